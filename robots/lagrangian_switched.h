#pragma once
// Switched constraints on the Lagrangian engine (sections 2.4.3, 2.6 and 3.2.3): a system whose
// constraint set changes with its state. Three kinds, each one row `a` of relative coordinates:
//
// - backlash (2.6): a gap g = a·q with |g| <= δ. Uncoupled inside; it COUPLES (a·q̇ = 0 is
//   enforced) when |g| >= δ and the relative velocity a·q̇ has the sign of g, and UNCOUPLES when
//   the relative acceleration from the uncoupled dynamics has the sign opposite to g;
// - contact: a one-sided limit a·q <= limit (a tread lying on the ground): the same rules with
//   one side only;
// - stiction (3.2.3): a sliding pair with relative velocity a·q̇ and Coulomb level N(q). While
//   sliding it adds the friction force −N·s·aᵀ (s the sliding direction); it STICKS when a·q̇
//   changes sign (passes through zero) and BREAKS AWAY when the constraint force |λ| exceeds N.
//
// Coupling and sticking are inelastic collisions: q̇⁺ = q̇⁻ − M⁻¹Aᵀ(AM⁻¹Aᵀ)⁻¹A q̇⁻ (the
// generalised momentum is conserved along every direction the constraints leave free; for two
// rotors this is the seed's (J₁ω₁ + J₂ω₂)/(J₁ + J₂) of section 2.6).
//
// Modes change only at step boundaries (`resolve`), never inside a Runge-Kutta step, so the
// right-hand side is smooth while integrating. No Zeno loop: within one `resolve` a constraint
// released there is not re-engaged, so it ends after at most 2·K + 1 passes; a state sitting
// exactly on a switching surface gets one deterministic mode (ties stay as they are).
//
// Speed (issue 15): `step`, `resolve` and the allocation-free `accelerations` work in
// fixed-capacity types (M, the active rows, the factorisations and multipliers on the stack), in
// fixed-size algebra for the platforms' sizes (4, 5 and 7 coordinates) and evaluate M and F once
// per right-hand side; none touches the heap (tests/robots_alloc). When the active rows are all
// constant, `step`'s RK4 stages solve the projected system S (SᵀMS)⁻¹ Sᵀ r (eq. 2.17) with a basis
// S of those rows computed once per engagement pattern: the same q̈ as the multipliers' (eqs.
// 2.60-2.61) with one (n − m)-square factorisation. `Evaluation::kGeneric` runs the multipliers'
// algorithm in runtime-size types, the cross-check of the fixed-size, projected path.

#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "robots/lagrangian.h"

namespace rapid::robots {

/// At most this many switched constraints per system (a mode word of `runClosedLoop` has 32 bits).
inline constexpr std::size_t kMaxSwitched = 32;

template <int N>
class SwitchedKernel;

/// Accelerations and multipliers of M q̈ + F = Q + Aᵀλ with A q̈ = b.
struct ConstrainedMotion {
  Eigen::VectorXd qdd;
  Eigen::VectorXd lambda;  ///< one per row of A (generalised-force units of that row)
};

/// λ = (AM⁻¹Aᵀ)⁻¹(b − AM⁻¹r), q̈ = M⁻¹(r + Aᵀλ) with r = Q − F (eqs. 2.60-2.61; with b = 0 and
/// constant A the same q̈ as the null-space projection of eq. 2.17). A may have zero rows.
/// Redundant or all but vanishing rows (AM⁻¹Aᵀ ill-conditioned) get the Moore-Penrose solution,
/// eq. 2.60's own form. @throws std::runtime_error if the result is not finite.
ConstrainedMotion constrainedMotion(const Eigen::LLT<Eigen::MatrixXd>& mass,
                                    const Eigen::VectorXd& rhs, const Eigen::MatrixXd& a,
                                    const Eigen::VectorXd& b);

/// Inelastic impact onto A q̇ = 0 (see the file comment). Kinetic energy never increases.
Eigen::VectorXd inelasticImpact(const Eigen::LLT<Eigen::MatrixXd>& mass, const Eigen::MatrixXd& a,
                                const Eigen::VectorXd& qd);

enum class SwitchKind { kBacklash, kContact, kStiction };

struct SwitchedConstraint {
  std::string name;
  SwitchKind kind = SwitchKind::kBacklash;
  Eigen::RowVectorXd row;  ///< a (n entries): gap or relative position a·q, velocity a·q̇
  double limit = 0.0;      ///< backlash: δ (half the total gap 2δ); contact: a·q <= limit
  /// Stiction: Coulomb level N(q) > 0 (the breakaway level too: no Stribeck effect). Takes a view,
  /// so a lambda declared with `const VectorView&` is called without a copy.
  std::function<double(const VectorView& q)> friction_level;
};

/// Mode of one switched constraint.
struct SwitchMode {
  bool engaged = false;  ///< coupled / in contact / stuck
  int sign = 0;          ///< backlash: side of the gap; stiction: sliding direction when not stuck
};

struct SwitchedState {
  Eigen::VectorXd q;
  Eigen::VectorXd qd;
  std::vector<SwitchMode> modes;
};

/// What one `resolve` did.
struct SwitchReport {
  int mode_changes = 0;
  int impacts = 0;
  int passes = 0;
  double energy_lost_j = 0.0;  ///< kinetic energy taken by the impacts
};

class SwitchedSystem {
 public:
  /// kFixedSize: fixed-size algebra where the system has 4, 5 or 7 coordinates, fixed-capacity
  /// runtime-size algebra otherwise. kGeneric: runtime-size algebra always (cross-checks).
  enum class Evaluation { kFixedSize, kGeneric };

  /// `permanent` rows hold always (constant A q̇ = 0, e.g. no-slip); `extra`, if set, adds
  /// q-dependent acceleration constraints A(q, q̇) q̈ = b (Udwadia-Kalaba, eq. 2.61) whose A is also
  /// their velocity Jacobian. The system must outlive this object.
  /// @throws std::invalid_argument on sizes, more than kMaxSwitched switched constraints or a
  /// stiction entry without a friction level.
  SwitchedSystem(const LagrangianSystem& system, Eigen::MatrixXd permanent,
                 std::vector<SwitchedConstraint> switched, AccelerationConstraint extra = {},
                 Evaluation evaluation = Evaluation::kFixedSize);

  [[nodiscard]] const LagrangianSystem& system() const { return *system_; }
  [[nodiscard]] const std::vector<SwitchedConstraint>& switched() const { return switched_; }
  [[nodiscard]] const Eigen::MatrixXd& permanent() const { return permanent_; }
  [[nodiscard]] const AccelerationConstraint& extra() const { return extra_; }
  [[nodiscard]] Evaluation evaluation() const { return evaluation_; }

  /// A state at rest in q with every contact/stiction engaged when `engage_all`.
  [[nodiscard]] SwitchedState restState(const Eigen::VectorXd& q, bool engage_all) const;

  /// q̈ in the state's current mode for duty u (saturated) and extra generalised forces
  /// `external` (n entries or empty). M and F are evaluated once.
  [[nodiscard]] Eigen::VectorXd accelerations(const SwitchedState& s, const VectorView& q,
                                              const VectorView& qd, const VectorView& u,
                                              const VectorView& external) const;
  /// The same into `qdd`, without a heap allocation.
  void accelerations(const SwitchedState& s, const VectorView& q, const VectorView& qd,
                     const VectorView& u, const VectorView& external, DofVector& qdd) const;
  /// Full motion (q̈ and the multipliers of the permanent, extra and engaged rows, in that order).
  [[nodiscard]] ConstrainedMotion motion(const SwitchedState& s, const VectorView& q,
                                         const VectorView& qd, const VectorView& u,
                                         const VectorView& external) const;

  /// Applies the switching rules at a step boundary (impacts and position resets included).
  /// No heap allocation.
  SwitchReport resolve(SwitchedState& s, const VectorView& u, const VectorView& external) const;

  /// One classical RK4 step of length h with the mode frozen, then `resolve`. No heap allocation.
  SwitchReport step(SwitchedState& s, const VectorView& u, const VectorView& external,
                    double h) const;

  /// Residual of the permanent and engaged constant rows at velocity level, |A q̇|.
  [[nodiscard]] double velocityResidual(const SwitchedState& s) const;

 private:
  template <int N>
  friend class SwitchedKernel;
  /// Calls f(kernel) with the kernel of this system's size (fixed for 4 and 5 coordinates).
  template <class F>
  decltype(auto) dispatch(F&& f) const;
  void checkState(const SwitchedState& s) const;

  const LagrangianSystem* system_;
  Eigen::MatrixXd permanent_;
  std::vector<SwitchedConstraint> switched_;
  AccelerationConstraint extra_;
  Evaluation evaluation_;
  /// Projector onto the complement of the permanent rows' span, I − Pᵀ(PPᵀ)⁻¹P (identity without
  /// permanent rows): a gap reset moves along the permanent constraints only.
  DofMatrix permanent_complement_;
  /// For the projected RK4 stages of `step`: a null-space basis of the active constant rows per
  /// engagement pattern (index bit i: switched constraint i engaged), computed once; 0 × 0 where
  /// the rows are redundant. Empty with `extra` rows or more than kMaxCachedSwitched switched
  /// constraints (`step` then computes the basis per step).
  static constexpr std::size_t kMaxCachedSwitched = 4;
  std::vector<DofMatrix> mode_bases_;
};

}  // namespace rapid::robots
