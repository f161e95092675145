// The Lagrangian engine against independent truth: closed forms (a pendulum; the Switchblade
// perching M(q), F(q, q̇) printed in section 2.4.3; the MIP energies of section 2.3), energy
// conservation, and agreement of the two constraint methods (null space vs Udwadia-Kalaba).
#include "robots/lagrangian.h"
#include "base/numeric.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>

#include "robots/mip.h"
#include "robots/switchblade.h"

namespace rapid::robots {
namespace {

using base::kPi;

template <class F>
Eigen::VectorXd rk4Step(const F& f, const Eigen::VectorXd& x, double h) {
  const Eigen::VectorXd k1 = f(x);
  const Eigen::VectorXd k2 = f(x + 0.5 * h * k1);
  const Eigen::VectorXd k3 = f(x + 0.5 * h * k2);
  const Eigen::VectorXd k4 = f(x + h * k3);
  return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

LagrangianSystem pendulum(double m, double l, double inertia) {
  auto geometry = [l](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    return std::vector<PlanarPose<S>>{{l * sin(q(0)), -l * cos(q(0)), q(0)}};
  };
  return LagrangianSystem(1, {{"bob", m, inertia}}, geometry, 9.81);
}

TEST(Lagrangian, PendulumMatchesClosedForm) {
  const double m = 0.7, l = 0.45, j = 0.01;
  const LagrangianSystem sys = pendulum(m, l, j);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> d(-3.0, 3.0);
  for (int i = 0; i < 20; ++i) {
    Eigen::VectorXd q(1), qd(1);
    q << d(rng);
    qd << d(rng);
    EXPECT_NEAR(sys.massMatrix(q)(0, 0), m * l * l + j, 1e-14);
    EXPECT_NEAR(sys.biasForces(q, qd)(0), m * 9.81 * l * std::sin(q(0)), 1e-12);
    EXPECT_NEAR(sys.potentialHessian(q)(0, 0), m * 9.81 * l * std::cos(q(0)), 1e-12);
    EXPECT_NEAR(sys.kineticEnergy(q, qd), 0.5 * (m * l * l + j) * qd(0) * qd(0), 1e-12);
  }
}

TEST(Lagrangian, PendulumPeriodMatchesEllipticIntegral) {
  // Point mass, amplitude 120°: T = 4√(l/g)·K(sin(θ₀/2)), far outside the small-angle regime.
  const double l = 0.3, theta0 = 2.0 * kPi / 3.0;
  const LagrangianSystem sys = pendulum(1.0, l, 0.0);
  const double period = 4.0 * std::sqrt(l / 9.81) * std::comp_ellint_1(std::sin(theta0 / 2.0));
  auto f = [&](const Eigen::VectorXd& x) {
    Eigen::VectorXd xd(2);
    xd << x(1), sys.accelerations(x.head(1), x.tail(1), Eigen::VectorXd(0))(0);
    return xd;
  };
  Eigen::VectorXd x(2);
  x << theta0, 0.0;
  const double h = 1e-4;
  // From rest at +θ₀ the velocity goes negative and turns positive again at −θ₀, half a period.
  double t = 0.0;
  double t_cross = -1.0;
  for (int i = 0; i < 100000 && t_cross < 0.0; ++i) {
    const Eigen::VectorXd next = rk4Step(f, x, h);
    if (x(1) < 0.0 && next(1) >= 0.0) t_cross = t + h * (-x(1)) / (next(1) - x(1));
    x = next;
    t += h;
  }
  EXPECT_NEAR(t_cross, period / 2.0, 1e-7);  // −θ₀ is reached at half a period
}

// Section 2.4.3 (Switchblade perching): geometry reconstructed from the printed kinetic energies
// (sprocket point P, tread and chassis offset along α and θ); the engine must reproduce the
// printed M(q) and F(q, q̇).
struct Perching {
  double ms = 0.21, mt = 0.35, mc = 0.9, js = 3e-4, jt = 4e-3, jc = 6e-3, jsm = 2e-4, jtm = 5e-4;
  double r = 0.03, rho = 0.01, lt = 0.08, lc = 0.05, g = 9.81;

  [[nodiscard]] SwitchbladeParameters parameters() const {
    SwitchbladeParameters p;
    p.m_S = ms, p.m_T = mt, p.m_C = mc, p.J_S = js, p.J_T = jt, p.J_C = jc, p.J_SM = jsm;
    p.J_TM = jtm, p.r = r, p.rho = rho, p.L_T = lt, p.L_C = lc, p.g = g;
    p.sigma_S = p.sigma_T = 1.0;  // inputs play no part in M and F
    return p;
  }
};

TEST(Lagrangian, ReproducesPrintedPerchingMassMatrixAndForces) {
  const Perching p;
  const SwitchbladePerchModel model(p.parameters());  // the production geometry of 2.4.3
  const LagrangianSystem& sys = model.system();
  const double m = p.ms + p.mt + p.mc, rr = p.r + p.rho;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> d(-1.5, 1.5);
  for (int trial = 0; trial < 25; ++trial) {
    Eigen::Vector4d q(d(rng) * 0.05, d(rng), d(rng), d(rng));
    Eigen::Vector4d qd(d(rng), d(rng), d(rng), d(rng));
    const double w = q(0), al = q(2), th = q(3);
    const double wd = qd(0), ad = qd(2), td = qd(3);
    Eigen::Matrix4d mp = Eigen::Matrix4d::Zero();
    mp(0, 0) = m;
    mp(0, 2) = -rr * m;
    mp(0, 3) = -p.lc * p.mc * std::sin(al - th);
    mp(1, 1) = p.js + p.jsm;
    mp(1, 3) = -p.jsm;
    mp(2, 2) = p.jt + p.jtm + p.mt * p.lt * (p.lt - 2 * w) + m * (rr * rr + w * w);
    mp(2, 3) = p.lc * p.mc * (rr * std::sin(al - th) - w * std::cos(al - th)) - p.jtm;
    mp(3, 3) = p.mc * p.lc * p.lc + p.jc + p.jsm + p.jtm;
    mp = mp.selfadjointView<Eigen::Upper>();
    EXPECT_LT((sys.massMatrix(q) - mp).norm(), 1e-12) << "q = " << q.transpose();

    Eigen::Vector4d fp;
    fp(0) = p.mt * p.lt * ad * ad - m * w * ad * ad - m * p.g * std::cos(al) +
            p.mc * p.lc * td * td * std::cos(al - th);
    fp(1) = 0.0;
    fp(2) = 2 * ad * m * w * wd + m * p.g * rr * std::cos(al) +
            p.g * (m * w - p.mt * p.lt) * std::sin(al) - 2 * p.lt * ad * p.mt * wd -
            p.mc * p.lc * td * td * (rr * std::cos(al - th) + w * std::sin(al - th));
    fp(3) = p.lc * p.mc *
            (rr * ad * ad * std::cos(al - th) - 2 * ad * wd * std::cos(al - th) +
             ad * ad * w * std::sin(al - th) - p.g * std::sin(th));
    EXPECT_LT((sys.biasForces(q, qd) - fp).norm(), 1e-10) << "q = " << q.transpose();
  }
}

TEST(Lagrangian, MipKineticEnergyMatchesSection23WithCorrectedChassisTerm) {
  const MipModel model(eyeFlingParameters());
  const MipParameters& p = model.parameters();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> d(-2.0, 2.0);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector4d q(d(rng), d(rng), d(rng), d(rng));  // γ, x, φ, θ unconstrained
    const Eigen::Vector4d qd(d(rng), d(rng), d(rng), d(rng));
    const double th = q(3), thd = qd(3);
    const double tm = 0.5 * p.rotor_inertia_kgm2 * (qd(0) - thd) * (qd(0) - thd);
    const double tw =
        0.5 * (p.wheel_mass_kg * qd(1) * qd(1) + p.wheel_inertia_kgm2 * qd(2) * qd(2));
    const double lc = p.chassis_com_m;
    const double a = qd(1) - lc * thd * std::cos(th);
    const double b2 = lc * lc * thd * thd * std::sin(th) * std::sin(th);
    // Section 2.3 prints T_C = ½[m_C(ẋ − L_Cθ̇cosθ)² + L_C²θ̇²sin²θ + J_Cθ̇²]: the second term
    // lacks m_C (Appendix B line 46 has it: mc·(xcd² + ycd²)).
    const double tc_right =
        0.5 * (p.chassis_mass_kg * (a * a + b2) + p.chassis_inertia_kgm2 * thd * thd);
    const double tc_printed =
        0.5 * (p.chassis_mass_kg * a * a + b2 + p.chassis_inertia_kgm2 * thd * thd);
    const double t = model.system().kineticEnergy(q, qd);
    EXPECT_NEAR(t, tm + tw + tc_right, 1e-12);
    if (std::abs(b2) > 1e-3) {
      EXPECT_GT(std::abs(t - (tm + tw + tc_printed)), 1e-5);
    }
    // V = g[m_C L_C cos θ + r(m_W + m_C)] as printed.
    EXPECT_NEAR(model.system().potentialEnergy(q),
                p.gravity_mps2 * (p.chassis_mass_kg * lc * std::cos(th) +
                                  p.wheel_radius_m * (p.wheel_mass_kg + p.chassis_mass_kg)),
                1e-12);
  }
}

TEST(Lagrangian, PrintedNullSpaceBasisOfEq222SpansTheEngineOne) {
  const MipModel model(eyeFlingParameters());
  const double r = model.parameters().wheel_radius_m;
  const double s = std::sqrt(r * r + 2.0);
  Eigen::Matrix<double, 4, 2> printed;
  printed << 1 / s, 0, -r / s, 0, 1 / s, 0, 0, 1;
  const auto& c = model.reduced().constraint();
  EXPECT_LT((c.constraintMatrix() * printed).norm(), 1e-15);
  EXPECT_LT((printed.transpose() * printed - Eigen::Matrix2d::Identity()).norm(), 1e-15);
  const Eigen::MatrixXd& ours = c.basis();
  EXPECT_LT((ours * ours.transpose() - printed * printed.transpose()).norm(), 1e-14);
}

TEST(Lagrangian, EnergyIsConservedWithoutInputAndDissipation) {
  MipParameters p = eyeFlingParameters();
  p.motor.backemf_damping_nm_s = 0.0;
  p.motor.viscous_friction_nm_s = 0.0;
  p.motor.coulomb_friction_nm = 0.0;
  const MipModel model(p);
  Eigen::VectorXd x(4);
  x << 0.2, kPi - 0.6, 1.0, -2.0;  // swinging below the axle: large, bounded motion
  const double e0 = model.energy(x);
  auto f = [&](const Eigen::VectorXd& s) -> Eigen::VectorXd { return model.derivative(s, 0.0); };
  double max_drift = 0.0;
  for (int i = 0; i < 3000; ++i) {  // 3 s at 1 kHz
    x = rk4Step(f, x, 1e-3);
    max_drift = std::max(max_drift, std::abs(model.energy(x) - e0));
  }
  EXPECT_LT(max_drift, 1e-9 * std::max(1.0, std::abs(e0)));
  EXPECT_GT(std::abs(x(3) - (kPi - 0.6)), 0.01);  // it did move
}

TEST(Lagrangian, UdwadiaKalabaMatchesNullSpaceProjectionForTheMip) {
  const MipModel model(eyeFlingParameters());
  const auto& red = model.reduced();
  const Eigen::MatrixXd a = red.constraint().constraintMatrix();
  AccelerationConstraint uk{[a](const VectorView&, const VectorView&, DofMatrix& am, DofVector& b) {
    am = a;
    b = Eigen::VectorXd::Zero(a.rows());  // d/dt(A q̇) = A q̈ for constant A
  }};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  for (int i = 0; i < 10; ++i) {
    const Eigen::Vector2d qr(d(rng), d(rng)), qrd(d(rng), d(rng));
    Eigen::VectorXd u(1);
    u << d(rng);
    const Eigen::VectorXd q = red.fullPositions(qr), qd = red.fullVelocities(qrd);
    const Eigen::VectorXd ns = red.constraint().accelerations(model.system(), q, qd, u);
    const Eigen::VectorXd ukq = udwadiaKalabaAccelerations(model.system(), uk, q, qd, u);
    EXPECT_LT((ns - ukq).norm(), 1e-9 * (1.0 + ns.norm()));
    Eigen::Vector4d x;
    x << qr, qrd;
    EXPECT_LT((model.derivative(x, u(0)).tail<2>() - ns.segment<2>(2)).norm(),
              1e-9 * (1.0 + ns.norm()));
  }
}

TEST(Lagrangian, UdwadiaKalabaPendulumKeepsItsConstraint) {
  // A free point mass in the plane held on a circle by x² + y² = l², differentiated twice:
  // [x y] q̈ = −(ẋ² + ẏ²). Compared with the 1-DOF pendulum; drift of the constraint bounded.
  const double l = 0.5;
  auto geometry = [](const auto& q) {
    using S = typename std::decay_t<decltype(q)>::Scalar;
    return std::vector<PlanarPose<S>>{{q(0), q(1), S(0.0)}};
  };
  const LagrangianSystem free_mass(2, {{"bob", 1.0, 0.0}}, geometry, 9.81);
  const AccelerationConstraint circle{
      [](const VectorView& q, const VectorView& qd, DofMatrix& a, DofVector& b) {
        a = q.transpose();
        b = Eigen::VectorXd::Constant(1, -qd.squaredNorm());
      }};
  const LagrangianSystem pend = pendulum(1.0, l, 0.0);
  const double th0 = 1.0;
  Eigen::VectorXd x(4), y(2);
  x << l * std::sin(th0), -l * std::cos(th0), 0.0, 0.0;
  y << th0, 0.0;
  auto fx = [&](const Eigen::VectorXd& s) {
    Eigen::VectorXd d(4);
    d << s.tail(2),
        udwadiaKalabaAccelerations(free_mass, circle, s.head(2), s.tail(2), Eigen::VectorXd(0));
    return d;
  };
  auto fy = [&](const Eigen::VectorXd& s) {
    Eigen::VectorXd d(2);
    d << s(1), pend.accelerations(s.head(1), s.tail(1), Eigen::VectorXd(0))(0);
    return d;
  };
  double max_drift = 0.0;
  for (int i = 0; i < 2000; ++i) {  // 2 s at 1 kHz
    x = rk4Step(fx, x, 1e-3);
    y = rk4Step(fy, y, 1e-3);
    max_drift = std::max(max_drift, std::abs(x.head(2).norm() - l));
  }
  EXPECT_LT(max_drift, 1e-9);  // stated bound: 1 nm on a 0.5 m pendulum over 2 s
  EXPECT_NEAR(std::atan2(x(0), -x(1)), y(0), 1e-8);
}

// The kernel compiled for a Dof<N> declaration and the runtime-sized pass are the same
// algorithm on different scalar types: M and F agree to rounding, for std::array and std::vector
// geometries alike, and a geometry with a constant coordinate (the wheel's y = r).
TEST(Lagrangian, CompiledKernelEqualsTheRuntimeSizedPass) {
  const double r = 0.07, lc = 0.09;
  auto mip = [r, lc](const auto& q) {
    using std::cos;
    using std::sin;
    using S = typename std::decay_t<decltype(q)>::Scalar;
    return std::array<PlanarPose<S>, 3>{{{q(1), S(r), q(2)},
                                         {q(1) - lc * sin(q(3)), r + lc * cos(q(3)), q(3)},
                                         {q(1), S(r), q(0) - q(3)}}};
  };
  auto as_vector = [mip](const auto& q) {
    const auto a = mip(q);
    return std::vector<std::decay_t<decltype(a[0])>>(a.begin(), a.end());
  };
  const std::vector<BodySpec> bodies{
      {"wheel", 0.13, 3e-4}, {"chassis", 1.15, 6e-3}, {"rotor", 0, 9e-4}};
  const LagrangianSystem compiled(Dof<4>{}, bodies, mip), runtime(4, bodies, mip),
      compiled_vector(Dof<4>{}, bodies, as_vector);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> d(-2.0, 2.0);
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::Vector4d q, qd;
    for (int i = 0; i < 4; ++i) {
      q(i) = d(rng);
      qd(i) = 3.0 * d(rng);
    }
    DofMatrix m1, m2, m3;
    DofVector f1, f2, f3;
    compiled.massAndBias(q, qd, m1, f1);
    runtime.massAndBias(q, qd, m2, f2);
    compiled_vector.massAndBias(q, qd, m3, f3);
    EXPECT_LT((m1 - m2).norm(), 1e-14 * m2.norm());
    EXPECT_LT((f1 - f2).norm(), 1e-14 * (1.0 + f2.norm()));
    EXPECT_EQ(m1, m3);
    EXPECT_EQ(f1, f3);
    // The chassis term of F by hand: m_C L_C θ̇² (sin θ, −cos θ)·J plus gravity.
    const double th = q(3), thd = qd(3);
    EXPECT_NEAR(f1(1), 1.15 * lc * std::sin(th) * thd * thd, 1e-12);
  }
}

TEST(Lagrangian, RejectsBadDeclarationsAndSizes) {
  auto geometry = [](const auto& q) {
    using S = typename std::decay_t<decltype(q)>::Scalar;
    return std::vector<PlanarPose<S>>{{q(0), S(0.0), S(0.0)}};
  };
  EXPECT_THROW(LagrangianSystem(1, {{"a", -1.0, 0.0}}, geometry), std::invalid_argument);
  EXPECT_THROW(LagrangianSystem(1, {{"a", 1.0, 0.0}, {"b", 1.0, 0.0}}, geometry),
               std::invalid_argument);
  const LagrangianSystem sys(1, {{"a", 1.0, 0.0}}, geometry);
  try {
    (void)sys.massMatrix(Eigen::VectorXd::Zero(3));
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "q has 3 entries, expected 1");
  }
  EXPECT_THROW(NullSpaceConstraint(Eigen::MatrixXd::Identity(2, 2)), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::robots

namespace rapid::robots {
namespace {

TEST(Lagrangian, CoulombDissipationGivesTheLinearSpinDownOfEq21) {
  // A disc on bearings (eq. 2.1): J ω̇ = −c·sgn(ω), entered as δP/δq̇ (eqs. 2.33-2.34).
  const double j = 3.37e-5, c = 1.72e-3, omega0 = 40.0;
  auto geometry = [](const auto& q) {
    using S = typename std::decay_t<decltype(q)>::Scalar;
    return std::vector<PlanarPose<S>>{{S(0.0), S(0.0), q(0)}};
  };
  LagrangianSystem disc(1, {{"disc", 0.0, j}}, geometry, 9.81);
  disc.setDissipation([c](const Eigen::VectorXd&, const Eigen::VectorXd& qd) {
    return Eigen::VectorXd::Constant(1, qd(0) > 0 ? -c : (qd(0) < 0 ? c : 0.0));
  });
  Eigen::VectorXd x(2);
  x << 0.0, omega0;
  const double h = 1e-4;
  for (int i = 0; i < 5000; ++i) {  // 0.5 s, well before the stop at ω₀J/c = 0.78 s
    Eigen::VectorXd k(2);
    k << x(1), disc.accelerations(x.head(1), x.tail(1), Eigen::VectorXd(0))(0);
    x += h * k;  // the acceleration is constant while ω > 0, so Euler is exact for ω
  }
  EXPECT_NEAR(x(1), omega0 - c / j * 0.5, 1e-9);
  EXPECT_NEAR(x(0), omega0 * 0.5 - 0.5 * c / j * 0.25, 0.5 * c / j * h * 0.5 + 1e-9);
}

}  // namespace
}  // namespace rapid::robots
