#include "ident/least_squares.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "ident/simd_clones.h"

namespace rapid::ident {

LeastSquaresResult solveLeastSquares(const Eigen::Ref<const Eigen::MatrixXd>& a,
                                     const Eigen::Ref<const Eigen::VectorXd>& b) {
  return solveLeastSquares(a, b, a.rows());
}

LeastSquaresResult solveLeastSquares(const Eigen::Ref<const Eigen::MatrixXd>& a,
                                     const Eigen::Ref<const Eigen::VectorXd>& b,
                                     Eigen::Index observations) {
  const Eigen::Index rows = a.rows();
  const Eigen::Index cols = a.cols();
  if (b.size() != rows) {
    throw std::invalid_argument("solveLeastSquares: b has " + std::to_string(b.size()) +
                                " entries, expected " + std::to_string(rows));
  }
  if (cols < 1 || rows < cols) {
    throw std::invalid_argument("solveLeastSquares: " + std::to_string(rows) + " rows for " +
                                std::to_string(cols) + " unknowns");
  }
  if (observations <= cols) {
    throw std::invalid_argument("solveLeastSquares: " + std::to_string(observations) +
                                " observations for " + std::to_string(cols) + " unknowns");
  }
  if (!a.allFinite() || !b.allFinite()) {
    throw std::invalid_argument("solveLeastSquares: non-finite entry in A or b");
  }
  const Eigen::VectorXd norms = a.colwise().norm().transpose();
  for (Eigen::Index j = 0; j < cols; ++j) {
    if (!(norms(j) > 0.0)) {
      throw std::invalid_argument("solveLeastSquares: column " + std::to_string(j) +
                                  " is all zero");
    }
  }
  const Eigen::VectorXd scale = norms.cwiseInverse();
  const Eigen::MatrixXd scaled = a * scale.asDiagonal();
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(scaled);
  const Eigen::MatrixXd r = qr.matrixQR().topRows(cols).triangularView<Eigen::Upper>();

  LeastSquaresResult out;
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(r);
  const Eigen::VectorXd& sv = svd.singularValues();
  out.condition_number =
      sv(cols - 1) > 0.0 ? sv(0) / sv(cols - 1) : std::numeric_limits<double>::infinity();
  const Eigen::VectorXd y = qr.solve(b);
  out.x = scale.asDiagonal() * y;
  out.residuals = b - a * out.x;
  out.rss = out.residuals.squaredNorm();
  const double s2 = out.rss / static_cast<double>(observations - cols);
  // (AᵀA)⁻¹ = D·(RᵀR)⁻¹·D for the scaled factor R.
  const Eigen::MatrixXd r_inv =
      r.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(cols, cols));
  out.covariance = s2 * scale.asDiagonal() * (r_inv * r_inv.transpose()) * scale.asDiagonal();
  return out;
}

namespace {

// --- The Householder QR of orthogonalReduction ---------------------------------------------------
// The balances' component matrices are tall and narrow (thousands of rows, 4 or 9 columns), so the
// QR's cost is the application of each reflector to the columns to its right: one dot product
// and one update a column. Eigen runs them column by column through its general kernels (SSE2 on
// this build's baseline). Here the column count is a template parameter: each reflector's dot
// products with every column to its right are accumulated in one pass over the rows (the
// reflector loaded once for all of them), and likewise the updates, four rows at a time in GCC
// vector types (compiled per clone, ident/simd_clones.h: the same IEEE operations in the same
// order in both clones, so the factor is bit-identical between them).

/// Four doubles (one AVX2 register, two SSE2 registers), loaded and stored unaligned.
using Quad = double __attribute__((vector_size(4 * sizeof(double))));
/// (By reference: GCC warns that 32-byte vectors by value without AVX change the ABI, -Wpsabi,
/// even where the calls are inlined.)
[[gnu::always_inline]] inline void loadQuad(const double* p, Quad& q) {
  std::memcpy(&q, p, sizeof q);
}
[[gnu::always_inline]] inline void storeQuad(double* p, const Quad& q) {
  std::memcpy(p, &q, sizeof q);
}
[[gnu::always_inline]] inline double laneSum(const Quad& q) {
  return (q[0] + q[1]) + (q[2] + q[3]);
}

/// Step k of the Householder QR of the m × kCols column-major matrix `a` (leading dimension ld),
/// m > k, Eigen's convention (makeHouseholder, applyHouseholderOnTheLeft): the reflector
/// H = I − τ·v·vᵀ, v = [1; essential], maps column k's x = a[k:, k] to β·e₁ with
/// β = −sgn(x₀)·‖x‖ (no reflection, τ = 0, when the tail below x₀ is exactly zero or below
/// DBL_MIN squared). β is written at a[k, k] and the essential part over the tail; H is applied to
/// the columns to the right.
template <int kCols, int kStep>
[[gnu::always_inline]] inline void householderStep(double* a, std::ptrdiff_t m, std::ptrdiff_t ld) {
  constexpr std::ptrdiff_t k = kStep;
  double* column = a + k * ld;
  double* tail = column + k + 1;
  const std::ptrdiff_t len = m - k - 1;
  // ‖tail‖², two accumulators (the adds' latency), the rest row by row.
  Quad acc0{}, acc1{};
  std::ptrdiff_t i = 0;
  for (; i + 8 <= len; i += 8) {
    Quad q0, q1;
    loadQuad(tail + i, q0);
    loadQuad(tail + i + 4, q1);
    acc0 += q0 * q0;
    acc1 += q1 * q1;
  }
  for (; i + 4 <= len; i += 4) {
    Quad q0;
    loadQuad(tail + i, q0);
    acc0 += q0 * q0;
  }
  double tail_sq = laneSum(acc0 + acc1);
  for (; i < len; ++i) tail_sq += tail[i] * tail[i];
  const double c0 = column[k];
  if (tail_sq <= DBL_MIN) {
    // H = I: column k is already triangular (the entries below its diagonal are not part of R).
    return;
  }
  double beta = std::sqrt(c0 * c0 + tail_sq);
  if (c0 >= 0.0) beta = -beta;
  const double denom = c0 - beta;
  for (i = 0; i < len; ++i) tail[i] /= denom;  // the essential part of v
  const double tau = (beta - c0) / beta;
  column[k] = beta;
  constexpr int kRight = kCols - kStep - 1;  // columns to the right
  if constexpr (kRight > 0) {
    // s_j = vᵀ·a[k:, j] for every column j to the right, in one pass over the rows.
    Quad dot[kRight] = {};
    std::ptrdiff_t row = 0;
    for (; row + 4 <= len; row += 4) {
      Quad v;
      loadQuad(tail + row, v);
      for (int j = 0; j < kRight; ++j) {
        Quad x;
        loadQuad(tail + (j + 1) * ld + row, x);
        dot[j] += v * x;
      }
    }
    double w[kRight];
    for (int j = 0; j < kRight; ++j) {
      const double* right = tail + (j + 1) * ld;
      double s = laneSum(dot[j]);
      for (std::ptrdiff_t r = row; r < len; ++r) s += tail[r] * right[r];
      s += column[k + (j + 1) * ld];  // v₀ = 1
      w[j] = tau * s;
      column[k + (j + 1) * ld] -= w[j];
    }
    // a[k+1:, j] −= (τ·s_j)·essential, again one pass over the rows for all columns.
    row = 0;
    for (; row + 4 <= len; row += 4) {
      Quad v;
      loadQuad(tail + row, v);
      for (int j = 0; j < kRight; ++j) {
        double* right = tail + (j + 1) * ld + row;
        Quad x;
        loadQuad(right, x);
        x -= w[j] * v;
        storeQuad(right, x);
      }
    }
    for (; row < len; ++row) {
      for (int j = 0; j < kRight; ++j) tail[(j + 1) * ld + row] -= w[j] * tail[row];
    }
  }
}

/// Every step of the QR of a matrix of kCols columns (a fold, not a lambda: a lambda would be
/// a function of its own, compiled for the baseline only, not inlined into each clone).
template <int kCols, int... kStep>
[[gnu::always_inline]] inline void householderSteps(double* a, std::ptrdiff_t m, std::ptrdiff_t ld,
                                                    std::integer_sequence<int, kStep...>) {
  (householderStep<kCols, kStep>(a, m, ld), ...);
}
template <int kCols>
[[gnu::always_inline]] inline void householderColumns(double* a, std::ptrdiff_t m,
                                                      std::ptrdiff_t ld) {
  householderSteps<kCols>(a, m, ld, std::make_integer_sequence<int, kCols>{});
}

/// The Householder QR in place of the m × cols matrix `a` (m ≥ cols, 1 ≤ cols ≤ kMaxFastCols):
/// R on and above the diagonal.
constexpr int kMaxFastCols = 9;
RAPID_SIMD_CLONES void householderInPlace(double* a, std::ptrdiff_t m, std::ptrdiff_t ld,
                                          int cols) {
  switch (cols) {
    case 1:
      householderColumns<1>(a, m, ld);
      break;
    case 2:
      householderColumns<2>(a, m, ld);
      break;
    case 3:
      householderColumns<3>(a, m, ld);
      break;
    case 4:
      householderColumns<4>(a, m, ld);
      break;
    case 5:
      householderColumns<5>(a, m, ld);
      break;
    case 6:
      householderColumns<6>(a, m, ld);
      break;
    case 7:
      householderColumns<7>(a, m, ld);
      break;
    case 8:
      householderColumns<8>(a, m, ld);
      break;
    case 9:
      householderColumns<9>(a, m, ld);
      break;
    default:
      break;
  }
}

/// Σ c_ij² of each column, four rows at a time.
RAPID_SIMD_CLONES void columnSquaredNorms(const double* a, std::ptrdiff_t m, std::ptrdiff_t ld,
                                          int cols, double* out) {
  for (int j = 0; j < cols; ++j) {
    const double* x = a + j * ld;
    Quad acc0{}, acc1{};
    std::ptrdiff_t i = 0;
    for (; i + 8 <= m; i += 8) {
      Quad q0, q1;
      loadQuad(x + i, q0);
      loadQuad(x + i + 4, q1);
      acc0 += q0 * q0;
      acc1 += q1 * q1;
    }
    double sum = laneSum(acc0 + acc1);
    for (; i < m; ++i) sum += x[i] * x[i];
    out[j] = sum;
  }
}

/// orthogonalReduction by Eigen's Householder QR on unit-norm columns: for more columns than the
/// fast path has, or fewer rows than columns.
Eigen::MatrixXd orthogonalReductionGeneral(Eigen::Ref<Eigen::MatrixXd> c) {
  const Eigen::Index cols = c.cols();
  Eigen::VectorXd scale = c.colwise().norm().transpose();
  // A non-finite entry makes its column's norm non-finite, so the entries are checked one by one
  // only then (a norm can also overflow on finite entries): the same test as c.allFinite(),
  // without a scalar pass over the matrix when the norms are finite.
  if (!scale.allFinite() && !c.allFinite()) {
    throw std::invalid_argument("orthogonalReduction: non-finite entry");
  }
  for (Eigen::Index j = 0; j < cols; ++j) {
    if (!(scale(j) > 0.0)) scale(j) = 1.0;  // an all-zero column stays zero
  }
  c.array().rowwise() *= scale.cwiseInverse().transpose().array();
  const Eigen::HouseholderQR<Eigen::Ref<Eigen::MatrixXd>> qr(c);  // in place
  const Eigen::Index k = std::min(c.rows(), cols);
  // C·D⁻¹ = Q·R, so C = Q·(R·D): the factor of C itself is R·D.
  Eigen::MatrixXd r = qr.matrixQR().topRows(k).triangularView<Eigen::Upper>();
  return r * scale.asDiagonal();
}

}  // namespace

Eigen::MatrixXd orthogonalReduction(Eigen::Ref<Eigen::MatrixXd> c) {
  const Eigen::Index cols = c.cols();
  if (cols < 1) throw std::invalid_argument("orthogonalReduction: no columns");
  const Eigen::Index rows = c.rows();
  if (cols > kMaxFastCols || rows < cols) return orthogonalReductionGeneral(c);
  // A non-finite entry makes its column's sum of squares non-finite, so the entries are checked
  // one by one only then (it can also overflow on finite entries).
  double squared[kMaxFastCols];
  columnSquaredNorms(c.data(), rows, c.outerStride(), static_cast<int>(cols), squared);
  // Householder QR is invariant under scaling a column by a power of two (every operation on the
  // column scales exactly, and the reflector it makes does not change), so columns are scaled
  // only where their sums of squares would leave the range of doubles, and then by a power of
  // two (exact): the factor is the same as without scaling wherever that is representable.
  constexpr double kSafeLow = 0x1p-900, kSafeHigh = 0x1p+900;
  double scale[kMaxFastCols];
  bool scaled = false;
  for (Eigen::Index j = 0; j < cols; ++j) {
    scale[j] = 1.0;
    const double sq = squared[j];
    if (sq >= kSafeLow && sq <= kSafeHigh) continue;
    if (!std::isfinite(sq) && !c.col(j).allFinite()) {
      throw std::invalid_argument("orthogonalReduction: non-finite entry");
    }
    const double norm = c.col(j).stableNorm();  // finite entries: no overflow
    if (!(norm > 0.0)) continue;                // all entries zero or below DBL_MIN squared
    scale[j] = std::ldexp(1.0, -std::ilogb(norm));
    c.col(j) *= scale[j];
    scaled = true;
  }
  householderInPlace(c.data(), rows, c.outerStride(), static_cast<int>(cols));
  Eigen::MatrixXd r = c.topRows(cols).triangularView<Eigen::Upper>();
  if (scaled) {
    for (Eigen::Index j = 0; j < cols; ++j) r.col(j) /= scale[j];
  }
  return r;
}

}  // namespace rapid::ident
