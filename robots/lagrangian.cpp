#include "robots/lagrangian.h"

#include <stdexcept>
#include <string>

namespace rapid::robots {

namespace {

std::string sizeMessage(const char* what, Eigen::Index got, Eigen::Index expected) {
  return std::string(what) + " has " + std::to_string(got) + " entries, expected " +
         std::to_string(expected);
}

Eigen::MatrixXd solveSpd(const Eigen::MatrixXd& m, const Eigen::MatrixXd& rhs, const char* what) {
  const Eigen::LLT<Eigen::MatrixXd> llt(m);
  if (llt.info() != Eigen::Success) {
    throw std::runtime_error(std::string(what) +
                             " is not positive definite (a body without mass or inertia on a "
                             "free coordinate?)");
  }
  return llt.solve(rhs);
}

}  // namespace

LagrangianSystem::LagrangianSystem(int dof, std::vector<BodySpec> bodies, double gravity_mps2,
                                   PoseFunction<double> g0, PoseFunction<DualJ> gj,
                                   PoseFunction<Dual2> g2)
    : dof_(dof),
      bodies_(std::move(bodies)),
      gravity_mps2_(gravity_mps2),
      geometry_d_(std::move(g0)),
      geometry_j_(std::move(gj)),
      geometry_2_(std::move(g2)) {
  if (dof_ < 1 || dof_ > kMaxDof) {
    throw std::invalid_argument("LagrangianSystem: dof expected in [1, " + std::to_string(kMaxDof) +
                                "], got " + std::to_string(dof_));
  }
  if (bodies_.empty()) throw std::invalid_argument("LagrangianSystem: no bodies declared");
  if (bodies_.size() > kMaxBodies) {
    throw std::invalid_argument("LagrangianSystem: " + std::to_string(bodies_.size()) +
                                " bodies declared, at most " + std::to_string(kMaxBodies) +
                                " are supported");
  }
  for (const auto& b : bodies_) {
    if (b.mass_kg < 0.0 || b.inertia_kgm2 < 0.0) {
      throw std::invalid_argument(
          "LagrangianSystem: body '" + b.name + "': mass and inertia expected >= 0, got " +
          std::to_string(b.mass_kg) + " kg, " + std::to_string(b.inertia_kgm2) + " kg*m^2");
    }
  }
  PoseList<double> poses0;
  geometry_d_(DofVector::Zero(dof_), poses0);
  if (poses0.count != bodies_.size()) {
    throw std::invalid_argument("LagrangianSystem: geometry returns " +
                                std::to_string(poses0.count) + " poses, expected " +
                                std::to_string(bodies_.size()) + " (one per body)");
  }
}

void LagrangianSystem::checkSize(const VectorView& v, const char* what) const {
  if (v.size() != dof_) throw std::invalid_argument(sizeMessage(what, v.size(), dof_));
}

void LagrangianSystem::addMotor(MotorCoupling coupling) {
  if (coupling.input_column.size() != dof_) {
    throw std::invalid_argument(
        sizeMessage("MotorCoupling::input_column", coupling.input_column.size(), dof_));
  }
  if (coupling.relative_velocity.size() != dof_) {
    throw std::invalid_argument(
        sizeMessage("MotorCoupling::relative_velocity", coupling.relative_velocity.size(), dof_));
  }
  motors_.push_back(std::move(coupling));
}

Eigen::MatrixXd LagrangianSystem::inputMatrix() const {
  Eigen::MatrixXd b(dof_, inputCount());
  for (int k = 0; k < inputCount(); ++k)
    b.col(k) = motors_[static_cast<std::size_t>(k)].input_column;
  return b;
}

Eigen::MatrixXd LagrangianSystem::stallTorqueMatrix() const {
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(inputCount(), inputCount());
  for (int k = 0; k < inputCount(); ++k) {
    s(k, k) = motors_[static_cast<std::size_t>(k)].motor.stall_torque_nm;
  }
  return s;
}

Eigen::MatrixXd LagrangianSystem::motorDampingJacobian() const {
  Eigen::MatrixXd d(inputCount(), dof_);
  for (int k = 0; k < inputCount(); ++k) {
    const auto& m = motors_[static_cast<std::size_t>(k)];
    d.row(k) = -m.motor.linearDampingNmS() * m.relative_velocity;
  }
  return d;
}

std::vector<PlanarPose<double>> LagrangianSystem::poses(const Eigen::VectorXd& q) const {
  checkSize(q, "q");
  PoseList<double> p;
  geometry_d_(q, p);
  return {p.pose.begin(), p.pose.begin() + static_cast<std::ptrdiff_t>(p.count)};
}

std::vector<Eigen::Matrix3d> LagrangianSystem::directional(const Eigen::VectorXd& q,
                                                           const Eigen::VectorXd& v) const {
  // q + s·v with s carried by both dual levels: inner derivative = outer derivative = v.
  VecX<Dual2> qs(dof_);
  for (int i = 0; i < dof_; ++i) {
    const Dual1 inner(q(i), Eigen::Matrix<double, 1, 1>(v(i)));
    const Dual1 outer_d(v(i), Eigen::Matrix<double, 1, 1>(0.0));
    qs(i) = Dual2(inner, Eigen::Matrix<Dual1, 1, 1>(outer_d));
  }
  PoseList<Dual2> p;
  geometry_2_(qs, p);
  std::vector<Eigen::Matrix3d> out(bodies_.size());
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    const Dual2* c[3] = {&p.pose[b].x_m, &p.pose[b].y_m, &p.pose[b].angle_rad};
    for (int r = 0; r < 3; ++r) {
      out[b](r, 0) = c[r]->value().value();
      out[b](r, 1) = c[r]->value().derivatives()(0);
      out[b](r, 2) = c[r]->derivatives().size() > 0 ? c[r]->derivatives()(0).derivatives()(0) : 0.0;
    }
  }
  return out;
}

void LagrangianSystem::massAndBias(const VectorView& q, const VectorView& qd, DofMatrix& m,
                                   DofVector& f) const {
  checkSize(q, "q");
  checkSize(qd, "qd");
  if (compiled_) {
    compiled_(q, qd, m, f);
    return;
  }
  VecX<DualJ> qj(dof_);
  seedDuals<DualJ>(q, qd, qj);
  PoseList<DualJ> p;
  geometry_j_(qj, p);
  accumulateMassAndBias(p.pose.data(), bodies_, gravity_mps2_, qd, m, f);
}

void LagrangianSystem::massAndBias(const VectorView& q, const VectorView& qd, Eigen::MatrixXd& m,
                                   Eigen::VectorXd& f) const {
  DofMatrix mf;
  DofVector ff;
  massAndBias(q, qd, mf, ff);
  m = mf;
  f = ff;
}

Eigen::MatrixXd LagrangianSystem::massMatrix(const Eigen::VectorXd& q) const {
  DofMatrix m;
  DofVector f;
  massAndBias(q, DofVector::Zero(dof_), m, f);
  return m;
}

Eigen::VectorXd LagrangianSystem::gravityForces(const Eigen::VectorXd& q) const {
  DofMatrix m;
  DofVector f;
  massAndBias(q, DofVector::Zero(dof_), m, f);  // at rest F is ∂V/∂q alone
  return f;
}

Eigen::VectorXd LagrangianSystem::biasForces(const Eigen::VectorXd& q,
                                             const Eigen::VectorXd& qd) const {
  DofMatrix m;
  DofVector f;
  massAndBias(q, qd, m, f);
  return f;
}

Eigen::MatrixXd LagrangianSystem::potentialHessian(const Eigen::VectorXd& q) const {
  checkSize(q, "q");
  // d²V along v for V = Σ m g y; H_kl = ½[V''(e_k + e_l) − V''(e_k) − V''(e_l)] (polarisation).
  auto second = [&](const Eigen::VectorXd& v) {
    const auto d = directional(q, v);
    double s = 0.0;
    for (std::size_t b = 0; b < bodies_.size(); ++b) s += bodies_[b].mass_kg * d[b](1, 2);
    return gravity_mps2_ * s;
  };
  Eigen::VectorXd diag(dof_);
  for (int k = 0; k < dof_; ++k) diag(k) = second(Eigen::VectorXd::Unit(dof_, k));
  Eigen::MatrixXd h(dof_, dof_);
  for (int k = 0; k < dof_; ++k) {
    h(k, k) = diag(k);
    for (int l = k + 1; l < dof_; ++l) {
      const Eigen::VectorXd v = Eigen::VectorXd::Unit(dof_, k) + Eigen::VectorXd::Unit(dof_, l);
      h(k, l) = h(l, k) = 0.5 * (second(v) - diag(k) - diag(l));
    }
  }
  return h;
}

double LagrangianSystem::kineticEnergy(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) const {
  checkSize(q, "q");
  checkSize(qd, "qd");
  const auto d = directional(q, qd);
  double t = 0.0;
  for (std::size_t b = 0; b < bodies_.size(); ++b) {
    const Eigen::Vector3d vel = d[b].col(1);
    t += 0.5 * (bodies_[b].mass_kg * vel.head<2>().squaredNorm() +
                bodies_[b].inertia_kgm2 * vel(2) * vel(2));
  }
  return t;
}

double LagrangianSystem::potentialEnergy(const Eigen::VectorXd& q) const {
  const auto p = poses(q);
  double v = 0.0;
  for (std::size_t b = 0; b < bodies_.size(); ++b)
    v += bodies_[b].mass_kg * gravity_mps2_ * p[b].y_m;
  return v;
}

Eigen::VectorXd LagrangianSystem::motorTorques(const Eigen::VectorXd& qd, const Eigen::VectorXd& u,
                                               bool with_coulomb) const {
  checkSize(qd, "qd");
  if (u.size() != inputCount())
    throw std::invalid_argument(sizeMessage("u", u.size(), inputCount()));
  Eigen::VectorXd tau(inputCount());
  for (int k = 0; k < inputCount(); ++k) {
    const auto& m = motors_[static_cast<std::size_t>(k)];
    tau(k) = m.motor.torqueNm(u(k), m.relative_velocity.dot(qd), with_coulomb);
  }
  return tau;
}

Eigen::VectorXd LagrangianSystem::generalizedForces(const Eigen::VectorXd& q,
                                                    const Eigen::VectorXd& qd,
                                                    const Eigen::VectorXd& u,
                                                    bool with_coulomb) const {
  DofVector f;
  generalizedForces(q, qd, u, with_coulomb, f);
  return f;
}

void LagrangianSystem::generalizedForces(const VectorView& q, const VectorView& qd,
                                         const VectorView& u, bool with_coulomb,
                                         DofVector& out) const {
  checkSize(qd, "qd");
  if (u.size() != inputCount())
    throw std::invalid_argument(sizeMessage("u", u.size(), inputCount()));
  out.setZero(dof_);
  for (int k = 0; k < inputCount(); ++k) {  // B τ, eq. 2.18
    const auto& m = motors_[static_cast<std::size_t>(k)];
    out += m.motor.torqueNm(u(k), m.relative_velocity.dot(qd), with_coulomb) * m.input_column;
  }
  if (dissipation_) {
    const Eigen::VectorXd d = dissipation_(q, qd);
    if (d.size() != dof_) throw std::runtime_error(sizeMessage("dissipation", d.size(), dof_));
    out += d;
  }
}

Eigen::VectorXd LagrangianSystem::accelerations(const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                                const Eigen::VectorXd& u) const {
  return solveSpd(massMatrix(q), generalizedForces(q, qd, u) - biasForces(q, qd), "M(q)");
}

NullSpaceConstraint::NullSpaceConstraint(Eigen::MatrixXd a) : a_(std::move(a)) {
  if (a_.size() == 0) throw std::invalid_argument("NullSpaceConstraint: empty constraint matrix");
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a_, Eigen::ComputeFullV);
  const Eigen::Index rank = svd.rank();
  if (rank >= a_.cols()) {
    throw std::invalid_argument("NullSpaceConstraint: A has full column rank " +
                                std::to_string(rank) + "; no motion is left");
  }
  s_ = svd.matrixV().rightCols(a_.cols() - rank);
}

Eigen::VectorXd NullSpaceConstraint::accelerations(const LagrangianSystem& system,
                                                   const Eigen::VectorXd& q,
                                                   const Eigen::VectorXd& qd,
                                                   const Eigen::VectorXd& u) const {
  const Eigen::MatrixXd m = system.massMatrix(q);
  const Eigen::VectorXd rhs =
      s_.transpose() * (system.generalizedForces(q, qd, u) - system.biasForces(q, qd));
  return s_ * solveSpd(s_.transpose() * m * s_, rhs, "S^T M S");  // eq. 2.17
}

Eigen::VectorXd udwadiaKalabaAccelerations(const LagrangianSystem& system,
                                           const AccelerationConstraint& constraint,
                                           const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                           const Eigen::VectorXd& u) {
  DofMatrix a;
  DofVector b;
  constraint.evaluate(q, qd, a, b);
  if (a.cols() != system.dof() || a.rows() != b.size()) {
    throw std::invalid_argument("udwadiaKalabaAccelerations: A is " + std::to_string(a.rows()) +
                                "x" + std::to_string(a.cols()) + " and b has " +
                                std::to_string(b.size()) + " entries; expected m x " +
                                std::to_string(system.dof()) + " and m");
  }
  const Eigen::LLT<Eigen::MatrixXd> m(system.massMatrix(q));
  if (m.info() != Eigen::Success) throw std::runtime_error("M(q) is not positive definite");
  const Eigen::VectorXd unconstrained =
      system.generalizedForces(q, qd, u) - system.biasForces(q, qd);
  const Eigen::MatrixXd minv_at = m.solve(a.transpose());
  const Eigen::MatrixXd amat = a * minv_at;  // A M⁻¹ Aᵀ
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(amat);
  if (ldlt.info() != Eigen::Success || ldlt.rcond() < 1e-12) {
    throw std::runtime_error("A M^-1 A^T is singular: the constraints are redundant (eq. 2.61)");
  }
  const Eigen::VectorXd free_qdd = m.solve(unconstrained);
  return free_qdd + minv_at * ldlt.solve(b - a * free_qdd);  // eq. 2.61
}

ReducedSystem::ReducedSystem(const LagrangianSystem& system, NullSpaceConstraint constraint,
                             std::vector<int> reduced_indices, Eigen::VectorXd q0)
    : system_(&system), constraint_(std::move(constraint)), indices_(std::move(reduced_indices)) {
  system.checkSize(q0, "q0");
  q0_ = q0;
  const Eigen::MatrixXd& s = constraint_.basis();
  if (s.rows() != system.dof()) {
    throw std::invalid_argument(sizeMessage("constraint columns", s.rows(), system.dof()));
  }
  if (static_cast<Eigen::Index>(indices_.size()) != s.cols()) {
    throw std::invalid_argument(
        sizeMessage("reduced_indices", static_cast<Eigen::Index>(indices_.size()), s.cols()));
  }
  Eigen::MatrixXd sr(s.cols(), s.cols());
  qr0_.resize(s.cols());
  for (std::size_t i = 0; i < indices_.size(); ++i) {
    const int idx = indices_[i];
    if (idx < 0 || idx >= system.dof()) {
      throw std::invalid_argument("reduced_indices: index " + std::to_string(idx) +
                                  " out of range [0, " + std::to_string(system.dof()) + ")");
    }
    sr.row(static_cast<Eigen::Index>(i)) = s.row(idx);
    qr0_(static_cast<Eigen::Index>(i)) = q0_(idx);
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(sr);
  if (!lu.isInvertible()) {
    throw std::invalid_argument(
        "reduced_indices: these coordinates do not parametrise the constrained motion (S_r is "
        "singular)");
  }
  t_ = s * lu.inverse();
}

Eigen::VectorXd ReducedSystem::fullPositions(const Eigen::VectorXd& qr) const {
  if (qr.size() != reducedDof())
    throw std::invalid_argument(sizeMessage("q_r", qr.size(), reducedDof()));
  return q0_ + t_ * (qr - qr0_);
}

Eigen::VectorXd ReducedSystem::fullVelocities(const Eigen::VectorXd& qrd) const {
  if (qrd.size() != reducedDof())
    throw std::invalid_argument(sizeMessage("qd_r", qrd.size(), reducedDof()));
  return t_ * qrd;
}

Eigen::MatrixXd ReducedSystem::reducedMassMatrix(const Eigen::VectorXd& qr) const {
  return t_.transpose() * system_->massMatrix(fullPositions(qr)) * t_;
}

Eigen::VectorXd ReducedSystem::stateDerivative(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                               const Eigen::VectorXd* external,
                                               bool with_coulomb) const {
  Eigen::VectorXd xd(x.size());
  stateDerivative(x, u, external != nullptr ? VectorView(*external) : VectorView(DofVector()),
                  with_coulomb, xd);
  return xd;
}

void ReducedSystem::stateDerivative(const VectorView& x, const VectorView& u,
                                    const VectorView& external, bool with_coulomb,
                                    Eigen::Ref<Eigen::VectorXd> xd) const {
  const Eigen::Index nr = reducedDof();
  if (x.size() != 2 * nr) throw std::invalid_argument(sizeMessage("x", x.size(), 2 * nr));
  if (xd.size() != 2 * nr) throw std::invalid_argument(sizeMessage("xd", xd.size(), 2 * nr));
  if (external.size() > 0) system_->checkSize(external, "external force");
  // The MIP's sizes (section 3.1: q = (γ, x, φ, θ), q_r = (φ, θ)) get fixed-size algebra.
  if (system_->dof() == 4 && nr == 2) {
    stateDerivativeSized<4, 2>(x, u, external, with_coulomb, xd);
  } else {
    stateDerivativeSized<Eigen::Dynamic, Eigen::Dynamic>(x, u, external, with_coulomb, xd);
  }
}

template <int N, int NR>
void ReducedSystem::stateDerivativeSized(const VectorView& x, const VectorView& u,
                                         const VectorView& external, bool with_coulomb,
                                         Eigen::Ref<Eigen::VectorXd> xd) const {
  constexpr int kMaxN = N == Eigen::Dynamic ? kMaxDof : N;
  constexpr int kMaxNr = NR == Eigen::Dynamic ? kMaxDof : NR;
  using VecN = Eigen::Matrix<double, N, 1, 0, kMaxN, 1>;
  using VecNr = Eigen::Matrix<double, NR, 1, 0, kMaxNr, 1>;
  using MatN = Eigen::Matrix<double, N, N, 0, kMaxN, kMaxN>;
  using MatNr = Eigen::Matrix<double, NR, NR, 0, kMaxNr, kMaxNr>;
  using MatT = Eigen::Matrix<double, N, NR, 0, kMaxN, kMaxNr>;
  const Eigen::Index nr = reducedDof();
  const MatT t = t_;
  const VecNr dqr = x.head(nr) - qr0_;
  const VecNr qrd = x.tail(nr);
  const VecN q = q0_ + t * dqr;
  const VecN qd = t * qrd;
  DofMatrix m_full;
  DofVector bias, forces;
  system_->massAndBias(q, qd, m_full, bias);
  system_->generalizedForces(q, qd, u, with_coulomb, forces);
  VecN rhs = forces - bias;
  if (external.size() > 0) rhs += external;
  // With q̇ = T q̇_r, [TᵀMT]⁻¹Tᵀ equals S_r[SᵀMS]⁻¹Sᵀ of eq. 2.19 (T = S·S_r⁻¹).
  const MatN m = m_full;
  const MatNr mr = t.transpose() * m * t;
  const Eigen::LLT<MatNr> llt(mr);
  if (llt.info() != Eigen::Success) {
    throw std::runtime_error(
        "T^T M T is not positive definite (a body without mass or inertia on a free "
        "coordinate?)");
  }
  const VecNr rhs_r = t.transpose() * rhs;
  xd.head(nr) = qrd;
  xd.tail(nr) = llt.solve(rhs_r);
}

Equilibrium ReducedSystem::equilibriumInput(const Eigen::VectorXd& qr) const {
  const Eigen::VectorXd q = fullPositions(qr);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(system_->dof());
  Eigen::VectorXd other = -system_->gravityForces(q);
  const Eigen::VectorXd no_input = Eigen::VectorXd::Zero(system_->inputCount());
  other += system_->generalizedForces(q, zero, no_input, false);  // dissipation at rest
  const Eigen::MatrixXd g = t_.transpose() * system_->inputMatrix() * system_->stallTorqueMatrix();
  const Eigen::VectorXd rhs = -t_.transpose() * other;
  Equilibrium e;
  if (system_->inputCount() > 0) {
    e.u = g.completeOrthogonalDecomposition().solve(rhs);
  } else {
    e.u = Eigen::VectorXd(0);
  }
  e.residual = (g * e.u - rhs).norm();
  return e;
}

Linearization ReducedSystem::linearize(const Eigen::VectorXd& qr, const Eigen::VectorXd& u) const {
  const Eigen::Index nr = reducedDof();
  const Eigen::VectorXd q = fullPositions(qr);
  if (u.size() != system_->inputCount()) {
    throw std::invalid_argument(sizeMessage("u", u.size(), system_->inputCount()));
  }
  const Eigen::MatrixXd bsig = system_->inputMatrix() * system_->stallTorqueMatrix();
  const Eigen::VectorXd g = system_->gravityForces(q);
  const double residual = (t_.transpose() * (bsig * u - g)).norm();
  if (residual > 1e-8 * (1.0 + g.norm())) {
    throw std::invalid_argument("linearize: not an equilibrium, |T^T(B Sigma u - dV/dq)| = " +
                                std::to_string(residual) + " N*m");
  }
  const Eigen::MatrixXd mr = t_.transpose() * system_->massMatrix(q) * t_;
  const Eigen::LLT<Eigen::MatrixXd> llt(mr);
  if (llt.info() != Eigen::Success) throw std::runtime_error("T^T M T is not positive definite");
  const Eigen::MatrixXd hq = system_->potentialHessian(q);
  const Eigen::MatrixXd dtau = system_->inputMatrix() * system_->motorDampingJacobian();
  Linearization lin;
  lin.a = Eigen::MatrixXd::Zero(2 * nr, 2 * nr);
  lin.a.topRightCorner(nr, nr).setIdentity();
  lin.a.bottomLeftCorner(nr, nr) = llt.solve(-t_.transpose() * hq * t_);
  lin.a.bottomRightCorner(nr, nr) = llt.solve(t_.transpose() * dtau * t_);
  lin.b = Eigen::MatrixXd::Zero(2 * nr, system_->inputCount());
  lin.b.bottomRows(nr) = llt.solve(t_.transpose() * bsig);
  return lin;
}

}  // namespace rapid::robots
