// Switchbot (sections 2.4.4, 3.2.4): printed closed forms, the Udwadia-Kalaba constraints,
// equilibrium inputs, energy conservation and both maneuvers reaching their end conditions.
#include "robots/switchbot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "robots/robot_eval.h"
#include "robots/switchbot_sim.h"
#include "tests/robots/sensing_checks.h"

namespace rapid::robots {
namespace {

SwitchbotParameters params() {
  return switchbotParametersFrom(
      readRobotParameterFile(std::string(RAPID_SOURCE_DIR) + "/robots/params/switchbot.json"));
}

TEST(Switchbot, FourDofModelMatchesThePrintedMassMatrixAndForces) {
  const SwitchbotParameters p = params();
  const Switchbot4Model model(p);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> d(-2.0, 2.0);
  const double g = p.g, mb = p.m_B, mu = p.m_U, ml = p.m_L, mp = p.m_P;
  const double lk = p.L_K, ll = p.L_L, lh = p.L_H, lu = p.L_U, lb = p.L_B;
  for (int i = 0; i < 20; ++i) {
    Eigen::VectorXd q(5), qd(5);
    for (int j = 0; j < 5; ++j) {
      q(j) = d(rng);
      qd(j) = d(rng);
    }
    const double a = q(2), ga = q(3), th = q(4), ad = qd(2), gd = qd(3), td = qd(4);
    const double ka = lk * mb + 2 * ll * ml + 2 * lk * mu, kg = lh * mb + 2 * lu * mu;
    Eigen::MatrixXd m = Eigen::MatrixXd::Zero(5, 5);  // section 2.4.4, M(q)
    m(0, 0) = mb + 2 * mu + 2 * ml + 2 * mp;
    m(0, 2) = -ka * std::cos(a);
    m(0, 3) = -kg * std::cos(ga);
    m(0, 4) = -lb * mb * std::cos(th);
    m(1, 1) = 2 * p.J_P;
    m(2, 2) = 2 * p.J_L + lk * lk * mb + 2 * ll * ll * ml + 2 * lk * lk * mu;
    m(2, 3) = lk * kg * std::cos(a - ga);
    m(2, 4) = lb * lk * mb * std::cos(a - th);
    m(3, 3) = mb * lh * lh + 2 * mu * lu * lu + 2 * p.J_U;
    m(3, 4) = lb * lh * mb * std::cos(ga - th);
    m(4, 4) = mb * lb * lb + p.J_B;
    m = m.selfadjointView<Eigen::Upper>();
    Eigen::VectorXd f(5);  // F(q, q̇)
    f(0) =
        ka * ad * ad * std::sin(a) + kg * gd * gd * std::sin(ga) + lb * mb * td * td * std::sin(th);
    f(1) = 0.0;
    f(2) = kg * lk * gd * gd * std::sin(a - ga) - ka * g * std::sin(a) +
           lb * lk * mb * td * td * std::sin(a - th);
    f(3) = lb * lh * mb * td * td * std::sin(ga - th) - kg * g * std::sin(ga) -
           kg * lk * ad * ad * std::sin(a - ga);
    f(4) = -lb * mb *
           (lk * ad * ad * std::sin(a - th) + lh * gd * gd * std::sin(ga - th) + g * std::sin(th));
    EXPECT_LT((model.system().massMatrix(q) - m).norm(), 1e-12);
    EXPECT_LT((model.system().biasForces(q, qd) - f).norm(), 1e-11);
  }
}

TEST(Switchbot, SevenDofConstraintsAreTheLeftPulleysHeightAndSlipDifferentiated) {
  const SwitchbotParameters p = params();
  const Switchbot7Model model(p, 0.0);
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  for (int i = 0; i < 10; ++i) {
    Eigen::VectorXd q(7), qd(7);
    for (int j = 0; j < 7; ++j) {
      q(j) = d(rng);
      qd(j) = d(rng);
    }
    DofMatrix a;
    DofVector b;
    model.constraint().evaluate(q, qd, a, b);
    // c(q) = (left pulley height − r, −slip): its rate is A q̇ and its second derivative along
    // the motion is A q̈ − b; check both by central differences of c(q + s q̇).
    auto c = [&](double s) {
      const Eigen::Vector2d res = model.constraintResidual(q + s * qd);
      return Eigen::Vector2d(res(0), -res(1));
    };
    const double hs = 1e-4;
    const Eigen::Vector2d rate = (c(hs) - c(-hs)) / (2 * hs);
    const Eigen::Vector2d second = (c(hs) - 2 * c(0.0) + c(-hs)) / (hs * hs);
    EXPECT_LT((a * qd - rate).norm(), 1e-7);
    EXPECT_LT((-b - second).norm(), 1e-5);  // c̈ = A q̈ + (d/dt A) q̇ = A q̈ − b
    // The left pulley's pose from the engine's geometry agrees with eq. 2.57.
    const auto poses = model.system().poses(q);
    EXPECT_NEAR(poses[1].y_m - p.r, model.constraintResidual(q)(0), 1e-14);
    EXPECT_NEAR(poses[1].x_m + p.r * q(1), -model.constraintResidual(q)(1), 1e-14);
  }
}

TEST(Switchbot, EquilibriumInputsOfSection324AndTheCorrectedEq312) {
  const SwitchbotParameters p = params();
  const Switchbot4Model half(p, true);
  for (const double alpha : {-0.25, -0.1, 0.0, 0.15, 0.25}) {
    const double gamma = half.gammaStar(alpha, 0.0);
    const Eigen::Vector4d qr(0.0, alpha, gamma, 0.0);
    const Equilibrium e = half.reduced().equilibriumInput(qr);
    EXPECT_LT(e.residual, 1e-12);
    const double u3 = -p.g * (p.m_L * p.L_L + (p.m_B / 2 + p.m_U) * p.L_K) * std::sin(alpha) /
                      p.sigma_K;  // printed u₃*
    const double u5 =
        (p.sigma_K * u3 - p.g * (p.m_U * p.L_U + p.m_B / 2 * p.L_H) * std::sin(gamma)) /
        p.sigma_H;  // printed u₅*
    EXPECT_NEAR(e.u(0), 0.0, 1e-12);
    EXPECT_NEAR(e.u(1), u3, 1e-12);
    EXPECT_NEAR(e.u(2), u5, 1e-12);
  }
  // Eq. 3.12 as printed (per-side masses counted once, the body whole) is not an equilibrium of
  // the 4-DOF model whose energies count both sides; the corrected form is.
  const Switchbot4Model whole(p);
  const double alpha = 1.0, theta = -0.6;
  const double printed = std::asin(-((p.L_L * p.m_L + p.L_K * (p.m_U + p.m_B)) * std::sin(alpha) +
                                     p.L_B * p.m_B * std::sin(theta)) /
                                   (p.L_U * p.m_U + p.L_H * p.m_B));
  const double corrected = whole.gammaStar(alpha, theta);
  EXPECT_LT(whole.reduced().equilibriumInput(Eigen::Vector4d(0, alpha, corrected, theta)).residual,
            1e-12);
  EXPECT_GT(whole.reduced().equilibriumInput(Eigen::Vector4d(0, alpha, printed, theta)).residual,
            1e-3);
}

TEST(Switchbot, PrintedInputsHoldTheSevenDofModelAtAMoonwalkPose) {
  const SwitchbotParameters p = params();
  const Switchbot7Model model(p, 0.0);
  const Switchbot4Model half(p, true);
  const double ar = 0.2, gr = half.gammaStar(ar, 0.0);
  Eigen::VectorXd q(7);
  q << 0.0, model.phiLeftStar(0.0, ar, gr), ar, -ar, gr, -gr, 0.0;  // eq. 3.13
  EXPECT_LT(model.constraintResidual(q).norm(), 1e-14);
  Eigen::VectorXd u(6);
  const double u3 = -p.g * (p.m_L * p.L_L + (p.m_B / 2 + p.m_U) * p.L_K) * std::sin(ar) / p.sigma_K;
  const double u4 = -u3;  // α_L = −α_R
  const double u5 =
      (p.sigma_K * u3 - p.g * (p.m_U * p.L_U + p.m_B / 2 * p.L_H) * std::sin(gr)) / p.sigma_H;
  u << 0.0, 0.0, u3, u4, u5, -u5;
  const SwitchedState s = model.plant().restState(q, false);
  EXPECT_LT(model.plant().accelerations(s, q, s.qd, u, Eigen::VectorXd(0)).norm(), 1e-10);
}

TEST(Switchbot, EnergyIsConservedWithoutInputsAndDissipation) {
  SwitchbotParameters p = params();
  p.zeta_P = p.zeta_K = p.zeta_H = 0.0;
  const Switchbot4Model four(p);
  const SwitchedSystem free4(four.system(), four.plant().permanent(), {});
  SwitchedState s =
      free4.restState(four.fullPositions(Eigen::Vector4d(0.0, 0.3, -0.5, 0.2)), false);
  s.qd = four.reduced().fullVelocities(Eigen::Vector4d(1.0, -0.5, 0.8, 0.3));
  const Switchbot7Model seven(p, 0.0);
  SwitchedState s7 = seven.plant().restState(Eigen::VectorXd::Zero(7), false);
  s7.qd << 0.5, 0.5, 0.4, 0.4, -0.3, -0.3, 0.2;  // legs together: satisfies A q̇ = 0
  // Largest |T + V − E₀| over 1 s of RK4 at h, and the left pulley's drift (7-DOF).
  auto run = [](const LagrangianSystem& sys, const SwitchedSystem& plant, SwitchedState st,
                double h, const Switchbot7Model* seven_model) {
    const Eigen::VectorXd u = Eigen::VectorXd::Zero(sys.inputCount());
    auto e = [&] { return sys.kineticEnergy(st.q, st.qd) + sys.potentialEnergy(st.q); };
    const double e0 = e();
    double worst = 0.0, drift = 0.0;
    for (int k = 0; k < static_cast<int>(std::lround(1.0 / h)); ++k) {
      (void)plant.step(st, u, Eigen::VectorXd(0), h);
      worst = std::max(worst, std::abs(e() - e0));
      if (seven_model) {
        drift = std::max(drift, seven_model->constraintResidual(st.q).cwiseAbs().maxCoeff());
      }
    }
    return std::make_pair(worst / std::max(1.0, std::abs(e0)), drift);
  };
  // Conserved to integrator tolerance: the drift is RK4's and falls as h⁴.
  const auto [d4, unused4] = run(four.system(), free4, s, 1e-3, nullptr);
  const auto [d4h, unused4h] = run(four.system(), free4, s, 5e-4, nullptr);
  EXPECT_LT(d4, 1e-3);
  EXPECT_GT(d4 / d4h, 10.0);
  const auto [d7, drift] = run(seven.system(), seven.plant(), s7, 1e-3, &seven);
  const auto [d7h, unused7h] = run(seven.system(), seven.plant(), s7, 5e-4, &seven);
  EXPECT_LT(d7, 1e-3);
  EXPECT_GT(d7 / d7h, 10.0);
  EXPECT_LT(drift, 1e-6);
  // The drift falls with h while RK4's truncation sets it (measured: 2.1e-7 to 6.1e-7 at 4 ms,
  // 6e-10 to 2.6e-9 at 2 ms); from 1 ms down it sits on the rounding floor (about 2e-10, also at
  // 0.5 ms), where the order of two runs is a coin toss. The motion amplifies rounding about
  // 100-fold per 0.1 s after 0.3 s, so the figures move with any change of summation order:
  // compare the two truncation-dominated step sizes.
  const auto [unused7d, drift_2ms] = run(seven.system(), seven.plant(), s7, 2e-3, &seven);
  const auto [unused7e, drift_4ms] = run(seven.system(), seven.plant(), s7, 4e-3, &seven);
  EXPECT_LT(drift_2ms, drift_4ms / 16.0);
}

TEST(Switchbot, KneelsToStandAlongTheScheduledTrajectory) {
  SwitchbotSimOptions o;
  o.scenario = SwitchbotScenario::kStand;
  const ScenarioResult r = simulateSwitchbot(params(), o);
  EXPECT_TRUE(r.verdict.reached) << r.verdict.reason;
  EXPECT_EQ(r.run.samples.front().modes, 1u);  // kneeling on the lower legs
  const Switchbot4Model model(params());
  for (const auto& s : r.run.samples) {
    ASSERT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(model.system().massMatrix(s.q))
                  .eigenvalues()(0),
              0.0);
  }
  EXPECT_EQ(designStand(model).points.size(), 6u);
}

TEST(Switchbot, MoonwalksWithTheDecentralizedController) {
  SwitchbotSimOptions o;
  o.scenario = SwitchbotScenario::kMoonwalk;
  const ScenarioResult r = simulateSwitchbot(params(), o);
  EXPECT_TRUE(r.verdict.reached) << r.verdict.reason;
  const Switchbot7Model model(params());
  double worst = 1e300;
  for (const auto& s : r.run.samples) {
    worst = std::min(worst,
                     Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(model.system().massMatrix(s.q))
                         .eigenvalues()(0));
  }
  EXPECT_GT(worst, 0.0);
  // The legs really did swing apart and back.
  double max_alpha = 0.0;
  for (const auto& s : r.run.samples) max_alpha = std::max(max_alpha, std::abs(s.q(2)));
  EXPECT_GT(max_alpha, 0.2);
}

/// The run's metric `name`; fails the test when absent.
double metric(const ScenarioResult& r, const std::string& name) {
  for (const auto& [k, v] : r.metrics) {
    if (k == name) return v;
  }
  ADD_FAILURE() << "no metric " << name;
  return 0.0;
}

TEST(Switchbot, ScheduledObserversErrorDynamicsAreStableAlongEachSchedule) {
  const Switchbot4Model model(params()), half(params(), true);
  for (ScheduledController c : {designStand(model), designMoonwalk(half)}) {
    ObserverDesign d;
    d.output = Eigen::MatrixXd::Zero(4, 8);
    d.output.leftCols(4) = Eigen::Matrix4d::Identity();
    d.input_noise = Eigen::Matrix3d::Identity() * 1e-6;
    d.measurement_noise = Eigen::Matrix4d::Identity() * 1e-6;
    c.addKalmanObserver(d);
    for (const GainPoint& g : c.points) {
      EXPECT_LT(g.max_observer_eigenvalue, 1.0) << "point " << g.parameter;
      EXPECT_EQ(g.observer_gain.rows(), 8);
    }
    // Between the points too, with the interpolated Φ and M the controller runs.
    const double lo = c.points.front().parameter, hi = c.points.back().parameter;
    for (int i = 0; i <= 20; ++i) {
      Eigen::MatrixXd phi, gamma, m;
      c.observerAt(lo + (hi - lo) * i / 20.0, phi, gamma, m);
      const Eigen::MatrixXd error = (Eigen::MatrixXd::Identity(8, 8) - m * d.output) * phi;
      EXPECT_LT(eigenvalues(error).cwiseAbs().maxCoeff(), 1.0) << "step " << i;
    }
    d.output = Eigen::MatrixXd::Zero(3, 8);
    EXPECT_THROW(c.addKalmanObserver(d), std::invalid_argument);
  }
}

TEST(Switchbot, StandsAndMoonwalksThroughItsSensorsAndIdeally) {
  // Through the sensors the controller feeds back the Kalman filter's estimate; checked against
  // the simulated plant's true state (the metrics compare the estimate's log with it).
  for (const SwitchbotScenario scenario :
       {SwitchbotScenario::kStand, SwitchbotScenario::kMoonwalk}) {
    SwitchbotSimOptions o;
    o.scenario = scenario;
    for (const bool ideal : {false, true}) {
      for (const std::uint32_t seed : {1u, 2u, 3u}) {
        if (ideal && seed > 1) continue;
        o.ideal_sensors = ideal;
        o.seed = seed;
        const ScenarioResult r = simulateSwitchbot(params(), o);
        const std::string what = std::string(scenarioName(scenario)) + " ideal " +
                                 std::to_string(ideal) + " seed " + std::to_string(seed);
        EXPECT_TRUE(r.verdict.reached) << what << ": " << r.verdict.reason;
        if (ideal) continue;
        EXPECT_LT(metric(r, "max_observer_error_eigenvalue"), 1.0) << what;
        for (const std::string& side : scenario == SwitchbotScenario::kStand
                                           ? std::vector<std::string>{""}
                                           : std::vector<std::string>{"_R", "_L"}) {
          EXPECT_LT(metric(r, "max_angle_estimate_error" + side + "_rad"), 0.03) << what;
          EXPECT_LT(metric(r, "rms_rate_estimate_error" + side + "_rad_s"), 0.1) << what;
        }
      }
    }
  }
}

TEST(Switchbot, ReadsItsSensorsReproduciblyUnlessIdeal) {
  SwitchbotSimOptions o;
  o.scenario = SwitchbotScenario::kStand;
  o.duration_s = 0.5;
  o.ideal_sensors = true;
  const ScenarioResult ideal = simulateSwitchbot(params(), o);
  o.ideal_sensors = false;
  const ScenarioResult a = simulateSwitchbot(params(), o);
  const ScenarioResult b = simulateSwitchbot(params(), o);
  o.seed = 2;
  const ScenarioResult other = simulateSwitchbot(params(), o);
  expectSensedAndReproducible(ideal, a, b, other);
}

}  // namespace
}  // namespace rapid::robots
