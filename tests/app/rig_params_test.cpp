#include "app/rig_params.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "app/rig_file.h"
#include "ident/disc_loads.h"

namespace rapid::app {
namespace {

using ::testing::HasSubstr;

std::string rigParamsErrorOf(std::string_view text) {
  try {
    parseRigParams(text, "p.scad");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(RigParams, AcceptsValidLinesWithValuesCommentsAndLines) {
  const RigParams p = parseRigParams(
      "// header\n\n  disc_radius_mm = 26.25; // mm, radius\nn = -3e2;//1, count\r\nk\t=\t4 ; // x",
      "p.scad");
  ASSERT_EQ(p.params().size(), 3U);
  EXPECT_DOUBLE_EQ(p.get("disc_radius_mm"), 26.25);
  EXPECT_EQ(p.find("disc_radius_mm")->comment, "mm, radius");
  EXPECT_EQ(p.find("disc_radius_mm")->line, 3U);
  EXPECT_DOUBLE_EQ(p.get("n"), -300.0);
  EXPECT_EQ(p.getInt("k"), 4);
  EXPECT_THAT([&] { (void)p.get("nope"); }, ::testing::Throws<std::runtime_error>());
}

TEST(RigParams, AnythingOutsideTheSubsetIsRefusedWithLineAndColumn) {
  EXPECT_EQ(rigParamsErrorOf("a = 1; // mm\nb = 2 * a; // mm\n"),
            "p.scad:2:7: expected ';' after the number, got \"* a; // mm\"");
  EXPECT_THAT(rigParamsErrorOf("a = 1;\n"), HasSubstr("p.scad:1:7: expected a trailing '// unit"));
  EXPECT_THAT(rigParamsErrorOf("a = 1; //   \n"), HasSubstr("p.scad:1:10: expected a unit"));
  EXPECT_THAT(rigParamsErrorOf("include <x.scad>\n"),
              HasSubstr("p.scad:1:9: expected '=' after 'include'"));
  EXPECT_THAT(rigParamsErrorOf("\n\n  Disc = 1; // mm\n"),
              HasSubstr("p.scad:3:3: expected a parameter"));
  EXPECT_THAT(rigParamsErrorOf("a = .5; // mm\n"),
              HasSubstr("p.scad:1:5: expected a plain decimal"));
  EXPECT_THAT(rigParamsErrorOf("a = [1, 2]; // mm\n"), HasSubstr("p.scad:1:5:"));
  EXPECT_THAT(rigParamsErrorOf("/* block */\n"), HasSubstr("p.scad:1:1:"));
  EXPECT_THAT(rigParamsErrorOf("a = 1e999; // mm\n"),
              HasSubstr("p.scad:1:5: expected a finite number"));
  EXPECT_EQ(rigParamsErrorOf("a = 1; // mm\nb = 1; // mm\n a = 2; // mm\n"),
            "p.scad:3:2: 'a' repeats the parameter of line 1");
  EXPECT_THAT([] { (void)parseRigParams("h = 2.5; // 1\n", "p").getInt("h"); },
              ::testing::ThrowsMessage<std::runtime_error>(HasSubstr("p:1: h = 2.5")));
}

TEST(RigParams, MissingOrBadGeometryNamesTheSource) {
  EXPECT_THAT([] { (void)boltNutGeometry(parseRigParams("a = 1; // mm\n", "p.scad")); },
              ::testing::ThrowsMessage<std::runtime_error>(
                  HasSubstr("p.scad: missing parameter 'hole_count'")));
}

// The repository's parameter file against an independent calculation: the same ISO geometry
// evaluated by a separate Python script (shown in mechanical/README.md, "Arithmetic"), whose
// results are typed in here.
TEST(RigParams, RepositoryFileGivesTheDocumentedInertiasAndTheSeedsRange) {
  const RigParams p = readRigParams(defaultRigParamsPath());
  const ident::BoltNutInertia in = ident::boltNutInertia(boltNutGeometry(p));
  // Masses in the file are the ISO-geometry masses (to their printed digits).
  EXPECT_NEAR(in.bolt_geometric_mass_kg, 0.0252022, 1e-7);
  EXPECT_NEAR(in.nut_geometric_mass_kg, 0.0056465, 1e-7);
  EXPECT_NEAR(in.bolt_mass_kg / in.bolt_geometric_mass_kg, 1.0, 1e-4);
  EXPECT_NEAR(in.nut_mass_kg / in.nut_geometric_mass_kg, 1.0, 1e-4);
  EXPECT_NEAR(in.jbolt_kgm2, 8.46713e-5, 1e-9);
  EXPECT_NEAR(in.jnut_kgm2, 2.49140e-5, 1e-9);
  ASSERT_EQ(in.jnut_slot_kgm2.size(), 3U);
  EXPECT_NEAR(in.jnut_slot_kgm2[0], 3.00730e-5, 1e-9);
  EXPECT_NEAR(in.jnut_slot_kgm2[2], 1.99288e-5, 1e-9);

  // Seed, section 5.3.1: 35 distinct loads from 3.37e-5 to 1.31e-3 kg·m².
  const auto loads = ident::enumerateDiscLoads(
      p.getInt("hole_count"), p.getInt("nuts_per_bolt_max"), in.jbolt_kgm2, in.jnut_kgm2);
  ASSERT_EQ(loads.size(), 35U);
  const double jb = 3.37e-5;
  EXPECT_NEAR(jb + loads.back().added_kgm2, 1.31e-3, 0.005 * 1.31e-3);
  EXPECT_GT(ident::smallestRelativeGap(loads), 0.01);  // every load at least 1 % from the next

  // The rig fixture carries these values.
  const ident::RigCalibration rig =
      readRigFile(std::filesystem::path(RAPID_SOURCE_DIR) / "fixtures/rig/rapid-rig.json");
  EXPECT_NEAR(rig.jbolt_kgm2, in.jbolt_kgm2, 1e-4 * in.jbolt_kgm2);
  EXPECT_NEAR(rig.jnut_kgm2, in.jnut_kgm2, 1e-4 * in.jnut_kgm2);
}

}  // namespace
}  // namespace rapid::app
