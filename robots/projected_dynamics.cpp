#include "robots/projected_dynamics.h"

namespace rapid::robots {

void QDependentNullSpaceConstraint::checkSizes(const Eigen::VectorXd& q,
                                               const Eigen::VectorXd& qd) const {
  if (q.size() != dof_ || qd.size() != dof_) {
    throw std::invalid_argument("QDependentNullSpaceConstraint: q and qd have " +
                                std::to_string(q.size()) + " and " + std::to_string(qd.size()) +
                                " entries, expected " + std::to_string(dof_));
  }
}

Eigen::MatrixXd QDependentNullSpaceConstraint::basis(const Eigen::VectorXd& q) const {
  checkSizes(q, q);
  Eigen::MatrixXd s = basis_d_(q);
  if (s.rows() != dof_) {
    throw std::invalid_argument("QDependentNullSpaceConstraint: the basis has " +
                                std::to_string(s.rows()) + " rows, expected " +
                                std::to_string(dof_));
  }
  if (!orthonormalizeColumns(s)) {
    throw std::runtime_error(
        "null-space basis: the columns are dependent (singular configuration)");
  }
  return s;
}

Eigen::VectorXd QDependentNullSpaceConstraint::basisRateTimesNu(const Eigen::VectorXd& q,
                                                                const Eigen::VectorXd& qd) const {
  checkSizes(q, qd);
  Eigen::MatrixXd s, sdot;
  basisAndRate(basis_1_, q, qd, s, sdot);
  return sdot * (s.transpose() * qd);
}

Eigen::VectorXd QDependentNullSpaceConstraint::accelerations(const LagrangianSystem& system,
                                                             const Eigen::VectorXd& q,
                                                             const Eigen::VectorXd& qd,
                                                             const Eigen::VectorXd& u) const {
  checkSizes(q, qd);
  system.checkSize(q, "q");
  Eigen::MatrixXd s, sdot;
  basisAndRate(basis_1_, q, qd, s, sdot);
  const Eigen::VectorXd sdot_nu = sdot * (s.transpose() * qd);
  const Eigen::VectorXd rhs = system.generalizedForces(q, qd, u) - system.biasForces(q, qd);
  return projectedAccelerations(system.massMatrix(q), rhs, s, sdot_nu);
}

}  // namespace rapid::robots
