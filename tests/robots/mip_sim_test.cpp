// Closed-loop MIP simulation and the section 4.1 estimator.
#include "robots/mip_sim.h"
#include "base/numeric.h"

#include <gtest/gtest.h>

#include <cmath>

#include "robots/estimation.h"

namespace rapid::robots {
namespace {

using base::kRadPerDeg;

struct Fixture {
  MipModel model{eyeFlingParameters()};
  MipController controller = designMipController(model);
};

TEST(ComplementaryFilter, ConstantsSumToOneAndErrorDecaysGeometrically) {
  // With consistent data (acc = θ_k, h·gyro = θ_k − θ_{k−1}) the section 4.1 recursion gives
  // e_k = μ_GHP·e_{k−1}: any initial error decays by exactly μ_GHP per sample.
  const double h = 0.01;
  ComplementaryFilter f(0.5, h);
  EXPECT_NEAR(f.gyroHighPassConstant() + f.accelLowPassConstant(), 1.0, 1e-15);
  f.reset(0.1);  // true θ₀ = 0: initial error 0.1
  double prev = 0.0, err = 0.1;
  for (int k = 1; k <= 100; ++k) {
    const double th = 0.3 * std::sin(2.0 * k * h);
    const double est = f.update(th, (th - prev) / h);
    err *= f.gyroHighPassConstant();
    EXPECT_NEAR(est - th, err, 1e-12);
    prev = th;
  }
}

TEST(ComplementaryFilter, GyroBiasLeavesBiasOverCrossoverOffset) {
  // Steady state of gyroIntHP under a constant rate b: μ_GHP·h·b/(1 − μ_GHP) = b/ω_c.
  ComplementaryFilter f(0.5, 0.01);
  f.reset(0.0);
  for (int k = 0; k < 5000; ++k) (void)f.update(0.0, 0.02);
  EXPECT_NEAR(f.estimate(), 0.02 / 0.5, 1e-9);
  EXPECT_THROW(ComplementaryFilter(0.0, 0.01), std::invalid_argument);
}

TEST(MipSim, RecoversFromTenDegreeTilt) {
  const Fixture fx;
  for (const bool ideal : {true, false}) {
    MipSimOptions o;
    o.scenario = MipScenario::kTilt;
    o.duration_s = 5.0;
    o.ideal_sensors = ideal;
    const MipSimResult r = simulateMip(fx.model, fx.controller, o);
    EXPECT_FALSE(r.fell);
    EXPECT_NEAR(r.max_tilt_rad, 10.0 * kRadPerDeg, 0.1 * kRadPerDeg);  // never worse than the start
    EXPECT_LT(r.settling_time_s, 3.0) << (ideal ? "ideal" : "sensors");
    EXPECT_LT(std::abs(r.samples.back().x(1)), 1.0 * kRadPerDeg);
    EXPECT_LT(std::abs(r.final_position_m), 0.05);
    EXPECT_EQ(r.samples.size(), 501u);
  }
}

TEST(MipSim, RejectsAPushAndDrivesToAPosition) {
  const Fixture fx;
  MipSimOptions push;
  push.scenario = MipScenario::kPush;
  push.duration_s = 5.0;
  const MipSimResult rp = simulateMip(fx.model, fx.controller, push);
  EXPECT_FALSE(rp.fell);
  EXPECT_GT(rp.max_tilt_rad, 2.0 * kRadPerDeg);  // the push was felt
  EXPECT_LT(std::abs(rp.samples.back().x(1)), 1.0 * kRadPerDeg);
  EXPECT_LT(std::abs(rp.position_error_m), 0.05);

  MipSimOptions drive;
  drive.scenario = MipScenario::kDrive;
  drive.duration_s = 7.0;
  const MipSimResult rd = simulateMip(fx.model, fx.controller, drive);
  EXPECT_FALSE(rd.fell);
  EXPECT_NEAR(rd.final_position_m, 0.5, 0.03);
}

TEST(MipSim, Rk4AndDopri5Agree) {
  const Fixture fx;
  MipSimOptions o;
  o.duration_s = 2.0;
  o.ideal_sensors = true;
  const MipSimResult a = simulateMip(fx.model, fx.controller, o);
  o.integrator = Integrator::kDopri5;
  const MipSimResult b = simulateMip(fx.model, fx.controller, o);
  ASSERT_EQ(a.samples.size(), b.samples.size());
  double worst = 0.0;
  for (std::size_t i = 0; i < a.samples.size(); ++i) {
    worst = std::max(worst, (a.samples[i].x - b.samples[i].x).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(worst, 1e-6);
  EXPECT_LT(b.integrator_steps, a.integrator_steps);  // adaptive steps are longer
}

TEST(MipSim, WithoutControlTheRobotFalls) {
  Fixture fx;
  fx.controller.k.setZero();
  fx.controller.ki.setZero();
  MipSimOptions o;
  o.ideal_sensors = true;
  EXPECT_TRUE(simulateMip(fx.model, fx.controller, o).fell);
}

TEST(MipSim, SeededNoiseIsReproducible) {
  const Fixture fx;
  MipSimOptions o;
  o.duration_s = 1.0;
  const MipSimResult a = simulateMip(fx.model, fx.controller, o);
  const MipSimResult b = simulateMip(fx.model, fx.controller, o);
  o.seed = 2;
  const MipSimResult c = simulateMip(fx.model, fx.controller, o);
  EXPECT_EQ(a.samples.back().x_est, b.samples.back().x_est);
  EXPECT_NE(a.samples.back().x_est, c.samples.back().x_est);
}

TEST(MipSim, RejectsBadOptions) {
  const Fixture fx;
  MipSimOptions o;
  o.duration_s = -1.0;
  EXPECT_THROW((void)simulateMip(fx.model, fx.controller, o), std::invalid_argument);
  EXPECT_THROW((void)parseMipScenario("fly"), std::invalid_argument);
  EXPECT_EQ(parseIntegrator("dopri5"), Integrator::kDopri5);
}

}  // namespace
}  // namespace rapid::robots
