// Switchblade (sections 2.4.1-2.4.3, 3.2.1-3.2.3) against the printed closed forms, the
// equilibrium conditions, energy conservation, and every scenario reaching its end condition.
#include "robots/switchblade.h"
#include "base/numeric.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>

#include "robots/robot_eval.h"
#include "robots/switchblade_sim.h"
#include "tests/robots/sensing_checks.h"
#include "tests/robots/test_params.h"

namespace rapid::robots {
namespace {

using base::kPi;

using test::robotParamsPath;

struct Files {
  SwitchbladeParameters v =
      switchbladeVParametersFrom(readRobotParameterFile(robotParamsPath("switchblade-v.json")));
  SwitchbladeParameters c =
      switchbladeCParametersFrom(readRobotParameterFile(robotParamsPath("switchblade-c.json")));
  SwitchbladeParameters perch = switchbladePerchParametersFrom(
      readRobotParameterFile(robotParamsPath("switchblade-perch.json")));
};

TEST(Switchblade, VModelMatchesThePrintedMassMatrixAndForces) {
  const Files f;
  const SwitchbladeParameters& p = f.v;
  const SwitchbladeBalanceModel model(p, BalanceMode::kV);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> d(-2.0, 2.0);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector4d q(d(rng), d(rng), d(rng), d(rng)), qd(d(rng), d(rng), d(rng), d(rng));
    const double ca = std::cos(q(2)), ct = std::cos(q(3));
    Eigen::Matrix4d m;                                                        // section 2.4.1
    m << p.m_S + p.m_C + p.m_T, 0, -p.m_T * p.L_T * ca, -p.m_C * p.L_C * ct,  //
        0, p.J_S, 0, 0,                                                       //
        -p.m_T * p.L_T * ca, 0, p.m_T * p.L_T * p.L_T + p.J_T, 0,             //
        -p.m_C * p.L_C * ct, 0, 0, p.m_C * p.L_C * p.L_C + p.J_C;
    const Eigen::Vector4d f_printed(p.m_C * p.L_C * qd(3) * qd(3) * std::sin(q(3)) +
                                        p.m_T * p.L_T * qd(2) * qd(2) * std::sin(q(2)),
                                    0.0, -p.m_T * p.g * p.L_T * std::sin(q(2)),
                                    -p.m_C * p.g * p.L_C * std::sin(q(3)));
    EXPECT_LT((model.system().massMatrix(q) - m).norm(), 1e-12);
    EXPECT_LT((model.system().biasForces(q, qd) - f_printed).norm(), 1e-12);
  }
  // B of section 2.4.1.
  Eigen::Matrix<double, 4, 2> b;
  b << 0, 0, 1, 0, 0, 1, -1, -1;
  EXPECT_EQ(model.system().inputMatrix(), b);
}

TEST(Switchblade, VEquilibriumManifoldOfSection321) {
  const Files f;
  const SwitchbladeBalanceModel model(f.v, BalanceMode::kV);
  for (const double alpha : {-0.8, -0.3, 0.0, 0.4, 0.9}) {
    const double theta = model.vThetaStar(alpha);
    EXPECT_NEAR(f.v.m_C * f.v.L_C * std::sin(theta) + f.v.m_T * f.v.L_T * std::sin(alpha), 0.0,
                1e-14);
    EXPECT_LT(model.reduced().equilibriumInput(Eigen::Vector3d(0.0, alpha, theta)).residual, 1e-12);
    EXPECT_GT(model.reduced().equilibriumInput(Eigen::Vector3d(0.0, alpha, theta + 0.1)).residual,
              1e-3);
  }
  const ScheduledController c = designVBalance(model);
  ASSERT_EQ(c.points.size(), 1u);
  EXPECT_EQ(c.points[0].k.rows(), 2);
  EXPECT_EQ(c.points[0].k.cols(), 6);
  EXPECT_LT(c.points[0].max_closed_loop_eigenvalue, 1.0);
}

TEST(Switchblade, CEquilibriumOfEq32AndAStableScheduleOverThetaStar) {
  const Files f;
  const SwitchbladeBalanceModel model(f.c, BalanceMode::kC);
  const auto& p = f.c;
  const double arm = p.m_T * (p.L_0 - p.L_T) + (p.m_S + p.m_C) * p.L_0;
  for (int i = 0; i <= 12; ++i) {
    const double theta = -kPi + 2 * kPi * i / 12;  // any θ* has an α* (section 3.2.2)
    const double alpha = model.cAlphaStar(theta);
    EXPECT_NEAR(p.m_C * p.L_C * std::sin(theta) + arm * std::sin(alpha), 0.0, 1e-14);
    EXPECT_LT(model.reduced().equilibriumInput(Eigen::Vector3d(0.0, alpha, theta)).residual, 1e-12);
  }
  const ScheduledController c = designCBalance(model);
  EXPECT_EQ(c.points.size(), 7u);
  for (const auto& g : c.points) EXPECT_LT(g.max_closed_loop_eigenvalue, 1.0) << g.parameter;
  EXPECT_GT((c.points.front().k - c.points.back().k).norm(), 0.1 * c.points.front().k.norm());
}

TEST(Switchblade, PrintedStictionBasesOfEq239SpanTheNullSpacesButTwoAreNotOrthonormal) {
  const Files f;
  const SwitchbladePerchModel model(f.perch);
  const double r = f.perch.r, rho = f.perch.rho, rr = r + rho;
  Eigen::RowVector4d a1(1, r, -rr, 0), a2(0, 1, -1, 0), a3(0, 0, 1, -1);
  Eigen::MatrixXd s_ns(4, 3), s_t(4, 2), s_c(4, 2), s_tc(4, 1);
  const double n1 = std::sqrt(r * r + 1), n2 = std::sqrt(rr * rr + 1), n3 = std::sqrt(rr * rr + 2);
  s_ns << -r / n1, rr / n2, 0, 1 / n1, 0, 0, 0, 1 / n2, 0, 0, 0, 1;
  const double nt = std::sqrt(rho * rho + 2);
  s_t << rho / nt, 0, 1 / nt, 0, 1 / nt, 0, 0, 1;
  s_c << -r / n1, rr / n3, 1 / n1, 0, 0, 1 / n3, 0, 1 / n3;
  const double ntc = std::sqrt(rho * rho + 3);
  s_tc << rho / ntc, 1 / ntc, 1 / ntc, 1 / ntc;
  auto check = [&](const Eigen::MatrixXd& a, const Eigen::MatrixXd& s) {
    EXPECT_LT((a * s).norm(), 1e-15);
    EXPECT_EQ(Eigen::FullPivLU<Eigen::MatrixXd>(s).rank(), 4 - a.rows());
    // The projector of eq. 2.42 needs a basis, not an orthonormal one: same as the engine's.
    const Eigen::Vector4d q(0.05, 0.3, 2.0, 1.0);
    const Eigen::MatrixXd m = model.system().massMatrix(q);
    const NullSpaceConstraint ns(a);
    const Eigen::MatrixXd& e = ns.basis();
    const Eigen::MatrixXd p1 = s * (s.transpose() * m * s).inverse() * s.transpose();
    const Eigen::MatrixXd p2 = e * (e.transpose() * m * e).inverse() * e.transpose();
    EXPECT_LT((p1 - p2).norm(), 1e-10 * p2.norm());
  };
  check(a1, s_ns);
  Eigen::MatrixXd at(2, 4), ac(2, 4), atc(3, 4);
  at << a1, a2;
  ac << a1, a3;
  atc << a1, a2, a3;
  check(at, s_t);
  check(ac, s_c);
  check(atc, s_tc);
  EXPECT_GT(std::abs(s_ns.col(0).dot(s_ns.col(1))), 1e-3);  // printed "orthonormal": it is not
  EXPECT_GT(std::abs(s_c.col(0).dot(s_c.col(1))), 1e-3);
  // No control authority in TC (section 3.2.3): S_TCᵀ B = 0.
  EXPECT_LT((s_tc.transpose() * model.system().inputMatrix()).norm(), 1e-15);
}

double energy(const LagrangianSystem& sys, const SwitchedState& s) {
  return sys.kineticEnergy(s.q, s.qd) + sys.potentialEnergy(s.q);
}

/// Largest |T + V − E₀| over `seconds` with u = 0 and no damping (ζ = 0, no friction), RK4 at h.
double energyDrift(const SwitchedSystem& plant, SwitchedState s, double seconds, double h) {
  const Eigen::VectorXd u = Eigen::VectorXd::Zero(plant.system().inputCount());
  const double e0 = energy(plant.system(), s);
  double worst = 0.0;
  for (int k = 0; k < static_cast<int>(std::lround(seconds / h)); ++k) {
    (void)plant.step(s, u, Eigen::VectorXd(0), h);
    worst = std::max(worst, std::abs(energy(plant.system(), s) - e0));
  }
  return worst;
}

TEST(Switchblade, EnergyIsConservedWithoutInputsAndDissipation) {
  Files f;
  for (auto* p : {&f.c, &f.perch}) p->zeta_S = p->zeta_T = 0.0;
  const SwitchbladeBalanceModel c(f.c, BalanceMode::kC);
  const SwitchedSystem c_free(c.system(), c.plant().permanent(), {});
  SwitchedState s = c_free.restState(c.fullPositions(Eigen::Vector3d(0.0, 0.2, -0.4)), false);
  s.qd = Eigen::Vector4d(-f.c.r * 1.0, 1.0, -0.5, 2.0);
  // Conserved to integrator tolerance: the drift is RK4's, falling as h⁴.
  const double e_c = energy(c_free.system(), s);
  const double d1 = energyDrift(c_free, s, 1.0, 1e-3), d2 = energyDrift(c_free, s, 1.0, 5e-4);
  EXPECT_LT(d1, 1e-3 * std::abs(e_c));
  EXPECT_GT(d1 / d2, 10.0);

  const SwitchbladePerchModel perch(f.perch);  // no stiction pairs: no-slip only
  const SwitchedSystem p_free(perch.system(), perch.plant().permanent(), {});
  SwitchedState sp = p_free.restState(perch.fullPositions(Eigen::Vector3d(-0.5, 1.8, 1.2)), false);
  sp.qd = perch.reduced().fullVelocities(Eigen::Vector3d(0.5, -0.3, 1.0));
  EXPECT_LT(energyDrift(p_free, sp, 1.0, 1e-3), 1e-8);
  EXPECT_LT(p_free.velocityResidual(sp), 1e-12);
}

void expectMassMatrixSpd(const LagrangianSystem& sys, const ClosedLoopResult& run) {
  double worst = 1e300;
  for (const auto& s : run.samples) {
    const Eigen::MatrixXd m = sys.massMatrix(s.q);
    ASSERT_LT((m - m.transpose()).norm(), 1e-14);
    worst = std::min(worst, Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(m).eigenvalues()(0));
  }
  EXPECT_GT(worst, 0.0);
}

// Upright and c-rotate run through the sensors by default (fused IMU, like-edge timed tread
// encoder, seeded noise); each scenario is checked with three seeds and with the true state.
TEST(Switchblade, UprightingOfFig31ReachesVBalanceThroughItsSensorsAndIdeally) {
  const Files f;
  SwitchbladeSimOptions o;
  o.scenario = SwitchbladeScenario::kUpright;
  for (const bool ideal : {false, true}) {
    for (const std::uint32_t seed : {1u, 2u, 3u}) {
      if (ideal && seed > 1) continue;  // the truth has no noise to seed
      o.ideal_sensors = ideal;
      o.seed = seed;
      const ScenarioResult r = simulateSwitchblade(f.v, f.c, f.perch, o);
      EXPECT_TRUE(r.verdict.reached)
          << "ideal " << ideal << " seed " << seed << ": " << r.verdict.reason;
      EXPECT_EQ(r.run.samples.front().modes, 1u);  // starts lying on the tread
      EXPECT_EQ(r.run.samples.back().modes, 0u);   // ends on the sprockets only
      EXPECT_NEAR(r.run.samples.front().q(2), kPi / 2, 1e-12);
      if (seed == 1) {
        expectMassMatrixSpd(SwitchbladeBalanceModel(f.v, BalanceMode::kV).system(), r.run);
      }
    }
  }
}

TEST(Switchblade, CBalancingRotatesTheChassisHalfATurnThroughItsSensorsAndIdeally) {
  const Files f;
  SwitchbladeSimOptions o;
  o.scenario = SwitchbladeScenario::kCRotate;
  for (const bool ideal : {false, true}) {
    for (const std::uint32_t seed : {1u, 2u, 3u}) {
      if (ideal && seed > 1) continue;
      o.ideal_sensors = ideal;
      o.seed = seed;
      const ScenarioResult r = simulateSwitchblade(f.v, f.c, f.perch, o);
      EXPECT_TRUE(r.verdict.reached)
          << "ideal " << ideal << " seed " << seed << ": " << r.verdict.reason;
      EXPECT_NEAR(r.run.samples.back().q(3), kPi, 2 * kPi / 180);
      // Balancing on sensors rolls the base a little; it stays small (a few mm/s).
      double base = 0.0;
      for (const auto& m : r.metrics) {
        if (m.first == "rms_sprocket_rate_last_1s_rad_s") base = m.second;
      }
      EXPECT_LT(base * f.c.r, 0.005);
      if (!ideal && seed == 1) {
        expectMassMatrixSpd(SwitchbladeBalanceModel(f.c, BalanceMode::kC).system(), r.run);
      }
    }
  }
  // An unreachable end (the run cut short) is reported, not passed.
  o.ideal_sensors = false;
  o.duration_s = 4.0;
  const ScenarioResult cut = simulateSwitchblade(f.v, f.c, f.perch, o);
  EXPECT_FALSE(cut.verdict.reached);
  EXPECT_FALSE(cut.verdict.reason.empty());
}

TEST(Switchblade, FrictionCompensationReproducesTable53Qualitatively) {
  const Files f;
  SwitchbladeSimOptions o;
  o.scenario = SwitchbladeScenario::kPerchHold;
  o.a_s = 0.0;
  const ScenarioResult off = simulateSwitchblade(f.v, f.c, f.perch, o);
  o.a_s = 0.06;
  const ScenarioResult on = simulateSwitchblade(f.v, f.c, f.perch, o);
  ASSERT_TRUE(off.verdict.reached) << off.verdict.reason;
  ASSERT_TRUE(on.verdict.reached) << on.verdict.reason;
  auto metric = [](const ScenarioResult& r, const std::string& name) {
    for (const auto& [k, v] : r.metrics) {
      if (k == name) return v;
    }
    ADD_FAILURE() << "no metric " << name;
    return 0.0;
  };
  EXPECT_LT(metric(on, "rms_tread_error_rad"), 0.8 * metric(off, "rms_tread_error_rad"));
  EXPECT_LT(metric(on, "rms_tread_speed_rad_s"), 0.8 * metric(off, "rms_tread_speed_rad_s"));
  EXPECT_LT(metric(on, "max_abs_tread_speed_rad_s"), metric(off, "max_abs_tread_speed_rad_s"));
  EXPECT_LT(metric(on, "rms_u1"), 1.2 * metric(off, "rms_u1"));  // little extra effort
  EXPECT_GT(metric(off, "tread_stiction_fraction"), 0.1);        // the stiction cases do switch
  EXPECT_GT(off.run.mode_changes, 10);
  expectMassMatrixSpd(SwitchbladePerchModel(f.perch).system(), on.run);
}

TEST(Switchblade, ClimbsAStepEdgeAlongTheScheduledTrajectory) {
  const Files f;
  SwitchbladeSimOptions o;
  o.scenario = SwitchbladeScenario::kPerchClimb;
  const ScenarioResult r = simulateSwitchblade(f.v, f.c, f.perch, o);
  EXPECT_TRUE(r.verdict.reached) << r.verdict.reason;
  EXPECT_NEAR(r.run.samples.back().q(0), o.climb_w_end_m, 0.01);
  EXPECT_LT(r.run.max_velocity_residual, 1e-9);  // no slip held through every switch
  const SwitchbladePerchModel model(f.perch);
  const double alpha = o.climb_alpha_rad;
  const ScheduledController c =
      designPerch(model, alpha,
                  {model.phiForContact(0.02, alpha), model.phiForContact(0.07, alpha),
                   model.phiForContact(0.12, alpha)});
  for (const auto& g : c.points) {
    EXPECT_LT(g.max_closed_loop_eigenvalue, 1.0);
    EXPECT_NEAR(g.k.norm(), c.points.front().k.norm(), 1e-6 * g.k.norm());  // section 3.2.3
    EXPECT_EQ(g.k.cols(), 8);
  }
}

TEST(Switchblade, BalancingReadsItsSensorsReproduciblyUnlessIdeal) {
  const Files f;
  SwitchbladeSimOptions o;
  o.scenario = SwitchbladeScenario::kUpright;
  o.duration_s = 0.5;
  o.ideal_sensors = true;
  const ScenarioResult ideal = simulateSwitchblade(f.v, f.c, f.perch, o);
  o.ideal_sensors = false;
  const ScenarioResult a = simulateSwitchblade(f.v, f.c, f.perch, o);
  const ScenarioResult b = simulateSwitchblade(f.v, f.c, f.perch, o);
  o.seed = 2;
  const ScenarioResult other = simulateSwitchblade(f.v, f.c, f.perch, o);
  expectSensedAndReproducible(ideal, a, b, other);
}

}  // namespace
}  // namespace rapid::robots
