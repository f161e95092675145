// stl_check FILE.stl: fails (exit 1) unless the STL is a non-empty closed manifold with
// consistent outward orientation; prints triangles, vertices and volume.
// stl_check --self-test: the checker itself must reject broken meshes (a test that can fail).

#include <cstdio>
#include <exception>
#include <string>

#include "tests/mechanical/stl_mesh.h"

namespace {

using rapid::mechanical::checkMesh;
using rapid::mechanical::parseAsciiStl;

std::string facet(const char* a, const char* b, const char* c) {
  return std::string("facet normal 0 0 0\nouter loop\nvertex ") + a + "\nvertex " + b +
         "\nvertex " + c + "\nendloop\nendfacet\n";
}

int selfTest() {
  // Unit tetrahedron, outward orientation: volume 1/6.
  const char* o = "0 0 0";
  const char* x = "1 0 0";
  const char* y = "0 1 0";
  const char* z = "0 0 1";
  const std::string good = "solid t\n" + facet(o, y, x) + facet(o, x, z) + facet(o, z, y) +
                           facet(x, y, z) + "endsolid\n";
  const std::string hole =
      "solid t\n" + facet(o, y, x) + facet(o, x, z) + facet(o, z, y) + "endsolid\n";
  const std::string flipped = "solid t\n" + facet(o, y, x) + facet(o, x, z) + facet(o, z, y) +
                              facet(x, z, y) + "endsolid\n";
  const std::string inside_out = "solid t\n" + facet(o, x, y) + facet(o, z, x) + facet(o, y, z) +
                                 facet(x, z, y) + "endsolid\n";
  int failures = 0;
  auto expect = [&](bool ok, const char* what) {
    if (!ok) {
      std::fprintf(stderr, "self-test failed: %s\n", what);
      ++failures;
    }
  };
  const auto g = checkMesh(parseAsciiStl(good, "good"));
  expect(g.problems.empty(), "a closed tetrahedron passes");
  expect(std::abs(g.volume - 1.0 / 6.0) < 1e-12, "tetrahedron volume is 1/6");
  // ∫(x²+y²) over the unit tetrahedron = 2·(1/60) = 1/30.
  expect(std::abs(g.izz - 1.0 / 30.0) < 1e-12, "tetrahedron Izz is 1/30");
  expect(!checkMesh(parseAsciiStl(hole, "hole")).problems.empty(), "a missing face fails");
  expect(!checkMesh(parseAsciiStl(flipped, "flipped")).problems.empty(), "a flipped face fails");
  expect(!checkMesh(parseAsciiStl(inside_out, "inside-out")).problems.empty(),
         "inward normals fail");
  expect(!checkMesh(parseAsciiStl("solid e\nendsolid\n", "empty")).problems.empty(),
         "an empty mesh fails");
  bool threw = false;
  try {
    parseAsciiStl("\x01\x02 binary", "bin");
  } catch (const std::exception&) {
    threw = true;
  }
  expect(threw, "binary/garbage input is refused");
  if (failures == 0) std::printf("stl_check self-test: all checks behave\n");
  return failures == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 2 && std::string(argv[1]) == "--self-test") return selfTest();
  if (argc != 2) {
    std::fprintf(stderr, "usage: stl_check FILE.stl | --self-test\n");
    return 2;
  }
  try {
    const auto mesh = rapid::mechanical::readAsciiStl(argv[1]);
    const auto report = checkMesh(mesh);
    std::printf("%s: %zu triangles, %zu vertices, volume %.6g\n", argv[1], mesh.triangles.size(),
                mesh.vertices.size(), report.volume);
    for (const auto& p : report.problems) std::fprintf(stderr, "%s: %s\n", argv[1], p.c_str());
    return report.problems.empty() ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
