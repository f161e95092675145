// Equilibria through the engine against the printed closed forms of section 3.2.3 (Switchblade
// perching on a step edge, eqs. 3.4-3.7), using the geometry reconstructed from section 2.4.3's
// kinetic energies and the no-slip constraint w + r(φ − α) + ρ(π/2 − α) = 0.
#include <gtest/gtest.h>

#include <cmath>

#include "robots/control.h"
#include "robots/lagrangian.h"

namespace rapid::robots {
namespace {

constexpr double kPi = 3.14159265358979323846;

struct Perch {
  double ms = 0.21, mt = 0.35, mc = 0.9, js = 3e-4, jt = 4e-3, jc = 6e-3, jsm = 2e-4, jtm = 5e-4;
  double r = 0.03, rho = 0.01, lt = 0.08, lc = 0.05, g = 9.81;
  double sigma_s = 0.8, sigma_t = 1.5, zeta_s = 0.01, zeta_t = 0.02;
};

LagrangianSystem perchSystem(const Perch& p) {
  auto geometry = [p](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S &w = q(0), &phi = q(1), &alpha = q(2), &theta = q(3);
    const S px = w * sin(alpha) + (p.r + p.rho) * cos(alpha);
    const S py = (p.r + p.rho) * sin(alpha) - w * cos(alpha);
    return std::vector<PlanarPose<S>>{{px, py, phi},
                                      {px - p.lt * sin(alpha), py + p.lt * cos(alpha), alpha},
                                      {px - p.lc * sin(theta), py + p.lc * cos(theta), theta},
                                      {S(0.0), S(0.0), phi - theta},
                                      {S(0.0), S(0.0), alpha - theta}};
  };
  LagrangianSystem sys(4,
                       {{"sprockets", p.ms, p.js},
                        {"treads", p.mt, p.jt},
                        {"chassis", p.mc, p.jc},
                        {"sprocket motors", 0, p.jsm},
                        {"tread motors", 0, p.jtm}},
                       geometry, p.g);
  // B of eq. 2.32: τ₁ between chassis and sprockets, τ₂ between chassis and tread assemblies;
  // Z of eq. 2.36 acts on θ̇ − φ̇ and θ̇ − α̇.
  MotorCoupling sprocket{{p.sigma_s, p.zeta_s, 0, 0, 0},
                         Eigen::Vector4d(0, -1, 0, 1),
                         Eigen::RowVector4d(0, -1, 0, 1)};
  MotorCoupling tread{{p.sigma_t, p.zeta_t, 0, 0, 0},
                      Eigen::Vector4d(0, 0, -1, 1),
                      Eigen::RowVector4d(0, 0, -1, 1)};
  sys.addMotor(sprocket);
  sys.addMotor(tread);
  return sys;
}

TEST(Equilibrium, PerchingMatchesEqs35To37) {
  const Perch p;
  const LagrangianSystem sys = perchSystem(p);
  Eigen::MatrixXd a(1, 4);
  a << 1, p.r, -(p.r + p.rho), 0;                              // d/dt of the no-slip constraint
  const Eigen::Vector4d q0(p.r * kPi / 2, 0.0, kPi / 2, 0.0);  // φ = 0, α = π/2 ⇒ w = rπ/2
  const ReducedSystem red(sys, NullSpaceConstraint(a), {1, 2, 3}, q0);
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
  const LagrangianSystem sys = perchSystem(p);
  Eigen::MatrixXd a(1, 4);
  a << 1, p.r, -(p.r + p.rho), 0;
  const ReducedSystem red(sys, NullSpaceConstraint(a), {1, 2, 3},
                          Eigen::Vector4d(p.r * kPi / 2, 0.0, kPi / 2, 0.0));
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
