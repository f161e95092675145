// Switched constraints (robots/lagrangian_switched.h) on hand-made cases: the momentum-conserving
// engagement of section 2.6, the coupling and uncoupling rules, stiction breakaway and re-entry,
// and states sitting exactly on a switching surface (no Zeno loop).
#include "base/numeric.h"
#include "robots/lagrangian_switched.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "robots/backlash.h"
#include "robots/mip.h"
#include "robots/robot_eval.h"
#include "robots/switchblade.h"
#include "robots/switchbot.h"
#include "robots/switched_sim.h"
#include "tests/robots/test_params.h"

namespace rapid::robots {
namespace {

/// Two rotors (motor J1 on q0, load J2 on q1) with a motor torque σu on q0.
LagrangianSystem twoRotors(double j1, double j2) {
  auto geometry = [](const auto& q) {
    using S = typename std::decay_t<decltype(q)>::Scalar;
    return std::vector<PlanarPose<S>>{{S(0.0), S(0.0), q(0)}, {S(0.0), S(0.0), q(1)}};
  };
  LagrangianSystem sys(2, {{"motor", 0.0, j1}, {"load", 0.0, j2}}, geometry, 9.81);
  sys.addMotor({{1.0, 0.0, 0, 0, 0}, Eigen::Vector2d(1, 0), Eigen::RowVector2d(1, 0)});
  return sys;
}

Eigen::VectorXd duty(double u) {
  return Eigen::VectorXd::Constant(1, u);
}

TEST(Switched, EngagementConservesMomentumAsSection26) {
  const double j1 = 0.002, j2 = 0.03;
  const LagrangianSystem sys = twoRotors(j1, j2);
  const SwitchedSystem plant(sys, {}, {backlashJoint(2, 0, 1, 0.01)});
  SwitchedState s = plant.restState(Eigen::Vector2d(0.0125, 0.0), false);  // past the gap
  s.qd = Eigen::Vector2d(5.0, -1.0);  // closing: relative velocity has the sign of the gap
  const double t0 = 0.5 * (j1 * 25.0 + j2 * 1.0);
  const SwitchReport rep = plant.resolve(s, duty(0.0), Eigen::VectorXd(0));
  ASSERT_TRUE(s.modes[0].engaged);
  EXPECT_EQ(rep.impacts, 1);
  const double v = (j1 * 5.0 + j2 * -1.0) / (j1 + j2);  // resetVel of section 2.6
  EXPECT_NEAR(s.qd(0), v, 1e-12);
  EXPECT_NEAR(s.qd(1), v, 1e-12);
  EXPECT_NEAR(s.q(0) - s.q(1), 0.01, 1e-15);  // reset onto the gap
  EXPECT_NEAR(rep.energy_lost_j, t0 - 0.5 * (j1 + j2) * v * v, 1e-12);
  EXPECT_GT(rep.energy_lost_j, 0.0);
}

TEST(Switched, BacklashCouplesAndUncouplesByTheSeedsRules) {
  const LagrangianSystem sys = twoRotors(0.002, 0.03);
  const SwitchedSystem plant(sys, {}, {backlashJoint(2, 0, 1, 0.01)});
  // Inside the gap: nothing happens whatever the velocity.
  SwitchedState inside = plant.restState(Eigen::Vector2d(0.005, 0.0), false);
  inside.qd = Eigen::Vector2d(3.0, 0.0);
  EXPECT_EQ(plant.resolve(inside, duty(0.5), Eigen::VectorXd(0)).mode_changes, 0);
  EXPECT_FALSE(inside.modes[0].engaged);
  // At the gap but separating (velocity against the gap's sign): no engagement.
  SwitchedState leaving = plant.restState(Eigen::Vector2d(0.01, 0.0), false);
  leaving.qd = Eigen::Vector2d(-1.0, 0.0);
  (void)plant.resolve(leaving, duty(0.0), Eigen::VectorXd(0));
  EXPECT_FALSE(leaving.modes[0].engaged);
  // Coupled on the + side: a motor torque pushing into the gap keeps it coupled ...
  SwitchedState pushing = plant.restState(Eigen::Vector2d(0.01, 0.0), true);
  ASSERT_TRUE(pushing.modes[0].engaged);
  (void)plant.resolve(pushing, duty(0.5), Eigen::VectorXd(0));
  EXPECT_TRUE(pushing.modes[0].engaged);
  // ... and one pulling away (relative acceleration opposite to the gap) uncouples it.
  SwitchedState pulling = plant.restState(Eigen::Vector2d(0.01, 0.0), true);
  (void)plant.resolve(pulling, duty(-0.5), Eigen::VectorXd(0));
  EXPECT_FALSE(pulling.modes[0].engaged);
  // Negative side mirrors it.
  SwitchedState neg = plant.restState(Eigen::Vector2d(-0.0101, 0.0), false);
  neg.qd = Eigen::Vector2d(-2.0, 0.0);
  (void)plant.resolve(neg, duty(-0.2), Eigen::VectorXd(0));
  EXPECT_TRUE(neg.modes[0].engaged);
  EXPECT_EQ(neg.modes[0].sign, -1);
}

TEST(Switched, StateOnTheSwitchingSurfaceGetsOneModeWithoutALoop) {
  const LagrangianSystem sys = twoRotors(0.002, 0.03);
  const SwitchedSystem plant(sys, {}, {backlashJoint(2, 0, 1, 0.01)});
  for (const bool coupled : {false, true}) {
    // Exactly at the gap, at rest, no torque: relative velocity and acceleration both zero.
    SwitchedState s = plant.restState(Eigen::Vector2d(0.01, 0.0), coupled);
    for (int i = 0; i < 3; ++i) {
      const SwitchReport rep = plant.resolve(s, duty(0.0), Eigen::VectorXd(0));
      EXPECT_EQ(rep.mode_changes, 0) << "coupled " << coupled << " pass " << i;
      EXPECT_EQ(s.modes[0].engaged, coupled);
    }
  }
  // Stepping a chattering case (a torque reversing every step at the gap) changes the mode at
  // most twice per step and never loops.
  SwitchedState s = plant.restState(Eigen::Vector2d(0.01, 0.0), true);
  for (int k = 0; k < 200; ++k) {
    const SwitchReport rep = plant.step(s, duty(k % 2 == 0 ? 0.3 : -0.3), Eigen::VectorXd(0), 1e-3);
    EXPECT_LE(rep.mode_changes, 2);
    EXPECT_LE(rep.passes, 3);
    EXPECT_LE(std::abs(s.q(0) - s.q(1)), 0.01 + 1e-9);
  }
}

/// One rotor with stiction to the frame (Coulomb level 1 N·m) and a motor of σ = 2 N·m.
struct Stuck {
  LagrangianSystem sys = [] {
    auto geometry = [](const auto& q) {
      using S = typename std::decay_t<decltype(q)>::Scalar;
      return std::vector<PlanarPose<S>>{{S(0.0), S(0.0), q(0)}};
    };
    LagrangianSystem s(1, {{"rotor", 0.0, 0.01}}, geometry, 9.81);
    s.addMotor({{2.0, 0.0, 0, 0, 0}, Eigen::VectorXd::Ones(1), Eigen::RowVectorXd::Ones(1)});
    return s;
  }();
  SwitchedConstraint stiction() const {
    SwitchedConstraint c;
    c.name = "rotor on frame";
    c.kind = SwitchKind::kStiction;
    c.row = Eigen::RowVectorXd::Ones(1);
    c.friction_level = [](const VectorView&) { return 1.0; };
    return c;
  }
  SwitchedSystem plant{sys, {}, {stiction()}};
};

TEST(Switched, StictionBreaksAwayAboveTheCoulombLevelAndReSticksAtZeroSpeed) {
  const Stuck st;
  SwitchedState s = st.plant.restState(Eigen::VectorXd::Zero(1), true);
  (void)st.plant.resolve(s, duty(0.4), Eigen::VectorXd(0));  // 0.8 N·m < 1 N·m
  EXPECT_TRUE(s.modes[0].engaged);
  (void)st.plant.resolve(s, duty(-0.6), Eigen::VectorXd(0));  // 1.2 N·m > 1 N·m
  ASSERT_FALSE(s.modes[0].engaged);
  EXPECT_EQ(s.modes[0].sign, -1);  // slides where the torque pushes
  // Sliding: q̈ = (σu + N)/J with friction against the motion.
  EXPECT_NEAR(st.plant.accelerations(s, s.q, s.qd, duty(-0.6), Eigen::VectorXd(0))(0),
              (-1.2 + 1.0) / 0.01, 1e-9);
  for (int k = 0; k < 50; ++k) (void)st.plant.step(s, duty(-0.6), Eigen::VectorXd(0), 1e-3);
  EXPECT_LT(s.qd(0), 0.0);
  // Torque removed: friction decelerates it to zero, where it sticks (inelastic: q̇ = 0).
  int steps = 0;
  while (!s.modes[0].engaged && steps < 1000) {
    (void)st.plant.step(s, duty(0.0), Eigen::VectorXd(0), 1e-3);
    ++steps;
  }
  EXPECT_TRUE(s.modes[0].engaged);
  EXPECT_NEAR(s.qd(0), 0.0, 1e-15);
  EXPECT_LT(steps, 100);  // v₀ = 0.05 · 20 rad/s² = 1 rad/s, friction 100 rad/s²: about 10 ms
}

TEST(Switched, StictionExactlyAtTheLevelAndSlidingFromZeroSpeedDoNotChatter) {
  const Stuck st;
  // |λ| equal to the level: stays stuck, repeatedly.
  SwitchedState s = st.plant.restState(Eigen::VectorXd::Zero(1), true);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(st.plant.resolve(s, duty(0.5), Eigen::VectorXd(0)).mode_changes, 0);
    EXPECT_TRUE(s.modes[0].engaged);
  }
  // Sliding direction set but speed exactly zero with a net force beyond the level: one
  // resolve sticks it and releases it again in the same direction, then it accelerates away.
  SwitchedState z = st.plant.restState(Eigen::VectorXd::Zero(1), false);
  z.modes[0].sign = 1;
  const SwitchReport rep = st.plant.resolve(z, duty(0.8), Eigen::VectorXd(0));
  EXPECT_FALSE(z.modes[0].engaged);
  EXPECT_EQ(z.modes[0].sign, 1);
  EXPECT_LE(rep.passes, 3);
  for (int k = 0; k < 20; ++k) {
    EXPECT_LE(st.plant.step(z, duty(0.8), Eigen::VectorXd(0), 1e-3).mode_changes, 0);
  }
  EXPECT_GT(z.qd(0), 0.0);
}

TEST(Switched, ConstrainedMotionMatchesNullSpaceProjectionAndBalancesForces) {
  const MipModel mip(eyeFlingParameters());
  const LagrangianSystem& sys = mip.system();
  Eigen::MatrixXd a(2, 4);
  const double r = mip.parameters().wheel_radius_m;
  a << 0, 1, r, 0, 1, 0, -1, 0;
  const NullSpaceConstraint ns(a);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector4d q(d(rng), d(rng), d(rng), d(rng));
    const Eigen::VectorXd qd = ns.basis() * Eigen::Vector2d(d(rng), d(rng));
    const Eigen::VectorXd u = duty(d(rng));
    Eigen::MatrixXd m;
    Eigen::VectorXd f;
    sys.massAndBias(q, qd, m, f);
    EXPECT_LT((m - sys.massMatrix(q)).norm(), 1e-14);
    EXPECT_LT((f - sys.biasForces(q, qd)).norm(), 1e-12);
    const Eigen::VectorXd rhs = sys.generalizedForces(q, qd, u) - f;
    const ConstrainedMotion cm =
        constrainedMotion(Eigen::LLT<Eigen::MatrixXd>(m), rhs, a, Eigen::Vector2d::Zero());
    EXPECT_LT((cm.qdd - ns.accelerations(sys, q, qd, u)).norm(), 1e-10);
    EXPECT_LT((m * cm.qdd - rhs - a.transpose() * cm.lambda).norm(), 1e-10);  // eq. 2.15
    EXPECT_LT((a * cm.qdd).norm(), 1e-12);
  }
}

// The fixed-size path (compiled M and F of Dof<N>, fixed-size switched algebra) against the
// generic one (runtime-size M and F pass, runtime-size algebra) on the same closed loop. The
// fixed-size step integrates the projected system S (SᵀMS)⁻¹ Sᵀ r, the generic one the
// multipliers' (eqs. 2.60-2.61): the same q̈ by two algebras, so the runs agree to rounding and
// switch modes at the same steps (issue 15).
using test::robotParamsPath;

void expectGenericAgrees(const SwitchedSystem& plant, const SwitchedState& s0,
                         const ControlLaw& law, double duration_s, const char* what,
                         bool expect_switching) {
  ASSERT_TRUE(plant.system().compiled()) << what;
  const LagrangianSystem generic_system = plant.system().genericEvaluation();
  ASSERT_FALSE(generic_system.compiled());
  const SwitchedSystem generic(generic_system, plant.permanent(), plant.switched(), plant.extra(),
                               SwitchedSystem::Evaluation::kGeneric);
  ClosedLoopOptions o;
  o.duration_s = duration_s;
  const ClosedLoopResult fast = runClosedLoop(plant, s0, law, o);
  const ClosedLoopResult slow = runClosedLoop(generic, s0, law, o);
  ASSERT_EQ(fast.samples.size(), slow.samples.size()) << what;
  EXPECT_EQ(fast.mode_changes, slow.mode_changes) << what;
  if (expect_switching) {
    EXPECT_GT(fast.mode_changes, 0) << what;
  }
  double dq = 0.0, dqd = 0.0;
  for (std::size_t k = 0; k < fast.samples.size(); ++k) {
    EXPECT_EQ(fast.samples[k].modes, slow.samples[k].modes) << what << " at " << k;
    dq = std::max(dq, (fast.samples[k].q - slow.samples[k].q).cwiseAbs().maxCoeff());
    dqd = std::max(dqd, (fast.samples[k].qd - slow.samples[k].qd).cwiseAbs().maxCoeff());
  }
  EXPECT_LT(dq, 1e-9) << what;
  EXPECT_LT(dqd, 1e-8) << what;
  EXPECT_TRUE(fast.samples.back().q.allFinite()) << what;
}

/// A duty varying on every motor (open loop), reversing so that gaps and stiction switch.
ControlLaw wavingDuty(int inputs, double amplitude) {
  return [inputs, amplitude](double t, const Measurement&, Eigen::VectorXd&) {
    Eigen::VectorXd u(inputs);
    for (int k = 0; k < inputs; ++k) u(k) = amplitude * std::sin(3.0 * t + k);
    return u;
  };
}

TEST(Switched, FixedSizePathAgreesWithTheGenericOne) {
  // Switchblade uprighting (Fig. 3.1): the V-balance LQR lifts the tread off the ground.
  const SwitchbladeBalanceModel v(
      switchbladeVParametersFrom(readRobotParameterFile(robotParamsPath("switchblade-v.json"))),
      BalanceMode::kV);
  const GainPoint g = designVBalance(v).points.front();
  const ControlLaw balance = [g](double, const Measurement& m, Eigen::VectorXd&) {
    Eigen::VectorXd x(6);
    x << m.q.tail<3>() - g.qr, m.qd.tail<3>();
    return Eigen::VectorXd(g.k * x + g.u);
  };
  expectGenericAgrees(
      v.plant(),
      v.plant().restState(v.fullPositions({0.0, base::kPi / 2, -15.0 * base::kPi / 180}), true),
      balance, 3.0, "Switchblade upright", true);
  // Perching: the two stiction pairs stick and slip under a reversing duty.
  const SwitchbladePerchModel perch(switchbladePerchParametersFrom(
      readRobotParameterFile(robotParamsPath("switchblade-perch.json"))));
  expectGenericAgrees(perch.plant(),
                      perch.plant().restState(perch.fullPositions({0.3, 2.6, 1.4}), true),
                      wavingDuty(2, 0.5), 0.5, "Switchblade perching", true);
  // Switchbot kneeling (knee contact) and with both legs (Udwadia-Kalaba loop constraint).
  const SwitchbotParameters bot =
      switchbotParametersFrom(readRobotParameterFile(robotParamsPath("switchbot.json")));
  const Switchbot4Model four(bot);
  expectGenericAgrees(
      four.plant(),
      four.plant().restState(
          four.fullPositions(Eigen::Vector4d(0.0, base::kPi / 2, -1.0, -base::kPi / 2)), true),
      wavingDuty(3, 0.6), 1.0, "Switchbot 4-DOF", true);
  // The 7-DOF one has no fixed-size switched algebra (robots/lagrangian_switched.cpp,
  // dispatch): this compares its compiled M and F with the generic ones.
  const Switchbot7Model seven(bot);
  expectGenericAgrees(seven.plant(), seven.plant().restState(Eigen::VectorXd::Zero(7), false),
                      wavingDuty(6, 0.3), 0.5, "Switchbot 7-DOF", false);
  // The MIP with a 1 degree backlash (section 2.6): the gap closes and opens.
  const MipModel mip(eyeFlingParameters());
  const SwitchedSystem backlash = mipBacklashPlant(mip, base::kPi / 180.0);
  expectGenericAgrees(backlash, backlash.restState(Eigen::Vector4d(0.0, 0.0, 0.0, 0.02), true),
                      wavingDuty(1, 0.5), 0.5, "MIP backlash", true);
}

/// 5 s of 100 Hz samples: a pose that holds from `settled_s`, and a rate that is white noise of
/// standard deviation `rate_std` around `rate_mean`.
ClosedLoopResult noisyHold(double settled_s, double rate_mean, double rate_std,
                           double pose_spike_at_s = -1.0) {
  ClosedLoopResult r;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(rate_mean, rate_std);
  for (int k = 0; k <= 500; ++k) {
    ClosedLoopSample s;
    s.t_s = 0.01 * k;
    const bool spike = pose_spike_at_s >= 0.0 && std::abs(s.t_s - pose_spike_at_s) < 0.005;
    s.q = Eigen::VectorXd::Constant(1, s.t_s < settled_s || spike ? 1.0 : 0.0);
    s.qd = Eigen::VectorXd::Constant(1, noise(rng));
    r.samples.push_back(s);
  }
  return r;
}

EndCondition atRest() {
  EndCondition c;
  c.description = "at rest";
  c.hold_s = 1.0;
  c.holds = [](const ClosedLoopSample& s) { return std::abs(s.q(0)) < 0.5; };
  c.settling = [](const ClosedLoopSample& s) -> Eigen::VectorXd { return s.qd; };
  c.settling_rms_below = 0.05;
  return c;
}

TEST(EndCondition, RatesAtANoiseFloorSettleByTheirRmsThoughTheirLargestSampleExceedsTheBound) {
  // σ = 0.02: over 101 samples the largest |rate| is about 2.6σ = 0.052, past 0.05, which a
  // per-sample bound would refuse; the RMS, about 0.02, is well below.
  const ClosedLoopResult r = noisyHold(2.0, 0.0, 0.02);
  double largest = 0.0, sum_sq = 0.0;
  int n = 0;
  for (const auto& s : r.samples) {
    if (s.t_s + 1e-9 < 4.0) continue;
    largest = std::max(largest, std::abs(s.qd(0)));
    sum_sq += s.qd(0) * s.qd(0);
    ++n;
  }
  ASSERT_EQ(n, 101);  // the final second, both ends included
  ASSERT_GT(largest, 0.05);
  const EndConditionReport rep = evaluateEndCondition(atRest(), r);
  EXPECT_TRUE(rep.reached) << rep.reason;
  EXPECT_NEAR(rep.reached_at_s, 2.0, 1e-12);  // where the pose began to hold
  EXPECT_NEAR(rep.settling_rms, std::sqrt(sum_sq / n), 1e-15);
}

TEST(EndCondition, RatesThatDoNotSettleOrAPoseThatLeavesAreRefusedWithTheReason) {
  // A steady 0.06 rad/s drift with little noise: its RMS, 0.06, is over the bound.
  const EndConditionReport drift = evaluateEndCondition(atRest(), noisyHold(2.0, 0.06, 0.001));
  EXPECT_FALSE(drift.reached);
  EXPECT_NEAR(drift.settling_rms, 0.06, 0.002);
  EXPECT_NE(drift.reason.find("not settled: an RMS of 0.06"), std::string::npos) << drift.reason;
  // One sample off the pose 0.5 s before the end breaks the stretch: poses hold at every sample.
  const EndConditionReport leave = evaluateEndCondition(atRest(), noisyHold(2.0, 0.0, 0.001, 4.5));
  EXPECT_FALSE(leave.reached);
  EXPECT_NE(leave.reason.find("holds only from 4.51 s"), std::string::npos) << leave.reason;
  // Without a settling part nothing is computed for it.
  EndCondition pose_only = atRest();
  pose_only.settling = nullptr;
  const EndConditionReport pose = evaluateEndCondition(pose_only, noisyHold(2.0, 0.06, 0.001));
  EXPECT_TRUE(pose.reached);
  EXPECT_EQ(pose.settling_rms, 0.0);
}

TEST(ConstrainedMotion, RedundantOrVanishingRowsGetTheMoorePenroseSolutionInsteadOfStoppingTheRun) {
  // M = I, r = (1, 2, 3). The row q̈₀ = 0.5 twice: the same motion and force as once (how the
  // force is split between the two copies is not determined).
  const Eigen::LLT<Eigen::MatrixXd> mass(Eigen::MatrixXd::Identity(3, 3));
  const Eigen::Vector3d rhs(1.0, 2.0, 3.0);
  Eigen::MatrixXd twice(2, 3);
  twice << 1, 0, 0, 1, 0, 0;
  const ConstrainedMotion dup = constrainedMotion(mass, rhs, twice, Eigen::Vector2d(0.5, 0.5));
  EXPECT_NEAR((dup.qdd - Eigen::Vector3d(0.5, 2.0, 3.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((twice.transpose() * dup.lambda - Eigen::Vector3d(-0.5, 0.0, 0.0)).norm(), 0.0,
              1e-12);
  // A row whose gradient all but vanishes (1e-9: AM⁻¹Aᵀ's eigenvalues 1 and 1e-18), as
  // Switchbot's height row where the legs pass vertical: that row's force is dropped, the other
  // row holds exactly. (Its exact multiplier, −2e9, is what made the solve give up before.)
  Eigen::MatrixXd vanishing(2, 3);
  vanishing << 1, 0, 0, 0, 1e-9, 0;
  const ConstrainedMotion v = constrainedMotion(mass, rhs, vanishing, Eigen::Vector2d(0.5, 0.0));
  EXPECT_NEAR((v.qdd - Eigen::Vector3d(0.5, 2.0, 3.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(v.lambda(0), -0.5, 1e-12);
  EXPECT_EQ(v.lambda(1), 0.0);
  // Well-conditioned rows are solved as before (eq. 2.60 by LDLT): q̈₁ = 0 costs λ₂ = −2.
  vanishing(1, 1) = 1.0;
  const ConstrainedMotion w = constrainedMotion(mass, rhs, vanishing, Eigen::Vector2d(0.5, 0.0));
  EXPECT_NEAR((w.qdd - Eigen::Vector3d(0.5, 0.0, 3.0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(w.lambda(1), -2.0, 1e-12);
  // A non-finite request is still refused.
  EXPECT_THROW(constrainedMotion(mass, rhs, twice, Eigen::Vector2d(base::kNaN, 0.5)),
               std::runtime_error);
}

}  // namespace
}  // namespace rapid::robots
