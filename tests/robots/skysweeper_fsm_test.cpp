// The SkySweeper state machines on hand-made sensor traces: each transition fires on what the
// prototype senses (separation, deflection, grasp, time) and nothing else.
#include "robots/skysweeper_fsm.h"
#include "base/numeric.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

namespace rapid::robots {
namespace {

using base::kRadPerDeg;
using CS = ClampState;

/// Feeds constant readings for `duration` s at 100 Hz; returns the last action.
SkyAction hold(SkyStateMachine& m, double& t, double duration, double sep_deg, double defl_deg,
               bool grasp1, bool grasp2) {
  SkyAction a;
  const int n = static_cast<int>(std::lround(duration / 0.01));
  for (int i = 0; i < n; ++i) {
    SkySensed s;
    s.t_s = t;
    s.separation_rad = sep_deg * kRadPerDeg;
    s.deflection_rad = defl_deg * kRadPerDeg;
    s.cable_in_grasp = {grasp1, grasp2};
    a = m.step(s);
    t += 0.01;
  }
  return a;
}

TEST(SkyStateMachine, InchwormStrokesOnSeparationAndTime) {
  const SkyManeuverTuning k;
  SkyStateMachine m = makeManeuverMachine(SkyManeuver::kInchworm, 2, k);
  double t = 0.0;
  hold(m, t, 0.1, 65, 0, true, true);
  EXPECT_EQ(m.stateName(), "READY");
  SkyAction a = hold(m, t, 0.2, 65, 0, true, true);
  EXPECT_EQ(m.stateName(), "OPEN");
  EXPECT_EQ(a.clamp1, CS::kPivoting);
  EXPECT_EQ(a.clamp2, CS::kRolling);
  EXPECT_DOUBLE_EQ(a.motor.at(0.0).duty, k.inch_open_duty);
  hold(m, t, 1.0, 140, 40, true, true);  // not open enough yet
  EXPECT_EQ(m.stateName(), "OPEN");
  a = hold(m, t, 0.01, 146, 40, true, true);
  EXPECT_EQ(m.stateName(), "SWAP_RP");
  EXPECT_EQ(a.clamp1, CS::kRolling);
  EXPECT_EQ(a.clamp2, CS::kPivoting);
  hold(m, t, 0.1, 146, 40, true, true);
  EXPECT_EQ(m.stateName(), "SWAP_RP");  // the clamps take their time
  hold(m, t, 0.1, 146, 40, true, true);
  EXPECT_EQ(m.stateName(), "CLOSE");
  hold(m, t, 0.05, 64, -30, true, true);
  EXPECT_EQ(m.stateName(), "SWAP_PR");
  hold(m, t, 0.2, 64, -30, true, true);
  EXPECT_EQ(m.stateName(), "OPEN");  // a second stroke
  EXPECT_EQ(m.cyclesCompleted(), 1);
  hold(m, t, 0.1, 146, 40, true, true);
  hold(m, t, 0.2, 146, 40, true, true);
  hold(m, t, 0.1, 64, -30, true, true);
  a = hold(m, t, 0.3, 64, -30, true, true);
  EXPECT_EQ(m.stateName(), "DONE");
  EXPECT_TRUE(m.finished());
  EXPECT_FALSE(m.failed());
  EXPECT_EQ(m.cyclesCompleted(), 2);
  EXPECT_EQ(a.clamp1, CS::kPivoting);
  EXPECT_EQ(a.clamp2, CS::kPivoting);
}

TEST(SkyStateMachine, InchwormFailsWhenAClampLosesTheCableOrAStrokeStalls) {
  const SkyManeuverTuning k;
  SkyStateMachine lost = makeManeuverMachine(SkyManeuver::kInchworm, 1, k);
  double t = 0.0;
  hold(lost, t, 0.3, 65, 0, true, true);
  hold(lost, t, 0.05, 90, 0, true, false);
  EXPECT_TRUE(lost.failed());
  EXPECT_EQ(lost.failure(), "a clamp lost the cable");
  SkyStateMachine stalled = makeManeuverMachine(SkyManeuver::kInchworm, 1, k);
  t = 0.0;
  hold(stalled, t, 0.3, 65, 0, true, true);
  hold(stalled, t, k.inch_stroke_timeout_s + 0.1, 100, 0, true, true);
  EXPECT_TRUE(stalled.failed());
  EXPECT_EQ(stalled.stateName(), "FAIL_STROKE");
}

TEST(SkyStateMachine, SwingAndRollRunsOnTimeAlone) {
  const SkyManeuverTuning k;
  SkyStateMachine m = makeManeuverMachine(SkyManeuver::kSwingAndRoll, 1, k);
  double t = 0.0;
  SkyAction a = hold(m, t, 0.25, 90, 0, true, true);
  EXPECT_EQ(m.stateName(), "RELEASE");
  EXPECT_EQ(a.clamp2, CS::kOpen);
  EXPECT_TRUE(a.motor.at(0.0).coast);  // "allowed to spin idly"
  a = hold(m, t, k.roll_release_s, 120, 0, true, false);
  EXPECT_EQ(m.stateName(), "ROLL");
  EXPECT_EQ(a.clamp1, CS::kRolling);
  hold(m, t, k.roll_coast_s, 170, 0, true, false);
  EXPECT_EQ(m.stateName(), "SETTLE");
  a = hold(m, t, k.roll_settle_s + 0.02, 180, 0, true, false);
  EXPECT_TRUE(m.finished());
  EXPECT_EQ(a.clamp1, CS::kPivoting);  // parked
  EXPECT_EQ(a.clamp2, CS::kOpen);
}

TEST(SkyStateMachine, SwingUpPumpsUntilTheCableIsHeldAndRetriesAMiss) {
  const SkyManeuverTuning k;
  SkyStateMachine m = makeManeuverMachine(SkyManeuver::kSwingUp, 1, k);
  double t = 0.0;
  hold(m, t, 0.25, 180, 0, true, false);
  EXPECT_EQ(m.stateName(), "PUMP");
  // The input is the sinusoid in the time since PUMP began.
  const MotorCommand u =
      m.states()[static_cast<std::size_t>(m.state())].action.motor.at(0.25 / k.swing_frequency_hz);
  EXPECT_NEAR(u.duty, k.swing_amplitude, 1e-12);  // a quarter period in: the crest
  hold(m, t, 2.0, 120, 10, true, false);
  EXPECT_EQ(m.stateName(), "PUMP");
  SkyAction a = hold(m, t, 0.01, 50, 10, true, true);  // clamp 2 reaches the cable
  EXPECT_EQ(m.stateName(), "CLOSE");
  EXPECT_EQ(a.clamp2, CS::kPivoting);
  hold(m, t, 0.1, 50, 10, true, false);  // it closed on nothing
  EXPECT_EQ(m.stateName(), "PUMP");
  hold(m, t, 0.01, 50, 10, true, true);
  hold(m, t, 0.1, 50, 10, true, true);
  EXPECT_EQ(m.stateName(), "HOLD");
  hold(m, t, 0.5, 50, 10, true, true);
  EXPECT_TRUE(m.finished());
  EXPECT_FALSE(m.failed());

  SkyStateMachine never = makeManeuverMachine(SkyManeuver::kSwingUp, 1, k);
  t = 0.0;
  hold(never, t, k.swing_timeout_s + 0.5, 180, 0, true, false);
  EXPECT_TRUE(never.failed());
}

TEST(SkyStateMachine, BackflipPreloadsReleasesAndGraspsOnTheFarSideOnly) {
  const SkyManeuverTuning k;
  SkyStateMachine m = makeManeuverMachine(SkyManeuver::kBackflip, 2, k);
  double t = 0.0;
  const double pre = k.flip_preload_rad / kRadPerDeg;
  hold(m, t, 0.25, 90, 0, true, true);
  EXPECT_EQ(m.stateName(), "PRELOAD_A");
  SkyAction a = hold(m, t, 0.1, 90, pre + 1, true, true);
  EXPECT_EQ(m.stateName(), "RELEASE_A");
  EXPECT_EQ(a.clamp2, CS::kOpen);
  EXPECT_DOUBLE_EQ(a.motor.at(0.0).duty, -k.flip_swing_duty);
  hold(m, t, 0.1, 225, 10, true, false);
  EXPECT_EQ(m.stateName(), "REACH_A");
  hold(m, t, 0.1, 170, 10, true, true);  // cable seen on the near side: not this one
  EXPECT_EQ(m.stateName(), "REACH_A");
  hold(m, t, 0.01, 260, 10, true, true);
  EXPECT_EQ(m.stateName(), "GRASP_A");
  hold(m, t, 0.11, 260, 10, true, true);
  EXPECT_EQ(m.stateName(), "PRELOAD_B");
  EXPECT_EQ(m.cyclesCompleted(), 1);
  a = hold(m, t, 0.05, 270, -pre - 1, true, true);
  EXPECT_EQ(m.stateName(), "RELEASE_B");
  EXPECT_EQ(a.clamp1, CS::kOpen);
  EXPECT_EQ(a.clamp2, CS::kPivoting);
  hold(m, t, 0.05, 130, 0, false, true);
  EXPECT_EQ(m.stateName(), "REACH_B");
  hold(m, t, 0.01, 95, 0, true, true);
  hold(m, t, 0.11, 95, 0, true, true);
  EXPECT_TRUE(m.finished());
  EXPECT_EQ(m.cyclesCompleted(), 2);

  SkyStateMachine missed = makeManeuverMachine(SkyManeuver::kBackflip, 1, k);
  t = 0.0;
  hold(missed, t, 0.25, 90, 0, true, true);
  hold(missed, t, 0.05, 90, pre + 1, true, true);
  hold(missed, t, 0.05, 225, 0, true, false);
  hold(missed, t, 0.05, 260, 0, true, true);
  hold(missed, t, 0.2, 260, 0, true, false);  // the jaws closed after the cable left
  EXPECT_TRUE(missed.failed());
  EXPECT_EQ(missed.failure(), "the closing clamp missed the cable");
}

TEST(SkyStateMachine, DiagramsNameEveryStateAndGuard) {
  const SkyManeuverTuning k;
  for (const auto m : {SkyManeuver::kInchworm, SkyManeuver::kSwingAndRoll, SkyManeuver::kSwingUp,
                       SkyManeuver::kBackflip}) {
    const SkyStateMachine machine = makeManeuverMachine(m, 2, k);
    const std::string d = machine.mermaid();
    EXPECT_EQ(d.rfind("stateDiagram-v2\n", 0), 0u);
    for (std::size_t i = 0; i < machine.states().size(); ++i) {
      EXPECT_NE(d.find("\"" + machine.states()[i].name + "<br/>"), std::string::npos);
    }
    EXPECT_NE(d.find("--> [*]"), std::string::npos);
  }
  EXPECT_NE(makeManeuverMachine(SkyManeuver::kInchworm, 1, k).mermaid().find("separation ≥ 145°"),
            std::string::npos);
  EXPECT_EQ(parseSkyManeuver("swing-roll"), SkyManeuver::kSwingAndRoll);
  EXPECT_THROW(parseSkyManeuver("cartwheel"), std::invalid_argument);
  EXPECT_THROW(makeManeuverMachine(SkyManeuver::kInchworm, 0, k), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::robots
