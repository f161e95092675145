// The MIP model and controller against a hand-derived closed-form linear model (reduced
// coordinates φ, θ; Lagrangian written out by hand from section 2.3 with the corrected T_C) and an
// independent discretisation (Taylor series + Simpson quadrature) and Riccati iteration.
#include "robots/mip.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "robots/motor_file.h"

namespace rapid::robots {
namespace {

struct ClosedForm {
  Eigen::Matrix4d a;
  Eigen::Vector4d b;
};

/// By hand: T = ½J_M(φ̇−θ̇)² + ½(m_W r² + J_W)φ̇² + ½m_C(r²φ̇² + 2rL_Cφ̇θ̇cosθ + L_C²θ̇²) + ½J_Cθ̇²,
/// V = m_C g L_C cosθ; generalised forces n·τ·(1, −1), τ = σu − (ζ + b)(φ̇ − θ̇).
ClosedForm handDerived(const MipParameters& p) {
  const double r = p.wheel_radius_m, l = p.chassis_com_m, jm = p.rotor_inertia_kgm2;
  Eigen::Matrix2d m0;
  m0 << jm + p.wheel_inertia_kgm2 + (p.wheel_mass_kg + p.chassis_mass_kg) * r * r,
      -jm + p.chassis_mass_kg * r * l, -jm + p.chassis_mass_kg * r * l,
      jm + p.chassis_inertia_kgm2 + p.chassis_mass_kg * l * l;
  Eigen::Matrix2d stiff = Eigen::Matrix2d::Zero();
  stiff(1, 1) = p.chassis_mass_kg * p.gravity_mps2 * l;
  const double n = p.motor_count;
  const double z = n * (p.motor.backemf_damping_nm_s + p.motor.viscous_friction_nm_s);
  Eigen::Matrix2d damp;
  damp << -z, z, z, -z;
  ClosedForm c;
  c.a.setZero();
  c.a.topRightCorner<2, 2>().setIdentity();
  c.a.bottomLeftCorner<2, 2>() = m0.inverse() * stiff;
  c.a.bottomRightCorner<2, 2>() = m0.inverse() * damp;
  c.b.setZero();
  c.b.tail<2>() =
      m0.inverse() * Eigen::Vector2d(n * p.motor.stall_torque_nm, -n * p.motor.stall_torque_nm);
  return c;
}

/// K for u = +Kx by series ZOH, Simpson-quadrature cost and Riccati value iteration.
Eigen::RowVectorXd independentGain(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                   const Eigen::MatrixXd& q, double r, double h) {
  const Eigen::Index nx = a.rows();
  auto zoh = [&](double tau) {
    Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(nx, nx), term = phi;
    Eigen::MatrixXd theta = tau * Eigen::MatrixXd::Identity(nx, nx);
    for (int k = 1; k < 40; ++k) {
      term = term * a * tau / k;
      phi += term;
      theta += term * tau / (k + 1);
    }
    return std::make_pair(phi, Eigen::MatrixXd(theta * b));
  };
  const int steps = 200;
  Eigen::MatrixXd qd = Eigen::MatrixXd::Zero(nx, nx), nd = Eigen::MatrixXd::Zero(nx, 1);
  double rd = 0.0;
  for (int i = 0; i <= steps; ++i) {
    const double w = (i == 0 || i == steps) ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0);
    const auto [phi, theta] = zoh(h * i / steps);
    qd += w * phi.transpose() * q * phi;
    nd += w * phi.transpose() * q * theta;
    rd += w * ((theta.transpose() * q * theta)(0, 0) + r);
  }
  qd *= h / steps / 3.0;
  nd *= h / steps / 3.0;
  rd *= h / steps / 3.0;
  const auto [f, g] = zoh(h);
  Eigen::MatrixXd x = qd;
  for (int i = 0; i < 500000; ++i) {
    const Eigen::MatrixXd c = f.transpose() * x * g + nd;
    const double s = rd + (g.transpose() * x * g)(0, 0);
    const Eigen::MatrixXd next = f.transpose() * x * f - c * c.transpose() / s + qd;
    const double change = (next - x).norm();
    x = 0.5 * (next + next.transpose());
    if (change < 1e-15 * x.norm()) break;
  }
  const double s = rd + (g.transpose() * x * g)(0, 0);
  return -((g.transpose() * x * f + nd.transpose()) / s);
}

void expectRelativelyClose(const Eigen::MatrixXd& got, const Eigen::MatrixXd& want, double tol,
                           const char* what) {
  ASSERT_EQ(got.rows(), want.rows()) << what;
  ASSERT_EQ(got.cols(), want.cols()) << what;
  EXPECT_LT((got - want).norm(), tol * want.norm()) << what << "\n got\n"
                                                    << got << "\n want\n"
                                                    << want;
}

class MipParameterSets : public ::testing::TestWithParam<int> {
 protected:
  static MipParameters params(int i) {
    switch (i) {
      case 0:
        return eyeFlingParameters(false);
      case 1:
        return eyeFlingParameters(true);
      default: {
        MipParameters p = myMipParameters();
        p.motor.viscous_friction_nm_s = 2e-4;  // exercise b in the linear model
        return p;
      }
    }
  }
};

TEST_P(MipParameterSets, LinearisationMatchesHandDerivedClosedForm) {
  const MipParameters p = params(GetParam());
  const MipModel model(p);
  const Linearization lin = model.linearizeUpright();
  const ClosedForm cf = handDerived(p);
  expectRelativelyClose(lin.a, cf.a, 1e-12, "A");
  expectRelativelyClose(lin.b, cf.b, 1e-12, "B");
}

TEST_P(MipParameterSets, LinearisationMatchesDifferencesOfTheNonlinearPlant) {
  const MipModel model(params(GetParam()));
  const Linearization lin = model.linearizeUpright();
  const double eps = 1e-6;
  Eigen::Matrix4d fd;
  for (int j = 0; j < 4; ++j) {
    Eigen::Vector4d dx = Eigen::Vector4d::Zero();
    dx(j) = eps;
    fd.col(j) = (model.derivative(dx, 0.0) - model.derivative(-dx, 0.0)) / (2 * eps);
  }
  expectRelativelyClose(lin.a, fd, 1e-7, "A vs central differences");
  const Eigen::Vector4d fdu = (model.derivative(Eigen::Vector4d::Zero(), eps) -
                               model.derivative(Eigen::Vector4d::Zero(), -eps)) /
                              (2 * eps);
  expectRelativelyClose(lin.b, fdu, 1e-7, "B vs central differences");
}

TEST_P(MipParameterSets, GainsAgreeWithIndependentComputationTo1e6) {
  const MipParameters p = params(GetParam());
  const MipModel model(p);
  const MipDesignOptions o;
  const MipController c = designMipController(model, o);
  const ClosedForm cf = handDerived(p);
  Eigen::Vector4d qdiag = o.max_state.array().square().inverse();
  const double r = 1.0 / (o.max_duty * o.max_duty);
  const Eigen::RowVectorXd k =
      independentGain(cf.a, cf.b, Eigen::Matrix4d(qdiag.asDiagonal()), r, o.sample_time_s);
  expectRelativelyClose(c.k, k, 1e-6, "K");

  Eigen::MatrixXd ai = Eigen::MatrixXd::Zero(5, 5);
  ai.topLeftCorner<4, 4>() = cf.a;
  ai(4, 0) = 1.0;
  Eigen::MatrixXd bi = Eigen::MatrixXd::Zero(5, 1);
  bi.topRows<4>() = cf.b;
  Eigen::VectorXd qi(5);
  qi << qdiag, 1.0 / (o.max_integral * o.max_integral);
  const Eigen::RowVectorXd kint =
      independentGain(ai, bi, Eigen::MatrixXd(qi.asDiagonal()), r, o.sample_time_s);
  expectRelativelyClose(c.ki, kint, 1e-6, "K_i");

  EXPECT_LT(c.eigenvalues.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_LT(c.eigenvalues_i.cwiseAbs().maxCoeff(), 1.0);
  EXPECT_LT(c.riccati_residual, 1e-10);
  EXPECT_LT(c.riccati_residual_i, 1e-10);
  // Upright is open-loop unstable: one continuous eigenvalue in the right half plane.
  EXPECT_GT(eigenvalues(c.a).real().maxCoeff(), 1.0);
}

INSTANTIATE_TEST_SUITE_P(EyeFlingAndMyMip, MipParameterSets, ::testing::Values(0, 1, 2));

TEST(Mip, UprightEquilibriumNeedsNoInput) {
  const MipModel model(eyeFlingParameters());
  const Equilibrium e = model.uprightEquilibrium();
  ASSERT_EQ(e.u.size(), 1);
  EXPECT_NEAR(e.u(0), 0.0, 1e-15);
  EXPECT_LT(e.residual, 1e-12);
  // Tilted at rest is not an equilibrium of the level-ground MIP: the input cannot cancel gravity
  // on both the wheel and the chassis (Appendix B lines 113-133 find θ* = 0).
  const Equilibrium tilted = model.reduced().equilibriumInput(Eigen::Vector2d(0.0, 0.2));
  EXPECT_GT(tilted.residual, 0.1);
  EXPECT_THROW((void)model.reduced().linearize(Eigen::Vector2d(0.0, 0.2), tilted.u),
               std::invalid_argument);
}

TEST(Mip, MotorFileReplacesTheMotor) {
  MotorParameters m;
  m.model = "test";
  m.supply_v = 6.0;
  m.r_ohm.value = 2.0;
  m.k_nm_per_a.value = 0.2;
  m.je_kgm2.value = 1e-4;
  m.b_nm_s.value = 1e-3;
  m.cm_nm.value = 2e-3;
  const MipParameters p = withMotor(eyeFlingParameters(), m);
  EXPECT_NEAR(p.motor.stall_torque_nm, 0.2 * 11.1 / 2.0, 1e-15);  // at the robot's 11.1 V battery
  EXPECT_NEAR(p.motor.backemf_damping_nm_s, 0.02, 1e-15);
  EXPECT_NEAR(p.motor.viscous_friction_nm_s, 1e-3, 1e-15);
  EXPECT_NEAR(p.rotor_inertia_kgm2, 2e-4, 1e-15);
  MipParameters bad = eyeFlingParameters();
  bad.wheel_radius_m = -1.0;
  EXPECT_THROW(MipModel{bad}, std::invalid_argument);
}

}  // namespace
}  // namespace rapid::robots

namespace rapid::robots {
namespace {

TEST(Mip, DynoFixtureReproducesTheAppendixBPreset) {
  const auto dyno = readMotorFile(std::filesystem::path(RAPID_SOURCE_DIR) /
                                  "fixtures/motors/pololu-37d-18.75-dyno.json");
  const MipModel from_file(withMotor(eyeFlingParameters(), dyno));
  const MipModel preset(eyeFlingParameters());
  const MipController a = designMipController(from_file);
  const MipController b = designMipController(preset);
  EXPECT_LT((a.k - b.k).norm(), 1e-12 * b.k.norm());
  const auto catalogue = readMotorFile(std::filesystem::path(RAPID_SOURCE_DIR) /
                                       "fixtures/motors/pololu-37d-18.75-catalogue.json");
  const MipController c = designMipController(MipModel(withMotor(eyeFlingParameters(), catalogue)));
  EXPECT_GT((c.k - b.k).norm(), 1e-3 * b.k.norm());  // a different motor gives a different K
}

}  // namespace
}  // namespace rapid::robots
