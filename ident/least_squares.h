#pragma once
// Linear least squares min ‖A·x − b‖₂ solved soundly: columns scaled to unit norm (so the
// condition number reflects excitation, not units), Householder QR (never the normal equations,
// which square the condition number), and the covariance of x from the residual variance.

#include <Eigen/Dense>

namespace rapid::ident {

struct LeastSquaresResult {
  Eigen::VectorXd x;
  Eigen::MatrixXd covariance;     ///< s²·(AᵀA)⁻¹ with s² = RSS/(observations − cols)
  Eigen::VectorXd residuals;      ///< b − A·x (of the system as given, reduced or not)
  double rss = 0.0;               ///< residual sum of squares
  double condition_number = 0.0;  ///< of A with unit-norm columns (2-norm)
};

/// Throws std::invalid_argument on size mismatch, fewer rows than columns, non-finite entries or
/// an all-zero column (the column is named by index).
LeastSquaresResult solveLeastSquares(const Eigen::Ref<const Eigen::MatrixXd>& a,
                                     const Eigen::Ref<const Eigen::VectorXd>& b);

/// The same on a system reduced by orthogonalReduction(): `observations` is the row count of the
/// original problem, which sets the degrees of freedom of the residual variance. Throws also if
/// `observations` <= the number of columns.
LeastSquaresResult solveLeastSquares(const Eigen::Ref<const Eigen::MatrixXd>& a,
                                     const Eigen::Ref<const Eigen::VectorXd>& b,
                                     Eigen::Index observations);

/// The triangular factor R̃ (min(rows, cols) × cols) of C with ‖C·y‖ = ‖R̃·y‖ for every y.
/// When the regressors and the right-hand side of a least-squares problem are all linear
/// combinations of C's columns, A = C·M and b = C·m, the problem min ‖A·x − b‖ is exactly
/// min ‖R̃·M·x − R̃·m‖: same solution, residual norm, singular values and covariance, at the cost
/// of one QR of C however often M changes. Householder QR, whose backward error is columnwise
/// (each column's relative to its own norm), so however the columns are scaled it is as sound as
/// solving on C itself; columns are scaled, by powers of two, only where their sums of squares
/// would overflow or underflow. All-zero columns are allowed and stay zero. Up to 9 columns the
/// QR is this library's own (vectorised, the column count fixed at compile time); beyond, Eigen's.
/// `c` is overwritten (the QR runs in its storage, so a caller that reuses that storage allocates
/// nothing of the size of C). Throws std::invalid_argument on non-finite entries or a matrix
/// without columns.
Eigen::MatrixXd orthogonalReduction(Eigen::Ref<Eigen::MatrixXd> c);

}  // namespace rapid::ident
