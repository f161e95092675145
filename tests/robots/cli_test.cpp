// End-to-end: the real `rapid design mip` and `rapid sim mip` binaries.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>

#include "robots/mip.h"

namespace rapid::robots {
namespace {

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
  const auto dir = std::filesystem::temp_directory_path() / "rapid_robots_cli_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const auto csv = dir / "traj.csv";
  const auto html = dir / "mip.html";
  const CliRun r =
      run("sim mip --scenario push --duration 3 --json --out " + csv.string() + " --animate " +
          html.string() + " --plant-motor " + fixture("pololu-37d-18.75-catalogue.json"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_FALSE(j["fell"].get<bool>());
  EXPECT_EQ(j["samples"].get<int>(), 301);
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("t_s,phi_rad,theta_rad", 0), 0u);
  EXPECT_TRUE(std::filesystem::exists(html));
  EXPECT_EQ(run("sim mip --scenario fly --out " + csv.string()).exit_code, 2);
  EXPECT_EQ(run("sim mip").exit_code, 2);  // --out is required
  EXPECT_EQ(run("sim mip --motor /nonexistent.json --out " + csv.string()).exit_code, 3);
  EXPECT_EQ(run("sim mip --out " + (dir / "no-dir" / "t.csv").string()).exit_code, 3);
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 2u);  // no temporaries left behind
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace rapid::robots
