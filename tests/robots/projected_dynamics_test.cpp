// The engine's q-dependent null-space projection (with the Ṡν term) against the Udwadia-Kalaba
// equation with the constraint differentiated twice, on a double pendulum on a cart whose tip
// is held at a fixed height; and the switching collision's momentum balance.
#include "robots/projected_dynamics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rapid::robots {
namespace {

constexpr double kL1 = 0.4, kL2 = 0.3;

LagrangianSystem cartDoublePendulum() {
  auto geometry = [](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    const S x1 = q(0) + kL1 * sin(q(1)), y1 = -kL1 * cos(q(1));
    return std::vector<PlanarPose<S>>{
        {q(0), S(0.0), S(0.0)}, {x1, y1, q(1)}, {x1 + kL2 * sin(q(2)), y1 - kL2 * cos(q(2)), q(2)}};
  };
  LagrangianSystem s(3, {{"cart", 1.2, 0.0}, {"link 1", 0.5, 0.01}, {"link 2", 0.3, 0.004}},
                     geometry, 9.81);
  MotorModel m;
  m.stall_torque_nm = 0.8;
  m.backemf_damping_nm_s = 0.02;
  Eigen::VectorXd b(3);
  b << 0.0, -1.0, 1.0;
  s.addMotor({m, b, b.transpose()});
  return s;
}

/// Tip height fixed: ∂y_tip/∂q = (0, L1 sin θ1, L2 sin θ2); the null space is spanned by the cart
/// direction and (0, −L2 sin θ2, L1 sin θ1).
QDependentNullSpaceConstraint tipOnALine() {
  return QDependentNullSpaceConstraint(3, [](const auto& q) {
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> s(3, 2);
    s << S(1.0), S(0.0), S(0.0), -kL2 * sin(q(2)), S(0.0), kL1 * sin(q(1));
    return s;
  });
}

TEST(ProjectedDynamics, QDependentBasisWithSdotNuEqualsUdwadiaKalaba) {
  const LagrangianSystem sys = cartDoublePendulum();
  const QDependentNullSpaceConstraint c = tipOnALine();
  AccelerationConstraint uk;
  uk.evaluate = [](const VectorView& q, const VectorView& qd, DofMatrix& a, DofVector& b) {
    a.setZero(1, 3);
    a(0, 1) = kL1 * std::sin(q(1));
    a(0, 2) = kL2 * std::sin(q(2));
    b.resize(1);  // −Ȧq̇
    b(0) = -(kL1 * std::cos(q(1)) * qd(1) * qd(1) + kL2 * std::cos(q(2)) * qd(2) * qd(2));
  };
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> d(-1.5, 1.5);
  double literal_error = 0.0;
  for (int i = 0; i < 20; ++i) {
    Eigen::Vector3d q(d(rng), d(rng), d(rng));
    const Eigen::MatrixXd s = c.basis(q);
    EXPECT_LT((s.transpose() * s - Eigen::Matrix2d::Identity()).norm(), 1e-14);
    const Eigen::VectorXd qd = s * Eigen::Vector2d(d(rng), 2.0 * d(rng));
    const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, d(rng) / 1.5);
    const Eigen::VectorXd mine = c.accelerations(sys, q, qd, u);
    const Eigen::VectorXd truth = udwadiaKalabaAccelerations(sys, uk, q, qd, u);
    EXPECT_LT((mine - truth).norm(), 1e-10 * (1.0 + truth.norm()));
    // Without the term the result differs (the seed's eq. 2.65 as printed).
    const Eigen::MatrixXd m = sys.massMatrix(q);
    const Eigen::VectorXd rhs = sys.generalizedForces(q, qd, u) - sys.biasForces(q, qd);
    const Eigen::VectorXd sdot_nu = c.basisRateTimesNu(q, qd);
    const Eigen::VectorXd literal =
        projectedAccelerations(m, rhs, s, Eigen::VectorXd::Zero(3)) + sdot_nu;
    literal_error = std::max(literal_error, (literal - truth).norm() / truth.norm());
    // The multipliers reproduce Aᵀλ = M q̈ − (Q − F).
    DofMatrix a;
    DofVector b;
    uk.evaluate(q, qd, a, b);
    const Eigen::VectorXd lambda = constraintMultipliers(a, m, truth, rhs);
    EXPECT_LT((a.transpose() * lambda - (m * truth - rhs)).norm(), 1e-10);
  }
  EXPECT_GT(literal_error, 1e-2);
}

TEST(ProjectedDynamics, ConstantBasisAgreesWithTheNullSpaceConstraint) {
  const LagrangianSystem sys = cartDoublePendulum();
  Eigen::MatrixXd a(1, 3);
  a << 1.0, 0.0, 0.0;  // cart fixed
  const NullSpaceConstraint fixed(a);
  const QDependentNullSpaceConstraint same(3, [](const auto& q) {
    using S = typename std::decay_t<decltype(q)>::Scalar;
    Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic> s = Eigen::Matrix<S, 3, 2>::Zero();
    s(1, 0) = S(1.0);
    s(2, 1) = S(1.0);
    return s;
  });
  const Eigen::Vector3d q(0.2, 0.7, -0.4), qd(0.0, 1.3, -2.0);
  const Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 0.3);
  EXPECT_LT((same.accelerations(sys, q, qd, u) - fixed.accelerations(sys, q, qd, u)).norm(), 1e-12);
  EXPECT_LT(same.basisRateTimesNu(q, qd).norm(), 1e-15);
}

TEST(ProjectedDynamics, SwitchingCollisionKeepsTheGivenMomentumFraction) {
  const LagrangianSystem sys = cartDoublePendulum();
  const QDependentNullSpaceConstraint c = tipOnALine();
  const Eigen::Vector3d q(0.1, 0.8, 1.9), qd(0.4, -1.0, 2.5);  // violates the new constraint
  const Eigen::MatrixXd m = sys.massMatrix(q);
  const Eigen::MatrixXd s = c.basis(q);
  for (const double kept : {1.0, 0.85}) {
    const Eigen::VectorXd after = inelasticSwitchVelocity(m, s, qd, kept);
    EXPECT_LT((s.transpose() * m * after - kept * s.transpose() * m * qd).norm(), 1e-12);
    Eigen::RowVector3d a(0.0, kL1 * std::sin(q(1)), kL2 * std::sin(q(2)));
    EXPECT_NEAR(a.dot(after), 0.0, 1e-12);
    // Kelvin: the plastic impact loses exactly ½(q̇⁻ − q̇⁺)ᵀM(q̇⁻ − q̇⁺).
    if (kept == 1.0) {
      const Eigen::Vector3d jump = qd - after;
      EXPECT_NEAR(0.5 * qd.dot(m * qd) - 0.5 * after.dot(m * after), 0.5 * jump.dot(m * jump),
                  1e-12);
      // Projecting again changes nothing.
      EXPECT_LT((inelasticSwitchVelocity(m, s, after, 1.0) - after).norm(), 1e-12);
    }
  }
}

TEST(ProjectedDynamics, DependentColumnsAreASingularConfiguration) {
  const QDependentNullSpaceConstraint c = tipOnALine();
  // Both links vertical: the second column vanishes.
  EXPECT_THROW((void)c.basis(Eigen::Vector3d(0.0, 0.0, 0.0)), std::runtime_error);
  Eigen::Matrix<double, 3, 2> s;
  s << 1.0, 2.0, 0.0, 0.0, 0.0, 0.0;
  EXPECT_FALSE(orthonormalizeColumns(s));
}

}  // namespace
}  // namespace rapid::robots
