#pragma once
// The mobile inverted pendulum (myMIP, eyeFling) of sections 2.3 and 3.1 and Appendix B, built on
// the Lagrangian engine: q = (γ, x, φ, θ) (motor shaft, axle position, wheel and chassis angles,
// all CCW from vertical), bodies wheel / chassis / reflected rotor inertia, constraints no-slip
// x = −rφ and no-backlash γ = φ (eq. 2.21), reduced state x = (φ, θ, φ̇, θ̇).

#include <memory>
#include <string>
#include <string_view>

#include <Eigen/Dense>

#include "robots/control.h"
#include "robots/lagrangian.h"
#include "robots/motor_model.h"

namespace rapid::robots {

struct MipParameters {
  std::string name;
  double chassis_mass_kg = 0.0;       ///< m_C
  double wheel_mass_kg = 0.0;         ///< m_W, both wheels
  double wheel_radius_m = 0.0;        ///< r
  double chassis_com_m = 0.0;         ///< L_C, axle to chassis centre of mass
  double wheel_inertia_kgm2 = 0.0;    ///< J_W, both wheels, about the axle
  double chassis_inertia_kgm2 = 0.0;  ///< J_C about the chassis centre of mass
  int motor_count = 2;                ///< the factor 2 of B in eq. 2.20
  /// Total reflected motor inertia on γ − θ (T_M of section 2.3). Physically motor_count × J_E
  /// of one motor; Appendix B uses one motor's J_m (see robots/README.md).
  double rotor_inertia_kgm2 = 0.0;
  MotorModel motor;       ///< ONE motor at the wheel: σ, ζ, b, c_M
  double supply_v = 0.0;  ///< battery voltage σ is computed for
  double gravity_mps2 = 9.81;
  double encoder_counts_per_rev = 0.0;  ///< quadrature counts per wheel revolution

  /// @throws std::invalid_argument naming the first out-of-range field.
  void validate() const;
};

/// Appendix B (eyeFlingEOM.m lines 137-152): eyeFling with the mean of two dynamometer-identified
/// Pololu 37D 18.75:1 motors at 11.1 V. `appendix_b_literal` keeps the script's single J_m on
/// γ − θ; otherwise both motors' inertia (2·J_m) is used, which is what the model describes.
MipParameters eyeFlingParameters(bool appendix_b_literal = false);
/// myMIP: the seed prints no parameters for it; this set is an ASSUMED small educational MIP
/// (documented in robots/README.md), useful to exercise a second parameter set.
MipParameters myMipParameters();
/// "eyefling" | "eyefling-literal" | "mymip". @throws std::invalid_argument listing the names.
MipParameters mipPreset(std::string_view name);
/// Replaces the motor (σ, ζ, b, c_M, rotor inertia) with a motor file's values at p.supply_v.
MipParameters withMotor(MipParameters p, const MotorParameters& motor);

class MipModel {
 public:
  /// @throws std::invalid_argument for invalid parameters.
  explicit MipModel(MipParameters parameters);
  MipModel(MipModel&&) noexcept = default;
  MipModel& operator=(MipModel&&) noexcept = default;
  MipModel(const MipModel&) = delete;
  MipModel& operator=(const MipModel&) = delete;
  ~MipModel() = default;

  [[nodiscard]] const MipParameters& parameters() const { return p_; }
  [[nodiscard]] const LagrangianSystem& system() const { return *system_; }
  [[nodiscard]] const ReducedSystem& reduced() const { return *reduced_; }

  /// ẋ of the nonlinear plant for x = (φ, θ, φ̇, θ̇), duty u (saturated), and a horizontal force
  /// on the chassis centre of mass (N, +x), e.g. a push.
  [[nodiscard]] Eigen::Vector4d derivative(const Eigen::Vector4d& x, double u,
                                           double push_force_n = 0.0) const;
  /// Total energy T + V (J), for conservation checks.
  [[nodiscard]] double energy(const Eigen::Vector4d& x) const;
  /// u* and θ* of the upright equilibrium (both zero on level ground, Appendix B lines 113-133).
  [[nodiscard]] Equilibrium uprightEquilibrium() const;
  /// Exact linearisation about the upright equilibrium (section 3.1).
  [[nodiscard]] Linearization linearizeUpright() const;

 private:
  MipParameters p_;
  std::unique_ptr<LagrangianSystem> system_;
  std::unique_ptr<ReducedSystem> reduced_;
};

struct MipDesignOptions {
  double sample_time_s = 0.01;  ///< h, 100 Hz (Appendix B line 153)
  /// Bryson maxima for (φ, θ, φ̇, θ̇) (Appendix B line 191) and for ∫φ (line 190).
  Eigen::Vector4d max_state{2.0 * 3.14159265358979323846, 0.125, 6.0 * 3.14159265358979323846, 3.5};
  double max_integral = 3.14159265358979323846;
  double max_duty = 0.5;  ///< R = 1/0.5² (line 192)
};

/// The controller of Appendix B: u = K x and, with integral action on φ (eq. 3.11 with
/// C = [1 0 0 0]), u = K_i (x, ξ). Signs as Appendix B prints them (u = +K x).
struct MipController {
  Eigen::MatrixXd a;               ///< continuous A (4×4)
  Eigen::MatrixXd b;               ///< continuous B (4×1)
  Eigen::RowVectorXd k;            ///< 1×4
  Eigen::RowVectorXd ki;           ///< 1×5, last entry on ξ = ∫φ dt
  Eigen::VectorXcd eigenvalues;    ///< of Φ + ΓK (discrete closed loop)
  Eigen::VectorXcd eigenvalues_i;  ///< of Φ_i + Γ_i K_i
  double riccati_residual = 0.0;   ///< relative, without integral action
  double riccati_residual_i = 0.0;
  double sample_time_s = 0.0;
};
MipController designMipController(const MipModel& model, const MipDesignOptions& options = {});

}  // namespace rapid::robots
