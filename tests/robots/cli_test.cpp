// End-to-end: the real `rapid design mip` and `rapid sim mip` binaries.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "robots/mip.h"
#include "tests/robots/test_params.h"
#include "tests/sanitized_build.h"
#include "tests/temp_dir.h"

namespace rapid::robots {
namespace {

using rapid::testing::TempDir;

struct CliRun {
  int exit_code = -1;
  std::string out;
};

CliRun run(const std::string& args) {
  const std::string cmd = std::string(RAPID_BINARY) + " " + args + " 2>/dev/null";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string fixture(const char* name) {
  return std::string(RAPID_SOURCE_DIR) + "/fixtures/motors/" + name;
}

TEST(Cli, DesignMipJsonMatchesTheLibrary) {
  const CliRun r = run("design mip --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key : {"A", "B", "K", "Ki", "eigenvalues", "eigenvalues_i"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  const MipController c = designMipController(MipModel(eyeFlingParameters()));
  ASSERT_EQ(j["K"][0].size(), 4u);
  ASSERT_EQ(j["Ki"][0].size(), 5u);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(j["K"][0][i].get<double>(), c.k(i), 1e-12 * c.k.norm());
  for (const auto& z : j["eigenvalues"]) {
    EXPECT_LT(std::hypot(z[0].get<double>(), z[1].get<double>()), 1.0);
  }
  const CliRun with_motor =
      run("design mip --motor " + fixture("pololu-37d-18.75-dyno.json") + " --json");
  ASSERT_EQ(with_motor.exit_code, 0);
  EXPECT_NEAR(nlohmann::json::parse(with_motor.out)["K"][0][1].get<double>(), c.k(1), 1e-9);
}

TEST(Cli, DesignRejectsBadInput) {
  EXPECT_EQ(run("design").exit_code, 2);
  EXPECT_EQ(run("design robot").exit_code, 2);
  EXPECT_EQ(run("design mip --robot segway").exit_code, 2);
  EXPECT_EQ(run("design mip --motor /nonexistent/m.json").exit_code, 3);
  EXPECT_EQ(run("design mip --help").exit_code, 0);
}

TEST(Cli, SimMipWritesTrajectoryAndAnimation) {
  const TempDir scratch("robots-cli");
  const std::filesystem::path& dir = scratch.path();
  const auto csv = dir / "traj.csv";
  const auto html = dir / "mip.html";
  const CliRun r =
      run("sim mip --scenario push --duration 3 --json --out " + csv.string() + " --animate " +
          html.string() + " --plant-motor " + fixture("pololu-37d-18.75-catalogue.json"));
  // 3 s is too short for the push's end condition against the Coulomb-friction plant: exit 4
  // with the reason, the trajectory and animation still written.
  EXPECT_EQ(r.exit_code, 4) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["fell"].get<bool>());
  EXPECT_FALSE(j["reached"].get<bool>());
  EXPECT_EQ(j["samples"].get<int>(), 301);
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("t_s,phi_rad,theta_rad", 0), 0u);
  EXPECT_TRUE(std::filesystem::exists(html));
  EXPECT_EQ(run("sim mip --scenario fly --out " + csv.string()).exit_code, 2);
  EXPECT_EQ(run("sim mip --animate " + (dir / "only.html").string()).exit_code, 0);  // no --out
  std::filesystem::remove(dir / "only.html");
  EXPECT_EQ(run("sim mip --motor /nonexistent.json --out " + csv.string()).exit_code, 3);
  EXPECT_EQ(run("sim mip --out " + (dir / "no-dir" / "t.csv").string()).exit_code, 3);
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 2u);  // no temporaries left behind
}

using test::robotParamsPath;

TEST(Cli, RobotEvalPrintsTheIssuesJsonForm) {
  const CliRun r =
      run("robot eval switchblade-v --params " + robotParamsPath("switchblade-v.json") +
          " --q 0,0,0.3,-0.2 --qd 0,0,1,0 --u 0.1,-0.2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  std::vector<std::string> keys;
  for (const auto& [k, v] : j.items()) keys.push_back(k);
  std::sort(keys.begin(), keys.end());
  EXPECT_EQ(keys, (std::vector<std::string>{"F", "M", "model", "q_names", "qdd"}));
  EXPECT_EQ(j["q_names"], (nlohmann::json{"x", "phi", "alpha", "theta"}));
  ASSERT_EQ(j["M"].size(), 4u);
  EXPECT_NEAR(j["M"][0][2].get<double>(), -0.8 * 0.13 * std::cos(0.3), 1e-12);  // −m_T L_T cos α
  const double qdd_x = j["qdd"][0].get<double>(), qdd_phi = j["qdd"][1].get<double>();
  EXPECT_NEAR(qdd_x + 0.045 * qdd_phi, 0.0, 1e-12);  // constrained: no slip
  for (const char* contact : {"NS", "T", "C", "TC"}) {
    EXPECT_EQ(
        run(std::string("robot eval switchblade-perch --params ") +
            robotParamsPath("switchblade-perch.json") +
            " --q 0.07068583470577035,0,1.5707963267948966,1 --qd 0,0,0,0 --u 0,0 --contact " +
            contact)
            .exit_code,
        0)
        << contact;
  }
}

TEST(Cli, RobotEvalRefusesWrongCountsNamesAndStates) {
  const std::string v = " --params " + robotParamsPath("switchblade-v.json");
  EXPECT_EQ(run("robot eval switchblade-v" + v + " --q 0,0,0 --qd 0,0,0,0 --u 0,0").exit_code, 2);
  EXPECT_EQ(run("robot eval switchblade-v" + v + " --q 0,0,0,0 --qd 0,0,0,0 --u 0").exit_code, 2);
  EXPECT_EQ(run("robot eval switchblade-v" + v + " --q 0,0,0,x --qd 0,0,0,0 --u 0,0").exit_code, 2);
  EXPECT_EQ(run("robot eval skysweeper-x" + v + " --q 0 --qd 0 --u 0").exit_code, 2);
  EXPECT_EQ(run("robot eval switchblade-v" + v + " --q 0.1,0,0,0 --qd 0,0,0,0 --u 0,0").exit_code,
            3);  // off x + r phi = 0
  EXPECT_EQ(run("robot eval switchblade-v --params " + robotParamsPath("switchbot.json") +
                " --q 0,0,0,0 --qd 0,0,0,0 --u 0,0")
                .exit_code,
            3);  // unknown and missing symbols
  EXPECT_EQ(run("robot eval switchblade-v" + v + " --q 0,0,0,0 --qd 0,0,0,0 --u 0,0 --contact T")
                .exit_code,
            2);
}

TEST(Cli, PlatformScenariosEndOnTheirConditionAndAreListedInHelp) {
  const CliRun help = run("sim --help");
  for (const char* s : {"upright", "c-rotate", "perch-hold", "perch-climb", "stand", "moonwalk"}) {
    EXPECT_NE(help.out.find(s), std::string::npos) << s;
  }
  const TempDir scratch("robots-cli-platforms");
  const std::filesystem::path& dir = scratch.path();
  const CliRun ok =
      run("sim switchbot --scenario stand --json --animate " + (dir / "s.html").string());
  ASSERT_EQ(ok.exit_code, 0) << ok.out;
  const auto j = nlohmann::json::parse(ok.out);
  EXPECT_TRUE(j["reached"].get<bool>());
  EXPECT_FALSE(j["end_condition"].get<std::string>().empty());
  EXPECT_TRUE(std::filesystem::exists(dir / "s.html"));
  const CliRun cut = run("sim switchblade --scenario upright --duration 1 --json");
  EXPECT_EQ(cut.exit_code, 4);  // too short for its end condition: refused with the reason
  EXPECT_FALSE(nlohmann::json::parse(cut.out)["reason"].get<std::string>().empty());
  EXPECT_EQ(run("sim switchblade --scenario fly").exit_code, 2);
  EXPECT_EQ(run("sim switchblade").exit_code, 2);
  // Every platform reads its sensors by default (--ideal-sensors: the truth), and says so with
  // its noise seed in the JSON; the opt-in --sensors is gone.
  EXPECT_TRUE(j["ideal_sensors"].is_boolean());
  EXPECT_FALSE(j["ideal_sensors"].get<bool>());
  EXPECT_EQ(j["seed"].get<int>(), 1);
  // The moonwalk through the CLI too, but not in the sanitizer pass: there its two 13 s runs
  // made this test take 41 s, and Switchbot.StandsAndMoonwalksThroughItsSensorsAndIdeally runs
  // both (seed 2 through the sensors, and ideally) among its four, instrumented, in that pass.
  std::vector<std::string> scenarios = {"switchblade --scenario upright",
                                        "switchbot --scenario stand"};
  if (!testing::kSanitizedBuild) scenarios.emplace_back("switchbot --scenario moonwalk");
  for (const std::string& scenario : scenarios) {
    const CliRun sensed = run("sim " + scenario + " --seed 2 --json");
    const CliRun ideal = run("sim " + scenario + " --ideal-sensors --json");
    ASSERT_EQ(sensed.exit_code, 0) << scenario << ": " << sensed.out;
    ASSERT_EQ(ideal.exit_code, 0) << scenario << ": " << ideal.out;
    const auto js = nlohmann::json::parse(sensed.out), ji = nlohmann::json::parse(ideal.out);
    // Through the sensors the hold jitters at the loop's noise floor; ideally it comes to rest.
    EXPECT_GT(js["settling_rms"].get<double>(), 10 * ji["settling_rms"].get<double>()) << scenario;
    EXPECT_LT(js["settling_rms"].get<double>(), js["settling_rms_below"].get<double>()) << scenario;
    EXPECT_FALSE(js["ideal_sensors"].get<bool>()) << scenario;
    EXPECT_EQ(js["seed"].get<int>(), 2) << scenario;
    EXPECT_TRUE(ji["ideal_sensors"].get<bool>()) << scenario;
  }
  const auto mip = nlohmann::json::parse(run("sim mip --ideal-sensors --seed 4 --json").out);
  EXPECT_TRUE(mip["ideal_sensors"].get<bool>());
  EXPECT_EQ(mip["seed"].get<int>(), 4);
  EXPECT_EQ(run("sim switchbot --scenario stand --sensors").exit_code, 2);
  EXPECT_EQ(run("sim mip --sensors").exit_code, 2);
}

TEST(Cli, MipDriveDefaultDurationReachesItsEndCondition) {
  const CliRun r = run("sim mip --scenario drive --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["reached"].get<bool>());
  EXPECT_NEAR(j["final_position_m"].get<double>(), 0.5, 0.02);
  EXPECT_EQ(run("sim mip --scenario drive --duration 4.99").exit_code, 4);
  const CliRun design = run("design mip --json");
  EXPECT_NEAR(nlohmann::json::parse(design.out)["sigma_supply_v"].get<double>(), 11.1, 1e-12);
}

}  // namespace
}  // namespace rapid::robots
