// End-to-end: the real `rapid sim skysweeper` binary (exit codes, files, JSON).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "tests/app/rapid_process.h"
#include "tests/temp_dir.h"

namespace rapid::robots {
namespace {

namespace fs = std::filesystem;
using rapid::testing::readWhole;
using rapid::testing::runRapid;
using rapid::testing::TempDir;

class SkySweeperCli : public ::testing::Test {
 protected:
  const TempDir scratch_{"sky-cli"};
  const fs::path& dir_ = scratch_.path();
};

TEST_F(SkySweeperCli, ManeuverReachesItsEndConditionAndWritesEverything) {
  const auto r = runRapid({"sim", "skysweeper", "--maneuver", "backflip", "--cycles", "2", "--out",
                           "bf.csv", "--animate", "bf.html", "--json"},
                          dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["schema"], "rapid-sim");
  EXPECT_EQ(j["system"], "skysweeper");
  EXPECT_EQ(j["trajectory_file"], "bf.csv");
  EXPECT_EQ(j["maneuver"], "backflip");
  EXPECT_TRUE(j["reached"].get<bool>());
  EXPECT_TRUE(j["reason"].is_null());
  EXPECT_EQ(j["cycles_completed"], 2);
  EXPECT_GT(j["travel_per_cycle_m"].get<double>(), 0.3);
  EXPECT_GT(j["peak_swing_clamp_force_n"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j["seed_peak_swing_clamp_force_n"].get<double>(), 6.75);
  const std::string csv = readWhole(dir_ / "bf.csv");
  std::istringstream in(csv);
  std::string header, line;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("t_s,x_m,y_m,theta_rad,gamma_rad,alpha_rad", 0), 0u);
  std::size_t rows = 0;
  while (std::getline(in, line)) ++rows;
  EXPECT_EQ(rows, j["samples"].get<std::size_t>());
  EXPECT_NE(readWhole(dir_ / "bf.html").find("const D = {"), std::string::npos);
}

TEST_F(SkySweeperCli, TextSummaryNamesTheSeedsFigure) {
  const auto r = runRapid({"sim", "skysweeper", "--maneuver", "swing-up", "--ideal-sensors"}, dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("end condition reached"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("the seed: 6.75 N"), std::string::npos) << r.out;
}

TEST_F(SkySweeperCli, UsageErrorsExitTwo) {
  EXPECT_EQ(runRapid({"sim", "skysweeper"}, dir_).exit_code, 2);
  const auto bad = runRapid({"sim", "skysweeper", "--maneuver", "cartwheel"}, dir_);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("unknown maneuver 'cartwheel'"), std::string::npos) << bad.err;
  EXPECT_EQ(
      runRapid({"sim", "skysweeper", "--maneuver", "inchworm", "--cycles", "0"}, dir_).exit_code,
      2);
  const auto help = runRapid({"sim", "skysweeper", "--help"}, dir_);
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("swing-roll"), std::string::npos);
}

TEST_F(SkySweeperCli, DiagramPrintsTheStateMachine) {
  const auto r = runRapid({"sim", "skysweeper", "--maneuver", "inchworm", "--diagram"}, dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out.rfind("stateDiagram-v2\n", 0), 0u);
  EXPECT_NE(r.out.find("separation ≥ 145°"), std::string::npos);
}

TEST_F(SkySweeperCli, AnUnreachedEndConditionExitsFourWithTheReasonAndKeepsTheTrajectory) {
  const auto r = runRapid({"sim", "skysweeper", "--maneuver", "inchworm", "--cycles", "3",
                           "--max-duration", "1", "--out", "short.csv", "--json"},
                          dir_);
  EXPECT_EQ(r.exit_code, 4);
  EXPECT_NE(r.err.find("no end condition within 1"), std::string::npos) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out)["reached"].get<bool>());
  EXPECT_TRUE(fs::exists(dir_ / "short.csv"));
}

TEST_F(SkySweeperCli, ParamsFileGivesTheSameRunAsTheBuiltInPrototype) {
  const std::string file = std::string(RAPID_SOURCE_DIR) + "/robots/params/skysweeper.json";
  const auto a = runRapid({"sim", "skysweeper", "--maneuver", "swing-up", "--json"}, dir_);
  const auto b =
      runRapid({"sim", "skysweeper", "--maneuver", "swing-up", "--json", "--params", file}, dir_);
  ASSERT_EQ(a.exit_code, 0);
  ASSERT_EQ(b.exit_code, 0) << b.err;
  EXPECT_EQ(a.out, b.out);
  std::ofstream(dir_ / "bad.json") << R"({"parameters": {"m_L": 0.2}})";
  const auto bad =
      runRapid({"sim", "skysweeper", "--maneuver", "swing-up", "--params", "bad.json"}, dir_);
  EXPECT_EQ(bad.exit_code, 3);
  EXPECT_NE(bad.err.find("missing parameter 'L'"), std::string::npos) << bad.err;
}

TEST_F(SkySweeperCli, AnUnwritableOutputIsAnInputError) {
  const auto r =
      runRapid({"sim", "skysweeper", "--maneuver", "swing-up", "--out", "no/such/dir/x.csv"}, dir_);
  EXPECT_EQ(r.exit_code, 3) << r.err;
}

}  // namespace
}  // namespace rapid::robots
