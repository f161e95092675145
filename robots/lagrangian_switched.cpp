#include "robots/lagrangian_switched.h"

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace rapid::robots {

namespace {

int signOf(double v) {
  return (v > 0.0) - (v < 0.0);
}

Eigen::LLT<Eigen::MatrixXd> factor(const Eigen::MatrixXd& m) {
  Eigen::LLT<Eigen::MatrixXd> llt(m);
  if (llt.info() != Eigen::Success) throw std::runtime_error("M(q) is not positive definite");
  return llt;
}

}  // namespace

ConstrainedMotion constrainedMotion(const Eigen::LLT<Eigen::MatrixXd>& mass,
                                    const Eigen::VectorXd& rhs, const Eigen::MatrixXd& a,
                                    const Eigen::VectorXd& b) {
  ConstrainedMotion out;
  const Eigen::VectorXd free_qdd = mass.solve(rhs);
  if (a.rows() == 0) {
    out.qdd = free_qdd;
    out.lambda.resize(0);
    return out;
  }
  const Eigen::MatrixXd minv_at = mass.solve(a.transpose());
  const Eigen::MatrixXd s = a * minv_at;  // A M⁻¹ Aᵀ
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(s);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-13)) {
    throw std::runtime_error("A M^-1 A^T is singular: the active constraints are redundant");
  }
  out.lambda = ldlt.solve(b - a * free_qdd);
  out.qdd = free_qdd + minv_at * out.lambda;  // eq. 2.61
  return out;
}

Eigen::VectorXd inelasticImpact(const Eigen::LLT<Eigen::MatrixXd>& mass, const Eigen::MatrixXd& a,
                                const Eigen::VectorXd& qd) {
  if (a.rows() == 0) return qd;
  const Eigen::MatrixXd minv_at = mass.solve(a.transpose());
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(a * minv_at);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-13)) {
    throw std::runtime_error("inelasticImpact: the constraints are redundant");
  }
  return qd - minv_at * ldlt.solve(a * qd);
}

SwitchedSystem::SwitchedSystem(const LagrangianSystem& system, Eigen::MatrixXd permanent,
                               std::vector<SwitchedConstraint> switched,
                               AccelerationConstraint extra)
    : system_(&system),
      permanent_(std::move(permanent)),
      switched_(std::move(switched)),
      extra_(std::move(extra)) {
  const int n = system.dof();
  if (permanent_.size() == 0) permanent_.resize(0, n);
  if (permanent_.cols() != n) {
    throw std::invalid_argument("SwitchedSystem: permanent constraints have " +
                                std::to_string(permanent_.cols()) + " columns, expected " +
                                std::to_string(n));
  }
  for (const auto& c : switched_) {
    if (c.row.size() != n) {
      throw std::invalid_argument("SwitchedSystem: constraint '" + c.name + "' has " +
                                  std::to_string(c.row.size()) + " entries, expected " +
                                  std::to_string(n));
    }
    if (c.kind == SwitchKind::kStiction && !c.friction_level) {
      throw std::invalid_argument("SwitchedSystem: stiction '" + c.name +
                                  "' needs a friction level");
    }
    if (c.kind == SwitchKind::kBacklash && !(c.limit >= 0.0)) {
      throw std::invalid_argument("SwitchedSystem: backlash '" + c.name +
                                  "': delta expected >= 0, got " + std::to_string(c.limit));
    }
  }
}

SwitchedState SwitchedSystem::restState(const Eigen::VectorXd& q, bool engage_all) const {
  system_->checkSize(q, "q");
  SwitchedState s;
  s.q = q;
  s.qd = Eigen::VectorXd::Zero(system_->dof());
  s.modes.resize(switched_.size());
  for (std::size_t i = 0; i < switched_.size(); ++i) {
    const auto& c = switched_[i];
    const double g = c.row.dot(q);
    if (c.kind == SwitchKind::kStiction) {
      s.modes[i].engaged = engage_all;
    } else if (c.kind == SwitchKind::kContact) {
      s.modes[i].engaged = engage_all && g >= c.limit - 1e-12;
    } else {
      s.modes[i].engaged = engage_all && std::abs(g) >= c.limit - 1e-12;
      s.modes[i].sign = signOf(g);
    }
  }
  return s;
}

Eigen::MatrixXd SwitchedSystem::activeRows(const std::vector<SwitchMode>& modes, int skip) const {
  Eigen::Index count = permanent_.rows();
  for (std::size_t i = 0; i < modes.size(); ++i) {
    if (modes[i].engaged && static_cast<int>(i) != skip) ++count;
  }
  Eigen::MatrixXd a(count, system_->dof());
  a.topRows(permanent_.rows()) = permanent_;
  Eigen::Index r = permanent_.rows();
  for (std::size_t i = 0; i < modes.size(); ++i) {
    if (modes[i].engaged && static_cast<int>(i) != skip) a.row(r++) = switched_[i].row;
  }
  return a;
}

void SwitchedSystem::stackExtra(const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                Eigen::MatrixXd& a, Eigen::VectorXd& b) const {
  // [permanent; extra; engaged]: the extra rows go right after the permanent ones.
  Eigen::MatrixXd ae;
  Eigen::VectorXd be;
  if (extra_.evaluate) extra_.evaluate(q, qd, ae, be);
  const Eigen::Index np = permanent_.rows(), ne = extra_.evaluate ? ae.rows() : 0;
  if (ne > 0 && (ae.cols() != system_->dof() || be.size() != ne)) {
    throw std::invalid_argument("SwitchedSystem: the extra constraint has the wrong size");
  }
  // Block assignments, not a comma initializer: Eigen's operator<< asserts on the empty blocks
  // (no extra rows, or no permanent ones) that are the usual case here.
  Eigen::MatrixXd out(a.rows() + ne, system_->dof());
  out.topRows(np) = a.topRows(np);
  if (ne > 0) out.middleRows(np, ne) = ae;
  out.bottomRows(a.rows() - np) = a.bottomRows(a.rows() - np);
  b = Eigen::VectorXd::Zero(out.rows());
  if (ne > 0) b.segment(np, ne) = be;
  a = std::move(out);
}

Eigen::VectorXd SwitchedSystem::forces(const SwitchedState& s, const Eigen::VectorXd& q,
                                       const Eigen::VectorXd& qd, const Eigen::VectorXd& u,
                                       const Eigen::VectorXd& external,
                                       const Eigen::VectorXd& bias) const {
  Eigen::VectorXd rhs = system_->generalizedForces(q, qd, u) - bias;
  if (external.size() > 0) {
    system_->checkSize(external, "external force");
    rhs += external;
  }
  for (std::size_t i = 0; i < switched_.size(); ++i) {
    const auto& c = switched_[i];
    if (c.kind == SwitchKind::kStiction && !s.modes[i].engaged) {
      // Sliding: Coulomb friction against the sliding direction (eq. 2.34's sgn terms).
      rhs -= c.friction_level(q) * s.modes[i].sign * c.row.transpose();
    }
  }
  return rhs;
}

ConstrainedMotion SwitchedSystem::motion(const SwitchedState& s, const Eigen::VectorXd& q,
                                         const Eigen::VectorXd& qd, const Eigen::VectorXd& u,
                                         const Eigen::VectorXd& external) const {
  Eigen::MatrixXd m;
  Eigen::VectorXd f;
  system_->massAndBias(q, qd, m, f);
  Eigen::MatrixXd a = activeRows(s.modes);
  Eigen::VectorXd b;
  stackExtra(q, qd, a, b);
  return constrainedMotion(factor(m), forces(s, q, qd, u, external, f), a, b);
}

Eigen::VectorXd SwitchedSystem::accelerations(const SwitchedState& s, const Eigen::VectorXd& q,
                                              const Eigen::VectorXd& qd, const Eigen::VectorXd& u,
                                              const Eigen::VectorXd& external) const {
  return motion(s, q, qd, u, external).qdd;
}

SwitchReport SwitchedSystem::resolve(SwitchedState& s, const Eigen::VectorXd& u,
                                     const Eigen::VectorXd& external) const {
  SwitchReport rep;
  const std::size_t k = switched_.size();
  if (k == 0) return rep;
  std::vector<char> released(k, 0);
  const int max_passes = 2 * static_cast<int>(k) + 1;
  for (int pass = 0; pass < max_passes; ++pass) {
    ++rep.passes;
    bool changed = false;
    Eigen::MatrixXd m;
    Eigen::VectorXd f;
    // Engagement: gaps closing, contacts reached, sliding pairs passing through zero.
    for (std::size_t i = 0; i < k; ++i) {
      auto& mode = s.modes[i];
      if (mode.engaged || released[i]) continue;
      const auto& c = switched_[i];
      const double g = c.row.dot(s.q), v = c.row.dot(s.qd);
      double target = 0.0;
      bool engage = false;
      bool reset_position = false;
      if (c.kind == SwitchKind::kBacklash) {
        engage = std::abs(g) >= c.limit && signOf(v) == signOf(g) && v != 0.0;
        target = signOf(g) * c.limit;
        reset_position = engage;
        if (engage) mode.sign = signOf(g);
      } else if (c.kind == SwitchKind::kContact) {
        engage = g >= c.limit && v > 0.0;
        target = c.limit;
        reset_position = engage;
      } else {
        engage = v * mode.sign <= 0.0;  // changed sign (or stopped): re-enters stiction
      }
      if (!engage) continue;
      if (reset_position) {
        // Put the gap exactly on its limit, moving only along the permanent constraints.
        Eigen::VectorXd d = c.row.transpose();
        if (permanent_.rows() > 0) {
          const Eigen::MatrixXd p = permanent_;
          d -= p.transpose() * (p * p.transpose()).ldlt().solve(p * d);
        }
        const double along = c.row.dot(d);
        if (along > 0.0) s.q += d * ((target - g) / along);
      }
      mode.engaged = true;
      system_->massAndBias(s.q, s.qd, m, f);
      const auto llt = factor(m);
      Eigen::MatrixXd a = activeRows(s.modes);
      Eigen::VectorXd b;
      stackExtra(s.q, s.qd, a, b);
      const double t_before = 0.5 * s.qd.dot(m * s.qd);
      s.qd = inelasticImpact(llt, a, s.qd);
      rep.energy_lost_j += t_before - 0.5 * s.qd.dot(m * s.qd);
      ++rep.impacts;
      ++rep.mode_changes;
      changed = true;
    }
    // Release: uncoupling by the relative acceleration of the uncoupled dynamics (2.6),
    // breakaway by the stiction force exceeding the Coulomb level (3.2.3).
    system_->massAndBias(s.q, s.qd, m, f);
    const auto llt = factor(m);
    const Eigen::VectorXd rhs = forces(s, s.q, s.qd, u, external, f);
    Eigen::MatrixXd a = activeRows(s.modes);
    Eigen::VectorXd b;
    stackExtra(s.q, s.qd, a, b);
    const ConstrainedMotion full = constrainedMotion(llt, rhs, a, b);
    const Eigen::Index first_switched = a.rows() - (activeRows(s.modes).rows() - permanent_.rows());
    Eigen::Index lambda_index = first_switched;
    std::vector<SwitchMode> next = s.modes;
    for (std::size_t i = 0; i < k; ++i) {
      if (!s.modes[i].engaged) continue;
      const Eigen::Index my_lambda = lambda_index++;
      const auto& c = switched_[i];
      bool release = false;
      if (c.kind == SwitchKind::kStiction) {
        const double lambda = full.lambda(my_lambda);
        if (std::abs(lambda) > c.friction_level(s.q)) {
          release = true;
          next[i].sign = -signOf(lambda);  // slides where the holding force was pushing it
        }
      } else {
        Eigen::MatrixXd au = activeRows(s.modes, static_cast<int>(i));
        Eigen::VectorXd bu;
        stackExtra(s.q, s.qd, au, bu);
        const double rel_acc = c.row.dot(constrainedMotion(llt, rhs, au, bu).qdd);
        release =
            c.kind == SwitchKind::kContact ? rel_acc < 0.0 : signOf(rel_acc) == -s.modes[i].sign;
      }
      if (release) {
        next[i].engaged = false;
        released[i] = 1;
        ++rep.mode_changes;
        changed = true;
      }
    }
    s.modes = std::move(next);
    if (!changed) break;
  }
  return rep;
}

SwitchReport SwitchedSystem::step(SwitchedState& s, const Eigen::VectorXd& u,
                                  const Eigen::VectorXd& external, double h) const {
  const Eigen::VectorXd q0 = s.q, v0 = s.qd;
  const Eigen::VectorXd a1 = accelerations(s, q0, v0, u, external);
  const Eigen::VectorXd q2 = q0 + 0.5 * h * v0, v2 = v0 + 0.5 * h * a1;
  const Eigen::VectorXd a2 = accelerations(s, q2, v2, u, external);
  const Eigen::VectorXd q3 = q0 + 0.5 * h * v2, v3 = v0 + 0.5 * h * a2;
  const Eigen::VectorXd a3 = accelerations(s, q3, v3, u, external);
  const Eigen::VectorXd q4 = q0 + h * v3, v4 = v0 + h * a3;
  const Eigen::VectorXd a4 = accelerations(s, q4, v4, u, external);
  s.q = q0 + h / 6.0 * (v0 + 2.0 * v2 + 2.0 * v3 + v4);
  s.qd = v0 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  if (!s.q.allFinite() || !s.qd.allFinite()) {
    throw std::runtime_error("SwitchedSystem::step: the state diverged");
  }
  return resolve(s, u, external);
}

double SwitchedSystem::velocityResidual(const SwitchedState& s) const {
  const Eigen::MatrixXd a = activeRows(s.modes);
  return a.rows() == 0 ? 0.0 : (a * s.qd).norm();
}

}  // namespace rapid::robots
