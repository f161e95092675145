// Backlash (section 2.6) on the MIP: without a gap the switched plant is the rigid MIP; as the
// gap grows, the Appendix B controller (designed without backlash) falls into a limit cycle.
#include "robots/backlash.h"
#include "base/numeric.h"

#include <gtest/gtest.h>

#include <cmath>

namespace rapid::robots {
namespace {

using base::kRadPerDeg;

TEST(Backlash, ZeroGapCoupledPlantIsTheRigidMip) {
  const MipModel model(eyeFlingParameters());
  const SwitchedSystem plant = mipBacklashPlant(model, 0.0);
  const SwitchedState s = plant.restState(Eigen::Vector4d(0.0, 0.0, 0.0, 0.1), true);
  ASSERT_TRUE(s.modes[0].engaged);
  SwitchedState moving = s;
  moving.qd = model.reduced().fullVelocities(Eigen::Vector2d(0.7, -0.3));
  moving.q = model.reduced().fullPositions(Eigen::Vector2d(0.2, 0.1));
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.3);
  const Eigen::VectorXd qdd =
      plant.accelerations(moving, moving.q, moving.qd, u, Eigen::VectorXd(0));
  Eigen::Vector4d x;
  x << 0.2, 0.1, 0.7, -0.3;
  const Eigen::Vector4d xd = model.derivative(x, 0.3);
  EXPECT_NEAR(qdd(2), xd(2), 1e-10);
  EXPECT_NEAR(qdd(3), xd(3), 1e-10);
  EXPECT_NEAR(qdd(0), qdd(2), 1e-10);  // γ̈ = φ̈ while coupled
}

TEST(Backlash, ALimitCycleAppearsAsTheGapGrows) {
  const MipModel model(eyeFlingParameters());
  const MipController c = designMipController(model);
  MipBacklashOptions o;
  o.duration_s = 12.0;
  o.window_s = 6.0;
  o.half_gap_rad = 0.0;
  const MipBacklashResult rigid = simulateMipBacklash(model, c, o);
  o.half_gap_rad = 0.5 * kRadPerDeg;
  const MipBacklashResult small = simulateMipBacklash(model, c, o);
  o.half_gap_rad = 1.0 * kRadPerDeg;
  const MipBacklashResult large = simulateMipBacklash(model, c, o);
  ASSERT_FALSE(rigid.fell);
  ASSERT_FALSE(large.fell);
  EXPECT_LT(rigid.theta_peak_to_peak_rad, 0.01 * kRadPerDeg);  // settles
  EXPECT_EQ(rigid.run.impacts, 0);
  EXPECT_GT(small.theta_peak_to_peak_rad, 0.3 * kRadPerDeg);  // keeps oscillating
  EXPECT_GT(large.theta_peak_to_peak_rad, small.theta_peak_to_peak_rad);
  EXPECT_GT(large.impacts_per_s, 1.0);  // the gap keeps opening and closing
  EXPECT_GT(large.frequency_hz, 0.5);
  EXPECT_LE(large.run.max_velocity_residual, 1e-9);  // no slip held through every impact
}

}  // namespace
}  // namespace rapid::robots
