#pragma once
// The Lagrangian engine of section 2.2: a planar multibody system declared by geometry, not by
// hand-derived equations. The caller gives the generalised coordinates' count, each body's mass
// and inertia, and ONE generic function from q to every body's centre-of-mass position and
// orientation; the engine derives M(q), F(q, q̇) (eq. 2.13 in the form M q̈ + F = Q) and q̈ exactly.
//
// Exactness: derivatives of the geometry come from forward-mode automatic differentiation
// (Eigen's unsupported AutoDiff): first derivatives (Jacobians J_i) with a one-direction dual
// number, the second directional derivative J̇_i q̇ = d²/ds² p_i(q + s q̇) with a nested one. For a
// rigid body T = ½(m|J q̇|² + I(j q̇)²); Euler-Lagrange then gives M = Σ mJᵀJ + I jᵀj and
// F = Σ mJᵀ(J̇q̇) + I jᵀ(j̇q̇) + ∂V/∂q with V = Σ m g y (the symmetric-Hessian identity
// ∂(Jq̇)/∂q = J̇ makes the ½q̇ᵀ∂M/∂q q̇ term fold into the first one). No finite differences.
//
// Planar only: every platform of the seed is modelled in the sagittal plane (chapter 2).

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>

#include "robots/motor_model.h"

namespace rapid::robots {

template <class S>
using VecX = Eigen::Matrix<S, Eigen::Dynamic, 1>;

/// One-direction dual number (first derivatives) and its nested form (second derivatives).
using Dual1 = Eigen::AutoDiffScalar<Eigen::Matrix<double, 1, 1>>;
using Dual2 = Eigen::AutoDiffScalar<Eigen::Matrix<Dual1, 1, 1>>;

/// Centre of mass (m) and orientation (rad, CCW) of a body in the inertial plane; y is up.
template <class S>
struct PlanarPose {
  S x_m{};
  S y_m{};
  S angle_rad{};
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

class LagrangianSystem {
 public:
  /// `geometry` must be callable as `std::vector<PlanarPose<S>> geometry(const VecX<S>& q)` for
  /// S = double, Dual1 and Dual2 (write it as a generic lambda using `using std::sin;`), and must
  /// return one pose per entry of `bodies`.
  /// @throws std::invalid_argument if dof < 1, bodies is empty or a mass/inertia is negative.
  template <class Geometry>
  LagrangianSystem(int dof, std::vector<BodySpec> bodies, const Geometry& geometry,
                   double gravity_mps2 = 9.81)
      : LagrangianSystem(
            dof, std::move(bodies), gravity_mps2,
            [geometry](const VecX<double>& q) { return geometry(q); },
            [geometry](const VecX<Dual1>& q) { return geometry(q); },
            [geometry](const VecX<Dual2>& q) { return geometry(q); }) {}

  [[nodiscard]] int dof() const { return dof_; }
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
  /// They enter the plant but not the linearisation (the seed too drops them, eq. 3.9).
  using ForceFunction =
      std::function<Eigen::VectorXd(const Eigen::VectorXd& q, const Eigen::VectorXd& qd)>;
  void setDissipation(ForceFunction dissipation) { dissipation_ = std::move(dissipation); }

  [[nodiscard]] std::vector<PlanarPose<double>> poses(const Eigen::VectorXd& q) const;
  /// M(q), symmetric positive (semi)definite, eq. 2.13.
  [[nodiscard]] Eigen::MatrixXd massMatrix(const Eigen::VectorXd& q) const;
  /// F(q, q̇): velocity-product terms plus ∂V/∂q, so M q̈ + F = Q.
  [[nodiscard]] Eigen::VectorXd biasForces(const Eigen::VectorXd& q,
                                           const Eigen::VectorXd& qd) const;
  /// M(q) and F(q, q̇) from ONE pass over the geometry's derivatives (the Jacobians are shared),
  /// for simulation right-hand sides that need both. Resizes `m` and `f` only if needed.
  void massAndBias(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, Eigen::MatrixXd& m,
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
  /// Unconstrained q̈ = M⁻¹(Q − F). @throws std::runtime_error if M is not positive definite.
  [[nodiscard]] Eigen::VectorXd accelerations(const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                                              const Eigen::VectorXd& u) const;

  /// Checks sizes of q (and q̇); "q has 3 entries, expected 4".
  void checkSize(const Eigen::VectorXd& v, const char* what) const;

 private:
  using GeometryD = std::function<std::vector<PlanarPose<double>>(const VecX<double>&)>;
  using Geometry1 = std::function<std::vector<PlanarPose<Dual1>>(const VecX<Dual1>&)>;
  using Geometry2 = std::function<std::vector<PlanarPose<Dual2>>(const VecX<Dual2>&)>;
  LagrangianSystem(int dof, std::vector<BodySpec> bodies, double gravity_mps2, GeometryD g0,
                   Geometry1 g1, Geometry2 g2);

  struct Kinematics {
    std::vector<Eigen::Matrix3Xd> jacobians;  ///< rows: x, y, angle; columns: q
  };
  [[nodiscard]] Kinematics jacobians(const Eigen::VectorXd& q) const;
  /// Value, first and second derivative of every pose along q + s·v at s = 0.
  [[nodiscard]] std::vector<Eigen::Matrix3d> directional(const Eigen::VectorXd& q,
                                                         const Eigen::VectorXd& v) const;

  int dof_;
  std::vector<BodySpec> bodies_;
  double gravity_mps2_;
  GeometryD geometry_d_;
  Geometry1 geometry_1_;
  Geometry2 geometry_2_;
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
struct AccelerationConstraint {
  std::function<void(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, Eigen::MatrixXd& a,
                     Eigen::VectorXd& b)>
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
  [[nodiscard]] const Eigen::MatrixXd& velocityMap() const { return t_; }  ///< T
  [[nodiscard]] Eigen::VectorXd fullPositions(const Eigen::VectorXd& qr) const;
  [[nodiscard]] Eigen::VectorXd fullVelocities(const Eigen::VectorXd& qrd) const;
  /// ẋ for x = (q_r, q̇_r) and duty u (saturated): q̈_r = S_r[SᵀMS]⁻¹Sᵀ(Q − F) (eq. 2.19).
  /// `external` adds generalised forces (length n), e.g. a push.
  [[nodiscard]] Eigen::VectorXd stateDerivative(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                                const Eigen::VectorXd* external = nullptr,
                                                bool with_coulomb = true) const;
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
  const LagrangianSystem* system_;
  NullSpaceConstraint constraint_;
  std::vector<int> indices_;
  Eigen::VectorXd q0_;
  Eigen::VectorXd qr0_;
  Eigen::MatrixXd t_;
};

}  // namespace rapid::robots
