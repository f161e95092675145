// End-to-end tests of `rapid spindown` and `rapid rig` on the real binary, and the spin-down
// fixtures (fixtures/spindown/) against the simulator that made them.

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/rig_file.h"
#include "daq/spindown_sim.h"
#include "daq/trial_file.h"
#include "tests/temp_dir.h"

namespace rapid::app {
namespace {

namespace fs = std::filesystem;
using rapid::testing::TempDir;
using ::testing::HasSubstr;

const fs::path kSource = RAPID_SOURCE_DIR;
const fs::path kFixtures = kSource / "fixtures" / "spindown";

struct Fixture {
  const char* name;
  int bolts, nuts, direction;
  double peak_rad_s;
  daq::HandImpulse impulse;
  double friction_scale, phase;
};

// The truth is SpindownSimOptions' defaults: the seed's J_B, α, β and the parameter file's
// J_Bolt, J_Nut. Friction varies ±1 % between trials, as real bearings do.
const std::vector<Fixture> kSet{
    {"b0n0-ccw-35.csv", 0, 0, 1, 35.0, daq::HandImpulse::kHalfSine, 1.01, 0.1},
    {"b0n0-cw-25.csv", 0, 0, -1, 25.0, daq::HandImpulse::kRampDown, 0.99, 0.7},
    {"b4n12-ccw-30.csv", 4, 12, 1, 30.0, daq::HandImpulse::kRectangle, 0.995, 0.4},
    {"b4n12-cw-20.csv", 4, 12, -1, 20.0, daq::HandImpulse::kHalfSine, 1.005, 0.9},
    {"b8n24-ccw-20.csv", 8, 24, 1, 20.0, daq::HandImpulse::kRampDown, 1.0, 0.2},
    {"b8n24-cw-15.csv", 8, 24, -1, 15.0, daq::HandImpulse::kRectangle, 1.0, 0.5},
};

daq::Trial makeFixture(const Fixture& f) {
  daq::SpindownSimOptions o;
  o.bolts = f.bolts;
  o.nuts = f.nuts;
  o.direction = f.direction;
  o.peak_speed_rad_s = f.peak_rad_s;
  o.impulse = f.impulse;
  o.impulse_duration_s = 0.2;
  o.friction_scale = f.friction_scale;
  o.encoder_phase = f.phase;
  daq::Trial t = daq::simulateSpindown(o);
  t.metadata.set("fixture",
                 "regenerate with RAPID_REGENERATE_FIXTURES=1 app_tests "
                 "--gtest_filter=RigCli.FixturesAreTheSimulatorsOutput");
  return t;
}

daq::Trial makeNoSpin() {
  daq::Trial t;
  t.metadata.set("trial_kind", "spindown");
  t.metadata.set("disc_bolts", "0");
  t.metadata.set("disc_nuts", "0");
  t.metadata.set("note", "the disc was never spun: rest with encoder jitter only");
  for (int k = 0; k < 200; ++k) t.append({0.01 * k, 0.0, 0.0, 0.0, k % 7 == 0 ? 1 : 0});
  return t;
}

std::string readAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct CliRun {
  int code = -1;
  std::string out, err;
};

/// Each test's own scratch directory (ctest runs the tests of this file in parallel processes),
/// removed after it.
class RigCli : public ::testing::Test {
 protected:
  /// `rapid ARGS`, its output and errors captured in the test's directory.
  CliRun rapid(const std::vector<std::string>& args) const {
    std::string cmd = RAPID_BINARY;
    for (const auto& a : args) cmd += " '" + a + "'";
    cmd += " >" + (dir_ / "out").string() + " 2>" + (dir_ / "err").string();
    const int status = std::system(cmd.c_str());
    CliRun r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = readAll(dir_ / "out");
    r.err = readAll(dir_ / "err");
    return r;
  }
  const TempDir dir_{"rig-cli"};
};

TEST_F(RigCli, FixturesAreTheSimulatorsOutput) {
  const bool regenerate = std::getenv("RAPID_REGENERATE_FIXTURES") != nullptr;
  for (const Fixture& f : kSet) {
    const std::string text = daq::formatTrial(makeFixture(f));
    if (regenerate) daq::writeTrialFile(kFixtures / f.name, makeFixture(f));
    EXPECT_EQ(readAll(kFixtures / f.name), text) << f.name << " differs from the simulator";
  }
  if (regenerate) daq::writeTrialFile(kFixtures / "bad" / "no-spin.csv", makeNoSpin());
  EXPECT_EQ(readAll(kFixtures / "bad" / "no-spin.csv"), daq::formatTrial(makeNoSpin()));
}

std::vector<std::string> fixtureArgs() {
  std::vector<std::string> args{"spindown"};
  for (const Fixture& f : kSet) args.push_back((kFixtures / f.name).string());
  return args;
}

TEST_F(RigCli, SpindownCalibratesTheFixtureRigAndWritesTheRigFile) {
  const fs::path out = dir_ / "rig.json";
  auto args = fixtureArgs();
  args.insert(args.end(), {"--json", "--out", out.string()});
  const CliRun r = rapid(args);
  ASSERT_EQ(r.code, 0) << r.err;
  const RigFile rig = readRigFileWithProvenance(out);
  EXPECT_NEAR(rig.rig.jb_kgm2, 3.37e-5, 0.03 * 3.37e-5);
  EXPECT_NEAR(rig.rig.alpha_nm, 1.72e-3, 0.05 * 1.72e-3);
  EXPECT_NEAR(rig.rig.beta_per_s2, 2.68, 0.05 * 2.68);
  EXPECT_NEAR(rig.rig.jbolt_kgm2, 8.46713e-5, 1e-9);  // from the parameter file
  EXPECT_NEAR(rig.rig.jnut_kgm2, 2.49140e-5, 1e-9);
  ASSERT_EQ(rig.provenance.at("trials").size(), kSet.size());
  ASSERT_EQ(rig.provenance.at("configurations").size(), 3U);
  for (const auto& t : rig.provenance.at("trials")) EXPECT_GT(t.at("r2").get<double>(), 0.98);
  EXPECT_TRUE(rig.provenance.contains("eq_2_3"));  // the seed's 0, J_N, 2·J_N design
  EXPECT_TRUE(rig.provenance.contains("date"));
  // --json prints the same rig description.
  const auto printed = nlohmann::json::parse(r.out);
  EXPECT_DOUBLE_EQ(printed.at("jb_kgm2").get<double>(), rig.rig.jb_kgm2);
}

TEST_F(RigCli, SpindownFlagsOverrideTheParameterFile) {
  auto args = fixtureArgs();
  args.insert(args.end(), {"--jbolt", "9e-5", "--jnut", "2.5e-5", "--json"});
  const CliRun r = rapid(args);
  ASSERT_EQ(r.code, 0) << r.err;
  const RigFile rig = parseRigFile(r.out, "stdout");
  EXPECT_DOUBLE_EQ(rig.rig.jbolt_kgm2, 9e-5);
  EXPECT_DOUBLE_EQ(rig.rig.jnut_kgm2, 2.5e-5);
  EXPECT_EQ(rig.provenance.at("jbolt_jnut_source"), "command line");
}

TEST_F(RigCli, SpindownRefusesBadInputSayingWhich) {
  const fs::path out = dir_ / "refused.json";
  // Two configurations only.
  CliRun r = rapid({"spindown", (kFixtures / kSet[0].name).string(),
                    (kFixtures / kSet[5].name).string(), "--out", out.string()});
  EXPECT_EQ(r.code, 4);
  EXPECT_THAT(r.err, HasSubstr("need at least 3 disc configurations"));
  EXPECT_FALSE(fs::exists(out));
  // A trial without a coast-down.
  auto args = fixtureArgs();
  const std::string bad = (kFixtures / "bad" / "no-spin.csv").string();
  args.push_back(bad);
  r = rapid(args);
  EXPECT_EQ(r.code, 4);
  EXPECT_THAT(r.err, HasSubstr(bad + ": refused: no detectable coast-down"));
  // A sweep trial is not a spin-down.
  const fs::path sweep = dir_ / "sweep.csv";
  daq::Trial t = makeNoSpin();
  t.metadata.set("trial_kind", "sweep");
  daq::writeTrialFile(sweep, t);
  r = rapid({"spindown", sweep.string()});
  EXPECT_EQ(r.code, 3);
  EXPECT_THAT(r.err, HasSubstr("expected trial_kind: spindown"));
  // Not a file at all; a bad number.
  EXPECT_EQ(rapid({"spindown", "/nonexistent.csv"}).code, 3);
  EXPECT_EQ(rapid({"spindown", (kFixtures / kSet[0].name).string(), "--jbolt", "-1"}).code, 2);
  EXPECT_EQ(rapid({"spindown"}).code, 2);
}

TEST_F(RigCli, LoadsListsThirtyFiveAndRecommendsFourBoltsForTheSeedsMotor) {
  CliRun r = rapid(
      {"rig", "loads", "--json", "--rig", (kSource / "fixtures/rig/rapid-rig.json").string()});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto loads = nlohmann::json::parse(r.out);
  EXPECT_EQ(loads.at("count"), 35);
  ASSERT_EQ(loads.at("loads").size(), 35U);
  EXPECT_NEAR(loads.at("loads").at(0).at("total_kgm2").get<double>(), 3.37e-5, 1e-12);
  EXPECT_NEAR(loads.at("loads").at(34).at("total_kgm2").get<double>(), 1.31e-3, 0.005 * 1.31e-3);
  // Full load: every bolt carries all its nuts, so the placed and the eq. 2.9 values agree.
  EXPECT_NEAR(loads.at("loads").at(34).at("placed_kgm2").get<double>(),
              loads.at("loads").at(34).at("added_kgm2").get<double>(), 1e-8);
  r = rapid({"rig", "loads"});
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("35 loads"));
  r = rapid({"rig", "recommend", "--torque-nm", "0.01", "--json"});
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rec = nlohmann::json::parse(r.out);
  EXPECT_EQ(rec.at("bolts"), 4);
  EXPECT_EQ(rec.at("nuts"), 0);
  EXPECT_EQ(rapid({"rig", "recommend"}).code, 2);
  EXPECT_EQ(rapid({"rig", "recommend", "--torque-nm", "abc"}).code, 2);
  EXPECT_EQ(rapid({"rig", "bogus"}).code, 2);
  EXPECT_EQ(rapid({"rig", "params", "--help"}).code, 0);
}

TEST_F(RigCli, BadParameterFileIsReportedWithLineAndColumn) {
  const fs::path bad = dir_ / "bad.scad";
  std::ofstream(bad) << "disc_radius_mm = 26.25; // mm\nhole_count = 4 * 2; // 1\n";
  const CliRun r = rapid({"rig", "params", "--params", bad.string()});
  EXPECT_EQ(r.code, 3);
  EXPECT_THAT(r.err, HasSubstr(bad.string() + ":2:16: expected ';'"));
}

}  // namespace
}  // namespace rapid::app
