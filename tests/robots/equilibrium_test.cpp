// Equilibria through the engine against the printed closed forms of section 3.2.3 (Switchblade
// perching on a step edge, eqs. 3.4-3.7), using the geometry reconstructed from section 2.4.3's
// kinetic energies and the no-slip constraint w + r(φ − α) + ρ(π/2 − α) = 0.
#include <gtest/gtest.h>

#include <cmath>

#include "base/numeric.h"
#include "robots/control.h"
#include "robots/lagrangian.h"
#include "robots/switchblade.h"

namespace rapid::robots {
namespace {

using base::kPi;

struct Perch {
  double ms = 0.21, mt = 0.35, mc = 0.9, js = 3e-4, jt = 4e-3, jc = 6e-3, jsm = 2e-4, jtm = 5e-4;
  double r = 0.03, rho = 0.01, lt = 0.08, lc = 0.05, g = 9.81;
  double sigma_s = 0.8, sigma_t = 1.5, zeta_s = 0.01, zeta_t = 0.02;
};

SwitchbladeParameters perchParameters(const Perch& p) {
  SwitchbladeParameters s;
  s.m_S = p.ms, s.m_T = p.mt, s.m_C = p.mc, s.J_S = p.js, s.J_T = p.jt, s.J_C = p.jc;
  s.J_SM = p.jsm, s.J_TM = p.jtm, s.r = p.r, s.rho = p.rho, s.L_T = p.lt, s.L_C = p.lc, s.g = p.g;
  s.sigma_S = p.sigma_s, s.sigma_T = p.sigma_t, s.zeta_S = p.zeta_s, s.zeta_T = p.zeta_t;
  return s;
}

TEST(Equilibrium, PerchingMatchesEqs35To37) {
  const Perch p;
  // The production model (robots/switchblade.h): no slip A_1, reduced (φ, α, θ).
  const SwitchbladePerchModel model(perchParameters(p));
  const ReducedSystem& red = model.reduced();
  const double m = p.ms + p.mt + p.mc;
  int checked = 0;
  for (const double alpha : {1.0, 1.3, 1.6, 2.0}) {
    for (const double phi : {-0.5, 0.0, 0.7}) {
      const Eigen::VectorXd q = red.fullPositions(Eigen::Vector3d(phi, alpha, 0.0));
      const double w = q(0);
      ASSERT_NEAR(w + p.r * (phi - alpha) + p.rho * (kPi / 2 - alpha), 0.0, 1e-14);
      const double u1 = -m * p.g * p.r * std::cos(alpha) / p.sigma_s;               // eq. 3.5
      const double u2 = p.g * (p.mt * p.lt - m * w) * std::sin(alpha) / p.sigma_t;  // eq. 3.6
      const double s =
          (m * p.r * std::cos(alpha) - (p.mt * p.lt - m * w) * std::sin(alpha)) / (p.mc * p.lc);
      if (std::abs(s) >= 1.0) continue;   // no balancing posture for this (φ, α)
      const double theta = std::asin(s);  // eq. 3.7
      ++checked;
      const Eigen::Vector3d qr(phi, alpha, theta);
      const Equilibrium e = red.equilibriumInput(qr);
      EXPECT_LT(e.residual, 1e-12) << "alpha " << alpha << " phi " << phi;
      EXPECT_NEAR(e.u(0), u1, 1e-12);
      EXPECT_NEAR(e.u(1), u2, 1e-12);
      // At that equilibrium the nonlinear accelerations vanish and the linearisation exists.
      Eigen::VectorXd x(6);
      x << qr, Eigen::Vector3d::Zero();
      EXPECT_LT(red.stateDerivative(x, e.u, nullptr, false).norm(), 1e-10);
      const Linearization lin = red.linearize(qr, e.u);
      EXPECT_EQ(lin.a.rows(), 6);
      // Any other chassis angle is not an equilibrium (eq. 3.7 is unique).
      EXPECT_GT(red.equilibriumInput(Eigen::Vector3d(phi, alpha, theta + 0.2)).residual, 1e-3);
    }
  }
  EXPECT_GE(checked, 6);
}

TEST(Equilibrium, PerchingGainScheduleOverPhiStar) {
  // Section 3.2.3: n_G = 5 gains along φ* at constant α*, interpolated linearly by φ*.
  const Perch p;
  const SwitchbladePerchModel model(perchParameters(p));
  const ReducedSystem& red = model.reduced();
  const double alpha = 1.3, m = p.ms + p.mt + p.mc;
  std::vector<double> phis;
  std::vector<Eigen::MatrixXd> gains;
  for (int i = 0; i < 5; ++i) {
    const double phi = 0.1 * i;  // 0 … 0.4 rad: postures with |sin θ*| < 1
    const double w = red.fullPositions(Eigen::Vector3d(phi, alpha, 0.0))(0);
    const double theta = std::asin(
        (m * p.r * std::cos(alpha) - (p.mt * p.lt - m * w) * std::sin(alpha)) / (p.mc * p.lc));
    const Eigen::Vector3d qr(phi, alpha, theta);
    const Linearization lin = red.linearize(qr, red.equilibriumInput(qr).u);
    const LqrResult k = lqrd(lin.a, lin.b, Eigen::MatrixXd::Identity(6, 6),
                             Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Zero(6, 2), 0.01);
    const DiscreteSystem d = c2d(lin.a, lin.b, 0.01);
    EXPECT_LT(eigenvalues(d.phi - d.gamma * k.k).cwiseAbs().maxCoeff(), 1.0);
    phis.push_back(phi);
    gains.push_back(k.k);
  }
  const GainSchedule schedule(phis, gains);
  EXPECT_LT((schedule.gainAt(0.05) - 0.5 * (gains[0] + gains[1])).norm(), 1e-12);
  EXPECT_GT((gains[0] - gains[4]).norm(), 1e-3 * gains[0].norm());  // the dynamics do change
}

}  // namespace
}  // namespace rapid::robots
