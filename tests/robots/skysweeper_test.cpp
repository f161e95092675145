// The SkySweeper model (section 2.5) against independent truth: the engine's declaration of the
// same bodies, the Udwadia-Kalaba equation with the constraints differentiated twice, Newton's
// second law for the clamp force, finite differences of the basis, and energy conservation.
#include "robots/skysweeper.h"
#include "base/numeric.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "base/json.h"
#include "robots/lagrangian.h"
#include "robots/projected_dynamics.h"
#include "robots/skysweeper_sim.h"

namespace rapid::robots {
namespace {

using base::kPi;
using CS = ClampState;

SkySweeperModel prototype() {
  return SkySweeperModel(skySweeperPrototype());
}

/// ‖SᵀS − I‖ (on dynamic copies: GCC 12 misreads the fixed-capacity product as uninitialised).
double orthonormalityError(const Eigen::MatrixXd& s) {
  return (s.transpose() * s - Eigen::MatrixXd::Identity(s.cols(), s.cols())).norm();
}

bool clampOn(ClampState s) {
  return s != CS::kOpen;
}

/// A random state consistent with configuration c: positions on its constraints, velocities in
/// its null space.
struct State {
  SkyVec q;
  SkyVec qd;
};
State randomState(const SkySweeperModel& model, ClampConfig c, std::mt19937& rng) {
  std::uniform_real_distribution<double> angle(-1.2, 1.2), rate(-3.0, 3.0), pos(-0.5, 0.5);
  const double l = model.parameters().half_length_m;
  SkyVec q;
  q << pos(rng), pos(rng), angle(rng), angle(rng), angle(rng);
  if (clampOn(c.clamp1) && clampOn(c.clamp2)) {
    // Both on the cable: a V below it, θ ∈ (0.3, 1.3), α = π − θ (+ an asymmetric y = 0 branch
    // is the same V; the links must not be folded).
    q(2) = 0.8 + 0.4 * angle(rng);
    q(4) = kPi - q(2);
    q(1) = 0.0;
  } else if (clampOn(c.clamp1)) {
    q(1) = 0.0;
  } else if (clampOn(c.clamp2)) {
    q(4) = kPi + angle(rng);  // link 2 points up from the elbow to clamp 2
    q(1) = 2.0 * l * (std::cos(q(2)) + std::cos(q(4)));
  }
  const SkyBasis s = model.nullSpaceBasis(c, q);
  Eigen::VectorXd xi(s.cols());
  for (Eigen::Index i = 0; i < xi.size(); ++i) xi(i) = rate(rng);
  return {q, s * xi};
}

TEST(SkySweeper, PrintedMassMatrixAndForcesMatchTheEngine) {
  const SkySweeperModel model = prototype();
  const LagrangianSystem engine = model.engineSystem();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> d(-3.0, 3.0);
  for (int i = 0; i < 25; ++i) {
    SkyVec q, qd;
    for (int k = 0; k < 5; ++k) {
      q(k) = d(rng);
      qd(k) = d(rng);
    }
    const Eigen::MatrixXd m_engine = engine.massMatrix(q);
    EXPECT_LT((model.massMatrix(q) - m_engine).norm(), 1e-13);
    // The engine carries the spring as a generalised force; F of eq. 2.62 has it inside.
    const Eigen::VectorXd spring =
        engine.generalizedForces(q, qd, Eigen::VectorXd::Zero(1), false) -
        engine.inputMatrix() * engine.motorTorques(qd, Eigen::VectorXd::Zero(1));
    const Eigen::VectorXd f_engine = engine.biasForces(q, qd) - spring;
    EXPECT_LT((model.biasForces(q, qd) - f_engine).norm(), 1e-12);
    EXPECT_NEAR(model.kineticEnergy(q, qd), engine.kineticEnergy(q, qd), 1e-12);
    const double spring_v =
        0.5 * model.parameters().spring_nm_per_rad * (q(4) - q(3)) * (q(4) - q(3));
    EXPECT_NEAR(model.potentialEnergy(q), engine.potentialEnergy(q) + spring_v, 1e-12);
    EXPECT_NEAR(model.motorTorque({0.4, false}, qd),
                engine.motorTorques(qd, Eigen::VectorXd::Constant(1, 0.4))(0), 1e-14);
  }
}

TEST(SkySweeper, ConfigurationNamesRoundTripAndRejectGarbage) {
  for (const ClampConfig c : allClampConfigs()) EXPECT_EQ(parseClampConfig(clampConfigName(c)), c);
  EXPECT_EQ(parseClampConfig("pr"), (ClampConfig{CS::kPivoting, CS::kRolling}));
  EXPECT_THROW(parseClampConfig("P"), std::invalid_argument);
  EXPECT_THROW(parseClampConfig("PX"), std::invalid_argument);
  EXPECT_THROW(parseClampConfig("PRO"), std::invalid_argument);
}

TEST(SkySweeper, EveryConfigurationHasAnOrthonormalNullSpaceBasis) {
  const SkySweeperModel model = prototype();
  std::mt19937 rng(3);
  for (const ClampConfig c : allClampConfigs()) {
    SCOPED_TRACE(clampConfigName(c));
    const ConstraintLayout layout = constraintLayout(c);
    for (int trial = 0; trial < 10; ++trial) {
      const State st = randomState(model, c, rng);
      const SkyRows a = model.constraintMatrix(c, st.q);
      const SkyBasis s = model.nullSpaceBasis(c, st.q);
      ASSERT_EQ(a.rows(), layout.count);
      ASSERT_EQ(s.cols(), 5 - layout.count);
      EXPECT_LT((a * s).norm(), 1e-13);
      EXPECT_LT(orthonormalityError(s), 1e-13);
      // The mirrored ones through the coordinate transformation give the same rows.
      EXPECT_LT((model.transformedConstraintMatrix(c, st.q) - a).norm(), 1e-13);
      // The state is consistent: on the constraints, velocity in the null space.
      EXPECT_LT((a * st.qd).norm(), 1e-12);
    }
  }
}

TEST(SkySweeper, BasisRateMatchesCentralDifferences) {
  const SkySweeperModel model = prototype();
  std::mt19937 rng(5);
  for (const ClampConfig c : allClampConfigs()) {
    SCOPED_TRACE(clampConfigName(c));
    const State st = randomState(model, c, rng);
    SkyBasis s, sdot;
    model.nullSpaceBasisAndRate(c, st.q, st.qd, s, sdot);
    const double h = 1e-6;
    const SkyBasis sp = model.nullSpaceBasis(c, st.q + h * st.qd);
    const SkyBasis sm = model.nullSpaceBasis(c, st.q - h * st.qd);
    EXPECT_LT((sdot - (sp - sm) / (2.0 * h)).norm(), 1e-7);
    EXPECT_LT((s - model.nullSpaceBasis(c, st.q)).norm(), 1e-15);
  }
}

TEST(SkySweeper, PrintedBasesOfSection25SpanTheSameSpace) {
  // S_PR and S_RR as printed (valid where sin θ ≠ 0).
  const SkySweeperModel model = prototype();
  for (const double theta : {0.4, 0.9, 1.3}) {
    SkyVec q;
    q << 0.1, 0.0, theta, 0.2, kPi - theta;
    const double st = std::sin(q(2)), sa = std::sin(q(4));
    const double root = std::sqrt(sa * sa / (st * st) + 1.0);
    Eigen::Matrix<double, 5, 2> s_pr = Eigen::Matrix<double, 5, 2>::Zero();
    s_pr(3, 0) = 1.0;
    s_pr(2, 1) = -sa / (st * root);
    s_pr(4, 1) = 1.0 / root;
    Eigen::Matrix<double, 5, 3> s_rr = Eigen::Matrix<double, 5, 3>::Zero();
    s_rr(0, 0) = 1.0;
    s_rr(3, 1) = 1.0;
    s_rr.col(2) = s_pr.col(1);
    const ClampConfig pr{CS::kPivoting, CS::kRolling}, rr{CS::kRolling, CS::kRolling};
    const SkyBasis mine_pr = model.nullSpaceBasis(pr, q), mine_rr = model.nullSpaceBasis(rr, q);
    EXPECT_LT((model.constraintMatrix(pr, q) * s_pr).norm(), 1e-14);
    EXPECT_LT((model.constraintMatrix(rr, q) * s_rr).norm(), 1e-14);
    EXPECT_LT((s_pr * s_pr.transpose() - mine_pr * mine_pr.transpose()).norm(), 1e-13);
    EXPECT_LT((s_rr * s_rr.transpose() - mine_rr * mine_rr.transpose()).norm(), 1e-13);
  }
}

TEST(SkySweeper, ProjectionWithSdotNuEqualsUdwadiaKalaba) {
  const SkySweeperModel model = prototype();
  const LagrangianSystem engine = model.engineSystem();
  std::mt19937 rng(17);
  for (const ClampConfig c : allClampConfigs()) {
    SCOPED_TRACE(clampConfigName(c));
    for (int trial = 0; trial < 5; ++trial) {
      const State st = randomState(model, c, rng);
      const MotorCommand u{0.6, false};
      const SkySweeperDynamics dyn = model.dynamics(c, st.q, st.qd, u, false);
      AccelerationConstraint uk;
      uk.evaluate = [&](const VectorView& q, const VectorView& qd, DofMatrix& a, DofVector& b) {
        a = model.constraintMatrix(c, q);
        b = -model.constraintRateTimesQd(c, q, qd);
      };
      if (constraintLayout(c).count == 0) {
        EXPECT_LT(
            (dyn.qdd - engine.accelerations(st.q, st.qd, Eigen::VectorXd::Constant(1, 0.6))).norm(),
            1e-10);
        continue;
      }
      const Eigen::VectorXd qdd_uk =
          udwadiaKalabaAccelerations(engine, uk, st.q, st.qd, Eigen::VectorXd::Constant(1, 0.6));
      EXPECT_LT((dyn.qdd - qdd_uk).norm(), 1e-9 * (1.0 + qdd_uk.norm()));
      // The constrained acceleration keeps the constraint: A q̈ = −Ȧ q̇.
      EXPECT_LT(
          (model.constraintMatrix(c, st.q) * dyn.qdd + model.constraintRateTimesQd(c, st.q, st.qd))
              .norm(),
          1e-9);
    }
  }
}

TEST(SkySweeper, ThePrintedEq267IsExactForItsOwnBasesButNotForTheMirroredOnes) {
  // On the PR and RR manifolds cos θ + cos α = 0 on the V branch α = π − θ, so sin α = sin θ and
  // the printed S_PR, S_RR are constant along every admissible motion: (2.67) without SᵀMṠν is
  // exact there. The mirrored RP, OR, OP written in the seed's coordinates (one M, F, B for all
  // nine) have bases that vary along the manifold, and there the term matters.
  const SkySweeperModel model = prototype();
  std::mt19937 rng(23);
  for (const ClampConfig c : allClampConfigs()) {
    SCOPED_TRACE(clampConfigName(c));
    double worst = 0.0;
    for (int trial = 0; trial < 5; ++trial) {
      const State st = randomState(model, c, rng);
      const MotorCommand u{0.0, true};
      const SkyVec full = model.dynamics(c, st.q, st.qd, u, false, true).qdd;
      const SkyVec literal = model.dynamics(c, st.q, st.qd, u, false, false).qdd;
      worst = std::max(worst, (full - literal).norm() / (1.0 + full.norm()));
    }
    if (isMirroredConfig(c)) {
      EXPECT_GT(worst, 1e-5);
    } else {
      EXPECT_LT(worst, 1e-13);
    }
  }
}

TEST(SkySweeper, MultipliersAreTheClampForcesOfNewtonsSecondLaw) {
  // Sum of m·a over the links = clamp forces + gravity: an independent computation of λ.
  const SkySweeperModel model = prototype();
  const SkySweeperParameters& p = model.parameters();
  const double m = p.link_mass_kg, l = p.half_length_m, g = p.gravity_mps2;
  std::mt19937 rng(29);
  for (const ClampConfig c : allClampConfigs()) {
    SCOPED_TRACE(clampConfigName(c));
    const ConstraintLayout layout = constraintLayout(c);
    if (layout.count == 0) continue;
    for (int trial = 0; trial < 5; ++trial) {
      const State st = randomState(model, c, rng);
      const SkySweeperDynamics d = model.dynamics(c, st.q, st.qd, {-0.3, false}, false);
      const SkyVec& q = st.q;
      const SkyVec& v = st.qd;
      const SkyVec& a = d.qdd;
      const double th = q(2), al = q(4);
      auto link_acc = [&](double along_theta, double along_alpha) {
        // acceleration of x + a_θ·L(sin θ, −cos θ) + a_α·L(sin α, −cos α)
        return Eigen::Vector2d(
            a(0) + l * (along_theta * (a(2) * std::cos(th) - v(2) * v(2) * std::sin(th)) +
                        along_alpha * (a(4) * std::cos(al) - v(4) * v(4) * std::sin(al))),
            a(1) + l * (along_theta * (a(2) * std::sin(th) + v(2) * v(2) * std::cos(th)) +
                        along_alpha * (a(4) * std::sin(al) + v(4) * v(4) * std::cos(al))));
      };
      const Eigen::Vector2d total =
          m * (link_acc(1.0, 0.0) + link_acc(2.0, 1.0)) + Eigen::Vector2d(0.0, 2.0 * m * g);
      Eigen::Vector2d from_lambda = Eigen::Vector2d::Zero();
      for (int i = 0; i < layout.count; ++i) {
        from_lambda(layout.rows[static_cast<std::size_t>(i)].horizontal ? 0 : 1) += d.lambda(i);
      }
      EXPECT_LT((from_lambda - total).norm(), 1e-9 * (1.0 + total.norm()));
    }
  }
}

TEST(SkySweeper, Eq268MissesTheElbowCentripetalTerm) {
  // Hanging from clamp 1 (PO), both links straight down, swinging rigidly at ω through the
  // bottom: the exact clamp force is m_L(2g + 4Lω²) (centripetal at L and 3L); eq. 2.68 gives
  // m_L(2g + 2Lω²). At rest both are the robot's weight.
  const SkySweeperModel model = prototype();
  const SkySweeperParameters& p = model.parameters();
  const ClampConfig po{CS::kPivoting, CS::kOpen};
  for (const double omega : {0.0, 2.0, 5.0}) {
    SkyVec q = SkyVec::Zero(), qd;
    qd << 0.0, 0.0, omega, omega, omega;
    const SkySweeperDynamics d = model.dynamics(po, q, qd, {0.0, true}, false);
    const double exact =
        p.link_mass_kg * (2.0 * p.gravity_mps2 + 4.0 * p.half_length_m * omega * omega);
    const double printed =
        p.link_mass_kg * (2.0 * p.gravity_mps2 + 2.0 * p.half_length_m * omega * omega);
    EXPECT_NEAR(d.lambda(0), exact, 1e-9);
    EXPECT_NEAR(d.lambda(1), 0.0, 1e-9);
    EXPECT_NEAR(model.printedClampReaction(po, q, qd), printed, 1e-12);
  }
  // The mirrored case (hanging from clamp 2) reads the same.
  const ClampConfig op{CS::kOpen, CS::kPivoting};
  SkyVec q, qd;
  q << 0.0, 4.0 * p.half_length_m, kPi, 0.0, kPi;
  qd << 0.0, 0.0, 3.0, 3.0, 3.0;
  EXPECT_NEAR(model.printedClampReaction(op, q, qd),
              p.link_mass_kg * (2.0 * p.gravity_mps2 + 2.0 * p.half_length_m * 9.0), 1e-12);
}

TEST(SkySweeper, SwitchingKeeps85PercentOfTheMomentum) {
  const SkySweeperModel model = prototype();
  std::mt19937 rng(31);
  // Inchworm alternation PR → RP, and grasping OP ← PO (clamp 2 closing).
  const ClampConfig pr{CS::kPivoting, CS::kRolling}, rp{CS::kRolling, CS::kPivoting};
  const ClampConfig po{CS::kPivoting, CS::kOpen}, pp{CS::kPivoting, CS::kPivoting};
  for (const auto& [from, to] : {std::pair{pr, rp}, std::pair{po, pp}, std::pair{rp, pr}}) {
    SCOPED_TRACE(clampConfigName(from) + " -> " + clampConfigName(to));
    State st = randomState(model, from, rng);
    if (from == po) {  // put clamp 2 on the cable so PP can close
      st.q(2) = 0.7;
      st.q(4) = kPi - 0.7;
      const SkyBasis s = model.nullSpaceBasis(from, st.q);
      st.qd = s * Eigen::Vector3d(1.0, -2.0, 0.5);
    }
    const SkyMat m = model.massMatrix(st.q);
    const SkyBasis s_new = model.nullSpaceBasis(to, st.q);
    const SkyVec after = inelasticSwitchVelocity(m, s_new, st.qd, 0.85);
    const Eigen::VectorXd p_before = s_new.transpose() * m * st.qd;
    const Eigen::VectorXd p_after = s_new.transpose() * m * after;
    EXPECT_LT((p_after - 0.85 * p_before).norm(), 1e-12 * (1.0 + p_before.norm()));
    EXPECT_LT((model.constraintMatrix(to, st.q) * after).norm(), 1e-12);
    EXPECT_LT(model.kineticEnergy(st.q, after), model.kineticEnergy(st.q, st.qd));
  }
}

template <class F>
void rk4(const F& f, SkyVec& q, SkyVec& qd, double h) {
  auto [a1, b1] = f(q, qd);
  auto [a2, b2] = f(q + 0.5 * h * a1, qd + 0.5 * h * b1);
  auto [a3, b3] = f(q + 0.5 * h * a2, qd + 0.5 * h * b2);
  auto [a4, b4] = f(q + h * a3, qd + h * b3);
  q += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  qd += h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
}

TEST(SkySweeper, EnergyIsConservedAndConstraintsHoldInEveryConfiguration) {
  // Coasting motor, no rolling resistance, 1 kHz RK4, no drift correction. With both clamps on
  // the cable the V closes under gravity towards the singular fold, so those runs start opening
  // and last 0.5 s; the others 2 s.
  const SkySweeperModel model = prototype();
  std::mt19937 rng(37);
  for (const ClampConfig c : allClampConfigs()) {
    if (constraintLayout(c).count == 0) continue;  // free fall is covered by the engine tests
    SCOPED_TRACE(clampConfigName(c));
    State st = randomState(model, c, rng);
    const bool both = clampOn(c.clamp1) && clampOn(c.clamp2);
    if (both) {
      st.q(2) = 1.2;
      st.q(4) = kPi - 1.2;
      const SkyBasis s = model.nullSpaceBasis(c, st.q);
      SkyVec v;
      v << 0.2, 0.0, 1.0, 0.5, -1.0;
      st.qd = s * (s.transpose() * v);
    } else {
      st.qd *= 0.5;
    }
    const std::array<double, 2> anchor{model.clampPosition(0, st.q).x(),
                                       model.clampPosition(1, st.q).x()};
    const double e0 = model.kineticEnergy(st.q, st.qd) + model.potentialEnergy(st.q);
    auto f = [&](const SkyVec& q, const SkyVec& qd) {
      return std::pair<SkyVec, SkyVec>{qd, model.dynamics(c, q, qd, {0.0, true}, false).qdd};
    };
    double worst_e = 0.0, worst_pos = 0.0, worst_vel = 0.0;
    for (int k = 0; k < (both ? 500 : 2000); ++k) {
      rk4(f, st.q, st.qd, 1e-3);
      const double e = model.kineticEnergy(st.q, st.qd) + model.potentialEnergy(st.q);
      worst_e = std::max(worst_e, std::abs(e - e0));
      worst_pos =
          std::max(worst_pos, model.constraintResidual(c, st.q, anchor).cwiseAbs().maxCoeff());
      worst_vel =
          std::max(worst_vel, (model.constraintMatrix(c, st.q) * st.qd).cwiseAbs().maxCoeff());
    }
    EXPECT_LT(worst_e, 1e-7) << "energy drift (J)";
    EXPECT_LT(worst_pos, 1e-8) << "position residual (m)";
    EXPECT_LT(worst_vel, 1e-8) << "velocity residual (m/s)";
  }
}

TEST(SkySweeper, WithoutTheSdotNuTermTheMirroredSwingDriftsInEnergy) {
  // Hanging from clamp 2 (OP), swinging, coasting: (2.67) as printed, in the seed's coordinates.
  const SkySweeperModel model = prototype();
  const ClampConfig op{CS::kOpen, CS::kPivoting};
  SkyVec q, qd;
  q << 0.0, 0.0, 0.9, 0.0, kPi - 0.5;
  q(1) = 2.0 * model.parameters().half_length_m * (std::cos(q(2)) + std::cos(q(4)));
  const SkyBasis s = model.nullSpaceBasis(op, q);
  qd = s * Eigen::Vector3d(0.5, 2.0, -1.0);
  const double e0 = model.kineticEnergy(q, qd) + model.potentialEnergy(q);
  auto f = [&](const SkyVec& qq, const SkyVec& qqd) {
    return std::pair<SkyVec, SkyVec>{qqd,
                                     model.dynamics(op, qq, qqd, {0.0, true}, false, false).qdd};
  };
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    rk4(f, q, qd, 1e-3);
    worst = std::max(worst, std::abs(model.kineticEnergy(q, qd) + model.potentialEnergy(q) - e0));
  }
  EXPECT_GT(worst, 1e-3) << "J";
}

double fileValue(const base::JsonValue& parameters, const char* symbol) {
  return parameters.at(symbol).object().at("value").number();
}

TEST(SkySweeper, ParametersMatchTheirFile) {
  // The built-in preset is robots/params/skysweeper*.json, where each number has its source.
  const SkySweeperParameters p = skySweeperPrototype();
  const std::string dir = std::string(RAPID_SOURCE_DIR) + "/robots/params/";
  const auto model = base::readJsonFile(dir + "skysweeper.json");
  const base::JsonValue mp = model.root().object().at("parameters").object();
  EXPECT_EQ(fileValue(mp, "m_L"), p.link_mass_kg);
  EXPECT_EQ(fileValue(mp, "L"), p.half_length_m);
  EXPECT_EQ(fileValue(mp, "J_L"), p.link_inertia_kgm2);
  EXPECT_EQ(fileValue(mp, "J_J"), p.shaft_inertia_kgm2);
  EXPECT_EQ(fileValue(mp, "k"), p.spring_nm_per_rad);
  EXPECT_EQ(fileValue(mp, "g"), p.gravity_mps2);
  EXPECT_EQ(fileValue(mp, "sigma"), p.stall_torque_nm);
  EXPECT_EQ(fileValue(mp, "zeta"), p.backemf_damping_nm_s);
  EXPECT_EQ(mp.members().size(), 8u);
  for (const auto& [symbol, entry] : mp.members()) {
    EXPECT_FALSE(entry.object().at("source").string().empty()) << symbol;
  }
  const auto cable = base::readJsonFile(dir + "skysweeper-cable.json");
  const base::JsonValue cp = cable.root().object().at("parameters").object();
  EXPECT_EQ(fileValue(cp, "clamp_delay_s"), p.clamp_delay_s);
  EXPECT_EQ(fileValue(cp, "momentum_kept"), p.momentum_kept);
  EXPECT_EQ(fileValue(cp, "rolling_resistance"), p.rolling_resistance);
  EXPECT_EQ(fileValue(cp, "rolling_speed_scale_mps"), p.rolling_speed_scale_mps);
  EXPECT_EQ(fileValue(cp, "grasp_window_m"), p.grasp_window_m);
  const SkySimOptions sim;
  EXPECT_EQ(fileValue(cp, "control_period_s"), sim.control_period_s);
  EXPECT_NEAR(fileValue(cp, "potentiometer_travel_deg") * kPi / 180.0, sim.potentiometer.travel_rad,
              1e-15);
  EXPECT_EQ(fileValue(cp, "adc_bits"), sim.potentiometer.adc_bits);
  EXPECT_EQ(fileValue(cp, "adc_noise_lsb"), sim.potentiometer.noise_lsb);
  for (const auto& [symbol, entry] : cp.members()) {
    EXPECT_FALSE(entry.object().at("source").string().empty()) << symbol;
  }
}

TEST(SkySweeper, ParametersAreValidated) {
  SkySweeperParameters p = skySweeperPrototype();
  p.shaft_inertia_kgm2 = 0.0;
  EXPECT_THROW(SkySweeperModel{p}, std::invalid_argument);
  p = skySweeperPrototype();
  p.momentum_kept = 1.2;
  EXPECT_THROW(SkySweeperModel{p}, std::invalid_argument);
}

}  // namespace
}  // namespace rapid::robots
