// Validation on a second trial (ident/validation.h): the MATLAB compare fit, the free-run
// simulation against the bench model's truth, and validateMotor's flags.
#include "ident/validation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "ident/signal.h"
#include "simulated_trial.h"

namespace rapid::ident {
namespace {

using testing::inputOf;
using testing::simulateSweep;

TEST(CompareFit, IsMatlabsNormalisedRootMeanSquareFit) {
  std::vector<double> y, perfect, mean, noisy;
  double sum = 0.0, err2 = 0.0, var2 = 0.0;
  for (int k = 0; k < 200; ++k) y.push_back(std::sin(0.1 * k) + 0.3);
  for (double v : y) sum += v;
  const double ybar = sum / static_cast<double>(y.size());
  for (std::size_t k = 0; k < y.size(); ++k) {
    perfect.push_back(y[k]);
    mean.push_back(ybar);
    const double e = 0.05 * std::cos(0.37 * static_cast<double>(k));
    noisy.push_back(y[k] + e);
    err2 += e * e;
    var2 += (y[k] - ybar) * (y[k] - ybar);
  }
  EXPECT_DOUBLE_EQ(compareFitPercent(y, perfect), 100.0);
  EXPECT_NEAR(compareFitPercent(y, mean), 0.0, 1e-12);
  EXPECT_NEAR(compareFitPercent(y, noisy), 100.0 * (1.0 - std::sqrt(err2 / var2)), 1e-12);
  noisy[5] = std::nan("");  // samples where either is not finite are left out
  EXPECT_TRUE(std::isfinite(compareFitPercent(y, noisy)));
  EXPECT_TRUE(std::isnan(compareFitPercent(std::vector<double>(5, 1.0), perfect)));
}

MotorModel truthOf(const daq::BenchPlantParameters& p) {
  MotorModel m;
  m.r_ohm = p.r_ohm;
  m.k_nm_per_a = p.k_nm_per_a;
  m.js_kgm2 = p.js_kgm2;
  m.b_nm_s = p.b_nm_s;
  m.cs_nm = p.cs_nm;
  m.inductance_h = p.inductance_h;
  m.current_filter_tau_s = 1.0 / (2.0 * std::numbers::pi * p.current_filter_hz);
  return m;
}

TEST(SimulateMotor, ReproducesTheBenchModelFromItsOwnParameters) {
  // The bench model (daq/bench_model.h) integrates the same plant its own way; noise-free, no
  // supply sag and stiction at c_S, the free-run simulation from the logged voltage must follow
  // its speed and current closely. Quantised encoder speed and the logged supply stay.
  daq::BenchPlantParameters p;
  p.current_noise_a = p.current_lsb_a = p.supply_noise_v = p.supply_lsb_v = 0.0;
  p.supply_internal_ohm = 0.0;
  p.stiction_nm = p.cs_nm;
  const daq::Trial t = simulateSweep(p, 1);
  const FitInput in = inputOf(t);
  const SimulatedResponse sim = simulateMotor(truthOf(p), in);
  std::vector<double> theta(t.size()), speed(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) {
    theta[k] = static_cast<double>(t.encoder_counts[k]) * 2.0 * std::numbers::pi / 1e4;
  }
  fourthOrderDerivative(theta, 0.01, speed);
  EXPECT_GT(compareFitPercent(speed, sim.speed_rad_s), 99.0);
  EXPECT_GT(compareFitPercent(t.current_a, sim.current_a), 99.0);
  // A model with twice the inertia does not.
  MotorModel heavy = truthOf(p);
  heavy.js_kgm2 *= 2.0;
  EXPECT_LT(compareFitPercent(speed, simulateMotor(heavy, in).speed_rad_s), 90.0);
  EXPECT_THROW(simulateMotor(MotorModel{}, in), std::invalid_argument);
}

TEST(ValidateMotor, AGoodModelValidatesOnAnotherTrialAndABadOneIsFlagged) {
  const daq::BenchPlantParameters p;
  const daq::Trial a = simulateSweep(p, 1);
  const daq::Trial b = simulateSweep(p, 2);
  FitOptions o;
  o.inductance_h = p.inductance_h;
  const FitReport fit = identifyMotor(inputOf(a), o);
  const ValidationReport v = validateMotor(fit, o, inputOf(a), inputOf(b));
  EXPECT_EQ(v.n_samples, b.size());
  EXPECT_GT(v.speed_fit_pct, 95.0);
  EXPECT_GT(v.current_fit_pct, 90.0);
  EXPECT_NEAR(v.speed_fit_pct, v.estimation_speed_fit_pct, 2.0);
  EXPECT_FALSE(v.poor) << v.reason;
  // One-step-ahead residuals on B are those of the fit on A, give or take the noise.
  EXPECT_NEAR(v.voltage_rmse_v, fit.rmse_v, 0.2 * fit.rmse_v);
  EXPECT_NEAR(v.torque_rmse_nm, fit.rmse_nm, 0.2 * fit.rmse_nm);
  // The model of another motor (r and k off by half) validates poorly, and says why.
  FitReport wrong = fit;
  wrong.r_ohm.value *= 1.5;
  wrong.k_nm_per_a.value *= 0.6;
  const ValidationReport bad = validateMotor(wrong, o, inputOf(a), inputOf(b));
  EXPECT_TRUE(bad.poor);
  EXPECT_NE(bad.reason.find("below"), std::string::npos) << bad.reason;
  EXPECT_GT(bad.voltage_rmse_v, 3.0 * fit.rmse_v);
}

}  // namespace
}  // namespace rapid::ident
