#include "robots/lagrangian_switched.h"

#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace rapid::robots {

namespace {

int signOf(double v) {
  return (v > 0.0) - (v < 0.0);
}

/// x = S⁺y for S = AM⁻¹Aᵀ (symmetric, positive semi-definite). Well-conditioned S (every case
/// but one below): its LDLT. Ill-conditioned (rcond ≤ 1e-13): the Moore-Penrose solution, the
/// form eq. 2.60 is stated in (Udwadia-Kalaba), with the eigenvalues below 1e-13 of the largest
/// taken as zero, as Eigen's LDLT already does for an exactly zero pivot. That case is a row
/// whose gradient all but vanishes, not a modelling error: Switchbot's height row (eq. 2.56)
/// where all four legs pass vertical within ~1e-7 rad, which its sensed hold at α* = 0 reaches
/// in a few runs in a hundred (docs/benchmarks.md, "fifth step"); the LDLT there gave up and
/// the run stopped. The row's force is dropped for that evaluation and the stabilisation (the
/// platforms' b) keeps the constraint, which their end conditions check (drift < 1e-6 m).
/// Returns false only if the result is not finite.
template <class Small, class Rhs, class Out>
bool solveGram(const Small& s, const Rhs& y, Out& x) {
  const Eigen::LDLT<Small> ldlt(s);
  if (ldlt.info() == Eigen::Success && ldlt.rcond() > 1e-13) {
    x = ldlt.solve(y);
  } else {
    const Eigen::SelfAdjointEigenSolver<Small> eig(s);
    if (eig.info() != Eigen::Success) return false;
    const auto& values = eig.eigenvalues();
    const double largest = values.cwiseAbs().maxCoeff();
    Rhs coefficients = eig.eigenvectors().transpose() * y;
    for (Eigen::Index i = 0; i < values.size(); ++i) {
      coefficients(i) = values(i) > 1e-13 * largest ? coefficients(i) / values(i) : 0.0;
    }
    x = eig.eigenvectors() * coefficients;
  }
  return x.allFinite();
}

/// λ = (AM⁻¹Aᵀ)⁺(b − AM⁻¹r), q̈ = M⁻¹(r + Aᵀλ) (eqs. 2.60-2.61) for any matrix types: the one
/// formula behind `constrainedMotion` and every SwitchedKernel. Returns false if the result is
/// not finite.
template <class Llt, class R, class A, class B, class Qdd, class Lambda>
bool solveConstrained(const Llt& mass, const R& rhs, const A& a, const B& b, Qdd& qdd,
                      Lambda& lambda) {
  qdd = mass.solve(rhs);
  if (a.rows() == 0) {
    lambda.resize(0);
    return true;
  }
  using MinvAt = Eigen::Matrix<double, A::ColsAtCompileTime, Eigen::Dynamic, 0,
                               A::MaxColsAtCompileTime, A::MaxRowsAtCompileTime>;
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, A::MaxRowsAtCompileTime,
                              A::MaxRowsAtCompileTime>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, A::MaxRowsAtCompileTime, 1>;
  const MinvAt minv_at = mass.solve(a.transpose());
  const Small s = a * minv_at;  // A M⁻¹ Aᵀ
  const SmallVec residual = b - a * qdd;
  SmallVec l;
  if (!solveGram(s, residual, l)) return false;
  lambda = l;
  qdd += minv_at * lambda;  // eq. 2.61
  return true;
}

/// q̇⁺ = q̇⁻ − M⁻¹Aᵀ(AM⁻¹Aᵀ)⁺A q̇⁻ (the file comment of the header); false if not finite.
template <class Llt, class A, class V>
bool impact(const Llt& mass, const A& a, V& qd) {
  if (a.rows() == 0) return true;
  using MinvAt = Eigen::Matrix<double, A::ColsAtCompileTime, Eigen::Dynamic, 0,
                               A::MaxColsAtCompileTime, A::MaxRowsAtCompileTime>;
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, A::MaxRowsAtCompileTime,
                              A::MaxRowsAtCompileTime>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, A::MaxRowsAtCompileTime, 1>;
  const MinvAt minv_at = mass.solve(a.transpose());
  const SmallVec velocity = a * qd;
  SmallVec x;
  if (!solveGram(Small(a * minv_at), velocity, x)) return false;
  qd -= minv_at * x;
  return true;
}

const char* const kRedundant = "more active constraints than coordinates: they are redundant";
const char* const kNotFinite = "the constrained motion is not finite (A M^-1 A^T, eqs. 2.60-2.61)";

}  // namespace

ConstrainedMotion constrainedMotion(const Eigen::LLT<Eigen::MatrixXd>& mass,
                                    const Eigen::VectorXd& rhs, const Eigen::MatrixXd& a,
                                    const Eigen::VectorXd& b) {
  ConstrainedMotion out;
  if (!solveConstrained(mass, rhs, a, b, out.qdd, out.lambda)) throw std::runtime_error(kNotFinite);
  return out;
}

Eigen::VectorXd inelasticImpact(const Eigen::LLT<Eigen::MatrixXd>& mass, const Eigen::MatrixXd& a,
                                const Eigen::VectorXd& qd) {
  Eigen::VectorXd out = qd;
  if (!impact(mass, a, out)) {
    throw std::runtime_error("inelasticImpact: the velocity after the impact is not finite");
  }
  return out;
}

/// The null-space widths D = n − m (free directions of a constant-row mode) that get a
/// fixed-size projected RK4: the ones the seed's platforms reach, found by logging every
/// projected step of the robots tests and of every `rapid sim` scenario, sensed and ideal
/// (2026-12-17): Switchblade (n = 4) D = 1, 2, 3; Switchbot's stand (n = 5) D = 3, 4; the 7-DOF
/// moonwalk has extra rows and never projects. Each (N, D) instantiation is a projected RK4
/// with its own LLT, tens of compile-seconds apiece: instantiating all of D = 1 … N for N = 4,
/// 5, 7 made this file take 290 CPU-s to compile; the others run with a run-time width.
template <int N>
struct FixedBasisWidths {
  using type = std::integer_sequence<int>;
};
template <>
struct FixedBasisWidths<4> {
  using type = std::integer_sequence<int, 1, 2, 3>;
};
template <>
struct FixedBasisWidths<5> {
  using type = std::integer_sequence<int, 3, 4>;
};

/// The switched system's algorithm in the algebra of its size: N coordinates at compile time
/// (Eigen::Dynamic: any size, with kMaxDof capacity). Every vector and matrix lives on the stack.
template <int N>
class SwitchedKernel {
 public:
  static constexpr int kCap = N == Eigen::Dynamic ? kMaxDof : N;
  using Vec = Eigen::Matrix<double, N, 1, 0, kCap, 1>;
  using Mat = Eigen::Matrix<double, N, N, 0, kCap, kCap>;
  /// Active rows: at most n (more are redundant).
  using Rows = Eigen::Matrix<double, Eigen::Dynamic, N, 0, kCap, kCap>;
  using RowsVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kCap, 1>;
  using Llt = Eigen::LLT<Mat>;
  /// Null-space bases of the active rows (n × (n − m)).
  using Basis = Eigen::Matrix<double, N, Eigen::Dynamic, 0, kCap, kCap>;

  explicit SwitchedKernel(const SwitchedSystem& plant)
      : p_(plant), n_(plant.system_->dof()), k_(plant.switched_.size()) {}

  void massAndBias(const Vec& q, const Vec& qd, Mat& m, Vec& f) const {
    DofMatrix mm;
    DofVector ff;
    p_.system_->massAndBias(q, qd, mm, ff);
    m = mm;
    f = ff;
  }

  static void factor(const Mat& m, Llt& llt) {
    llt.compute(m);
    if (llt.info() != Eigen::Success) throw std::runtime_error("M(q) is not positive definite");
  }

  /// [permanent; extra(q, q̇); engaged except `skip`] and b (zero but for the extra rows); returns
  /// the index of the first engaged row.
  Eigen::Index rows(const SwitchMode* modes, int skip, const Vec& q, const Vec& qd, Rows& a,
                    RowsVec& b) const {
    const Eigen::Index np = p_.permanent_.rows();
    DofMatrix ae;
    DofVector be;
    Eigen::Index ne = 0;
    if (p_.extra_.evaluate) {
      p_.extra_.evaluate(q, qd, ae, be);
      ne = ae.rows();
      if (ne > 0 && (ae.cols() != n_ || be.size() != ne)) {
        throw std::invalid_argument("SwitchedSystem: the extra constraint has the wrong size");
      }
    }
    Eigen::Index count = np + ne;
    for (std::size_t i = 0; i < k_; ++i) {
      if (modes[i].engaged && static_cast<int>(i) != skip) ++count;
    }
    if (count > n_) throw std::runtime_error(kRedundant);
    a.resize(count, n_);
    b.setZero(count);
    a.topRows(np) = p_.permanent_;
    if (ne > 0) {
      a.middleRows(np, ne) = ae;
      b.segment(np, ne) = be;
    }
    Eigen::Index r = np + ne;
    for (std::size_t i = 0; i < k_; ++i) {
      if (modes[i].engaged && static_cast<int>(i) != skip) a.row(r++) = p_.switched_[i].row;
    }
    return np + ne;
  }

  /// Q − F + external, minus the Coulomb force of every sliding stiction pair (eq. 2.34).
  void forces(const SwitchMode* modes, const Vec& q, const Vec& qd, const VectorView& u,
              const VectorView& external, const Vec& bias, Vec& rhs) const {
    DofVector q_forces;
    p_.system_->generalizedForces(q, qd, u, true, q_forces);
    rhs = q_forces - bias;
    if (external.size() > 0) rhs += external;
    for (std::size_t i = 0; i < k_; ++i) {
      const auto& c = p_.switched_[i];
      if (c.kind == SwitchKind::kStiction && !modes[i].engaged) {
        rhs -= c.friction_level(q) * modes[i].sign * c.row.transpose();
      }
    }
  }

  static void motion(const Llt& llt, const Vec& rhs, const Rows& a, const RowsVec& b, Vec& qdd,
                     RowsVec& lambda) {
    if (!solveConstrained(llt, rhs, a, b, qdd, lambda)) throw std::runtime_error(kNotFinite);
  }

  /// q̈ and λ in the modes `modes`; M and F evaluated once.
  void motion(const SwitchMode* modes, const Vec& q, const Vec& qd, const VectorView& u,
              const VectorView& external, Vec& qdd, RowsVec& lambda) const {
    Mat m;
    Vec f, rhs;
    massAndBias(q, qd, m, f);
    Llt llt;
    factor(m, llt);
    Rows a;
    RowsVec b;
    rows(modes, -1, q, qd, a, b);
    forces(modes, q, qd, u, external, f, rhs);
    motion(llt, rhs, a, b, qdd, lambda);
  }

  SwitchReport resolve(SwitchedState& s, const VectorView& u, const VectorView& external) const {
    SwitchReport rep;
    if (k_ == 0) return rep;
    std::array<bool, kMaxSwitched> released{};
    std::array<SwitchMode, kMaxSwitched> next{};
    const int max_passes = 2 * static_cast<int>(k_) + 1;
    SwitchMode* modes = s.modes.data();
    Vec q = s.q, qd = s.qd;
    Mat m;
    Vec f;
    Llt llt;
    Rows a;
    RowsVec b;
    for (int pass = 0; pass < max_passes; ++pass) {
      ++rep.passes;
      bool changed = false;
      // Engagement: gaps closing, contacts reached, sliding pairs passing through zero.
      for (std::size_t i = 0; i < k_; ++i) {
        auto& mode = modes[i];
        if (mode.engaged || released[i]) continue;
        const auto& c = p_.switched_[i];
        const double g = c.row.dot(q), v = c.row.dot(qd);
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
          const Vec d = p_.permanent_complement_ * c.row.transpose();
          const double along = c.row.dot(d);
          if (along > 0.0) q += d * ((target - g) / along);
        }
        mode.engaged = true;
        massAndBias(q, qd, m, f);
        factor(m, llt);
        rows(modes, -1, q, qd, a, b);
        const double t_before = 0.5 * qd.dot(m * qd);
        if (!impact(llt, a, qd)) {
          throw std::runtime_error("inelasticImpact: the velocity after the impact is not finite");
        }
        rep.energy_lost_j += t_before - 0.5 * qd.dot(m * qd);
        ++rep.impacts;
        ++rep.mode_changes;
        changed = true;
      }
      // Release: uncoupling by the relative acceleration of the uncoupled dynamics (2.6),
      // breakaway by the stiction force exceeding the Coulomb level (3.2.3).
      bool any_engaged = false;
      for (std::size_t i = 0; i < k_; ++i) any_engaged = any_engaged || modes[i].engaged;
      if (any_engaged) {
        massAndBias(q, qd, m, f);
        factor(m, llt);
        Vec rhs, qdd, qdd_free;
        forces(modes, q, qd, u, external, f, rhs);
        RowsVec lambda, lambda_free;
        Eigen::Index lambda_index = rows(modes, -1, q, qd, a, b);
        motion(llt, rhs, a, b, qdd, lambda);
        for (std::size_t i = 0; i < k_; ++i) next[i] = modes[i];
        for (std::size_t i = 0; i < k_; ++i) {
          if (!modes[i].engaged) continue;
          const Eigen::Index my_lambda = lambda_index++;
          const auto& c = p_.switched_[i];
          bool release = false;
          if (c.kind == SwitchKind::kStiction) {
            const double l = lambda(my_lambda);
            if (std::abs(l) > c.friction_level(q)) {
              release = true;
              next[i].sign = -signOf(l);  // slides where the holding force was pushing it
            }
          } else {
            Rows au;
            RowsVec bu;
            rows(modes, static_cast<int>(i), q, qd, au, bu);
            motion(llt, rhs, au, bu, qdd_free, lambda_free);
            const double rel_acc = c.row.dot(qdd_free);
            release =
                c.kind == SwitchKind::kContact ? rel_acc < 0.0 : signOf(rel_acc) == -modes[i].sign;
          }
          if (release) {
            next[i].engaged = false;
            released[i] = true;
            ++rep.mode_changes;
            changed = true;
          }
        }
        for (std::size_t i = 0; i < k_; ++i) modes[i] = next[i];
      }
      if (!changed) break;
    }
    s.q = q;
    s.qd = qd;
    return rep;
  }

  /// A basis S of the null space of the active rows when they are all constant (permanent and
  /// engaged switched rows, no `extra`): q̇ = S ν. False when there are extra rows or the active
  /// rows are redundant (the multipliers' path then reports it).
  bool nullBasis(const SwitchMode* modes, Basis& basis) const {
    if (p_.extra_.evaluate) return false;
    Rows a;
    RowsVec b;
    rows(modes, -1, Vec::Zero(n_), Vec::Zero(n_), a, b);
    const Eigen::Index m = a.rows();
    if (m == 0) {
      basis.setIdentity(n_, n_);
      return true;
    }
    // Runtime-size QR (once per engagement pattern, cached by the constructor): one
    // instantiation for every kernel size, not one per size.
    const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(Eigen::MatrixXd(a.transpose()));
    if (qr.rank() < m) return false;
    const Eigen::MatrixXd q_full = qr.householderQ();
    basis = q_full.rightCols(n_ - m);  // orthonormal, A S = 0
    return true;
  }

  /// q̈ = S (SᵀMS)⁻¹ Sᵀ r (eq. 2.17 with the basis of the active rows): the q̈ of `motion`
  /// (eqs. 2.60-2.61, b = 0 for constant rows) with one (n − m)-square factorisation in place of
  /// the n-square one, the n × m solve and the m-square LDLT. M and F evaluated once. `S` is
  /// n × D, D = n − m fixed where the kernel's size is (Eigen::Dynamic otherwise).
  template <class BasisD>
  void projectedMotion(const SwitchMode* modes, const BasisD& basis, const Vec& q, const Vec& qd,
                       const VectorView& u, const VectorView& external, Vec& qdd) const {
    constexpr int kD = BasisD::ColsAtCompileTime;
    using MatD = Eigen::Matrix<double, kD, kD, 0, BasisD::MaxColsAtCompileTime,
                               BasisD::MaxColsAtCompileTime>;
    using VecD = Eigen::Matrix<double, kD, 1, 0, BasisD::MaxColsAtCompileTime, 1>;
    Mat m;
    Vec f, rhs;
    massAndBias(q, qd, m, f);
    forces(modes, q, qd, u, external, f, rhs);
    const MatD mr = basis.transpose() * m * basis;
    const Eigen::LLT<MatD> llt(mr);
    if (llt.info() != Eigen::Success) throw std::runtime_error("S^T M S is not positive definite");
    const VecD rhs_r = basis.transpose() * rhs;
    qdd = basis * llt.solve(rhs_r);
  }

  /// Calls f with the basis in an n × D matrix, D = its column count fixed at compile time where
  /// (N, D) is one of `FixedBasisWidths`, and with the column count at run time otherwise (the
  /// same algorithm; only the rounding of the products can differ).
  template <class F>
  static void withFixedBasis(const Basis& basis, F&& f) {
    if constexpr (N == Eigen::Dynamic) {
      f(basis);
    } else {
      if (!callFixed(basis, typename FixedBasisWidths<N>::type{}, f)) f(basis);
    }
  }

  template <int... D, class F>
  static bool callFixed(const Basis& basis, std::integer_sequence<int, D...>, F& f) {
    return ((basis.cols() == D && (f(Eigen::Matrix<double, N, D>(basis)), true)) || ...);
  }

  /// Classical RK4 of length h on s with the accelerations `accel(q, q̇, q̈)`.
  template <class Accel>
  static void rk4(SwitchedState& s, double h, const Accel& accel) {
    const Vec q0 = s.q, v0 = s.qd;
    Vec a1, a2, a3, a4;
    accel(q0, v0, a1);
    const Vec q2 = q0 + 0.5 * h * v0, v2 = v0 + 0.5 * h * a1;
    accel(q2, v2, a2);
    const Vec q3 = q0 + 0.5 * h * v2, v3 = v0 + 0.5 * h * a2;
    accel(q3, v3, a3);
    const Vec q4 = q0 + h * v3, v4 = v0 + h * a3;
    accel(q4, v4, a4);
    s.q = q0 + h / 6.0 * (v0 + 2.0 * v2 + 2.0 * v3 + v4);
    s.qd = v0 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  }

  SwitchReport step(SwitchedState& s, const VectorView& u, const VectorView& external,
                    double h) const {
    const SwitchMode* modes = s.modes.data();
    // The mode is frozen over the step: one basis for its four stages (the pattern's, computed
    // once). The generic evaluation keeps the multipliers' solve, the cross-check of the
    // projected one.
    Basis basis;
    bool projected = false;
    if (p_.evaluation_ == SwitchedSystem::Evaluation::kFixedSize) {
      std::size_t pattern = 0;
      for (std::size_t i = 0; i < k_; ++i) pattern |= modes[i].engaged ? std::size_t{1} << i : 0;
      if (pattern < p_.mode_bases_.size()) {
        const DofMatrix& cached = p_.mode_bases_[pattern];
        projected = cached.rows() > 0;
        if (projected) basis = cached;
      } else {
        projected = nullBasis(modes, basis);
      }
    }
    if (projected) {
      withFixedBasis(basis, [&](const auto& fixed_basis) {
        rk4(s, h, [&](const Vec& q, const Vec& qd, Vec& qdd) {
          projectedMotion(modes, fixed_basis, q, qd, u, external, qdd);
        });
      });
    } else {
      RowsVec lambda;
      rk4(s, h, [&](const Vec& q, const Vec& qd, Vec& qdd) {
        motion(modes, q, qd, u, external, qdd, lambda);
      });
    }
    if (!s.q.allFinite() || !s.qd.allFinite()) {
      throw std::runtime_error("SwitchedSystem::step: the state diverged");
    }
    return resolve(s, u, external);
  }

 private:
  const SwitchedSystem& p_;
  Eigen::Index n_;
  std::size_t k_;
};

template <class F>
decltype(auto) SwitchedSystem::dispatch(F&& f) const {
  if (evaluation_ == Evaluation::kFixedSize) {
    // The seed's platforms: Switchblade, MIP (4), Switchbot's stand (5). The 7-DOF moonwalk
    // runs the run-time-size kernel: a fixed-size one made it 12 % faster but cost 108 of this
    // file's 254 compile-seconds in every build (docs/benchmarks.md, "CI passes").
    switch (system_->dof()) {
      case 4:
        return f(SwitchedKernel<4>(*this));
      case 5:
        return f(SwitchedKernel<5>(*this));
      default:
        break;
    }
  }
  return f(SwitchedKernel<Eigen::Dynamic>(*this));
}

SwitchedSystem::SwitchedSystem(const LagrangianSystem& system, Eigen::MatrixXd permanent,
                               std::vector<SwitchedConstraint> switched,
                               AccelerationConstraint extra, Evaluation evaluation)
    : system_(&system),
      permanent_(std::move(permanent)),
      switched_(std::move(switched)),
      extra_(std::move(extra)),
      evaluation_(evaluation) {
  const int n = system.dof();
  if (permanent_.size() == 0) permanent_.resize(0, n);
  if (permanent_.cols() != n) {
    throw std::invalid_argument("SwitchedSystem: permanent constraints have " +
                                std::to_string(permanent_.cols()) + " columns, expected " +
                                std::to_string(n));
  }
  if (permanent_.rows() > n) {
    throw std::invalid_argument("SwitchedSystem: " + std::to_string(permanent_.rows()) +
                                " permanent constraints on " + std::to_string(n) +
                                " coordinates are redundant");
  }
  if (switched_.size() > kMaxSwitched) {
    throw std::invalid_argument("SwitchedSystem: " + std::to_string(switched_.size()) +
                                " switched constraints, at most " + std::to_string(kMaxSwitched) +
                                " are supported");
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
  permanent_complement_ = DofMatrix::Identity(n, n);
  if (permanent_.rows() > 0) {
    const Eigen::MatrixXd& p = permanent_;
    permanent_complement_ -= p.transpose() * (p * p.transpose()).ldlt().solve(p);
  }
  if (!extra_.evaluate && switched_.size() <= kMaxCachedSwitched) {
    std::vector<SwitchMode> modes(switched_.size());
    mode_bases_.resize(std::size_t{1} << switched_.size());
    for (std::size_t pattern = 0; pattern < mode_bases_.size(); ++pattern) {
      for (std::size_t i = 0; i < modes.size(); ++i) modes[i].engaged = (pattern >> i) & 1u;
      dispatch([&](const auto& kernel) {
        typename std::decay_t<decltype(kernel)>::Basis basis;
        if (kernel.nullBasis(modes.data(), basis)) mode_bases_[pattern] = basis;
      });
    }
  }
}

void SwitchedSystem::checkState(const SwitchedState& s) const {
  system_->checkSize(s.q, "q");
  system_->checkSize(s.qd, "qd");
  if (s.modes.size() != switched_.size()) {
    throw std::invalid_argument("SwitchedSystem: the state has " + std::to_string(s.modes.size()) +
                                " modes, expected " + std::to_string(switched_.size()));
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

ConstrainedMotion SwitchedSystem::motion(const SwitchedState& s, const VectorView& q,
                                         const VectorView& qd, const VectorView& u,
                                         const VectorView& external) const {
  checkState(s);
  system_->checkSize(q, "q");
  system_->checkSize(qd, "qd");
  if (external.size() > 0) system_->checkSize(external, "external force");
  return dispatch([&](const auto& kernel) {
    using K = std::decay_t<decltype(kernel)>;
    typename K::Vec qdd;
    typename K::RowsVec lambda;
    kernel.motion(s.modes.data(), q, qd, u, external, qdd, lambda);
    return ConstrainedMotion{qdd, lambda};
  });
}

void SwitchedSystem::accelerations(const SwitchedState& s, const VectorView& q,
                                   const VectorView& qd, const VectorView& u,
                                   const VectorView& external, DofVector& qdd) const {
  checkState(s);
  system_->checkSize(q, "q");
  system_->checkSize(qd, "qd");
  if (external.size() > 0) system_->checkSize(external, "external force");
  dispatch([&](const auto& kernel) {
    using K = std::decay_t<decltype(kernel)>;
    typename K::Vec out;
    typename K::RowsVec lambda;
    kernel.motion(s.modes.data(), q, qd, u, external, out, lambda);
    qdd = out;
  });
}

Eigen::VectorXd SwitchedSystem::accelerations(const SwitchedState& s, const VectorView& q,
                                              const VectorView& qd, const VectorView& u,
                                              const VectorView& external) const {
  DofVector qdd;
  accelerations(s, q, qd, u, external, qdd);
  return qdd;
}

SwitchReport SwitchedSystem::resolve(SwitchedState& s, const VectorView& u,
                                     const VectorView& external) const {
  checkState(s);
  if (external.size() > 0) system_->checkSize(external, "external force");
  return dispatch([&](const auto& kernel) { return kernel.resolve(s, u, external); });
}

SwitchReport SwitchedSystem::step(SwitchedState& s, const VectorView& u, const VectorView& external,
                                  double h) const {
  checkState(s);
  if (external.size() > 0) system_->checkSize(external, "external force");
  return dispatch([&](const auto& kernel) { return kernel.step(s, u, external, h); });
}

double SwitchedSystem::velocityResidual(const SwitchedState& s) const {
  checkState(s);
  double sum = 0.0;
  for (Eigen::Index r = 0; r < permanent_.rows(); ++r) {
    const double v = permanent_.row(r).dot(s.qd);
    sum += v * v;
  }
  for (std::size_t i = 0; i < switched_.size(); ++i) {
    if (!s.modes[i].engaged) continue;
    const double v = switched_[i].row.dot(s.qd);
    sum += v * v;
  }
  return std::sqrt(sum);
}

}  // namespace rapid::robots
