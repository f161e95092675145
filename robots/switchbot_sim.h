#pragma once
// Switchbot maneuvers in closed loop (section 3.2.4), named scenarios with end conditions:
//
//   stand     kneel (α = π/2, θ = −π/2, lower legs on the ground) to standing (α = 0.25,
//             θ = 0) on the 4-DOF model with the 6-point gain schedule along eq. 3.12
//   moonwalk  the 7-DOF model (Udwadia-Kalaba) pivoting its legs alternately, α_R* = −α_L*
//             = 0.25 sin(2πt/P), φ_L* of eq. 3.13, decentralized: one 5-point schedule on the
//             half model drives both halves

#include <cstdint>
#include <string>
#include <string_view>

#include "robots/switchbot.h"
#include "robots/switched_sim.h"

namespace rapid::robots {

enum class SwitchbotScenario { kStand, kMoonwalk };

/// "stand" | "moonwalk". @throws listing the names.
SwitchbotScenario parseSwitchbotScenario(std::string_view name);
const char* scenarioName(SwitchbotScenario s);
std::string switchbotScenarioHelp();

/// RK4 steps per 10 ms control period of the moonwalk (4 kHz, not the loop's default 1 kHz):
/// where the legs pass all vertical the left pulley's height row (eq. 2.56) vanishes and its
/// multiplier turns the accelerations within a few ms; at 1 kHz the step errs by 5.2e-4 rad in
/// φ against solve_ivp, at 4 kHz by 8.8e-7 (docs/benchmarks.md, "fifth step").
inline constexpr int kMoonwalkRk4Substeps = 40;

struct SwitchbotSimOptions {
  SwitchbotScenario scenario = SwitchbotScenario::kStand;
  double duration_s = 0.0;  ///< 0: the scenario's default
  double stand_s = 4.0;     ///< duration of the kneel-to-stand reference
  double moonwalk_amplitude_rad = 0.25;
  double moonwalk_period_s = 4.0;
  int moonwalk_cycles = 2;
  /// Sensors of section 5.5.5 through robots/sensors.h: the quadrature encoder of each pulley
  /// motor on φ − α (2400 counts per pulley revolution, ASSUMED: 64 counts per motor revolution
  /// behind the 18.75:1 gearbox and the 2:1 bevel gear; like-edge timed, section 4.2.1), a
  /// potentiometer on each knee (α − γ) and hip (γ − θ) read by a 12-bit ADC over 300° with
  /// 1 LSB noise (ASSUMED: the myRIO's 12-bit inputs, SkySweeper's 300° pots), and the IMU on
  /// the body (the MIP's accelerometer and gyro figures, ASSUMED) through the complementary
  /// filter of section 4.1. The controller estimates the state from the angles with a
  /// steady-state Kalman filter on each schedule point's discrete model (robots/estimation.h
  /// KalmanObserver): the potentiometers' differenced rates are too noisy to feed back
  /// (docs/estimation.md). `ideal_sensors`: the controller sees the true state instead.
  bool ideal_sensors = false;
  /// The observer's design noise (ASSUMED, docs/estimation.md): white duty noise per motor for
  /// the process, and the fused tilt's error; the potentiometers' and the encoder's come from
  /// their models.
  double observer_duty_sd = 5e-4;
  double observer_tilt_sd_rad = 5e-4;
  std::uint32_t seed = 1;

  [[nodiscard]] double defaultDuration() const;
  void validate() const;
};

ScenarioResult simulateSwitchbot(const SwitchbotParameters& p, const SwitchbotSimOptions& o);

}  // namespace rapid::robots
