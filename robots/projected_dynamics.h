#pragma once
// Constraints whose null-space basis depends on the configuration, S = S(q) (section 2.5), the
// Lagrange multipliers they carry, and switching between constraint sets as an inelastic
// collision (section 3.3). Complements NullSpaceConstraint (constant S, eq. 2.17) and
// udwadiaKalabaAccelerations (eq. 2.61) of robots/lagrangian.h.
//
// The Ṡν term. With q̇ = S(q)ν (eq. 2.64), q̈ = Sν̇ + Ṡν, so premultiplying
// M q̈ + F = Q + Aᵀλ (eq. 2.63) by Sᵀ gives
//     SᵀMS ν̇ = Sᵀ(Q − F − M Ṡ ν).                                         (eq. 2.65 completed)
// The seed's (2.65) and (2.67) carry no SᵀMṠν term: they are exact only where S is constant
// along the admissible motions (eq. 2.17's case; also the seed's own S_PR and S_RR, which are
// constant on their constraint manifolds). Where S varies, q̈ recovered as Sν̇ + Ṡν still keeps
// the constraints, but ν̇ is wrong and energy is not conserved (docs/skysweeper.md, measured by
// build/tests/skysweeper_study; tests `ProjectedDynamics.QDependentBasisWithSdotNuEquals…`,
// `SkySweeper.WithoutTheSdotNuTermTheMirroredSwingDriftsInEnergy`).
//
// The core formulas are templates over Eigen expressions so that the same code serves the
// dynamic-size engine (QDependentNullSpaceConstraint below) and fixed-size platform models (no
// heap allocation per call, e.g. robots/skysweeper.h).

#include <cmath>
#include <functional>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "robots/lagrangian.h"

namespace rapid::robots {

/// Value of a plain or dual number (for checks inside generic code).
inline double valueOf(double x) {
  return x;
}
template <class D>
double valueOf(const Eigen::AutoDiffScalar<D>& x) {
  return valueOf(x.value());
}

/// Modified Gram-Schmidt on the columns of `s`, in place, for any scalar (plain or dual: the
/// result is differentiable where the columns stay independent). Returns false if a column
/// collapses below `tolerance` relative to its original length (the columns were dependent).
template <class Derived>
bool orthonormalizeColumns(Eigen::MatrixBase<Derived>& s, double tolerance = 1e-10) {
  using std::sqrt;
  using Scalar = typename Derived::Scalar;
  for (Eigen::Index j = 0; j < s.cols(); ++j) {
    const double before = std::sqrt(valueOf(Scalar(s.col(j).squaredNorm())));
    for (Eigen::Index i = 0; i < j; ++i) {
      const Scalar along = s.col(i).dot(s.col(j));  // named: Eigen expressions keep references
      s.col(j) -= along * s.col(i);
    }
    const Scalar norm = sqrt(Scalar(s.col(j).squaredNorm()));
    if (!(valueOf(norm) > tolerance * before) || !(before > 0.0)) return false;
    s.col(j) /= norm;
  }
  return true;
}

/// q̈ = S ν̇ + Ṡν with ν̇ = [SᵀMS]⁻¹Sᵀ(Q − F − M Ṡν) (eq. 2.65 completed, see above).
/// `rhs` is Q − F, `sdot_nu` is Ṡν (zero for constant S). S may have zero columns (everything
/// locked): then q̈ = Ṡν. @throws std::runtime_error if SᵀMS is not positive definite.
template <class DM, class DR, class DS, class DW>
typename DR::PlainObject projectedAccelerations(const Eigen::MatrixBase<DM>& m,
                                                const Eigen::MatrixBase<DR>& rhs,
                                                const Eigen::MatrixBase<DS>& s,
                                                const Eigen::MatrixBase<DW>& sdot_nu) {
  constexpr int kMaxK = DS::MaxColsAtCompileTime;
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxK, kMaxK>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxK, 1>;
  typename DR::PlainObject qdd = sdot_nu;
  if (s.cols() == 0) return qdd;
  const Small reduced = s.transpose() * m * s;
  const Eigen::LLT<Small> llt(reduced);
  if (llt.info() != Eigen::Success) {
    throw std::runtime_error("S^T M S is not positive definite (eq. 2.65)");
  }
  const SmallVec nudot = llt.solve(s.transpose() * (rhs - m * sdot_nu));
  qdd.noalias() += s * nudot;
  return qdd;
}

/// The multipliers λ of M q̈ + F = Q + Aᵀλ (eq. 2.63) for a q̈ that satisfies the constraints:
/// least squares of Aᵀλ = M q̈ − (Q − F), exact when q̈ is the constrained acceleration. With A's
/// rows the Jacobians of constrained point coordinates, λ are the constraint forces on those
/// points. @throws std::runtime_error if A has dependent rows.
template <class DA, class DM, class DQ, class DR>
Eigen::Matrix<double, Eigen::Dynamic, 1, 0, DA::MaxRowsAtCompileTime, 1> constraintMultipliers(
    const Eigen::MatrixBase<DA>& a, const Eigen::MatrixBase<DM>& m,
    const Eigen::MatrixBase<DQ>& qdd, const Eigen::MatrixBase<DR>& rhs) {
  constexpr int kMaxM = DA::MaxRowsAtCompileTime;
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxM, kMaxM>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxM, 1>;
  if (a.rows() == 0) return SmallVec(0);
  const Small aat = a * a.transpose();
  const Eigen::LDLT<Small> ldlt(aat);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12)) {
    throw std::runtime_error("constraintMultipliers: the constraint rows are dependent");
  }
  return ldlt.solve(a * (m * qdd - rhs));
}

/// Velocity after switching to constraints with null-space basis S, as an inelastic collision
/// that keeps `kept_fraction` of the momentum (section 3.3: 85 %). The perfectly plastic impact
/// M(q̇⁺ − q̇⁻) = Aᵀ Λ with A q̇⁺ = 0 keeps the generalised momentum along the free directions,
/// SᵀM q̇⁺ = SᵀM q̇⁻, i.e. q̇⁺ = S[SᵀMS]⁻¹SᵀM q̇⁻; the seed's collision then keeps that fraction:
/// SᵀM q̇⁺ = kept_fraction · SᵀM q̇⁻. With kept_fraction = 1 this is also the M-orthogonal
/// projection of a slightly drifted velocity back onto the constraints.
/// @throws std::runtime_error if SᵀMS is not positive definite.
template <class DM, class DS, class DV>
typename DV::PlainObject inelasticSwitchVelocity(const Eigen::MatrixBase<DM>& m,
                                                 const Eigen::MatrixBase<DS>& s,
                                                 const Eigen::MatrixBase<DV>& qd_before,
                                                 double kept_fraction) {
  constexpr int kMaxK = DS::MaxColsAtCompileTime;
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxK, kMaxK>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxK, 1>;
  typename DV::PlainObject qd = DV::PlainObject::Zero(qd_before.rows());
  if (s.cols() == 0) return qd;
  const Small reduced = s.transpose() * m * s;
  const Eigen::LLT<Small> llt(reduced);
  if (llt.info() != Eigen::Success) {
    throw std::runtime_error("S^T M S is not positive definite (switch)");
  }
  const SmallVec nu = llt.solve(s.transpose() * (m * qd_before));
  qd.noalias() = kept_fraction * (s * nu);
  return qd;
}

/// S(q) and Ṡ = d/ds S(q + s q̇)|₀ from one forward-mode pass of a generic basis function
/// `basis(q)` (callable for plain and Dual1 vectors, returning a matrix of that scalar whose
/// columns span null(A(q))). Both results are orthonormalised (Gram-Schmidt on the dual numbers,
/// so Ṡ is the derivative of the orthonormal basis). @throws std::runtime_error if the columns
/// are dependent at q (a singular configuration of the constraints).
template <class BasisFn, class DQ, class SMat>
void basisAndRate(const BasisFn& basis, const Eigen::MatrixBase<DQ>& q,
                  const Eigen::MatrixBase<DQ>& qd, SMat& s, SMat& sdot) {
  constexpr int kN = DQ::RowsAtCompileTime;
  Eigen::Matrix<Dual1, kN, 1, 0, DQ::MaxRowsAtCompileTime, 1> qs(q.rows());
  for (Eigen::Index i = 0; i < q.rows(); ++i) {
    qs(i) = Dual1(q(i), Eigen::Matrix<double, 1, 1>(qd(i)));
  }
  auto ds = basis(qs);
  if (!orthonormalizeColumns(ds)) {
    throw std::runtime_error(
        "null-space basis: the columns are dependent (singular configuration)");
  }
  s.resize(ds.rows(), ds.cols());
  sdot.resize(ds.rows(), ds.cols());
  for (Eigen::Index j = 0; j < ds.cols(); ++j) {
    for (Eigen::Index i = 0; i < ds.rows(); ++i) {
      s(i, j) = ds(i, j).value();
      sdot(i, j) = ds(i, j).derivatives()(0);
    }
  }
}

/// Constraints A(q) q̇ = 0 applied by projection on a configuration-dependent orthonormal basis
/// S(q) of null(A(q)), with the Ṡν term (eq. 2.65 completed). The basis is declared like the
/// engine's geometry: one generic function of q returning columns that span the null space
/// (any spanning set of independent columns; they are orthonormalised), callable for
/// S = double and Dual1.
class QDependentNullSpaceConstraint {
 public:
  template <class Basis>
  QDependentNullSpaceConstraint(int dof, const Basis& basis)
      : dof_(dof),
        basis_d_([basis](const VecX<double>& q) -> Eigen::MatrixXd { return basis(q); }),
        basis_1_(
            [basis](const VecX<Dual1>& q) -> Eigen::Matrix<Dual1, Eigen::Dynamic, Eigen::Dynamic> {
              return basis(q);
            }) {
    if (dof_ < 1) {
      throw std::invalid_argument("QDependentNullSpaceConstraint: dof expected >= 1, got " +
                                  std::to_string(dof_));
    }
  }

  [[nodiscard]] int dof() const { return dof_; }
  /// S(q), orthonormal. @throws std::runtime_error at a singular configuration.
  [[nodiscard]] Eigen::MatrixXd basis(const Eigen::VectorXd& q) const;
  /// Ṡν with ν = Sᵀq̇ (q̇ assumed to satisfy the constraints).
  [[nodiscard]] Eigen::VectorXd basisRateTimesNu(const Eigen::VectorXd& q,
                                                 const Eigen::VectorXd& qd) const;
  /// Constrained q̈ of `system` under input u. @throws std::invalid_argument on sizes.
  [[nodiscard]] Eigen::VectorXd accelerations(const LagrangianSystem& system,
                                              const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                              const Eigen::VectorXd& u) const;

 private:
  void checkSizes(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) const;

  int dof_;
  std::function<Eigen::MatrixXd(const VecX<double>&)> basis_d_;
  std::function<Eigen::Matrix<Dual1, Eigen::Dynamic, Eigen::Dynamic>(const VecX<Dual1>&)> basis_1_;
};

}  // namespace rapid::robots
