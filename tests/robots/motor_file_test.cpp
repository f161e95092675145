#include "robots/motor_file.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>

#include "tests/temp_dir.h"

namespace rapid::robots {
namespace {

using rapid::testing::TempDir;

const std::filesystem::path kFixture =
    std::filesystem::path(RAPID_SOURCE_DIR) / "fixtures/motors/maxon-amax22-64.json";

std::string fixtureText() {
  std::ifstream in(kFixture);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

/// Expects parsing `text` to throw a message containing every fragment.
void expectRejected(const std::string& text, std::initializer_list<std::string> fragments) {
  try {
    (void)parseMotorParameters(text, "m.json");
    ADD_FAILURE() << "accepted: " << text.substr(0, 200);
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    for (const auto& f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << msg;
  }
}

std::string mutate(const std::function<void(nlohmann::json&)>& edit) {
  auto j = nlohmann::json::parse(fixtureText());
  edit(j);
  return j.dump();
}

TEST(MotorFile, ParsesTheFixtureAndDerivesSigmaZeta) {
  const MotorParameters m = readMotorFile(kFixture);
  EXPECT_EQ(m.model, "Maxon A-max 22 64:1");
  ASSERT_TRUE(m.gear_ratio.has_value());
  EXPECT_DOUBLE_EQ(*m.gear_ratio, 64.0);
  EXPECT_DOUBLE_EQ(m.supply_v, 9.0);
  EXPECT_DOUBLE_EQ(m.r_ohm.value, 3.85);
  EXPECT_DOUBLE_EQ(m.k_nm_per_a.value, 0.361);
  EXPECT_FALSE(m.k_nm_per_a.se.has_value());
  EXPECT_DOUBLE_EQ(m.je_kgm2.value, 1.7e-3);
  EXPECT_DOUBLE_EQ(m.cm_nm.value, 5.1e-3);
  ASSERT_TRUE(m.stiction_nm.has_value());
  EXPECT_DOUBLE_EQ(*m.stiction_nm, 6.5e-3);
  // Hand arithmetic: σ = 0.361·9/3.85 = 0.843896..., ζ = 0.361²/3.85 = 0.0338496...
  EXPECT_NEAR(m.stallTorqueNm(), 0.8438961039, 1e-9);
  EXPECT_NEAR(m.backEmfDampingNmS(), 0.0338496104, 1e-9);
  EXPECT_TRUE(m.provenance.contains("source"));
}

TEST(MotorFile, WriteParseRoundTripsExactly) {
  MotorParameters m = readMotorFile(kFixture);
  m.serial = "SN-0042";
  m.k_nm_per_a.se = 1.0 / 3.0 * 1e-3;  // a value with no short decimal form
  m.r_ohm.value = 3.8512345678901234;
  m.provenance["trials"] = nlohmann::json::array({1, 2, 3});
  const std::string text = formatMotorParameters(m);
  const MotorParameters back = parseMotorParameters(text, "round.json");
  EXPECT_EQ(back.serial, m.serial);
  EXPECT_EQ(back.r_ohm.value, m.r_ohm.value);  // bit-exact is the claim under test
  EXPECT_EQ(*back.k_nm_per_a.se, *m.k_nm_per_a.se);
  EXPECT_EQ(back.je_kgm2.value, m.je_kgm2.value);
  EXPECT_EQ(*back.gear_ratio, *m.gear_ratio);
  EXPECT_EQ(back.provenance, m.provenance);
  EXPECT_EQ(formatMotorParameters(back), text);
}

TEST(MotorFile, WritesDerivedAndMotorSideBlocks) {
  const MotorParameters m = readMotorFile(kFixture);
  const auto j = nlohmann::json::parse(formatMotorParameters(m));
  EXPECT_EQ(j["schema"], "rapid-motor-params");
  EXPECT_EQ(j["schema_version"], 1);
  EXPECT_EQ(j["reference_side"], "output_shaft");
  EXPECT_TRUE(j.contains("reference_note"));
  EXPECT_NEAR(j["derived"]["stall_torque_nm"]["value"].get<double>(), 0.361 * 9 / 3.85, 1e-12);
  EXPECT_EQ(j["derived"]["stall_torque_nm"]["unit"], "N*m");
  EXPECT_NEAR(j["derived"]["backemf_damping_nm_s"]["value"].get<double>(), 0.361 * 0.361 / 3.85,
              1e-12);
  EXPECT_NEAR(j["motor_side"]["k_nm_per_a"]["value"].get<double>(), 0.361 / 64, 1e-15);
  EXPECT_NEAR(j["motor_side"]["je_kgm2"]["value"].get<double>(), 1.7e-3 / 4096, 1e-18);
  EXPECT_NEAR(j["motor_side"]["b_nm_s"]["value"].get<double>(), 9.5e-4 / 4096, 1e-18);
  EXPECT_NEAR(j["motor_side"]["cm_nm"]["value"].get<double>(), 5.1e-3 / 64, 1e-15);
  EXPECT_EQ(j["motor_side"]["je_kgm2"]["unit"], "kg*m^2");

  MotorParameters direct = m;
  direct.gear_ratio.reset();
  EXPECT_FALSE(nlohmann::json::parse(formatMotorParameters(direct)).contains("motor_side"));
}

TEST(MotorFile, RejectsWrongSchemaAndVersion) {
  expectRejected(mutate([](auto& j) { j["schema"] = "rapid-rig"; }),
                 {"m.json", "/schema", "expected \"rapid-motor-params\"", "got \"rapid-rig\""});
  expectRejected(mutate([](auto& j) { j["schema_version"] = 2; }),
                 {"/schema_version", "expected 1", "got"});
  expectRejected(mutate([](auto& j) { j.erase("schema"); }), {"/schema", "missing"});
}

TEST(MotorFile, RejectsMissingOrNonPositiveRAndK) {
  expectRejected(mutate([](auto& j) { j.erase("r_ohm"); }), {"/r_ohm", "missing"});
  expectRejected(mutate([](auto& j) { j["k_nm_per_a"]["value"] = -0.3; }),
                 {"m.json:1:", "/k_nm_per_a/value: expected a finite number > 0, got -0.3"});
  expectRejected(mutate([](auto& j) { j["r_ohm"]["value"] = 0; }),
                 {"/r_ohm/value", "> 0", "got 0"});
}

TEST(MotorFile, RejectsNegativeFrictionAndInertia) {
  expectRejected(mutate([](auto& j) { j["je_kgm2"]["value"] = -1e-3; }),
                 {"/je_kgm2/value", ">= 0"});
  expectRejected(mutate([](auto& j) { j["b_nm_s"]["value"] = -1e-3; }), {"/b_nm_s/value"});
  expectRejected(mutate([](auto& j) { j["cm_nm"]["value"] = -1e-3; }), {"/cm_nm/value"});
  // Zero friction is legal (an ideal motor).
  EXPECT_NO_THROW(
      (void)parseMotorParameters(mutate([](auto& j) { j["b_nm_s"]["value"] = 0; }), "m.json"));
}

TEST(MotorFile, RejectsWrongTypes) {
  expectRejected(mutate([](auto& j) { j["k_nm_per_a"] = 0.361; }),
                 {"/k_nm_per_a", "expected an object", "got 0.361"});
  expectRejected(mutate([](auto& j) { j["r_ohm"]["value"] = "3.85"; }),
                 {"/r_ohm/value", "got \"3.85\""});
  expectRejected(mutate([](auto& j) { j["model"] = 7; }), {"/model", "expected a string"});
  expectRejected(mutate([](auto& j) { j["r_ohm"]["unit"] = "kohm"; }),
                 {"/r_ohm/unit", "expected \"ohm\"", "got \"kohm\""});
  expectRejected(mutate([](auto& j) { j["gear_ratio"] = -64; }), {"/gear_ratio"});
  expectRejected("[1,2]", {"expected a JSON object"});
}

TEST(MotorFile, ReportsLineAndColumnOfSyntaxErrors) {
  expectRejected("{\n  \"schema\": \"rapid-motor-params\",\n  \"x\": ?\n}",
                 {"m.json:3:8: /x: expected a JSON value, got \"?\""});
}

// A range error found after the parse still names the line and column of the value, counted
// here by hand from the fixture's text.
TEST(MotorFile, ReportsLineAndColumnOfOutOfRangeValues) {
  std::string text = fixtureText();
  const std::string key = "\"r_ohm\": {\"value\": ";
  const std::size_t at = text.find(key);
  ASSERT_NE(at, std::string::npos);
  const std::size_t value_at = at + key.size();
  text.insert(value_at, "-");
  const std::size_t line =
      1 + static_cast<std::size_t>(
              std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(value_at), '\n'));
  const std::size_t column = value_at - text.rfind('\n', value_at - 1);
  expectRejected(text, {"m.json:" + std::to_string(line) + ":" + std::to_string(column) +
                        ": /r_ohm/value: expected a finite number > 0, got -3.85"});
}

TEST(MotorFile, RejectsInconsistentDerivedValues) {
  auto j = nlohmann::json::parse(formatMotorParameters(readMotorFile(kFixture)));
  j["k_nm_per_a"]["value"] = 0.5;  // edited by hand, derived block left stale
  expectRejected(j.dump(), {"/derived/stall_torque_nm/value", "inconsistent"});
}

TEST(MotorFile, WriteIsAtomicAndLeavesNoTemporary) {
  const TempDir scratch("motor-file");
  const std::filesystem::path& dir = scratch.path();
  const auto path = dir / "m.json";
  writeMotorFile(path, readMotorFile(kFixture));
  EXPECT_EQ(readMotorFile(path).k_nm_per_a.value, 0.361);
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1u);
  EXPECT_THROW(writeMotorFile(dir / "no-such-dir" / "m.json", readMotorFile(kFixture)),
               std::runtime_error);
  EXPECT_THROW((void)readMotorFile(dir / "absent.json"), std::runtime_error);
}

}  // namespace
}  // namespace rapid::robots
