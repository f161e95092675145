#pragma once
// The brushed-DC motor as the robot models see it: torque from signed PWM duty and shaft speed,
// τ = σ·sat(u) − ζ·ω (eq. 2.8), with σ = k·V_S/r and ζ = k²/r; a further transmission of ratio
// γ between the identified output shaft and the joint scales them as in eq. 2.30 (σ·γ, ζ·γ²).
// Viscous and Coulomb friction (b, c_M of eq. 2.6) are carried along for the plant; controllers
// use σ, ζ and b only (the Coulomb term is not linearisable, section 3.2.3).

#include "robots/motor_file.h"

namespace rapid::robots {

struct MotorModel {
  double stall_torque_nm = 0.0;        ///< σ (N·m) at the joint
  double backemf_damping_nm_s = 0.0;   ///< ζ (N·m·s) at the joint
  double viscous_friction_nm_s = 0.0;  ///< b (N·m·s) at the joint
  double coulomb_friction_nm = 0.0;    ///< c_M (N·m) at the joint
  double inertia_kgm2 = 0.0;           ///< J_E reflected to the joint (kg·m²)

  /// Net torque on the joint for duty `u` (saturated to [−1, 1]) and relative speed `omega_rad_s`.
  /// `with_coulomb` adds −c_M·sgn(ω) (plants); controllers' models leave it out.
  [[nodiscard]] double torqueNm(double u, double omega_rad_s, bool with_coulomb = true) const;

  /// Linear part of the torque's speed dependence, ζ + b (N·m·s).
  [[nodiscard]] double linearDampingNmS() const {
    return backemf_damping_nm_s + viscous_friction_nm_s;
  }
};

/// Signed duty saturated to the physically available range [−1, 1] (the model of eq. 2.8 holds
/// only there).
[[nodiscard]] double saturateDuty(double u);

struct MotorModelOptions {
  double supply_v = 0.0;          ///< 0: use the file's supply_v
  double extra_gear_ratio = 1.0;  ///< γ of a transmission after the identified shaft (eq. 2.30)
  bool include_friction = true;   ///< carry b and c_M from the file
};

/// Builds the joint-side model from a motor file. Throws std::invalid_argument when the options
/// are out of range (non-positive ratio, negative voltage).
MotorModel motorModelFrom(const MotorParameters& motor, const MotorModelOptions& options = {});

}  // namespace rapid::robots
