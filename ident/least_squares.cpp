#include "ident/least_squares.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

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

Eigen::MatrixXd orthogonalReduction(Eigen::Ref<Eigen::MatrixXd> c) {
  const Eigen::Index cols = c.cols();
  if (cols < 1) throw std::invalid_argument("orthogonalReduction: no columns");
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

}  // namespace rapid::ident
