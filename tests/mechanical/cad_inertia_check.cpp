// cad_inertia_check OPENSCAD MECHANICAL_DIR WORK_DIR
//
// CAD and inertia figures must never disagree: renders the bolt with 0..3 nuts and the disc
// from mechanical/*.scad (which include the same rapid_params.scad that rapid reads), integrates
// the meshes exactly (tests/mechanical/stl_mesh.h), and compares with what rapid computes from
// the parameter file (ident::boltNutInertia): masses and J_Bolt, J_Nut per slot within 0.3 %
// (the CAD's round parts are 96-gons). Also prints the CAD inertia of the disc and shaft+hub and
// checks they leave room in the measured J_B = 3.37e-5 kg·m² for the chuck and bearings.
// Exit 0 on agreement, 1 otherwise.

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>

#include "app/rig_params.h"
#include "ident/disc_loads.h"
#include "tests/mechanical/stl_mesh.h"

namespace {

namespace fs = std::filesystem;
using rapid::mechanical::checkMesh;
using rapid::mechanical::MeshReport;
using rapid::mechanical::readAsciiStl;

int failures = 0;

MeshReport render(const std::string& openscad, const fs::path& scad, const fs::path& stl,
                  const std::string& defines = "") {
  const std::string cmd = "'" + openscad + "' --hardwarnings " + defines + " -o '" + stl.string() +
                          "' '" + scad.string() + "' >/dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error("openscad failed: " + cmd);
  }
  MeshReport r = checkMesh(readAsciiStl(stl.string()));
  for (const auto& p : r.problems) {
    std::fprintf(stderr, "%s: %s\n", stl.c_str(), p.c_str());
    ++failures;
  }
  return r;
}

void compare(const char* what, double cad, double rapid_value, double tolerance) {
  const double rel = cad / rapid_value - 1.0;
  const bool ok = std::abs(rel) <= tolerance;
  std::printf("%-28s CAD %.6e  rapid %.6e  (%+.3f %%) %s\n", what, cad, rapid_value, 100.0 * rel,
              ok ? "ok" : "MISMATCH");
  if (!ok) ++failures;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: cad_inertia_check OPENSCAD MECHANICAL_DIR WORK_DIR\n");
    return 2;
  }
  const std::string openscad = argv[1];
  const fs::path mech = argv[2];
  const fs::path work = argv[3];
  try {
    fs::create_directories(work);
    const auto params = rapid::app::readRigParams(mech / "rapid_params.scad");
    const auto geometry = rapid::app::boltNutGeometry(params);
    const auto in = rapid::ident::boltNutInertia(geometry);
    const double steel = params.get("steel_density_kg_m3");
    const double alu = params.get("disc_density_kg_m3");
    constexpr double kMm3 = 1e-9, kMm5 = 1e-15;

    double j_prev = 0.0, v_prev = 0.0;
    for (int n = 0; n <= geometry.max_nuts_per_bolt; ++n) {
      const MeshReport r =
          render(openscad, mech / "bolt_with_nuts.scad",
                 work / ("bolt_" + std::to_string(n) + ".stl"), "-D n_nuts=" + std::to_string(n));
      const double j = steel * r.izz * kMm5;
      const double m = steel * r.volume * kMm3;
      if (n == 0) {
        compare("bolt mass kg", m, in.bolt_geometric_mass_kg, 3e-3);
        compare("J_Bolt kg*m^2", j, in.jbolt_kgm2 * in.bolt_geometric_mass_kg / in.bolt_mass_kg,
                3e-3);
      } else {
        const auto slot = static_cast<std::size_t>(n - 1);
        const std::string label = "J_Nut slot " + std::to_string(n - 1) + " kg*m^2";
        compare(("nut " + std::to_string(n - 1) + " mass kg").c_str(), m - steel * v_prev * kMm3,
                in.nut_geometric_mass_kg, 3e-3);
        compare(label.c_str(), j - j_prev,
                in.jnut_slot_kgm2[slot] * in.nut_geometric_mass_kg / in.nut_mass_kg, 3e-3);
      }
      j_prev = j;
      v_prev = r.volume;
    }

    const MeshReport disc = render(openscad, mech / "disc.scad", work / "disc.stl");
    const MeshReport shaft = render(openscad, mech / "shaft_hub.scad", work / "shaft_hub.stl");
    const double j_disc = alu * disc.izz * kMm5;
    const double j_shaft = alu * shaft.ixx * kMm5;  // the shaft model lies along x
    std::printf("disc (CAD)                   mass %.4f kg, J %.4e kg*m^2\n",
                alu * disc.volume * kMm3, j_disc);
    std::printf("shaft + hub (CAD)            mass %.4f kg, J %.4e kg*m^2\n",
                alu * shaft.volume * kMm3, j_shaft);
    constexpr double kMeasuredJb = 3.37e-5;
    std::printf("measured J_B %.3e leaves %.3e kg*m^2 for chuck, bearings, encoder\n", kMeasuredJb,
                kMeasuredJb - j_disc - j_shaft);
    if (!(j_disc + j_shaft < kMeasuredJb)) {
      std::fprintf(stderr, "the CAD disc and shaft alone exceed the measured J_B\n");
      ++failures;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cad_inertia_check: %s\n", e.what());
    return 1;
  }
  return failures == 0 ? 0 : 1;
}
