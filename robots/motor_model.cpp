#include "robots/motor_model.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace rapid::robots {

double saturateDuty(double u) {
  return std::clamp(u, -1.0, 1.0);
}

double MotorModel::torqueNm(double u, double omega_rad_s, bool with_coulomb) const {
  double tau = stall_torque_nm * saturateDuty(u) - linearDampingNmS() * omega_rad_s;  // eq. 2.8
  if (with_coulomb && omega_rad_s != 0.0) {
    tau -= omega_rad_s > 0.0 ? coulomb_friction_nm : -coulomb_friction_nm;  // eq. 2.6
  }
  return tau;
}

MotorModel motorModelFrom(const MotorParameters& motor, const MotorModelOptions& options) {
  if (!(options.extra_gear_ratio > 0.0)) {
    throw std::invalid_argument("MotorModelOptions::extra_gear_ratio: expected > 0, got " +
                                std::to_string(options.extra_gear_ratio));
  }
  if (options.supply_v < 0.0) {
    throw std::invalid_argument("MotorModelOptions::supply_v: expected >= 0, got " +
                                std::to_string(options.supply_v));
  }
  const double v = options.supply_v > 0.0 ? options.supply_v : motor.supply_v;
  const double g = options.extra_gear_ratio;
  const double k = motor.k_nm_per_a.value;
  const double r = motor.r_ohm.value;
  MotorModel m;
  m.stall_torque_nm = g * k * v / r;               // eq. 2.30: σ = γkV/R
  m.backemf_damping_nm_s = (g * k) * (g * k) / r;  // eq. 2.30: ζ = (γk)²/R
  m.inertia_kgm2 = g * g * motor.je_kgm2.value;
  if (options.include_friction) {
    m.viscous_friction_nm_s = g * g * motor.b_nm_s.value;
    m.coulomb_friction_nm = g * motor.cm_nm.value;
  }
  return m;
}

}  // namespace rapid::robots
