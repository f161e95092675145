// The least-squares solver against exact and statistical truth.
#include "ident/least_squares.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

namespace rapid::ident {
namespace {

TEST(SolveLeastSquares, RecoversExactParametersFromNoiseFreeRegressorsOfEq43) {
  // Rows of eq. 4.3: [i, ω, 0, 0, 0 | V] and [0, −i, dω/dt, ω, sgn ω | 0], built from arbitrary
  // signals with V and dω/dt chosen so both balances hold exactly; units differ by 1e4.
  const double r = 3.9, k = 0.36, js = 2.1e-3, b = 9e-4, cs = 7.5e-3;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const int n = 500;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(2 * n, 5);
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(2 * n);
  for (int s = 0; s < n; ++s) {
    const double i = 1.5 * u(rng), w = 15.0 * u(rng), sgn = w > 0 ? 1.0 : -1.0;
    const double acc = (k * i - b * w - cs * sgn) / js;
    a.row(2 * s) << i, w, 0, 0, 0;
    rhs(2 * s) = r * i + k * w;
    a.row(2 * s + 1) << 0, -i, acc, w, sgn;
  }
  const auto fit = solveLeastSquares(a, rhs);
  EXPECT_NEAR(fit.x(0) / r, 1.0, 1e-12);
  EXPECT_NEAR(fit.x(1) / k, 1.0, 1e-12);
  EXPECT_NEAR(fit.x(2) / js, 1.0, 1e-10);
  EXPECT_NEAR(fit.x(3) / b, 1.0, 1e-9);
  EXPECT_NEAR(fit.x(4) / cs, 1.0, 1e-10);
  EXPECT_LT(fit.rss, 1e-20);
  EXPECT_LT(fit.condition_number, 100.0);
}

TEST(SolveLeastSquares, CovarianceMatchesTheAnalyticFormula) {
  // Straight line y = 2 + 3t + noise: Var of slope = σ²/Σ(t − t̄)².
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 0.1);
  const int n = 2000;
  Eigen::MatrixXd a(n, 2);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) {
    const double t = i * 0.01;
    a.row(i) << 1.0, t;
    y(i) = 2.0 + 3.0 * t + noise(rng);
  }
  const auto fit = solveLeastSquares(a, y);
  const double s2 = fit.rss / (n - 2);
  const Eigen::VectorXd t = a.col(1);
  const double sxx = (t.array() - t.mean()).square().sum();
  EXPECT_NEAR(fit.covariance(1, 1), s2 / sxx, 1e-12 * s2 / sxx + 1e-18);
  EXPECT_NEAR(fit.x(1), 3.0, 5.0 * std::sqrt(fit.covariance(1, 1)));
  EXPECT_NEAR(std::sqrt(s2), 0.1, 0.005);
}

TEST(SolveLeastSquares, ConditionNumberIgnoresUnitsButSeesCollinearity) {
  Eigen::MatrixXd a(4, 2);
  a << 1, 0, 0, 1e6, -1, 0, 0, -1e6;  // orthogonal columns, wildly different scales
  EXPECT_NEAR(solveLeastSquares(a, Eigen::VectorXd::Ones(4)).condition_number, 1.0, 1e-12);
  Eigen::MatrixXd c(3, 2);
  c << 1, 2, 2, 4.000001, 3, 6;  // nearly collinear
  EXPECT_GT(solveLeastSquares(c, Eigen::VectorXd::Ones(3)).condition_number, 1e5);
}

TEST(SolveLeastSquares, RejectsMalformedProblems) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Ones(3, 2);
  EXPECT_THROW(solveLeastSquares(a, Eigen::VectorXd::Ones(2)), std::invalid_argument);
  EXPECT_THROW(solveLeastSquares(Eigen::MatrixXd::Ones(1, 2), Eigen::VectorXd::Ones(1)),
               std::invalid_argument);
  a.col(1).setZero();
  EXPECT_THROW(solveLeastSquares(a, Eigen::VectorXd::Ones(3)), std::invalid_argument);
  a.setOnes();
  a(0, 0) = std::nan("");
  EXPECT_THROW(solveLeastSquares(a, Eigen::VectorXd::Ones(3)), std::invalid_argument);
}

TEST(OrthogonalReduction, PreservesNormsAndTheSolutionOfAnyCombination) {
  // Columns of wildly different scale, one all zero: ‖C·y‖ = ‖R̃·y‖ for random y, and a problem
  // A = C·M, b = C·m solved on R̃ gives the full problem's x, RSS, covariance and condition.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  const int n = 800;
  Eigen::MatrixXd c(n, 5);
  for (int i = 0; i < n; ++i) {
    c.row(i) << g(rng), 1e4 * g(rng), 1e-3 * (g(rng) + 0.5), 0.0, std::sin(0.01 * i) + 0.1 * g(rng);
  }
  Eigen::MatrixXd scratch = c;
  const Eigen::MatrixXd r = orthogonalReduction(scratch);
  ASSERT_EQ(r.rows(), 5);
  ASSERT_EQ(r.cols(), 5);
  EXPECT_TRUE(r.isUpperTriangular());
  for (int trial = 0; trial < 5; ++trial) {
    Eigen::VectorXd y(5);
    for (int j = 0; j < 5; ++j) y(j) = g(rng);
    EXPECT_NEAR((r * y).norm() / (c * y).norm(), 1.0, 1e-13);
  }
  Eigen::MatrixXd mix(5, 3);
  mix << 1, 0, 0, 0, 2, 0, 0, 0.5, 1, 0, 0, 0, 0, 0, 3;
  Eigen::VectorXd rhs_mix(5);
  rhs_mix << 2.0, 1e-4, 300.0, 0.0, 1.0;
  const auto full = solveLeastSquares(c * mix, c * rhs_mix);
  const auto reduced = solveLeastSquares(r * mix, r * rhs_mix, n);
  for (int j = 0; j < 3; ++j) EXPECT_NEAR(reduced.x(j) / full.x(j), 1.0, 1e-11) << j;
  EXPECT_NEAR(reduced.rss / full.rss, 1.0, 1e-9);
  EXPECT_NEAR(reduced.condition_number / full.condition_number, 1.0, 1e-11);
  EXPECT_NEAR(reduced.covariance(2, 2) / full.covariance(2, 2), 1.0, 1e-9);
  EXPECT_THROW(solveLeastSquares(r * mix, r * rhs_mix, 3), std::invalid_argument);
  // Fewer rows than columns: a trapezoidal factor with the same norms.
  Eigen::MatrixXd top = c.topRows(3);
  const Eigen::MatrixXd short_r = orthogonalReduction(top);
  EXPECT_EQ(short_r.rows(), 3);
  Eigen::VectorXd y = Eigen::VectorXd::Ones(5);
  EXPECT_NEAR((short_r * y).norm() / (c.topRows(3) * y).norm(), 1.0, 1e-13);
}

TEST(OrthogonalReduction, RefusesANonFiniteEntryAnywhere) {
  // A NaN or an infinity in any place, also where the other entries of its column are large; a
  // matrix whose column norm overflows on finite entries is not refused as non-finite.
  for (const double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
        -std::numeric_limits<double>::infinity()}) {
    for (int row = 0; row < 7; ++row) {
      for (int col = 0; col < 3; ++col) {
        Eigen::MatrixXd c = Eigen::MatrixXd::Constant(7, 3, 1e150);
        c(row, col) = bad;
        EXPECT_THROW(orthogonalReduction(c), std::invalid_argument) << row << ", " << col;
      }
    }
  }
  Eigen::MatrixXd huge = Eigen::MatrixXd::Constant(7, 3, 1e200);
  EXPECT_NO_THROW(orthogonalReduction(huge));
}

}  // namespace
}  // namespace rapid::ident
