#include "app/rig_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "tests/temp_dir.h"

namespace rapid::app {
namespace {

using rapid::testing::TempDir;
using ::testing::HasSubstr;

std::string rigFileErrorOf(std::string_view json) {
  try {
    parseRigFile(json, "rig.json");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

constexpr std::string_view kGood =
    R"({"jb_kgm2": 3.37e-5, "alpha_nm": 1.72e-3, "beta_per_s2": 2.68,
        "jbolt_kgm2": 5.0e-5, "jnut_kgm2": 3.65e-5, "provenance": {"trials": ["a.csv"]}})";

TEST(RigFile, ParsesTheDocumentedExample) {
  const RigFile f = parseRigFile(kGood, "rig.json");
  EXPECT_DOUBLE_EQ(f.rig.jb_kgm2, 3.37e-5);
  EXPECT_DOUBLE_EQ(f.rig.alpha_nm, 1.72e-3);
  EXPECT_DOUBLE_EQ(f.rig.beta_per_s2, 2.68);
  EXPECT_DOUBLE_EQ(f.rig.jbolt_kgm2, 5.0e-5);
  EXPECT_DOUBLE_EQ(f.rig.jnut_kgm2, 3.65e-5);
  EXPECT_EQ(f.provenance.at("trials").at(0), "a.csv");
  EXPECT_DOUBLE_EQ(parseRigCalibration(kGood, "x").jb_kgm2, 3.37e-5);
}

TEST(RigFile, NegativeValueNamesFileFieldAndValue) {
  EXPECT_EQ(rigFileErrorOf(R"({"jb_kgm2": -1, "alpha_nm": 0, "beta_per_s2": 0, "jbolt_kgm2": 0,
                        "jnut_kgm2": 0})"),
            "rig.json:1:13: /jb_kgm2: expected a finite number >= 0, got -1");
}

TEST(RigFile, WrongTypeMissingAndUnknownFieldsAreRefused) {
  EXPECT_THAT(rigFileErrorOf(R"({"jb_kgm2": "3e-5", "alpha_nm": 0, "beta_per_s2": 0,
                          "jbolt_kgm2": 0, "jnut_kgm2": 0})"),
              HasSubstr("rig.json:1:13: /jb_kgm2: expected a finite number >= 0, got \"3e-5\""));
  EXPECT_THAT(
      rigFileErrorOf(R"({"jb_kgm2": 1, "alpha_nm": 0, "beta_per_s2": 0, "jbolt_kgm2": 0})"),
      HasSubstr("rig.json:1:1: /jnut_kgm2: expected a finite number >= 0, got nothing (missing)"));
  EXPECT_THAT(rigFileErrorOf(R"({"jb_kgm2": 1, "alpha_nm": 0, "beta_per_s2": 0, "jbolt_kgm2": 0,
                          "jnut_kgm2": 0, "jbolts_kgm2": 1})"),
              HasSubstr("rig.json:2:58: /jbolts_kgm2: expected a key among \"jb_kgm2\""));
  EXPECT_THAT(
      rigFileErrorOf(R"({"jb_kgm2": 1, "alpha_nm": 0, "beta_per_s2": 0, "jbolt_kgm2": 0,
                          "jnut_kgm2": 0, "schema": "rapid-motor-params"})"),
      HasSubstr("rig.json:2:53: /schema: expected \"rapid-rig\", got \"rapid-motor-params\""));
  EXPECT_THAT(rigFileErrorOf("[1, 2]"),
              HasSubstr("rig.json:1:1: /: expected a JSON object, got [1,2]"));
  EXPECT_THAT(rigFileErrorOf(R"({"jb_kgm2": 1, "alpha_nm": 0, "beta_per_s2": 0, "jbolt_kgm2": 0,
                          "jnut_kgm2": 0, "provenance": 3})"),
              HasSubstr("rig.json:2:57: /provenance: expected an object, got 3"));
}

TEST(RigFile, SyntaxErrorGivesLineAndColumn) {
  EXPECT_THAT(rigFileErrorOf("{\n  \"jb_kgm2\": 1,\n  oops\n}"),
              HasSubstr("rig.json:3:3: /: expected a key string, got \"oops\" (invalid literal)"));
}

TEST(RigFile, WriteThenReadRoundTripsExactly) {
  const TempDir scratch("rig-file");
  const std::filesystem::path& dir = scratch.path();
  const auto path = dir / "rig.json";
  ident::RigCalibration rig{3.3712345678901e-5, 1.72e-3, 2.68, 4.1e-5, 1.23456789e-5};
  writeRigFile(path, rig, {{"date", "2026-12-12"}});
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir), {}), 1);  // no temporary
  const RigFile back = readRigFileWithProvenance(path);
  EXPECT_EQ(back.rig.jb_kgm2, rig.jb_kgm2);  // shortest round-trip formatting: bit-exact
  EXPECT_EQ(back.rig.jnut_kgm2, rig.jnut_kgm2);
  EXPECT_EQ(back.provenance.at("date"), "2026-12-12");
}

TEST(RigFile, WriterRefusesInvalidValuesAndLeavesNoFile) {
  const TempDir scratch("rig-file");
  const std::filesystem::path& dir = scratch.path();
  const auto path = dir / "rig.json";
  ident::RigCalibration rig{-1.0, 0, 0, 0, 0};
  EXPECT_THROW(writeRigFile(path, rig), std::invalid_argument);
  EXPECT_FALSE(std::filesystem::exists(path));
  EXPECT_THROW(writeRigFile(dir / "no" / "such" / "dir.json", {}), std::runtime_error);
}

TEST(RigFile, MissingFileIsNamed) {
  try {
    readRigFile("/nonexistent/rig.json");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(),
                HasSubstr("/nonexistent/rig.json: cannot open for reading: No such file"));
  }
}

TEST(RigFile, FixtureParses) {
  const RigFile f = readRigFileWithProvenance(std::filesystem::path(RAPID_SOURCE_DIR) /
                                              "fixtures/rig/rapid-rig.json");
  EXPECT_NEAR(f.rig.jb_kgm2, 3.37e-5, 1e-12);
  EXPECT_NEAR(f.rig.alpha_nm, 1.72e-3, 1e-12);
  EXPECT_NEAR(f.rig.beta_per_s2, 2.68, 1e-12);
  EXPECT_GT(f.rig.jbolt_kgm2, 0.0);
  EXPECT_GT(f.rig.jnut_kgm2, 0.0);
}

}  // namespace
}  // namespace rapid::app
