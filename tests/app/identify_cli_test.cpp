// End-to-end: `rapid identify` on shipped fixture trials, its JSON, its exit codes and errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "../ident/simulated_trial.h"
#include "daq/bench_model.h"
#include "daq/trial_file.h"
#include "rapid_process.h"
#include "tests/temp_dir.h"

namespace {

using rapid::testing::runRapid;
using rapid::testing::TempDir;
using ::testing::HasSubstr;

using rapid::testing::kFixtureRig;
using rapid::testing::kFixtureTrial;
using rapid::testing::kSourceDir;

class IdentifyCli : public ::testing::Test {
 protected:
  const TempDir scratch_{"identify-cli"};
  const std::filesystem::path& dir_ = scratch_.path();
};

TEST_F(IdentifyCli, JsonHasEveryKeyAndRecoversTheSimulatedMotor) {
  // The fixture was simulated from fixtures/motors/maxon-amax22-64.json on a disc with 4 bolts
  // and the rig of fixtures/rig/rapid-rig.json: J_E = 1.7e-3, c_M = 5.1e-3, r = 3.85, k = 0.361.
  const auto r = runRapid({"identify", kFixtureTrial, "--rig", kFixtureRig, "--json"}, dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  for (const char* key :
       {"r_ohm",    "k_nm_per_a",       "js_kgm2",  "b_nm_s",        "cs_nm",      "je_kgm2",
        "cm_nm",    "rmse_v",           "rmse_nm",  "mse_v2",        "mse_nm2",    "r2",
        "n_used",   "condition_number", "r_ohm_se", "k_nm_per_a_se", "js_kgm2_se", "b_nm_s_se",
        "cs_nm_se", "je_kgm2_se",       "cm_nm_se"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  EXPECT_FALSE(j.contains("offset_nm"));
  EXPECT_NEAR(j["r_ohm"].get<double>(), 3.85, 3.85 * 0.005);
  EXPECT_NEAR(j["k_nm_per_a"].get<double>(), 0.361, 0.361 * 0.005);
  EXPECT_NEAR(j["je_kgm2"].get<double>(), 1.7e-3, 1.7e-3 * 0.02);
  EXPECT_NEAR(j["cm_nm"].get<double>(), 5.1e-3, 5.1e-3 * 0.05);
  EXPECT_NEAR(j["b_nm_s"].get<double>(), 9.5e-4, 9.5e-4 * 0.05);
  EXPECT_EQ(j["method"], "weighted");
  EXPECT_GT(j["r2"].get<double>(), 0.99);
}

TEST_F(IdentifyCli, WithoutARigJeAndCmAreNull) {
  const auto r = runRapid({"identify", kFixtureTrial, "--json"}, dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["je_kgm2"].is_null());
  EXPECT_TRUE(j["cm_nm"].is_null());
}

TEST_F(IdentifyCli, TableNamesUnitsAndThePaperMethodDiffers) {
  const auto table = runRapid({"identify", kFixtureTrial}, dir_);
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_THAT(table.out, HasSubstr("ohm"));
  EXPECT_THAT(table.out, HasSubstr("N*m/A"));
  EXPECT_THAT(table.out, HasSubstr("condition number"));
  const auto paper = runRapid({"identify", kFixtureTrial, "--method", "paper", "--json"}, dir_);
  ASSERT_EQ(paper.exit_code, 0) << paper.err;
  const auto j = nlohmann::json::parse(paper.out);
  EXPECT_EQ(j["method"], "paper");
  EXPECT_GT(std::abs(j["r_ohm"].get<double>() - 3.85), 0.05 * 3.85);  // the biased baseline
}

TEST_F(IdentifyCli, OptionsForKnownKOffsetAndSmoothingInSeconds) {
  const auto r = runRapid({"identify", kFixtureTrial, "--json", "--k-nm-per-a", "0.361", "--offset",
                           "--smoothing-window", "0.21s", "--smoothing-sigma", "0.035s"},
                          dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["k_given"].get<bool>());
  EXPECT_DOUBLE_EQ(j["k_nm_per_a"].get<double>(), 0.361);
  ASSERT_TRUE(j.contains("offset_nm"));
  EXPECT_LT(std::abs(j["offset_nm"].get<double>()), 5e-4);  // the plant has no offset
}

TEST_F(IdentifyCli, UsageErrorsExitTwo) {
  EXPECT_EQ(runRapid({"identify"}, dir_).exit_code, 2);
  const auto bad_method = runRapid({"identify", kFixtureTrial, "--method", "magic"}, dir_);
  EXPECT_EQ(bad_method.exit_code, 2);
  EXPECT_THAT(bad_method.err, HasSubstr("magic"));
  EXPECT_EQ(runRapid({"identify", kFixtureTrial, "--smoothing-window", "20"}, dir_).exit_code, 2);
  EXPECT_EQ(runRapid({"identify", kFixtureTrial, "--smoothing-window", "abc"}, dir_).exit_code, 2);
  const auto help = runRapid({"identify", "--help"}, dir_);
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.out, HasSubstr("Exit codes"));
}

TEST_F(IdentifyCli, InvalidInputExitsThreeWithFileLineColumn) {
  EXPECT_EQ(runRapid({"identify", (dir_ / "missing.csv").string()}, dir_).exit_code, 3);
  std::ofstream(dir_ / "bad.csv")
      << "# rapid-trial: 1\ntime_s,duty,supply_v,current_a,encoder_counts\n"
         "0,0,9,0,0\n0.01,1.5,9,0,0\n";
  const auto r = runRapid({"identify", (dir_ / "bad.csv").string()}, dir_);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("bad.csv:4:"));
  const auto bad_rig =
      runRapid({"identify", kFixtureTrial, "--rig", (dir_ / "none.json").string()}, dir_);
  EXPECT_EQ(bad_rig.exit_code, 3);
}

TEST_F(IdentifyCli, ATrialThatCannotSupportTheFitIsRefusedWithExitFour) {
  rapid::daq::BenchPlant plant(rapid::daq::BenchPlantParameters{}, 1);
  const std::vector<double> zero(2000, 0.0);
  const auto still = rapid::daq::simulateTrial(plant, zero, 100.0);
  rapid::daq::writeTrialFile(dir_ / "still.csv", still);
  const auto r = runRapid({"identify", (dir_ / "still.csv").string()}, dir_);
  EXPECT_EQ(r.exit_code, 4);
  EXPECT_THAT(r.err, HasSubstr("refused"));
}

TEST_F(IdentifyCli, ASpindownTrialIsNotAnIdentificationInput) {
  rapid::daq::Trial t = rapid::daq::readTrialFile(kFixtureTrial);
  t.metadata.set("trial_kind", "spindown");
  rapid::daq::writeTrialFile(dir_ / "spin.csv", t);
  const auto r = runRapid({"identify", (dir_ / "spin.csv").string()}, dir_);
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("spindown"));
}

using rapid::ident::testing::currentDriveDisc;

TEST_F(IdentifyCli, ACurrentDriveTrialSaysItselfThatItIsTorqueOnly) {
  const rapid::daq::BenchPlantParameters p = currentDriveDisc();
  const auto t = rapid::ident::testing::simulatePositionControl(p, 3, 30.0, 1000.0, 8.0, 0.15, 3.0);
  ASSERT_EQ(t.metadata.get("drive"), std::optional<std::string>("current"));
  const std::string file = (dir_ / "servo.csv").string();
  rapid::daq::writeTrialFile(file, t);

  // Without k the torque balance cannot be scaled: refused, naming the option.
  const auto no_k = runRapid({"identify", file}, dir_);
  EXPECT_EQ(no_k.exit_code, 4) << no_k.err;
  EXPECT_THAT(no_k.err, HasSubstr("--k-nm-per-a"));

  const auto r = runRapid({"identify", file, "--k-nm-per-a", "0.361", "--json"}, dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_TRUE(j["r_ohm"].is_null());
  EXPECT_TRUE(j["r_ohm_se"].is_null());
  EXPECT_TRUE(j["rmse_v"].is_null());
  EXPECT_EQ(j["not_identified"], nlohmann::json::array({"r_ohm"}));
  EXPECT_TRUE(j["torque_only"].get<bool>());
  EXPECT_NEAR(j["js_kgm2"].get<double>(), p.js_kgm2, 0.01 * p.js_kgm2);
  EXPECT_NEAR(j["b_nm_s"].get<double>(), p.b_nm_s, 0.05 * p.b_nm_s);
  EXPECT_NEAR(j["cs_nm"].get<double>(), p.cs_nm, 0.05 * p.cs_nm);
  EXPECT_GT(j["js_kgm2_se"].get<double>(), 0.0);

  const auto table = runRapid({"identify", file, "--k-nm-per-a", "0.361"}, dir_);
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_THAT(table.out, HasSubstr("not identified"));

  // Validated on another run of the same axis, driven by that run's logged current.
  const std::string other = (dir_ / "servo2.csv").string();
  rapid::daq::writeTrialFile(
      other, rapid::ident::testing::simulatePositionControl(p, 4, 30.0, 1000.0, 8.0, 0.15, 3.0));
  const auto v =
      runRapid({"identify", file, "--k-nm-per-a", "0.361", "--validate", other, "--json"}, dir_);
  ASSERT_EQ(v.exit_code, 0) << v.err;
  const auto jv = nlohmann::json::parse(v.out)["validation"];
  EXPECT_GT(jv["speed_fit_pct"].get<double>(), 90.0);
  EXPECT_TRUE(jv["current_fit_pct"].is_null());
  EXPECT_TRUE(jv["voltage_rmse_v"].is_null());
  EXPECT_GT(jv["torque_rmse_nm"].get<double>(), 0.0);
  EXPECT_FALSE(jv["poor"].get<bool>());
}

TEST_F(IdentifyCli, AnAllZeroDutyColumnWithoutTheOptionIsRefusedNamingIt) {
  auto t = rapid::ident::testing::simulatePositionControl(currentDriveDisc(), 3, 10.0, 1000.0, 8.0,
                                                          0.15, 3.0);
  t.metadata.erase("drive");  // an old log that does not say what drove it
  const std::string file = (dir_ / "servo.csv").string();
  rapid::daq::writeTrialFile(file, t);
  const auto r = runRapid({"identify", file}, dir_);
  EXPECT_EQ(r.exit_code, 4);
  EXPECT_THAT(r.err, HasSubstr("no voltage excitation"));
  EXPECT_THAT(r.err, HasSubstr("--torque-only"));
  EXPECT_EQ(runRapid({"identify", file, "--torque-only"}, dir_).exit_code, 2);  // needs k
  const auto ok = runRapid({"identify", file, "--torque-only", "--k-nm-per-a", "0.361"}, dir_);
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
}

TEST_F(IdentifyCli, ALinearAxisIsIdentifiedInSIUnits) {
  const rapid::daq::BenchPlantParameters p = rapid::ident::testing::linearCarriage();
  const auto t =
      rapid::ident::testing::simulatePositionControl(p, 5, 30.0, 1000.0, 4000.0, 60.0, 0.05);
  ASSERT_EQ(t.metadata.get("axis"), std::optional<std::string>("linear"));
  const std::string file = (dir_ / "carriage.csv").string();
  rapid::daq::writeTrialFile(file, t);
  const auto r = runRapid({"identify", file, "--k-nm-per-a", "1", "--json"}, dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["js_kgm2"].get<double>(), 2.0, 0.02);  // kg
  EXPECT_NEAR(j["b_nm_s"].get<double>(), 5.0, 0.25);   // N*s/m
  EXPECT_NEAR(j["cs_nm"].get<double>(), 3.0, 0.15);    // N

  auto no_scale = t;
  no_scale.metadata.erase("scale_m_per_count");
  rapid::daq::writeTrialFile(dir_ / "noscale.csv", no_scale);
  const auto bad =
      runRapid({"identify", (dir_ / "noscale.csv").string(), "--k-nm-per-a", "1"}, dir_);
  EXPECT_EQ(bad.exit_code, 3);
  EXPECT_THAT(bad.err, HasSubstr("scale_m_per_count"));
}

TEST_F(IdentifyCli, ValidationOnASecondTrialOfTheSameMotorAndOfAnother) {
  const std::string other = (kSourceDir / "fixtures/trials/amax22-sim-02.csv").string();
  const auto r = runRapid({"identify", kFixtureTrial, "--validate", other, "--json"}, dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto v = nlohmann::json::parse(r.out)["validation"];
  ASSERT_TRUE(v.is_object()) << r.out;
  EXPECT_EQ(v["source"], other);
  EXPECT_GT(v["speed_fit_pct"].get<double>(), 90.0);
  EXPECT_GT(v["current_fit_pct"].get<double>(), 50.0);
  EXPECT_GT(v["voltage_rmse_v"].get<double>(), 0.0);
  EXPECT_GT(v["torque_rmse_nm"].get<double>(), 0.0);
  EXPECT_FALSE(v["poor"].get<bool>()) << v["reason"];

  // A trial of a motor with twice the inertia and friction: the model does not explain it.
  rapid::daq::BenchPlantParameters p;
  p.js_kgm2 *= 2.0;
  p.cs_nm *= 3.0;
  p.stiction_nm = 1.3 * p.cs_nm;
  p.b_nm_s *= 3.0;
  rapid::daq::writeTrialFile(dir_ / "heavy.csv", rapid::ident::testing::simulateSweep(p, 7));
  const auto poor =
      runRapid({"identify", kFixtureTrial, "--validate", (dir_ / "heavy.csv").string()}, dir_);
  ASSERT_EQ(poor.exit_code, 0) << poor.err;
  EXPECT_THAT(poor.out, HasSubstr("POOR VALIDATION"));
  EXPECT_EQ(runRapid({"identify", kFixtureTrial, "--validate", (dir_ / "none.csv").string()}, dir_)
                .exit_code,
            3);
}

TEST_F(IdentifyCli, DefaultSmoothingIsInSecondsAtAnyRate) {
  rapid::daq::SweepOptions sweep;
  sweep.sample_rate_hz = 1000.0;
  sweep.duration_s = 20.0;
  rapid::daq::writeTrialFile(dir_ / "fast.csv", rapid::ident::testing::simulateSweep({}, 2, sweep));
  const std::string file = (dir_ / "fast.csv").string();
  // --no-store: the stored ids would differ between the two otherwise identical outputs.
  const auto by_default = runRapid({"identify", file, "--json", "--no-store"}, dir_);
  const auto in_seconds = runRapid({"identify", file, "--json", "--no-store", "--smoothing-window",
                                    "0.21s", "--smoothing-sigma", "0.035s", "--row-stride", "40"},
                                   dir_);
  ASSERT_EQ(by_default.exit_code, 0) << by_default.err;
  EXPECT_EQ(by_default.out, in_seconds.out);
  const auto j = nlohmann::json::parse(by_default.out);
  EXPECT_NEAR(j["r_ohm"].get<double>(), 3.85, 3.85 * 0.005);
}

}  // namespace
