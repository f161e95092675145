#pragma once
// The Lagrangian engine of section 2.2: a planar multibody system declared by geometry, not by
// hand-derived equations. The caller gives the generalised coordinates' count, each body's mass
// and inertia, and ONE generic function from q to every body's centre-of-mass position and
// orientation; the engine derives M(q), F(q, q̇) (eq. 2.13 in the form M q̈ + F = Q) and q̈ exactly.
//
// Exactness: derivatives of the geometry come from forward-mode automatic differentiation
// (Eigen's unsupported AutoDiff). One pass of the geometry on a nested dual number gives every
// body's Jacobian J_i (the outer level carries all n directions) and J̇_i q̇ (the inner level
// carries the direction q̇: Σ_j q̇_j ∂(∂p/∂q_j)/∂s = q̇ᵀ(∂²p/∂q²)q̇ = d²/ds² p(q + s q̇)). For a
// rigid body T = ½(m|J q̇|² + I(j q̇)²); Euler-Lagrange then gives M = Σ mJᵀJ + I jᵀj and
// F = Σ mJᵀ(J̇q̇) + I jᵀ(j̇q̇) + ∂V/∂q with V = Σ m g y (the symmetric-Hessian identity
// ∂(Jq̇)/∂q = J̇ makes the ½q̇ᵀ∂M/∂q q̇ term fold into the first one). No finite differences.
//
// Speed: a system has at most kMaxDof coordinates and kMaxBodies bodies, so every vector and
// matrix of an evaluation (the dual numbers included) lives on the stack: M, F and the
// constrained accelerations are computed without a heap allocation when the geometry returns a
// std::array (a std::vector works too, at the cost of its own allocation), and the right-hand
// side of a simulation evaluates the geometry once.
//
// Planar only: every platform of the seed is modelled in the sagittal plane (chapter 2).

#include <array>
#include <cstddef>
#include <functional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>

#include "robots/motor_model.h"

namespace rapid::robots {

/// Capacity of a system: the seed's largest platform (Switchbot with both legs, section 2.4.4)
/// has 7 generalised coordinates and 7 bodies; the limits leave room and keep an evaluation's
/// dual numbers to a few kilobytes of stack.
inline constexpr int kMaxDof = 12;
inline constexpr std::size_t kMaxBodies = 16;

/// The geometry's argument: at most kMaxDof entries, stored inline (no heap).
template <class S>
using VecX = Eigen::Matrix<S, Eigen::Dynamic, 1, 0, kMaxDof, 1>;
/// Vectors and matrices of a system's size, stored inline (no heap).
using DofVector = VecX<double>;
using DofMatrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxDof, kMaxDof>;

/// One-direction dual number (first derivatives) and its nested form (second derivatives).
using Dual1 = Eigen::AutoDiffScalar<Eigen::Matrix<double, 1, 1>>;
using Dual2 = Eigen::AutoDiffScalar<Eigen::Matrix<Dual1, 1, 1>>;
/// Outer level: the n directions e_j (the Jacobian); inner level: the direction q̇. One pass of
/// the geometry gives p, J q̇, J and J̇ q̇ (see the file comment).
using DualJ = Eigen::AutoDiffScalar<VecX<Dual1>>;

/// Centre of mass (m) and orientation (rad, CCW) of a body in the inertial plane; y is up.
template <class S>
struct PlanarPose {
  S x_m{};
  S y_m{};
  S angle_rad{};
};

/// The poses of a system's bodies at one q, stored inline (no heap).
template <class S>
struct PoseList {
  std::array<PlanarPose<S>, kMaxBodies> pose{};
  std::size_t count = 0;
};

/// A body of the system. A "body" with zero mass and an `angle` that is a relative angle (e.g.
/// γ − θ for a geared rotor, T_M of section 2.3) models reflected motor inertia.
struct BodySpec {
  std::string name;
  double mass_kg = 0.0;
  double inertia_kgm2 = 0.0;  ///< about the centre of mass, normal to the plane
};

/// A motor acting on the system: τ enters the generalised forces through one column of B
/// (eq. 2.18) and its back-EMF acts on the relative speed ω = relative_velocity · q̇ (eq. 2.19).
struct MotorCoupling {
  MotorModel motor;
  Eigen::VectorXd input_column;          ///< B's column for this motor (n entries)
  Eigen::RowVectorXd relative_velocity;  ///< ω = this · q̇ (n entries)
};

/// The number of generalised coordinates known at compile time (see LagrangianSystem).
template <int N>
struct Dof {
  static_assert(N >= 1 && N <= kMaxDof, "Dof<N>: N must be in [1, kMaxDof]");
};

/// Read-only views of vectors (a VectorXd, a DofVector, a fixed-size vector: no copy).
using VectorView = Eigen::Ref<const Eigen::VectorXd>;

class LagrangianSystem {
 public:
  /// `geometry` must be callable as `geometry(const VecX<S>& q)` for S = double, DualJ and Dual2
  /// (write it as a generic lambda using `using std::sin;`), and must return one pose per entry
  /// of `bodies` as a `std::array<PlanarPose<S>, N>` (allocation-free) or a
  /// `std::vector<PlanarPose<S>>`.
  /// @throws std::invalid_argument if dof is outside [1, kMaxDof], bodies is empty or has more
  /// than kMaxBodies entries, or a mass/inertia is negative.
  template <class Geometry>
  LagrangianSystem(int dof, std::vector<BodySpec> bodies, const Geometry& geometry,
                   double gravity_mps2 = 9.81)
      : LagrangianSystem(dof, std::move(bodies), gravity_mps2, poseFunction<double>(geometry),
                         poseFunction<DualJ>(geometry), poseFunction<Dual2>(geometry)) {}
  /// The same with the number of coordinates known at compile time: M and F are then evaluated
  /// by a kernel compiled for this geometry (fixed-size dual numbers and matrices, the geometry
  /// called directly), the fastest form for simulation. Same algorithm, same results to rounding.
  template <int N, class Geometry>
  LagrangianSystem(Dof<N> /*dof*/, std::vector<BodySpec> bodies, const Geometry& geometry,
                   double gravity_mps2 = 9.81)
      : LagrangianSystem(N, std::move(bodies), geometry, gravity_mps2) {
    compiled_ = compileMassAndBias<N>(geometry);
  }

  [[nodiscard]] int dof() const { return dof_; }
  /// True if declared with Dof<N>: M and F come from the kernel compiled for the geometry.
  [[nodiscard]] bool compiled() const { return static_cast<bool>(compiled_); }
  /// A copy evaluated by the generic runtime-size pass (same geometry, bodies, motors and
  /// dissipation), for cross-checks of the compiled kernel and the fixed-size paths built on it.
  [[nodiscard]] LagrangianSystem genericEvaluation() const {
    LagrangianSystem copy = *this;
    copy.compiled_ = {};
    return copy;
  }
  [[nodiscard]] int inputCount() const { return static_cast<int>(motors_.size()); }
  [[nodiscard]] const std::vector<BodySpec>& bodies() const { return bodies_; }
  [[nodiscard]] double gravity() const { return gravity_mps2_; }

  /// Adds a motor (one input u_k ∈ [−1, 1]). @throws std::invalid_argument on wrong sizes.
  void addMotor(MotorCoupling coupling);
  [[nodiscard]] const std::vector<MotorCoupling>& motors() const { return motors_; }
  /// B (n × n_u), eq. 2.18.
  [[nodiscard]] Eigen::MatrixXd inputMatrix() const;
  /// Σ (n_u × n_u diagonal of stall torques), eq. 2.19.
  [[nodiscard]] Eigen::MatrixXd stallTorqueMatrix() const;
  /// ∂τ/∂q̇ of the linear motor torques: −diag(ζ + b)·C (n_u × n).
  [[nodiscard]] Eigen::MatrixXd motorDampingJacobian() const;

  /// Extra generalised forces, e.g. δP/δq̇ of a power dissipation function (eqs. 2.32-2.34).
  /// They enter the plant but not the linearisation (the seed too drops them, eq. 3.9). The
  /// function returns a VectorXd, so a system with one allocates once per evaluation.
  using ForceFunction =
      std::function<Eigen::VectorXd(const Eigen::VectorXd& q, const Eigen::VectorXd& qd)>;
  void setDissipation(ForceFunction dissipation) { dissipation_ = std::move(dissipation); }

  [[nodiscard]] std::vector<PlanarPose<double>> poses(const Eigen::VectorXd& q) const;
  /// M(q), symmetric positive (semi)definite, eq. 2.13.
  [[nodiscard]] Eigen::MatrixXd massMatrix(const Eigen::VectorXd& q) const;
  /// F(q, q̇): velocity-product terms plus ∂V/∂q, so M q̈ + F = Q.
  [[nodiscard]] Eigen::VectorXd biasForces(const Eigen::VectorXd& q,
                                           const Eigen::VectorXd& qd) const;
  /// M(q) and F(q, q̇) from ONE pass over the geometry (see the file comment), for simulation
  /// right-hand sides that need both. No heap allocation.
  void massAndBias(const VectorView& q, const VectorView& qd, DofMatrix& m, DofVector& f) const;
  /// The same into dynamic-size matrices (resized only if needed).
  void massAndBias(const VectorView& q, const VectorView& qd, Eigen::MatrixXd& m,
                   Eigen::VectorXd& f) const;
  /// ∂V/∂q.
  [[nodiscard]] Eigen::VectorXd gravityForces(const Eigen::VectorXd& q) const;
  /// ∂²V/∂q², exact (nested duals, polarisation of directional second derivatives).
  [[nodiscard]] Eigen::MatrixXd potentialHessian(const Eigen::VectorXd& q) const;
  [[nodiscard]] double kineticEnergy(const Eigen::VectorXd& q, const Eigen::VectorXd& qd) const;
  [[nodiscard]] double potentialEnergy(const Eigen::VectorXd& q) const;

  /// Motor torques τ_k(u_k, ω_k); `with_coulomb` adds the motors' Coulomb friction.
  [[nodiscard]] Eigen::VectorXd motorTorques(const Eigen::VectorXd& qd, const Eigen::VectorXd& u,
                                             bool with_coulomb = true) const;
  /// Q = B τ + dissipation (eq. 2.36).
  [[nodiscard]] Eigen::VectorXd generalizedForces(const Eigen::VectorXd& q,
                                                  const Eigen::VectorXd& qd,
                                                  const Eigen::VectorXd& u,
                                                  bool with_coulomb = true) const;
  /// The same into `out` (n entries), without a heap allocation unless a dissipation function
  /// is set. @throws std::invalid_argument if u has the wrong size.
  void generalizedForces(const VectorView& q, const VectorView& qd, const VectorView& u,
                         bool with_coulomb, DofVector& out) const;
  /// Unconstrained q̈ = M⁻¹(Q − F). @throws std::runtime_error if M is not positive definite.
  [[nodiscard]] Eigen::VectorXd accelerations(const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                              const Eigen::VectorXd& u) const;

  /// Checks sizes of q (and q̇); "q has 3 entries, expected 4".
  void checkSize(const VectorView& v, const char* what) const;

 private:
  template <class S>
  using PoseFunction = std::function<void(const VecX<S>&, PoseList<S>&)>;

  /// Wraps the user's geometry for one scalar type: its poses copied into a PoseList.
  template <class S, class Geometry>
  static PoseFunction<S> poseFunction(const Geometry& geometry) {
    return [geometry](const VecX<S>& q, PoseList<S>& out) {
      const auto poses = geometry(q);
      if (poses.size() > kMaxBodies) {
        throw std::invalid_argument("LagrangianSystem: the geometry returns " +
                                    std::to_string(poses.size()) + " poses, at most " +
                                    std::to_string(kMaxBodies) + " are supported");
      }
      out.count = poses.size();
      for (std::size_t b = 0; b < out.count; ++b) out.pose[b] = poses[b];
    };
  }

  LagrangianSystem(int dof, std::vector<BodySpec> bodies, double gravity_mps2,
                   PoseFunction<double> g0, PoseFunction<DualJ> gj, PoseFunction<Dual2> g2);

  /// Seeds q_i + s q̇_i on the inner level and e_i on the outer one (file comment).
  template <class D, class QJ>
  static void seedDuals(const VectorView& q, const VectorView& qd, QJ& qj) {
    for (Eigen::Index i = 0; i < q.size(); ++i) {
      qj(i).value() = Dual1(q(i), Eigen::Matrix<double, 1, 1>(qd(i)));
      qj(i).derivatives().setZero(q.size());
      qj(i).derivatives()(i) = Dual1(1.0);
    }
  }

  /// M = Σ mJ_xyᵀJ_xy + I jᵀj and F = Σ mJ_xyᵀ(J̇q̇)_xy + I jᵀ(j̇q̇) + m g ∂y/∂q (eq. 2.13) from the
  /// poses of one seeded pass; shared by the runtime-size and the compiled evaluation.
  template <class S, class M, class F>
  static void accumulateMassAndBias(const PlanarPose<S>* poses, const std::vector<BodySpec>& bodies,
                                    double gravity_mps2, const VectorView& qd, M& m, F& f) {
    const Eigen::Index n = qd.size();
    m.setZero(n, n);
    f.setZero(n);
    Eigen::Matrix<double, 3, M::ColsAtCompileTime, 0, 3, M::MaxColsAtCompileTime> j(3, n);
    Eigen::Vector3d jdot_qd;
    for (std::size_t b = 0; b < bodies.size(); ++b) {
      const S* c[3] = {&poses[b].x_m, &poses[b].y_m, &poses[b].angle_rad};
      for (int r = 0; r < 3; ++r) {
        const auto& d = c[r]->derivatives();  // empty for a constant of a runtime-size pass
        jdot_qd(r) = 0.0;
        for (Eigen::Index k = 0; k < n; ++k) {
          j(r, k) = k < d.size() ? d(k).value() : 0.0;
          // Σ_k q̇_k d/ds ∂p/∂q_k = q̇ᵀ(∂²p/∂q²)q̇ = J̇q̇
          if (k < d.size()) jdot_qd(r) += qd(k) * d(k).derivatives()(0);
        }
      }
      const double mass = bodies[b].mass_kg, inertia = bodies[b].inertia_kgm2;
      for (Eigen::Index col = 0; col < n; ++col) {
        const double wx = mass * j(0, col), wy = mass * j(1, col), wa = inertia * j(2, col);
        for (Eigen::Index row = col; row < n; ++row) {
          m(row, col) += wx * j(0, row) + wy * j(1, row) + wa * j(2, row);
        }
        f(col) += wx * jdot_qd(0) + wy * (jdot_qd(1) + gravity_mps2) + wa * jdot_qd(2);
      }
    }
    for (Eigen::Index col = 0; col < n; ++col) {
      for (Eigen::Index row = col + 1; row < n; ++row) m(col, row) = m(row, col);
    }
  }

  using CompiledMassAndBias =
      std::function<void(const VectorView& q, const VectorView& qd, DofMatrix& m, DofVector& f)>;
  template <int N, class Geometry>
  CompiledMassAndBias compileMassAndBias(const Geometry& geometry) const {
    return [geometry, bodies = bodies_, g = gravity_mps2_](
               const VectorView& q, const VectorView& qd, DofMatrix& m, DofVector& f) {
      using D = Eigen::AutoDiffScalar<Eigen::Matrix<Dual1, N, 1>>;
      Eigen::Matrix<D, N, 1> qj;
      seedDuals<D>(q, qd, qj);
      const auto poses = geometry(qj);
      Eigen::Matrix<double, N, N> mf;
      Eigen::Matrix<double, N, 1> ff;
      accumulateMassAndBias(poses.data(), bodies, g, qd, mf, ff);
      m = mf;
      f = ff;
    };
  }

  /// Value, first and second derivative of every pose along q + s·v at s = 0.
  [[nodiscard]] std::vector<Eigen::Matrix3d> directional(const Eigen::VectorXd& q,
                                                         const Eigen::VectorXd& v) const;

  int dof_;
  std::vector<BodySpec> bodies_;
  double gravity_mps2_;
  PoseFunction<double> geometry_d_;
  PoseFunction<DualJ> geometry_j_;
  PoseFunction<Dual2> geometry_2_;
  CompiledMassAndBias compiled_;  ///< set by the Dof<N> constructor
  std::vector<MotorCoupling> motors_;
  ForceFunction dissipation_;
};

/// Constraints A q̇ = 0 with constant A (eq. 2.14), applied by projection on an orthonormal basis
/// S of the null space of A (eqs. 2.16-2.19): q̈ = S[SᵀMS]⁻¹Sᵀ(Q − F).
class NullSpaceConstraint {
 public:
  /// @throws std::invalid_argument if A is empty or has full column rank (nothing can move).
  explicit NullSpaceConstraint(Eigen::MatrixXd a);
  [[nodiscard]] const Eigen::MatrixXd& constraintMatrix() const { return a_; }
  /// S: orthonormal columns spanning null(A), from a complete orthogonal decomposition.
  [[nodiscard]] const Eigen::MatrixXd& basis() const { return s_; }
  [[nodiscard]] Eigen::VectorXd accelerations(const LagrangianSystem& system,
                                              const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                              const Eigen::VectorXd& u) const;

 private:
  Eigen::MatrixXd a_;
  Eigen::MatrixXd s_;
};

/// Constraints in acceleration form A(q, q̇) q̈ = b(q, q̇), applied with the Udwadia-Kalaba
/// equation (eq. 2.61): q̈ = M⁻¹{Q − F + Aᵀ(AM⁻¹Aᵀ)⁻¹[b − AM⁻¹(Q − F)]}. Handles q-dependent and
/// nonholonomic constraints; holonomic ones must be differentiated twice by the caller.
/// `evaluate` fills A (m × n) and b (m entries) at (q, q̇); both are stored inline (m <= kMaxDof
/// rows), so a simulation right-hand side that evaluates the constraint does not touch the heap.
struct AccelerationConstraint {
  std::function<void(const VectorView& q, const VectorView& qd, DofMatrix& a, DofVector& b)>
      evaluate;
};

/// @throws std::runtime_error if AM⁻¹Aᵀ is singular (redundant constraints).
Eigen::VectorXd udwadiaKalabaAccelerations(const LagrangianSystem& system,
                                           const AccelerationConstraint& constraint,
                                           const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                           const Eigen::VectorXd& u);

/// A linear model ẋ = A x + B u about an equilibrium.
struct Linearization {
  Eigen::MatrixXd a;
  Eigen::MatrixXd b;
};

/// The equilibrium input and how well it holds (residual of Sᵀ(BΣu* − ∂V/∂q) = 0, N·m).
struct Equilibrium {
  Eigen::VectorXd u;
  double residual = 0.0;
};

/// A constantly constrained system in reduced coordinates q_r (a subset of q, e.g. (φ, θ) for the
/// MIP, section 3.1): q = q₀ + T(q_r − q_r₀), q̇ = T q̇_r with T = S·S_r⁻¹ (S_r the rows of S for
/// q_r). State x = (q_r, q̇_r).
class ReducedSystem {
 public:
  /// q₀ is any configuration on the constraint manifold (A q = A q₀ defines it).
  /// @throws std::invalid_argument if the chosen rows of S are not invertible.
  ReducedSystem(const LagrangianSystem& system, NullSpaceConstraint constraint,
                std::vector<int> reduced_indices, Eigen::VectorXd q0);

  [[nodiscard]] int reducedDof() const { return static_cast<int>(indices_.size()); }
  [[nodiscard]] const LagrangianSystem& system() const { return *system_; }
  [[nodiscard]] const NullSpaceConstraint& constraint() const { return constraint_; }
  [[nodiscard]] const DofMatrix& velocityMap() const { return t_; }  ///< T
  [[nodiscard]] Eigen::VectorXd fullPositions(const Eigen::VectorXd& qr) const;
  [[nodiscard]] Eigen::VectorXd fullVelocities(const Eigen::VectorXd& qrd) const;
  /// ẋ for x = (q_r, q̇_r) and duty u (saturated): q̈_r = S_r[SᵀMS]⁻¹Sᵀ(Q − F) (eq. 2.19).
  /// `external` adds generalised forces (length n), e.g. a push.
  [[nodiscard]] Eigen::VectorXd stateDerivative(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                                const Eigen::VectorXd* external = nullptr,
                                                bool with_coulomb = true) const;
  /// The same into `xd` (2·n_r entries) without a heap allocation; `external` empty for none.
  /// This is the simulation right-hand side: the geometry is evaluated once.
  void stateDerivative(const VectorView& x, const VectorView& u, const VectorView& external,
                       bool with_coulomb, Eigen::Ref<Eigen::VectorXd> xd) const;
  /// Mass matrix in reduced coordinates, TᵀMT.
  [[nodiscard]] Eigen::MatrixXd reducedMassMatrix(const Eigen::VectorXd& qr) const;
  /// u* holding q_r at rest: least squares of Sᵀ(BΣu − ∂V/∂q) = 0 (cf. eqs. 3.3-3.6).
  [[nodiscard]] Equilibrium equilibriumInput(const Eigen::VectorXd& qr) const;
  /// Exact linearisation about (q_r*, q̇_r = 0, u*) where Sᵀ(Q − F) = 0: the terms ∂M/∂q·q̈* and
  /// ∂F/∂q̇ vanish, leaving A = [0 I; P(−∂²V/∂q²)T, P·B·∂τ/∂q̇·T], B = [0; P·B·Σ] with
  /// P = S_r[SᵀMS]⁻¹Sᵀ. Coulomb and dissipation terms are left out (eq. 3.9).
  /// @throws std::invalid_argument if (q_r*, u*) is not an equilibrium to 1e-8 N·m.
  [[nodiscard]] Linearization linearize(const Eigen::VectorXd& qr, const Eigen::VectorXd& u) const;

 private:
  /// stateDerivative in fixed-size types for n = N, n_r = NR (Eigen::Dynamic: any size).
  template <int N, int NR>
  void stateDerivativeSized(const VectorView& x, const VectorView& u, const VectorView& external,
                            bool with_coulomb, Eigen::Ref<Eigen::VectorXd> xd) const;

  const LagrangianSystem* system_;
  NullSpaceConstraint constraint_;
  std::vector<int> indices_;
  DofVector q0_;
  DofVector qr0_;
  DofMatrix t_;
};

}  // namespace rapid::robots
