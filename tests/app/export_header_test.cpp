// Export: aggregation of stored identifications, the JSON motor file round trip through
// robots/motor_file.h, and the firmware header compiled as C99 and C++ with its values read back.

#include "app/header_export.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "robots/motor_file.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace rapid::app {
namespace {

using store::ResultRow;

using rapid::testing::TempDir;

ResultRow result(std::int64_t id, double k, bool with_rig = true) {
  ResultRow r;
  r.id = id;
  r.trial_id = id;
  r.motor_model = "Maxon A-max 22 64:1";
  r.motor_serial = "M1";
  r.gear_ratio = 64.0;
  r.supply_nominal_v = 9.0;
  r.method = "weighted";
  r.software_version = "0.1.0";
  r.r_ohm = {3.85, 0.02};
  r.k_nm_per_a = {k, 0.001};
  r.js_kgm2 = {2.07e-3, 1e-5};
  r.b_nm_s = {9.5e-4, 2e-5};
  r.cs_nm = {7.8e-3, 1e-4};
  if (with_rig) {
    r.je_kgm2 = ident::ParameterEstimate{1.7e-3, 1.1e-5};
    r.cm_nm = ident::ParameterEstimate{5.1e-3, 1.2e-4};
  }
  return r;
}

ExportSelection selection(std::vector<ResultRow> rows) {
  ExportSelection s;
  s.what = "motor 'M1'";
  s.results = std::move(rows);
  return s;
}

TEST(ExportAggregate, SingleResultKeepsItsStandardErrors) {
  const auto p = aggregateMotorParameters(selection({result(1, 0.361)}), std::nullopt);
  EXPECT_NEAR(p.k_nm_per_a.value, 0.361, 1e-15);
  ASSERT_TRUE(p.k_nm_per_a.se);
  EXPECT_NEAR(*p.k_nm_per_a.se, 0.001, 1e-15);
  EXPECT_NEAR(p.je_kgm2.value, 1.7e-3, 1e-18);
  EXPECT_NEAR(p.supply_v, 9.0, 1e-12);  // from the trials' supply_nominal_v
  ASSERT_TRUE(p.gear_ratio);
  EXPECT_NEAR(*p.gear_ratio, 64.0, 1e-12);
  EXPECT_EQ(p.serial, "M1");
  EXPECT_EQ(p.provenance["trials"].size(), 1u);
}

TEST(ExportAggregate, SeveralResultsGiveMeanAndStandardErrorOfTheMean) {
  // k = 0.36, 0.37, 0.38: mean 0.37, sample std 0.01, se = 0.01 / sqrt(3).
  const auto p = aggregateMotorParameters(
      selection({result(1, 0.36), result(2, 0.37), result(3, 0.38), result(4, 0.5, false)}), 12.0);
  EXPECT_NEAR(p.k_nm_per_a.value, 0.37, 1e-12);
  EXPECT_NEAR(*p.k_nm_per_a.se, 0.01 / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(p.supply_v, 12.0, 1e-12);
  // The result without a rig calibration is excluded, and says so.
  EXPECT_EQ(p.provenance["excluded_results_without_rig"], nlohmann::json::array({4}));
}

TEST(ExportAggregate, RefusesWithoutRigMixedModelsOrUnknownSupply) {
  EXPECT_THROW(aggregateMotorParameters(selection({result(1, 0.36, false)}), std::nullopt),
               ExportRefused);
  auto other = result(2, 0.36);
  other.motor_model = "Faulhaber 2224";
  EXPECT_THROW(aggregateMotorParameters(selection({result(1, 0.36), other}), std::nullopt),
               ExportRefused);
  auto no_supply = result(1, 0.36);
  no_supply.supply_nominal_v.reset();
  EXPECT_THROW(aggregateMotorParameters(selection({no_supply}), std::nullopt), ExportRefused);
  EXPECT_NO_THROW(aggregateMotorParameters(selection({no_supply}), 9.0));
}

TEST(ExportJson, RoundTripsThroughTheRobotsMotorFile) {
  TempDir dir("export");
  const auto p = aggregateMotorParameters(selection({result(1, 0.36), result(2, 0.37)}), 9.0);
  robots::writeMotorFile(dir / "m.json", p);
  const auto back = robots::readMotorFile(dir / "m.json");
  EXPECT_NEAR(back.k_nm_per_a.value, p.k_nm_per_a.value, 1e-15);
  EXPECT_NEAR(back.cm_nm.value, 5.1e-3, 1e-15);
  EXPECT_NEAR(back.stallTorqueNm(), 0.365 * 9.0 / 3.85, 1e-12);  // σ = k·V/r (eq. 2.8)
  EXPECT_EQ(back.provenance["selection"], "motor 'M1'");
}

/// Runs `cmd`, returning its exit status.
int shell(const std::string& cmd) {
  return std::system(cmd.c_str());
}

TEST(ExportHeader, CompilesAsC99AndCxxAndCarriesTheValues) {
  TempDir dir("header");
  auto p = aggregateMotorParameters(selection({result(1, 0.361)}), 9.0);
  p.model = "Maxon \"A-max\" 22 64:1 */ \\";  // quotes, comment end and backslash must survive
  const std::string header = formatMotorHeader(p, HeaderOptions{"AMAX22"});
  EXPECT_NE(header.find("#ifndef AMAX22_H"), std::string::npos);
  EXPECT_NE(header.find("#define AMAX22_K_NM_PER_A 0.361 "), std::string::npos) << header;
  EXPECT_NE(header.find("#define AMAX22_GEAR_RATIO 64.0"), std::string::npos) << header;
  EXPECT_NE(header.find("output shaft"), std::string::npos);
  testing::writeText(dir / "amax22.h", header);
  // Included twice (the guard), every constant used, printed at full precision.
  const std::string program = R"(#include "amax22.h"
#include "amax22.h"
#include <stdio.h>
int main(void) {
  printf("%.17g %.17g %.17g %.17g %.17g %.17g %.17g %d %s\n", AMAX22_R_OHM, AMAX22_K_NM_PER_A,
         AMAX22_JE_KGM2, AMAX22_B_NM_S, AMAX22_CM_NM, AMAX22_STALL_TORQUE_NM,
         AMAX22_MOTOR_SIDE_K_NM_PER_A, AMAX22_GEAR_RATIO_KNOWN, AMAX22_MODEL);
  return 0;
}
)";
  testing::writeText(dir / "main.c", program);
  testing::writeText(dir / "main.cpp", program);
  const std::string d = dir.path().string();
  ASSERT_EQ(shell("gcc -std=c99 -Wall -Wextra -Wpedantic -Werror -o " + d + "/c99 " + d +
                  "/main.c 2>" + d + "/c.err"),
            0)
      << testing::readText(dir / "c.err");
  ASSERT_EQ(shell("g++ -std=c++17 -Wall -Wextra -Wpedantic -Werror -o " + d + "/cxx " + d +
                  "/main.cpp 2>" + d + "/cxx.err"),
            0)
      << testing::readText(dir / "cxx.err");
  for (const char* exe : {"c99", "cxx"}) {
    ASSERT_EQ(shell(d + "/" + exe + " > " + d + "/" + exe + ".out"), 0);
    const std::string out = testing::readText(dir / (std::string(exe) + ".out"));
    double r = 0, k = 0, je = 0, b = 0, cm = 0, sigma = 0, k_motor = 0;
    int known = 0;
    ASSERT_EQ(std::sscanf(out.c_str(), "%lf %lf %lf %lf %lf %lf %lf %d", &r, &k, &je, &b, &cm,
                          &sigma, &k_motor, &known),
              8)
        << out;
    // Shortest round-trip literals read back to the same doubles (4 ulp here; in fact exact).
    EXPECT_DOUBLE_EQ(k, p.k_nm_per_a.value) << exe;
    EXPECT_DOUBLE_EQ(je, p.je_kgm2.value) << exe;
    EXPECT_NEAR(sigma, 0.361 * 9.0 / 3.85, 1e-12);
    EXPECT_NEAR(k_motor, 0.361 / 64.0, 1e-15);  // k/γ at the motor shaft
    EXPECT_EQ(known, 1);
    EXPECT_NE(out.find("Maxon \"A-max\" 22 64:1 */ \\"), std::string::npos) << out;
  }
}

TEST(ExportHeader, UnknownGearRatioOmitsMotorSideValues) {
  auto p = aggregateMotorParameters(selection({result(1, 0.361)}), 9.0);
  p.gear_ratio.reset();
  const std::string header = formatMotorHeader(p, HeaderOptions{});
  EXPECT_NE(header.find("#define RAPID_MOTOR_GEAR_RATIO_KNOWN 0"), std::string::npos);
  EXPECT_EQ(header.find("#define RAPID_MOTOR_MOTOR_SIDE"), std::string::npos);
  EXPECT_THROW(formatMotorHeader(p, HeaderOptions{"9bad-prefix"}), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::app
