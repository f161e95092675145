// Control design against independent truth: Taylor series and quadrature for the ZOH and cost
// discretisation, Riccati iteration and closed forms for the Riccati solvers, residuals on
// ill-conditioned problems.
#include "robots/control.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rapid::robots {
namespace {

Eigen::MatrixXd randomMatrix(std::mt19937& rng, int rows, int cols, double scale = 1.0) {
  std::normal_distribution<double> d(0.0, scale);
  Eigen::MatrixXd m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) m(i, j) = d(rng);
  }
  return m;
}

Eigen::MatrixXd randomSpd(std::mt19937& rng, int n, double shift) {
  const Eigen::MatrixXd l = randomMatrix(rng, n, n);
  return l * l.transpose() + shift * Eigen::MatrixXd::Identity(n, n);
}

/// Φ(τ), Θ(τ) by truncated Taylor series (independent of Eigen's Padé exponential).
std::pair<Eigen::MatrixXd, Eigen::MatrixXd> seriesZoh(const Eigen::MatrixXd& a,
                                                      const Eigen::MatrixXd& b, double tau) {
  const Eigen::Index n = a.rows();
  Eigen::MatrixXd phi = Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd theta = tau * Eigen::MatrixXd::Identity(n, n);
  Eigen::MatrixXd term = Eigen::MatrixXd::Identity(n, n);
  for (int k = 1; k < 40; ++k) {
    term = term * a * tau / k;  // (Aτ)^k / k!
    phi += term;
    theta += term * tau / (k + 1);  // A^k τ^{k+1} / (k+1)!
  }
  return {phi, theta * b};
}

/// Riccati value iteration X ← AᵀXA − (AᵀXB + N)(R + BᵀXB)⁻¹(BᵀXA + Nᵀ) + Q.
Eigen::MatrixXd dareByIteration(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                                const Eigen::MatrixXd& n) {
  Eigen::MatrixXd x = q;
  for (int i = 0; i < 200000; ++i) {
    const Eigen::MatrixXd g = a.transpose() * x * b + n;
    const Eigen::MatrixXd next =
        a.transpose() * x * a - g * (r + b.transpose() * x * b).inverse() * g.transpose() + q;
    const double change = (next - x).norm();
    x = 0.5 * (next + next.transpose());
    if (change < 1e-14 * x.norm()) break;
  }
  return x;
}

TEST(Control, ZohMatchesTaylorSeries) {
  std::mt19937 rng(1);
  const Eigen::MatrixXd a = randomMatrix(rng, 4, 4, 3.0);
  const Eigen::MatrixXd b = randomMatrix(rng, 4, 2);
  const auto d = c2d(a, b, 0.01);
  const auto [phi, gamma] = seriesZoh(a, b, 0.01);
  EXPECT_LT((d.phi - phi).norm(), 1e-13);
  EXPECT_LT((d.gamma - gamma).norm(), 1e-15);
  EXPECT_THROW((void)c2d(a, b, 0.0), std::invalid_argument);
}

TEST(Control, DiscretizedCostMatchesQuadratureOfSection31Integrals) {
  // Q_D = ∫ΦᵀQΦ, N_D = ∫Φᵀ(QΘ + N), R_D = ∫(ΘᵀQΘ + ΘᵀN + NᵀΘ + R): R_C is integrated too
  // (so contributes h·R_C), as lqrd does and as section 3.1 prints it with N_C = 0.
  std::mt19937 rng(2);
  const Eigen::MatrixXd a = randomMatrix(rng, 4, 4, 5.0);
  const Eigen::MatrixXd b = randomMatrix(rng, 4, 1);
  const Eigen::MatrixXd q = randomSpd(rng, 4, 1.0);
  const Eigen::MatrixXd r = Eigen::MatrixXd::Constant(1, 1, 4.0);
  for (const double nscale : {0.0, 0.3}) {
    const Eigen::MatrixXd n = nscale * randomMatrix(rng, 4, 1);
    const double h = 0.01;
    const int steps = 400;  // composite Simpson
    Eigen::MatrixXd qd = Eigen::MatrixXd::Zero(4, 4), nd = Eigen::MatrixXd::Zero(4, 1),
                    rd = Eigen::MatrixXd::Zero(1, 1);
    for (int i = 0; i <= steps; ++i) {
      const double tau = h * i / steps;
      const double w = (i == 0 || i == steps) ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0);
      const auto [phi, theta] = seriesZoh(a, b, tau);
      qd += w * phi.transpose() * q * phi;
      nd += w * phi.transpose() * (q * theta + n);
      rd += w * (theta.transpose() * q * theta + theta.transpose() * n + n.transpose() * theta + r);
    }
    const double scale = h / steps / 3.0;
    qd *= scale;
    nd *= scale;
    rd *= scale;
    const DiscreteCost c = discretizeCost(a, b, q, r, n, h);
    EXPECT_LT((c.q - qd).norm(), 1e-10 * qd.norm());
    EXPECT_LT((c.n - nd).norm(), 1e-10 * (nd.norm() + 1e-12));
    EXPECT_LT((c.r - rd).norm(), 1e-10 * rd.norm());
    EXPECT_GT(std::abs(c.r(0, 0) - r(0, 0)), 0.5 * r(0, 0));  // R_D ≈ h·R_C, not R_C
  }
}

TEST(Control, DareMatchesRiccatiIterationWithCrossTerm) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 10; ++trial) {
    const int nx = 2 + trial % 4, nu = 1 + trial % 2;
    const Eigen::MatrixXd a = randomMatrix(rng, nx, nx, 0.7);
    const Eigen::MatrixXd b = randomMatrix(rng, nx, nu);
    const Eigen::MatrixXd q = randomSpd(rng, nx, 1.0);
    const Eigen::MatrixXd r = randomSpd(rng, nu, 1.0);
    // Keep [[Q, N], [Nᵀ, R]] positive definite: N small relative to Q and R.
    const Eigen::MatrixXd n = 0.1 * randomMatrix(rng, nx, nu);
    const RiccatiResult res = solveDare(a, b, q, r, n);
    const Eigen::MatrixXd it = dareByIteration(a, b, q, r, n);
    EXPECT_LT((res.x - it).norm(), 1e-9 * it.norm()) << "trial " << trial;
    EXPECT_LT(res.relative_residual, 1e-12);
    EXPECT_LT(dareResidual(a, b, q, r, n, res.x), 1e-10 * res.x.norm());
  }
}

TEST(Control, SteadyStateKalmanMatchesTheCovarianceRecursion) {
  // A second method: run the filter's own recursion (predict P⁻ = ΦP⁺Φᵀ + W, update
  // P⁺ = P⁻ − P⁻Cᵀ(CP⁻Cᵀ + V)⁻¹CP⁻) to convergence from P = I.
  std::mt19937 rng(11);
  for (int trial = 0; trial < 6; ++trial) {
    const int nx = 2 + trial % 3, ny = 1 + trial % 2;
    const Eigen::MatrixXd phi = randomMatrix(rng, nx, nx, 0.7);
    const Eigen::MatrixXd c = randomMatrix(rng, ny, nx);
    const Eigen::MatrixXd w = randomSpd(rng, nx, 0.5);
    const Eigen::MatrixXd v = randomSpd(rng, ny, 0.5);
    const KalmanResult kf = dlqe(phi, c, w, v);
    Eigen::MatrixXd prior = Eigen::MatrixXd::Identity(nx, nx), gain, post;
    for (int k = 0; k < 5000; ++k) {
      gain = prior * c.transpose() * (c * prior * c.transpose() + v).inverse();
      post = prior - gain * c * prior;
      prior = phi * post * phi.transpose() + w;
    }
    EXPECT_LT((kf.p - prior).norm(), 1e-9 * prior.norm()) << "trial " << trial;
    EXPECT_LT((kf.m - gain).norm(), 1e-9 * gain.norm()) << "trial " << trial;
    EXPECT_LT((kf.p_updated - post).norm(), 1e-9 * post.norm()) << "trial " << trial;
    const Eigen::MatrixXd error = (Eigen::MatrixXd::Identity(nx, nx) - kf.m * c) * phi;
    EXPECT_LT(eigenvalues(error).cwiseAbs().maxCoeff(), 1.0);
  }
  // An unstable mode the output cannot see has no stabilising filter.
  const Eigen::Matrix2d phi{{1.2, 0.0}, {0.0, 0.5}};
  const Eigen::RowVector2d c(0.0, 1.0);
  EXPECT_THROW(dlqe(phi, c, Eigen::Matrix2d::Identity(), Eigen::MatrixXd::Identity(1, 1)),
               std::runtime_error);
}

TEST(Control, DareScalarClosedForm) {
  // x = a²x − (abx)²/(r + b²x) + q  ⇔  b²x² + (r − a²r − qb²)x − qr = 0.
  const double a = 1.2, b = 0.5, q = 2.0, r = 0.3;
  const double p = r - a * a * r - q * b * b;
  const double x = (-p + std::sqrt(p * p + 4 * b * b * q * r)) / (2 * b * b);
  const auto res = solveDare(Eigen::MatrixXd::Constant(1, 1, a), Eigen::MatrixXd::Constant(1, 1, b),
                             Eigen::MatrixXd::Constant(1, 1, q), Eigen::MatrixXd::Constant(1, 1, r),
                             Eigen::MatrixXd::Zero(1, 1));
  EXPECT_NEAR(res.x(0, 0), x, 1e-12 * x);
}

TEST(Control, DareIllConditionedCasesKeepSmallResiduals) {
  struct Case {
    const char* name;
    Eigen::MatrixXd a, b, q, r;
  };
  std::vector<Case> cases;
  {
    Eigen::MatrixXd a(2, 2);  // unstable mode 1e-6 from the unit circle, weakly actuated
    a << 1.0 + 1e-6, 1.0, 0.0, 0.5;
    Eigen::MatrixXd b(2, 1);
    b << 1e-3, 1.0;
    cases.push_back({"near-unit-circle", a, b, Eigen::MatrixXd::Identity(2, 2),
                     Eigen::MatrixXd::Identity(1, 1)});
  }
  {
    Eigen::MatrixXd a(3, 3);  // cheap control: R = 1e-8
    a << 1.1, 0.2, 0, 0, 0.9, 0.3, 0, 0, 1.05;
    cases.push_back({"cheap-control", a, Eigen::MatrixXd::Ones(3, 1),
                     Eigen::MatrixXd::Identity(3, 3), Eigen::MatrixXd::Constant(1, 1, 1e-8)});
  }
  {
    Eigen::MatrixXd a(3, 3);  // weights over 12 decades
    a << 1.02, 0.01, 0, 0, 0.98, 0.01, 0.01, 0, 1.01;
    Eigen::MatrixXd q = Eigen::Vector3d(1e6, 1.0, 1e-6).asDiagonal();
    cases.push_back({"badly-scaled-weights", a, Eigen::MatrixXd::Identity(3, 3).leftCols(2), q,
                     Eigen::MatrixXd::Identity(2, 2)});
  }
  for (const auto& c : cases) {
    const Eigen::MatrixXd n = Eigen::MatrixXd::Zero(c.a.rows(), c.b.cols());
    const RiccatiResult res = solveDare(c.a, c.b, c.q, c.r, n);
    EXPECT_LT(res.relative_residual, 1e-10) << c.name;
    const Eigen::MatrixXd it = dareByIteration(c.a, c.b, c.q, c.r, n);
    EXPECT_LT((res.x - it).norm(), 1e-6 * it.norm()) << c.name;
  }
}

TEST(Control, DareRejectsUnstabilisableAndBadInput) {
  Eigen::MatrixXd a(2, 2);
  a << 2.0, 0.0, 0.0, 0.5;  // the unstable mode is not actuated
  Eigen::MatrixXd b(2, 1);
  b << 0.0, 1.0;
  const Eigen::MatrixXd q = Eigen::MatrixXd::Identity(2, 2), r = Eigen::MatrixXd::Identity(1, 1);
  EXPECT_THROW((void)solveDare(a, b, q, r, Eigen::MatrixXd::Zero(2, 1)), std::runtime_error);
  EXPECT_THROW((void)solveDare(a, b, q, -r, Eigen::MatrixXd::Zero(2, 1)), std::invalid_argument);
  EXPECT_THROW((void)solveDare(a, b, q, r, Eigen::MatrixXd::Zero(3, 1)), std::invalid_argument);
  EXPECT_THROW((void)solveCare(a, b, q, r, Eigen::MatrixXd::Zero(2, 1)), std::runtime_error);
}

TEST(Control, CareDoubleIntegratorClosedForm) {
  Eigen::MatrixXd a(2, 2);
  a << 0, 1, 0, 0;
  const Eigen::MatrixXd b = Eigen::Vector2d(0, 1);
  const auto res = lqr(a, b, Eigen::MatrixXd::Identity(2, 2), Eigen::MatrixXd::Identity(1, 1),
                       Eigen::MatrixXd::Zero(2, 1));
  Eigen::Matrix2d x;
  x << std::sqrt(3.0), 1.0, 1.0, std::sqrt(3.0);
  EXPECT_LT((res.s - x).norm(), 1e-12);
  EXPECT_NEAR(res.k(0, 0), 1.0, 1e-12);
  EXPECT_NEAR(res.k(0, 1), std::sqrt(3.0), 1e-12);
}

TEST(Control, CareResidualAndStabilityOnRandomSystemsWithCrossTerm) {
  std::mt19937 rng(4);
  for (int trial = 0; trial < 10; ++trial) {
    const int nx = 2 + trial % 5, nu = 1 + trial % 2;
    const Eigen::MatrixXd a = randomMatrix(rng, nx, nx, 2.0);
    const Eigen::MatrixXd b = randomMatrix(rng, nx, nu);
    const Eigen::MatrixXd q = randomSpd(rng, nx, 1.0);
    const Eigen::MatrixXd r = randomSpd(rng, nu, 1.0);
    const Eigen::MatrixXd n = 0.1 * randomMatrix(rng, nx, nu);
    const auto res = lqr(a, b, q, r, n);
    EXPECT_LT(res.relative_residual, 1e-10) << "trial " << trial;
    EXPECT_LT(eigenvalues(a - b * res.k).real().maxCoeff(), 0.0);
  }
}

TEST(Control, LqrdApproachesLqrAsTheSampleTimeShrinks) {
  Eigen::MatrixXd a(2, 2);
  a << 0, 1, 20, -0.5;  // an inverted-pendulum-like unstable plant
  const Eigen::MatrixXd b = Eigen::Vector2d(0, 3);
  const Eigen::MatrixXd q = Eigen::Vector2d(10, 1).asDiagonal();
  const Eigen::MatrixXd r = Eigen::MatrixXd::Identity(1, 1);
  const Eigen::MatrixXd n = Eigen::MatrixXd::Zero(2, 1);
  const auto kc = lqr(a, b, q, r, n).k;
  const auto kd = lqrd(a, b, q, r, n, 1e-4).k;
  EXPECT_LT((kc - kd).norm(), 1e-3 * kc.norm());
  const auto kd_slow = lqrd(a, b, q, r, n, 0.05).k;
  EXPECT_GT((kc - kd_slow).norm(), 1e-2 * kc.norm());  // and the test can tell the difference
}

TEST(Control, AugmentationBrysonScheduleAndFrictionCompensator) {
  const Eigen::MatrixXd a = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::MatrixXd b = Eigen::Vector2d(1, 2);
  Eigen::MatrixXd c(1, 2);
  c << 1, 0;
  const auto aug = augmentIntegral(a, b, c);
  EXPECT_EQ(aug.a.rows(), 3);
  EXPECT_DOUBLE_EQ(aug.a(2, 0), 1.0);
  EXPECT_DOUBLE_EQ(aug.a(2, 2), 0.0);
  EXPECT_DOUBLE_EQ(aug.b(2, 0), 0.0);

  const Eigen::MatrixXd w = brysonWeights(Eigen::Vector2d(0.5, 4.0));
  EXPECT_DOUBLE_EQ(w(0, 0), 4.0);
  EXPECT_DOUBLE_EQ(w(1, 1), 1.0 / 16.0);
  EXPECT_THROW((void)brysonWeights(Eigen::Vector2d(1.0, 0.0)), std::invalid_argument);

  const GainSchedule s({0.0, 1.0, 3.0},
                       {Eigen::MatrixXd::Constant(1, 2, 0.0), Eigen::MatrixXd::Constant(1, 2, 2.0),
                        Eigen::MatrixXd::Constant(1, 2, 6.0)});
  EXPECT_NEAR(s.gainAt(0.5)(0, 1), 1.0, 1e-15);
  EXPECT_NEAR(s.gainAt(2.0)(0, 0), 4.0, 1e-15);
  EXPECT_NEAR(s.gainAt(-5.0)(0, 0), 0.0, 1e-15);
  EXPECT_NEAR(s.gainAt(9.0)(0, 0), 6.0, 1e-15);
  EXPECT_THROW(GainSchedule({1.0, 1.0}, {Eigen::MatrixXd(1, 1), Eigen::MatrixXd(1, 1)}),
               std::invalid_argument);

  EXPECT_NEAR(frictionCompensation(0.001, 0.1, 0.01), 0.01, 1e-15);  // linear band
  EXPECT_NEAR(frictionCompensation(0.5, 0.1, 0.01), 0.1, 1e-15);     // saturated
  EXPECT_NEAR(frictionCompensation(-0.5, 0.1, 0.01), -0.1, 1e-15);
  EXPECT_THROW((void)frictionCompensation(0.1, 0.1, 0.0), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::robots
