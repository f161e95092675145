#pragma once
// Switchbot (sections 2.4.4, 3.2.4): the anthropomorphic Switchblade with pulleys (treads), lower
// legs, upper legs and an upper body. Two planar models on the Lagrangian engine:
//
// - 4-DOF: q = (x, φ, α, γ, θ), right and left legs together (per-side masses and inertias
//   doubled, as the seed's energies are written; motors 2σ, 2ζ, eq. 2.45), no slip x + rφ = 0;
//   the lower leg lying on the ground (α = π/2, kneeling) is a one-sided contact;
// - 7-DOF: q = (φ_R, φ_L, α_R, α_L, γ_R, γ_L, θ), x ≜ −rφ_R, the left pulley held on the ground
//   without slip by Udwadia-Kalaba constraints (eqs. 2.55-2.61).
//
// Angles CCW from vertical; each link's far end at L(−sin β, cos β) from its near end.
// The pulley motors drive φ with their reaction out of plane (B of eq. 2.43) but their back-EMF
// acts on φ̇ − α̇ (Z of eq. 2.45), as printed.

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "robots/control.h"
#include "robots/lagrangian.h"
#include "robots/lagrangian_switched.h"
#include "robots/switchblade.h"

namespace rapid::robots {

/// The seed's symbols: per-side m_P, m_L, m_U, J_P, J_L, J_U; whole-body m_B, J_B; per-motor σ, ζ.
struct SwitchbotParameters {
  std::string name;
  double m_P = 0.0, m_L = 0.0, m_U = 0.0, m_B = 0.0;  ///< kg
  double J_P = 0.0, J_L = 0.0, J_U = 0.0, J_B = 0.0;  ///< kg·m² about each centre of mass
  double L_L = 0.0;  ///< pulley axle to lower-leg centre of mass (m)
  double L_K = 0.0;  ///< pulley axle to knee (m)
  double L_U = 0.0;  ///< knee to upper-leg centre of mass (m)
  double L_H = 0.0;  ///< knee to hip (m)
  double L_B = 0.0;  ///< hip to body centre of mass (m)
  double r = 0.0;    ///< pulley radius incl. tread (m)
  double g = 9.81;
  double sigma_P = 0.0, zeta_P = 0.0, sigma_K = 0.0, zeta_K = 0.0, sigma_H = 0.0, zeta_H = 0.0;

  /// @throws std::invalid_argument naming the first out-of-range field.
  void validate() const;
};

/// The 4-DOF model; `half` = one side with half the body (the decentralized moonwalk design of
/// section 3.2.4: per-side masses and motors once, m_B/2, J_B/2).
class Switchbot4Model {
 public:
  Switchbot4Model(SwitchbotParameters p, bool half = false);
  Switchbot4Model(const Switchbot4Model&) = delete;
  Switchbot4Model& operator=(const Switchbot4Model&) = delete;

  [[nodiscard]] const SwitchbotParameters& parameters() const { return p_; }
  [[nodiscard]] const LagrangianSystem& system() const { return *system_; }
  [[nodiscard]] const ReducedSystem& reduced() const { return *reduced_; }
  /// No slip always; the kneeling contact α <= π/2 switched.
  [[nodiscard]] const SwitchedSystem& plant() const { return *plant_; }
  /// q from q_r = (φ, α, γ, θ).
  [[nodiscard]] Eigen::VectorXd fullPositions(const Eigen::Vector4d& qr) const;
  /// γ* with the centre of mass over the pulleys for (α*, θ*): eq. 3.12 with per-side masses
  /// counted twice (the print drops the factor, robots/README.md). @throws if infeasible.
  [[nodiscard]] double gammaStar(double alpha, double theta) const;

 private:
  SwitchbotParameters p_;
  double side_ = 2.0;  ///< per-side multiplier
  double body_ = 1.0;  ///< body fraction
  std::unique_ptr<LagrangianSystem> system_;
  std::unique_ptr<ReducedSystem> reduced_;
  std::unique_ptr<SwitchedSystem> plant_;
};

/// The 7-DOF model with the left pulley constrained by Udwadia-Kalaba.
class Switchbot7Model {
 public:
  /// `stabilisation_rad_s` ω > 0 adds Baumgarte terms −2ω A q̇ − ω² c(q) to b (not in the seed:
  /// the twice-differentiated constraints of eqs. 2.56-2.58 otherwise let integration error
  /// accumulate as drift of the left pulley); 0 is the printed form.
  explicit Switchbot7Model(SwitchbotParameters p, double stabilisation_rad_s = 10.0);
  Switchbot7Model(const Switchbot7Model&) = delete;
  Switchbot7Model& operator=(const Switchbot7Model&) = delete;

  [[nodiscard]] const SwitchbotParameters& parameters() const { return p_; }
  [[nodiscard]] const LagrangianSystem& system() const { return *system_; }
  /// A_y, A_x and b_y, b_x of eqs. 2.56 and 2.58 (with the print's typos corrected).
  [[nodiscard]] const AccelerationConstraint& constraint() const { return constraint_; }
  [[nodiscard]] const SwitchedSystem& plant() const { return *plant_; }
  /// Holonomic residuals (m): left pulley height above r (2.56) and its slip (2.57).
  [[nodiscard]] Eigen::Vector2d constraintResidual(const Eigen::VectorXd& q) const;
  /// φ_L* of eq. 3.13 for mirrored legs.
  [[nodiscard]] double phiLeftStar(double phi_r, double alpha_r, double gamma_r) const;

 private:
  SwitchbotParameters p_;
  std::unique_ptr<LagrangianSystem> system_;
  AccelerationConstraint constraint_;
  std::unique_ptr<SwitchedSystem> plant_;
};

/// Gains along the kneel-to-stand trajectory (section 3.2.4): n_G points evenly in s ∈ [0, 1],
/// α* = π/2 + s(α_end − π/2), θ* = −π/2·(1 − s), γ* of eq. 3.12, φ* = 0; the parameter is s.
struct StandDesignOptions {
  double h = 0.01;
  int points = 6;
  double alpha_end_rad = 0.25;
  /// Bryson maxima on (φ, α, γ, θ, rates) and the three duties (assumed; the seed prints none).
  Eigen::VectorXd max_state;
  Eigen::Vector3d max_input{0.5, 0.5, 0.5};
  StandDesignOptions();
};
ScheduledController designStand(const Switchbot4Model& model, const StandDesignOptions& o = {});

/// The decentralized moonwalk gains: 5 points α* ∈ [−0.25, 0.25] on the half model with
/// θ* = 0, γ* of eq. 3.12 (sign opposite to α*); the parameter is α*.
ScheduledController designMoonwalk(const Switchbot4Model& half_model,
                                   const StandDesignOptions& o = {});

}  // namespace rapid::robots
