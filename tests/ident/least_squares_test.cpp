// The least-squares solver against exact and statistical truth.
#include "ident/least_squares.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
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

using LongMatrix = Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic>;
using LongVector = Eigen::Matrix<long double, Eigen::Dynamic, 1>;

/// A random m × n orthonormal basis (the Q of a Gaussian matrix).
Eigen::MatrixXd orthonormalColumns(int m, int n, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd x(m, n);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < m; ++i) x(i, j) = g(rng);
  }
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(x);
  return qr.householderQ() * Eigen::MatrixXd::Identity(m, n);
}

/// The least-squares solution of min ‖C·x − b‖ from the triangular factor of [C b]
/// (x = R₁₁⁻¹·r₁₂), as StackedSystem solves on a reduced balance.
template <typename Matrix>
auto solutionFromFactor(const Matrix& r) {
  const Eigen::Index n = r.cols() - 1;
  return r.topLeftCorner(n, n)
      .template triangularView<Eigen::Upper>()
      .solve(r.topRightCorner(n, 1))
      .eval();
}

/// 2-norm condition number of `a` with unit-norm columns, in long double.
long double scaledCondition(const LongMatrix& a) {
  LongMatrix scaled = a;
  for (Eigen::Index j = 0; j < a.cols(); ++j) scaled.col(j) /= a.col(j).norm();
  const Eigen::JacobiSVD<LongMatrix> svd(scaled);
  const LongVector& sv = svd.singularValues();
  return sv(0) / sv(sv.size() - 1);
}

TEST(OrthogonalReduction, IsAsAccurateAsEigensQrOnIllConditionedColumns) {
  // Tall regressor matrices (2,999 rows, odd so that every vector loop has a scalar tail) of 8
  // columns with prescribed condition numbers, column scales spread over 1e-3 … 1e3 as the
  // balances' units spread them, and a right-hand side with a residual: [C b] reduced, the
  // solution, residual norm and singular values read from the factor. Truth: the same from a
  // long-double Householder QR of the same (double) matrix. The factor must be as accurate as
  // Eigen's double QR on unit-norm columns (what orthogonalReduction ran before): within 4× its
  // error plus a few ulps of the problem's own sensitivity. The normal equations (or a QR
  // losing orthogonality) fail this from the second case on: their error grows with cond².
  std::mt19937_64 rng(12);
  std::normal_distribution<double> g(0.0, 1.0);
  constexpr int kRows = 2999, kCols = 8;
  constexpr double kEps = std::numeric_limits<double>::epsilon();
  for (const double cond : {1e1, 1e4, 1e7, 1e10}) {
    const Eigen::MatrixXd u = orthonormalColumns(kRows, kCols + 1, rng);
    const Eigen::MatrixXd v = orthonormalColumns(kCols, kCols, rng);
    Eigen::VectorXd sigma(kCols);
    for (int i = 0; i < kCols; ++i)
      sigma(i) = std::pow(cond, -static_cast<double>(i) / (kCols - 1));
    Eigen::MatrixXd c(kRows, kCols + 1);
    c.leftCols(kCols) = u.leftCols(kCols) * sigma.asDiagonal() * v.transpose();
    for (int j = 0; j < kCols; ++j) c.col(j) *= std::pow(10.0, 3.0 - 6.0 * j / (kCols - 1));
    Eigen::VectorXd x_true(kCols);
    for (int j = 0; j < kCols; ++j) x_true(j) = g(rng) / c.col(j).norm();
    // b = C·x + a residual orthogonal to C of 1e-6 of ‖C·x‖ (a well-fitting balance).
    const Eigen::VectorXd fitted = c.leftCols(kCols) * x_true;
    c.col(kCols) = fitted + 1e-6 * fitted.norm() * u.col(kCols);

    const LongMatrix c_long = c.cast<long double>();
    const Eigen::HouseholderQR<LongMatrix> qr_long(c_long);
    const LongMatrix r_long = qr_long.matrixQR().topRows(kCols + 1).triangularView<Eigen::Upper>();
    const LongVector x_ref = solutionFromFactor(r_long);
    const long double rss_ref = r_long(kCols, kCols) * r_long(kCols, kCols);
    const Eigen::JacobiSVD<LongMatrix> svd_ref(r_long.topLeftCorner(kCols, kCols));
    const long double kappa = scaledCondition(c_long.leftCols(kCols));

    // Eigen's double QR on unit-norm columns, as orthogonalReduction ran before.
    Eigen::VectorXd norms = c.colwise().norm().transpose();
    const Eigen::MatrixXd unit = c * norms.cwiseInverse().asDiagonal();
    const Eigen::HouseholderQR<Eigen::MatrixXd> qr_eigen(unit);
    const Eigen::MatrixXd r_eigen =
        Eigen::MatrixXd(qr_eigen.matrixQR().topRows(kCols + 1).triangularView<Eigen::Upper>()) *
        norms.asDiagonal();
    Eigen::MatrixXd scratch = c;
    const Eigen::MatrixXd r_new = orthogonalReduction(scratch);
    ASSERT_EQ(r_new.rows(), kCols + 1);
    ASSERT_TRUE(r_new.isUpperTriangular());

    const auto solutionError = [&](const Eigen::MatrixXd& r) {
      const LongVector x = solutionFromFactor(r).cast<long double>();
      return static_cast<double>((x - x_ref).norm() / x_ref.norm());
    };
    const auto rssError = [&](const Eigen::MatrixXd& r) {
      const auto r_last = static_cast<long double>(r(kCols, kCols));
      const long double rss = r_last * r_last;
      return static_cast<double>(std::abs(rss - rss_ref) / rss_ref);
    };
    const auto singularError = [&](const Eigen::MatrixXd& r) {
      const Eigen::JacobiSVD<LongMatrix> svd(
          r.topLeftCorner(kCols, kCols).cast<long double>().eval());
      double worst = 0.0;
      for (int i = 0; i < kCols; ++i) {
        const long double ref = svd_ref.singularValues()(i);
        worst = std::max(worst, static_cast<double>(std::abs(svd.singularValues()(i) - ref) /
                                                    svd_ref.singularValues()(0)));
      }
      return worst;
    };
    const double k = static_cast<double>(kappa);
    // Sensitivity of the least-squares solution to a relative perturbation ε of [C b]:
    // ε·(κ + κ²·‖res‖/‖C·x‖) (Golub & Van Loan, thm 5.3.1), here ‖res‖/‖C·x‖ = 1e-6.
    const double sensitivity = kEps * (k + k * k * 1e-6);
    const double x_new = solutionError(r_new), x_eigen = solutionError(r_eigen);
    const double rss_new = rssError(r_new), rss_eigen = rssError(r_eigen);
    const double sv_new = singularError(r_new), sv_eigen = singularError(r_eigen);
    std::printf("cond %.0e (scaled %.2e): x %.2e (Eigen %.2e), RSS %.2e (%.2e), sv %.2e (%.2e)\n",
                cond, k, x_new, x_eigen, rss_new, rss_eigen, sv_new, sv_eigen);
    EXPECT_LE(x_new, 4.0 * x_eigen + 16.0 * sensitivity) << cond;
    // The residual norm is well conditioned: a few ulps of ‖[C b]‖ over the residual.
    EXPECT_LE(rss_new, 4.0 * rss_eigen + 64.0 * kEps * 1e6) << cond;
    // Singular values: a backward-stable factor perturbs them by ε·‖C‖ at most.
    EXPECT_LE(sv_new, 4.0 * sv_eigen + 64.0 * kEps) << cond;
  }
}

TEST(OrthogonalReduction, ScalesColumnsThatWouldOverflowOrUnderflow) {
  // Columns whose sums of squares leave the range of doubles (1e200, 1e-170) are factored as
  // their well-scaled copies are, times their scale (the unit-norm scaling before divided the
  // 1e200 column by its norm, which overflowed to ∞).
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::MatrixXd base(301, 3);
  for (int i = 0; i < base.rows(); ++i) base.row(i) << g(rng), g(rng) + 1.0, g(rng) - 0.5;
  Eigen::MatrixXd copy = base;
  const Eigen::MatrixXd r_base = orthogonalReduction(copy);
  Eigen::MatrixXd extreme = base;
  extreme.col(0) *= 1e200;
  extreme.col(2) *= 1e-170;
  const Eigen::MatrixXd r = orthogonalReduction(extreme);
  ASSERT_TRUE(r.allFinite());
  const double scale[3] = {1e200, 1.0, 1e-170};
  for (int i = 0; i < 3; ++i) {
    for (int j = i; j < 3; ++j) {
      // Row i of R carries the scale of column i's reflector and the column's own.
      EXPECT_NEAR(r(i, j) / scale[j], r_base(i, j), 1e-13 * r_base.col(j).norm()) << i << j;
    }
  }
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
