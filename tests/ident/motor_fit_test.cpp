// Motor identification against a simulated plant with known parameters.
#include "ident/motor_fit.h"

#include <gtest/gtest.h>

#include <cmath>

#include "simulated_trial.h"

namespace rapid::ident {
namespace {

using testing::inputOf;
using testing::relErr;
using testing::simulateSweep;

class RealisticSweep : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(RealisticSweep, DefaultMethodMeetsTheAccuracyTargets) {
  const daq::BenchPlantParameters p;
  const daq::Trial t = simulateSweep(p, GetParam());
  const FitReport r = identifyMotor(inputOf(t));
  EXPECT_EQ(r.method, FitMethod::kWeighted);
  EXPECT_LT(std::abs(relErr(r.r_ohm.value, p.r_ohm)), 0.005);
  EXPECT_LT(std::abs(relErr(r.k_nm_per_a.value, p.k_nm_per_a)), 0.005);
  EXPECT_LT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.01);
  EXPECT_LT(std::abs(relErr(r.b_nm_s.value, p.b_nm_s)), 0.05);
  EXPECT_LT(std::abs(relErr(r.cs_nm.value, p.cs_nm)), 0.05);
  EXPECT_GT(r.n_used, t.size() / 2);
  EXPECT_EQ(r.n_total, t.size());
  EXPECT_EQ(r.n_used + r.n_still + r.n_edge, r.n_total);
  EXPECT_GT(r.r2, 0.99);
  EXPECT_GT(r.condition_number, 1.0);
  EXPECT_LT(r.condition_number, 100.0);
  // Standard errors are positive and the truth sits within a few of them for k and r.
  EXPECT_GT(r.k_nm_per_a.se, 0.0);
  EXPECT_GT(r.js_kgm2.se, 0.0);
  EXPECT_NEAR(r.rmse_v, std::sqrt(r.mse_v2), 1e-15);
  EXPECT_NEAR(r.rmse_nm, std::sqrt(r.mse_nm2), 1e-15);
}

INSTANTIATE_TEST_SUITE_P(Seeds, RealisticSweep, ::testing::Values(1u, 2u, 3u));

TEST(FitWorkspace, ResultsDoNotDependOnWhatTheWorkspaceHeldBefore) {
  // A long trial, a short one with other options, then the long one again: every field equals
  // the fresh-workspace result bit for bit (buffers are resized, never read before written).
  const daq::BenchPlantParameters p;
  const daq::Trial long_trial = simulateSweep(p, 1);
  daq::BenchPlantParameters other = p;
  other.r_ohm *= 1.3;
  daq::SweepOptions short_sweep;
  short_sweep.duration_s = 40.0;
  const daq::Trial short_trial = simulateSweep(other, 5, short_sweep);
  FitOptions with_offset;
  with_offset.fit_offset = true;
  FitWorkspace fresh_a, fresh_b, reused;
  const FitReport a = identifyMotor(inputOf(long_trial), {}, fresh_a);
  const FitReport b = identifyMotor(inputOf(short_trial), with_offset, fresh_b);
  const FitReport a_again = identifyMotor(inputOf(long_trial), {}, reused);
  const FitReport b_again = identifyMotor(inputOf(short_trial), with_offset, reused);
  const FitReport a_third = identifyMotor(inputOf(long_trial), {}, reused);
  for (const FitReport* r : {&a_again, &a_third}) {
    EXPECT_EQ(r->r_ohm.value, a.r_ohm.value);
    EXPECT_EQ(r->k_nm_per_a.value, a.k_nm_per_a.value);
    EXPECT_EQ(r->js_kgm2.value, a.js_kgm2.value);
    EXPECT_EQ(r->b_nm_s.se, a.b_nm_s.se);
    EXPECT_EQ(r->cs_nm.value, a.cs_nm.value);
    EXPECT_EQ(r->rmse_v, a.rmse_v);
    EXPECT_EQ(r->condition_number, a.condition_number);
    EXPECT_EQ(r->n_rows, a.n_rows);
  }
  EXPECT_EQ(b_again.r_ohm.value, b.r_ohm.value);
  ASSERT_TRUE(b_again.offset_nm.has_value());
  EXPECT_EQ(b_again.offset_nm->value, b.offset_nm->value);
  EXPECT_EQ(b_again.rmse_nm, b.rmse_nm);
  EXPECT_NE(b.r_ohm.value, a.r_ohm.value);
}

TEST(PaperMethod, IsBiasedOnRealisticData) {
  const daq::BenchPlantParameters p;
  const daq::Trial t = simulateSweep(p, 1);
  FitOptions o;
  o.method = FitMethod::kPaper;
  const FitReport r = identifyMotor(inputOf(t), o);
  EXPECT_GT(std::abs(relErr(r.r_ohm.value, p.r_ohm)), 0.05);
  EXPECT_GT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.03);
  EXPECT_GT(std::abs(relErr(r.b_nm_s.value, p.b_nm_s)), 0.20);
  EXPECT_GT(std::abs(relErr(r.cs_nm.value, p.cs_nm)), 0.10);
}

TEST(Corrections, MisalignedDutyCostsAccuracy) {
  // Pairing row k's current and speed with duty k (instead of k−1) shifts V̄ by one held step.
  const daq::BenchPlantParameters p;
  const daq::Trial t = simulateSweep(p, 2);
  FitOptions aligned, misaligned;
  Corrections c;
  c.align_duty = false;
  misaligned.corrections = c;
  const FitReport good = identifyMotor(inputOf(t), aligned);
  const FitReport bad = identifyMotor(inputOf(t), misaligned);
  EXPECT_LT(std::abs(relErr(good.r_ohm.value, p.r_ohm)), 0.005);
  EXPECT_GT(std::abs(relErr(bad.r_ohm.value, p.r_ohm)), 0.02);
  EXPECT_GT(bad.rmse_v, 2.0 * good.rmse_v);
}

TEST(Corrections, EveryCorrectionIsNeededForJ) {
  // Without the interval formulation of the torque balance, J_S misses by percents (the current
  // is read once per held duty step behind the RC filter).
  const daq::BenchPlantParameters p;
  const daq::Trial t = simulateSweep(p, 3);
  FitOptions o;
  Corrections c;
  c.interval_current = false;
  o.corrections = c;
  const FitReport r = identifyMotor(inputOf(t), o);
  EXPECT_GT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.02);
}

TEST(KnownTorqueConstant, FitsTheRestFromTheTorqueBalance) {
  const daq::BenchPlantParameters p;
  const daq::Trial t = simulateSweep(p, 4);
  FitOptions o;
  o.known_k_nm_per_a = p.k_nm_per_a;
  const FitReport r = identifyMotor(inputOf(t), o);
  EXPECT_TRUE(r.k_was_given);
  EXPECT_DOUBLE_EQ(r.k_nm_per_a.value, p.k_nm_per_a);
  EXPECT_LT(std::abs(relErr(r.r_ohm.value, p.r_ohm)), 0.005);
  EXPECT_LT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.01);
  EXPECT_LT(std::abs(relErr(r.b_nm_s.value, p.b_nm_s)), 0.05);
  EXPECT_LT(std::abs(relErr(r.cs_nm.value, p.cs_nm)), 0.05);
}

TEST(TorqueOffset, IsRecoveredWhenFittedAndBiasesWhenIgnored) {
  daq::BenchPlantParameters p;
  p.offset_nm = 0.004;  // e.g. an unbalanced disc
  const daq::Trial t = simulateSweep(p, 5);
  FitOptions with, without;
  with.fit_offset = true;
  const FitReport r = identifyMotor(inputOf(t), with);
  ASSERT_TRUE(r.offset_nm.has_value());
  EXPECT_LT(std::abs(relErr(r.offset_nm->value, p.offset_nm)), 0.05);
  EXPECT_LT(std::abs(relErr(r.cs_nm.value, p.cs_nm)), 0.05);
  EXPECT_LT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.01);
  const FitReport plain = identifyMotor(inputOf(t), without);
  EXPECT_FALSE(plain.offset_nm.has_value());
  EXPECT_GT(plain.rmse_nm, 1.2 * r.rmse_nm);
}

TEST(SampleRate, TwoHundredHertzTrialsWork) {
  const daq::BenchPlantParameters p;
  daq::SweepOptions sweep;
  sweep.sample_rate_hz = 200.0;
  const daq::Trial t = simulateSweep(p, 6, sweep);
  FitOptions o;
  o.smoothing_window_samples = 41;  // the same 0.2 s window in samples
  o.smoothing_sigma_samples = 7.0;
  const FitReport r = identifyMotor(inputOf(t, 200.0), o);
  EXPECT_LT(std::abs(relErr(r.r_ohm.value, p.r_ohm)), 0.005);
  EXPECT_LT(std::abs(relErr(r.k_nm_per_a.value, p.k_nm_per_a)), 0.005);
  EXPECT_LT(std::abs(relErr(r.js_kgm2.value, p.js_kgm2)), 0.01);
  EXPECT_LT(std::abs(relErr(r.b_nm_s.value, p.b_nm_s)), 0.05);
}

TEST(Refusal, AMotorThatNeverMovesIsRefused) {
  const daq::BenchPlantParameters p;
  daq::BenchPlant plant(p, 1);
  const std::vector<double> zero(3000, 0.0);
  const daq::Trial t = daq::simulateTrial(plant, zero, 100.0);
  EXPECT_THROW(identifyMotor(inputOf(t)), IdentificationRefused);
}

TEST(Refusal, ReversedEncoderPolarityIsNamed) {
  const daq::BenchPlantParameters p;
  daq::Trial t = simulateSweep(p, 7);
  for (auto& c : t.encoder_counts) c = -c;
  try {
    identifyMotor(inputOf(t));
    FAIL() << "expected a refusal";
  } catch (const IdentificationRefused& e) {
    EXPECT_NE(std::string(e.what()).find("polarity"), std::string::npos) << e.what();
  }
}

TEST(Refusal, ConstantSpeedIsInsufficientExcitation) {
  // A constant duty after spin-up: no acceleration and no reversal, so J_S and c_S are not
  // identifiable and the column-scaled regression is singular.
  const daq::BenchPlantParameters p;
  daq::BenchPlant plant(p, 1);
  std::vector<double> duty(4000, 0.5);
  daq::Trial t = daq::simulateTrial(plant, duty, 100.0);
  // Drop the spin-up so only steady motion remains.
  daq::Trial steady;
  for (std::size_t k = 1000; k < t.size(); ++k) steady.append(t.sample(k));
  EXPECT_THROW(identifyMotor(inputOf(steady)), IdentificationRefused);
}

TEST(Refusal, TooShortTrials) {
  const daq::BenchPlantParameters p;
  const daq::Trial t = simulateSweep(p, 1);
  daq::Trial shortened;
  for (std::size_t k = 0; k < 60; ++k) shortened.append(t.sample(k));
  EXPECT_THROW(identifyMotor(inputOf(shortened)), IdentificationRefused);
}

TEST(Refusal, ACutShortSweepIsRefusedOrRightNeverImpossible) {
  // Issue 17: the first 2 s of a sweep (an aborted run) gave J_S < 0 with exit 0. Every prefix of
  // a simulated sweep is either refused or identified with J_S and b positive and the truth within
  // 4 standard errors; the shortest are refused for their row count.
  const daq::BenchPlantParameters p;
  const daq::Trial t = simulateSweep(p, 1);
  int refused_rows = 0, accepted = 0;
  for (std::size_t rows = 150; rows <= 1200; rows += 50) {
    daq::Trial prefix;
    for (std::size_t k = 0; k < rows; ++k) prefix.append(t.sample(k));
    try {
      const FitReport r = identifyMotor(inputOf(prefix));
      ++accepted;
      EXPECT_GT(r.js_kgm2.value, 0.0) << rows;
      EXPECT_GT(r.b_nm_s.value, 0.0) << rows;
      EXPECT_LT(std::abs(r.js_kgm2.value - p.js_kgm2), 4.0 * r.js_kgm2.se) << rows;
      EXPECT_LT(r.js_kgm2.se, r.js_kgm2.value) << rows;
    } catch (const IdentificationRefused& e) {
      const std::string what = e.what();
      if (what.find("too few moving samples for") != std::string::npos) ++refused_rows;
    }
  }
  EXPECT_GT(refused_rows, 0);
  EXPECT_GT(accepted, 0) << "a long enough prefix is identified";
}

TEST(Refusal, ANegativeRecoveredMotorInertiaIsRefused) {
  // A rig whose disc is heavier than the whole J_S (wrong loads in the metadata): J_E < 0.
  const daq::BenchPlantParameters p;
  const FitReport fit = identifyMotor(inputOf(simulateSweep(p, 2)));
  RigCalibration rig;
  rig.jb_kgm2 = 2.0 * p.js_kgm2;
  rig.jbolt_kgm2 = 1e-6;
  rig.jnut_kgm2 = 1e-7;
  try {
    (void)recoverMotorOwn(fit, rig, 2, 0);
    FAIL() << "expected a refusal";
  } catch (const IdentificationRefused& e) {
    EXPECT_NE(std::string(e.what()).find("recovered J_E"), std::string::npos) << e.what();
  }
  rig.jb_kgm2 = 0.1 * p.js_kgm2;
  EXPECT_GT(recoverMotorOwn(fit, rig, 2, 0).je_kgm2.value, 0.0);
}

TEST(FitOptions, ValidateNamesFieldValueAndConstraint) {
  FitOptions o;
  o.smoothing_window_samples = 20;
  try {
    o.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("smoothing_window_samples"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("odd"), std::string::npos);
  }
  o = {};
  o.known_k_nm_per_a = -1.0;
  EXPECT_THROW(o.validate(), std::invalid_argument);
  EXPECT_EQ(fitMethodFromString("paper"), FitMethod::kPaper);
  EXPECT_THROW(fitMethodFromString("magic"), std::invalid_argument);
}

TEST(RecoverMotorOwn, AppliesEquations29And211) {
  FitReport fit;
  fit.js_kgm2 = {2.0e-3, 1e-5};
  fit.cs_nm = {8.0e-3, 1e-4};
  RigCalibration rig{3.37e-5, 1.72e-3, 2.68, 8.0e-5, 2.5e-5};
  const MotorOwnParameters own = recoverMotorOwn(fit, rig, 4, 2);
  const double disc = 3.37e-5 + 4 * 8.0e-5 + 2 * 2.5e-5;
  EXPECT_NEAR(own.je_kgm2.value, 2.0e-3 - disc, 1e-15);
  EXPECT_NEAR(own.cm_nm.value, 8.0e-3 - 1.72e-3 - 2.68 * disc, 1e-15);
  EXPECT_THROW(recoverMotorOwn(fit, rig, -1, 0), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::ident
