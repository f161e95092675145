#pragma once
// ASCII STL reading and the checks CI applies to every rendered model: non-empty, closed
// 2-manifold with consistent orientation (every directed edge a->b used by exactly one triangle
// and its reverse b->a by exactly one other), positive enclosed volume; plus the volume and the
// second moment about the z axis by exact polyhedral integration (divergence theorem, one
// signed tetrahedron per triangle).
//
// Hand-rolled: no Debian library reads STL into something we can walk edge by edge without
// pulling in a mesh framework; the format is four keywords.

#include <array>
#include <cmath>
#include <cstddef>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace rapid::mechanical {

struct Mesh {
  std::vector<std::array<double, 3>> vertices;
  std::vector<std::array<std::size_t, 3>> triangles;
};

/// Parses ASCII STL text. Vertices are welded by exact coordinate (OpenSCAD writes a shared
/// vertex with identical digits). Throws std::runtime_error "source:line: ..." on bad syntax.
inline Mesh parseAsciiStl(const std::string& text, const std::string& source) {
  Mesh mesh;
  std::map<std::tuple<double, double, double>, std::size_t> index;
  std::istringstream in(text);
  std::string line;
  std::size_t line_no = 0;
  std::vector<std::size_t> loop;
  bool seen_solid = false;
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream words(line);
    std::string word;
    if (!(words >> word)) continue;
    auto fail = [&](const std::string& what) {
      throw std::runtime_error(source + ":" + std::to_string(line_no) + ": " + what);
    };
    if (word == "solid") {
      seen_solid = true;
    } else if (word == "vertex") {
      double x = 0, y = 0, z = 0;
      if (!(words >> x >> y >> z)) fail("expected three coordinates after 'vertex'");
      auto [it, inserted] = index.try_emplace({x, y, z}, mesh.vertices.size());
      if (inserted) mesh.vertices.push_back({x, y, z});
      loop.push_back(it->second);
    } else if (word == "outer") {
      loop.clear();
    } else if (word == "endloop") {
      if (loop.size() != 3) fail("a facet with " + std::to_string(loop.size()) + " vertices");
      mesh.triangles.push_back({loop[0], loop[1], loop[2]});
    } else if (word != "facet" && word != "endfacet" && word != "endsolid") {
      fail("unexpected '" + word + "' (only ASCII STL is read)");
    }
  }
  if (!seen_solid) throw std::runtime_error(source + ": not an ASCII STL file (no 'solid')");
  return mesh;
}

inline Mesh readAsciiStl(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path + ": cannot open");
  std::ostringstream s;
  s << f.rdbuf();
  return parseAsciiStl(s.str(), path);
}

struct MeshReport {
  std::vector<std::string> problems;  ///< empty when the mesh passes
  double volume = 0.0;                ///< enclosed volume (units³)
  double izz = 0.0;                   ///< ∫(x² + y²) dV about the z axis (units⁵)
  double ixx = 0.0;                   ///< ∫(y² + z²) dV about the x axis (units⁵)
};

inline MeshReport checkMesh(const Mesh& mesh) {
  MeshReport r;
  if (mesh.triangles.empty()) {
    r.problems.push_back("empty mesh (no triangles)");
    return r;
  }
  std::map<std::pair<std::size_t, std::size_t>, int> directed;
  std::size_t degenerate = 0;
  for (const auto& t : mesh.triangles) {
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
      ++degenerate;
      continue;
    }
    for (int k = 0; k < 3; ++k)
      ++directed[{t[static_cast<std::size_t>(k)], t[static_cast<std::size_t>((k + 1) % 3)]}];
  }
  if (degenerate > 0) r.problems.push_back(std::to_string(degenerate) + " degenerate triangles");
  std::size_t open = 0, repeated = 0;
  for (const auto& [edge, count] : directed) {
    if (count > 1) ++repeated;  // two triangles traverse a->b: flipped or non-manifold
    auto it = directed.find({edge.second, edge.first});
    if (it == directed.end()) ++open;  // nobody traverses b->a: a hole
  }
  if (open > 0) r.problems.push_back(std::to_string(open) + " edges without a neighbour (holes)");
  if (repeated > 0) {
    r.problems.push_back(std::to_string(repeated) +
                         " directed edges used twice (inconsistent orientation or non-manifold)");
  }
  // Signed tetrahedra (0, a, b, c): V = a·(b×c)/6; ∫x² dV = V/20·(Σx_i² + (Σx_i)²) over the
  // four vertices, the origin contributing zero.
  for (const auto& t : mesh.triangles) {
    const auto& a = mesh.vertices[t[0]];
    const auto& b = mesh.vertices[t[1]];
    const auto& c = mesh.vertices[t[2]];
    const double v = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) +
                      a[2] * (b[0] * c[1] - b[1] * c[0])) /
                     6.0;
    r.volume += v;
    std::array<double, 3> m2{};  // ∫x², ∫y², ∫z² of this tetrahedron
    for (std::size_t i = 0; i < 3; ++i) {
      const double sum = a[i] + b[i] + c[i];
      m2[i] = v / 20.0 * (a[i] * a[i] + b[i] * b[i] + c[i] * c[i] + sum * sum);
    }
    r.izz += m2[0] + m2[1];
    r.ixx += m2[1] + m2[2];
  }
  if (!(r.volume > 0.0)) {
    r.problems.push_back("enclosed volume " + std::to_string(r.volume) +
                         " is not positive (normals point inwards)");
  }
  return r;
}

}  // namespace rapid::mechanical
