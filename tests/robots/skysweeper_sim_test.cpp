// SkySweeper in closed loop: every maneuver reaches its end condition on the section 5.6.1
// prototype, with sensors and with ideal ones; constraints hold along the runs; the clamp delay
// and the reported forces are what the model says.
#include "robots/skysweeper_sim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace rapid::robots {
namespace {

SkySimResult run(SkyManeuver m, int cycles, bool ideal = false, SkyManeuverTuning tuning = {}) {
  const SkySweeperModel model(skySweeperPrototype());
  SkySimOptions o;
  o.maneuver = m;
  o.cycles = cycles;
  o.ideal_sensors = ideal;
  o.tuning = tuning;
  return simulateSkySweeper(model, o);
}

class EveryManeuver : public ::testing::TestWithParam<SkyManeuver> {};

TEST_P(EveryManeuver, ReachesItsEndConditionWithConstraintsHeld) {
  for (const bool ideal : {false, true}) {
    SCOPED_TRACE(ideal ? "ideal sensors" : "sensors");
    const int cycles = GetParam() == SkyManeuver::kSwingUp ? 1 : 2;
    const SkySimResult r = run(GetParam(), cycles, ideal);
    EXPECT_TRUE(r.reached) << r.reason;
    EXPECT_EQ(r.cycles_completed, cycles);
    if (GetParam() != SkyManeuver::kSwingUp) {
      EXPECT_GT(r.travel_per_cycle_m, 0.1);
    }
    // RK4 at 1 kHz between the per-period projections.
    EXPECT_LT(r.max_position_residual_m, 1e-9);
    EXPECT_LT(r.max_velocity_residual_mps, 1e-8);
    EXPECT_GT(r.peak_clamp_force_n, 0.0);
    EXPECT_GT(r.switches, 0);
    EXPECT_LE(r.max_seat_offset_m, skySweeperPrototype().grasp_window_m + 1e-12);
  }
}

INSTANTIATE_TEST_SUITE_P(SkySweeper, EveryManeuver,
                         ::testing::Values(SkyManeuver::kInchworm, SkyManeuver::kSwingAndRoll,
                                           SkyManeuver::kSwingUp, SkyManeuver::kBackflip),
                         [](const auto& param_info) {
                           std::string n = maneuverName(param_info.param);
                           for (char& c : n) c = c == '-' ? '_' : c;
                           return n;
                         });

TEST(SkySweeperSim, SwingingPhasesReportBothClampForces) {
  const SkySimResult r = run(SkyManeuver::kBackflip, 1);
  ASSERT_TRUE(r.reached) << r.reason;
  // Eq. 2.68 and the multipliers are both reported while one clamp swings the robot.
  int swinging = 0;
  for (const SkySample& s : r.samples) {
    const bool one =
        (s.config.clamp1 == ClampState::kOpen) != (s.config.clamp2 == ClampState::kOpen);
    EXPECT_EQ(std::isnan(s.printed_reaction_n), !one);
    if (!one) continue;
    ++swinging;
    EXPECT_GT(s.clamp_force_n[0] + s.clamp_force_n[1], 0.0);
    // The along-link force never exceeds the clamp force's magnitude.
    EXPECT_LE(std::abs(s.link_force_n), s.clamp_force_n[0] + s.clamp_force_n[1] + 1e-9);
  }
  EXPECT_GT(swinging, 20);
  EXPECT_GT(r.peak_swing_clamp_force_n, r.peak_swing_printed_reaction_n * 0.5);
  EXPECT_GT(r.max_reaction_difference_n, 0.1);  // eq. 2.68 is not the exact force
}

TEST(SkySweeperSim, ClampsActFiftyMillisecondsAfterTheCommand) {
  const SkySimResult r = run(SkyManeuver::kSwingAndRoll, 1, true);
  ASSERT_TRUE(r.reached) << r.reason;
  double commanded = -1.0, acted = -1.0;
  for (const SkySample& s : r.samples) {
    if (commanded < 0 && s.commanded.clamp2 == ClampState::kOpen) commanded = s.t_s;
    if (acted < 0 && s.config.clamp2 == ClampState::kOpen) acted = s.t_s;
  }
  EXPECT_NEAR(acted - commanded, 0.05, 1e-9);
}

TEST(SkySweeperSim, TooMuchPowerInTheFlipStrikesTheCableAndIsReported) {
  SkyManeuverTuning k;
  k.flip_swing_duty = 0.45;
  const SkySimResult r = run(SkyManeuver::kBackflip, 1, false, k);
  EXPECT_FALSE(r.reached);
  EXPECT_NE(r.reason.find("struck the cable"), std::string::npos) << r.reason;
}

TEST(SkySweeperSim, SwingAndRollUsesNoBatteryEnergy) {
  // Coasting and braking (u = 0) draw nothing: "nearly zero control effort".
  const SkySimResult r = run(SkyManeuver::kSwingAndRoll, 1);
  ASSERT_TRUE(r.reached);
  EXPECT_EQ(r.electrical_energy_j, 0.0);
  EXPECT_GT(r.travel_m, 0.5);
}

TEST(SkySweeperSim, OptionsAreValidated) {
  SkySimOptions bad;
  bad.cycles = 0;
  EXPECT_THROW(simulateSkySweeper(SkySweeperModel(skySweeperPrototype()), bad),
               std::invalid_argument);
  bad = SkySimOptions{};
  bad.potentiometer.adc_bits = 40;
  EXPECT_THROW(simulateSkySweeper(SkySweeperModel(skySweeperPrototype()), bad),
               std::invalid_argument);
}

}  // namespace
}  // namespace rapid::robots
