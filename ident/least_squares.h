#pragma once
// Linear least squares min ‖A·x − b‖₂ solved soundly: columns scaled to unit norm (so the
// condition number reflects excitation, not units), Householder QR (never the normal equations,
// which square the condition number), and the covariance of x from the residual variance.

#include <Eigen/Dense>

namespace rapid::ident {

struct LeastSquaresResult {
  Eigen::VectorXd x;
  Eigen::MatrixXd covariance;     ///< s²·(AᵀA)⁻¹ with s² = RSS/(rows − cols)
  Eigen::VectorXd residuals;      ///< b − A·x
  double rss = 0.0;               ///< residual sum of squares
  double condition_number = 0.0;  ///< of A with unit-norm columns (2-norm)
};

/// Throws std::invalid_argument on size mismatch, fewer rows than columns, non-finite entries or
/// an all-zero column (the column is named by index).
LeastSquaresResult solveLeastSquares(const Eigen::Ref<const Eigen::MatrixXd>& a,
                                     const Eigen::Ref<const Eigen::VectorXd>& b);

}  // namespace rapid::ident
