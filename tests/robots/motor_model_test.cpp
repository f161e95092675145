#include "robots/motor_model.h"

#include <gtest/gtest.h>

namespace rapid::robots {
namespace {

MotorParameters motor() {
  MotorParameters m;
  m.model = "test";
  m.supply_v = 12.0;
  m.r_ohm.value = 3.0;
  m.k_nm_per_a.value = 0.15;
  m.je_kgm2.value = 2e-4;
  m.b_nm_s.value = 1e-3;
  m.cm_nm.value = 4e-3;
  return m;
}

TEST(MotorModel, SigmaZetaFromEq28AndGearScalingFromEq230) {
  const MotorModel direct = motorModelFrom(motor());
  EXPECT_NEAR(direct.stall_torque_nm, 0.15 * 12 / 3, 1e-15);
  EXPECT_NEAR(direct.backemf_damping_nm_s, 0.15 * 0.15 / 3, 1e-15);
  MotorModelOptions o;
  o.extra_gear_ratio = 3.0;
  o.supply_v = 6.0;
  const MotorModel geared = motorModelFrom(motor(), o);
  EXPECT_NEAR(geared.stall_torque_nm, 3 * 0.15 * 6 / 3, 1e-15);
  EXPECT_NEAR(geared.backemf_damping_nm_s, 9 * 0.15 * 0.15 / 3, 1e-15);
  EXPECT_NEAR(geared.inertia_kgm2, 9 * 2e-4, 1e-18);
  EXPECT_NEAR(geared.viscous_friction_nm_s, 9e-3, 1e-15);
  EXPECT_NEAR(geared.coulomb_friction_nm, 1.2e-2, 1e-15);
  o.extra_gear_ratio = 0.0;
  EXPECT_THROW((void)motorModelFrom(motor(), o), std::invalid_argument);
}

TEST(MotorModel, TorqueSaturatesDutyAndOpposesMotion) {
  const MotorModel m = motorModelFrom(motor());
  // Stall: τ = σ at u = 1, ω = 0; u beyond 1 gives no more (eq. 2.8 holds on [−1, 1]).
  EXPECT_NEAR(m.torqueNm(1.0, 0.0), m.stall_torque_nm, 1e-15);
  EXPECT_NEAR(m.torqueNm(3.0, 0.0), m.stall_torque_nm, 1e-15);
  EXPECT_NEAR(m.torqueNm(-3.0, 0.0), -m.stall_torque_nm, 1e-15);
  // No-load speed of the friction-free model: σ/ζ = V/k.
  MotorModel ideal = m;
  ideal.viscous_friction_nm_s = ideal.coulomb_friction_nm = 0.0;
  EXPECT_NEAR(ideal.torqueNm(1.0, 12.0 / 0.15), 0.0, 1e-12);
  EXPECT_NEAR(m.torqueNm(0.0, 10.0), -(m.linearDampingNmS() * 10.0) - 4e-3, 1e-15);
  EXPECT_NEAR(m.torqueNm(0.0, 10.0, false), -(m.linearDampingNmS() * 10.0), 1e-15);
}

}  // namespace
}  // namespace rapid::robots
