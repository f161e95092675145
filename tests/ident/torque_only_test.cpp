// The torque balance alone (FitOptions::torque_only) on simulated current-controlled axes under
// position control at 1 kHz, against the plant's known parameters.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "ident/motor_fit.h"
#include "ident/validation.h"
#include "simulated_trial.h"

namespace rapid::ident {
namespace {

using testing::currentDriveDisc;
using testing::relErr;
using testing::simulatePositionControl;

FitInput inputAt(const daq::Trial& t, double rate_hz, const daq::BenchPlantParameters& p) {
  FitInput in{t.time_s, t.duty, t.supply_v, t.current_a, t.encoder_counts, rate_hz, p.encoder_cpr};
  in.units_per_count = p.scale_per_count;
  return in;
}

TEST(TorqueOnly, CurrentControlledAxisUnderPositionControlMeetsTheTargets) {
  const daq::BenchPlantParameters p = currentDriveDisc();
  const daq::Trial t = simulatePositionControl(p, 3, 30.0, 1000.0, 8.0, 0.15, 3.0);
  for (double d : t.duty) ASSERT_EQ(d, 0.0);  // the log holds no voltage
  EXPECT_EQ(t.metadata.get("drive"), std::optional<std::string>("current"));
  FitOptions o;
  o.torque_only = true;
  o.known_k_nm_per_a = p.k_nm_per_a;
  o.current_filter_hz = p.current_filter_hz;
  const FitInput in = inputAt(t, 1000.0, p);
  const FitReport r = identifyMotor(in, o);
  EXPECT_TRUE(r.torque_only);
  EXPECT_TRUE(std::isnan(r.r_ohm.value));
  ASSERT_EQ(r.not_identified.size(), 1u);
  EXPECT_EQ(r.not_identified[0], "r_ohm");
  EXPECT_EQ(r.k_nm_per_a.value, p.k_nm_per_a);
  EXPECT_LT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.01);
  EXPECT_LT(std::abs(relErr(r.b_nm_s.value, p.b_nm_s)), 0.05);
  EXPECT_LT(std::abs(relErr(r.cs_nm.value, p.cs_nm)), 0.05);
  EXPECT_GT(r.js_kgm2.se, 0.0);
  // The drive's current lags its interval mean by about the loop's time constant.
  ASSERT_TRUE(r.current_lag_s.has_value());
  EXPECT_NEAR(r.current_lag_s->value, p.current_loop_tau_s, 0.3 * p.current_loop_tau_s);
  EXPECT_TRUE(std::isnan(r.rmse_v));
  EXPECT_GT(r.rmse_nm, 0.0);
  // The model, driven by the logged current, reproduces the speed of another run.
  const daq::Trial other = simulatePositionControl(p, 4, 30.0, 1000.0, 8.0, 0.15, 3.0);
  const ValidationReport v = validateMotor(r, o, in, inputAt(other, 1000.0, p));
  EXPECT_GT(v.speed_fit_pct, 90.0);
  EXPECT_FALSE(v.poor) << v.reason;
  EXPECT_TRUE(std::isnan(v.current_fit_pct));
  EXPECT_TRUE(std::isnan(v.voltage_rmse_v));
  EXPECT_NEAR(v.torque_rmse_nm, r.rmse_nm, 0.3 * r.rmse_nm);
}

TEST(TorqueOnly, LinearAxisInSIUnits) {
  const daq::BenchPlantParameters p = testing::linearCarriage();
  const daq::Trial t = simulatePositionControl(p, 5, 30.0, 1000.0, 4000.0, 60.0, 0.05);
  EXPECT_EQ(t.metadata.get("axis"), std::optional<std::string>("linear"));
  FitOptions o;
  o.torque_only = true;
  o.known_k_nm_per_a = 1.0;
  o.current_filter_hz = p.current_filter_hz;
  const FitReport r = identifyMotor(inputAt(t, 1000.0, p), o);
  EXPECT_LT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.01);  // kg
  EXPECT_LT(std::abs(relErr(r.b_nm_s.value, p.b_nm_s)), 0.05);    // N·s/m
  EXPECT_LT(std::abs(relErr(r.cs_nm.value, p.cs_nm)), 0.05);      // N
}

TEST(TorqueOnly, AnAllZeroDutyColumnIsRefusedNamingTheOption) {
  const daq::BenchPlantParameters p = currentDriveDisc();
  const daq::Trial t = simulatePositionControl(p, 3, 5.0, 1000.0, 8.0, 0.15, 3.0);
  try {
    identifyMotor(inputAt(t, 1000.0, p));
    FAIL() << "expected a refusal";
  } catch (const IdentificationRefused& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("no voltage excitation"), std::string::npos) << what;
    EXPECT_NE(what.find("--torque-only"), std::string::npos) << what;
  }
}

TEST(TorqueOnly, NeedsTheTorqueConstant) {
  FitOptions o;
  o.torque_only = true;
  EXPECT_THROW(o.validate(), std::invalid_argument);
  o.known_k_nm_per_a = 0.361;
  EXPECT_NO_THROW(o.validate());
}

}  // namespace
}  // namespace rapid::ident
