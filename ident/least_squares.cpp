#include "ident/least_squares.h"

#include <limits>
#include <stdexcept>
#include <string>

namespace rapid::ident {

LeastSquaresResult solveLeastSquares(const Eigen::Ref<const Eigen::MatrixXd>& a,
                                     const Eigen::Ref<const Eigen::VectorXd>& b) {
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
  const double dof = static_cast<double>(rows - cols);
  const double s2 = dof > 0 ? out.rss / dof : 0.0;
  // (AᵀA)⁻¹ = D·(RᵀR)⁻¹·D for the scaled factor R.
  const Eigen::MatrixXd r_inv =
      r.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(cols, cols));
  out.covariance = s2 * scale.asDiagonal() * (r_inv * r_inv.transpose()) * scale.asDiagonal();
  return out;
}

}  // namespace rapid::ident
