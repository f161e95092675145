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

struct SwitchbotSimOptions {
  SwitchbotScenario scenario = SwitchbotScenario::kStand;
  double duration_s = 0.0;  ///< 0: the scenario's default
  double stand_s = 4.0;     ///< duration of the kneel-to-stand reference
  double moonwalk_amplitude_rad = 0.25;
  double moonwalk_period_s = 4.0;
  int moonwalk_cycles = 2;
  /// Sensors through robots/sensors.h: an encoder on each pulley (φ − α), knee (α − γ) and hip
  /// (γ − θ), 2400 counts per joint revolution (ASSUMED: 64 CPR on the motor shaft behind the
  /// pulley's 18.75:1 and 2:1 reductions, section 5.5.5, and the same assumed for knee and hip),
  /// the IMU's tilt and gyro with Switchblade's white noise. Off by default: the LQR designs
  /// do not reach their end conditions through them (docs/estimation.md); `--sensors`.
  bool sensors = false;
  std::uint32_t seed = 1;

  [[nodiscard]] double defaultDuration() const;
  void validate() const;
};

ScenarioResult simulateSwitchbot(const SwitchbotParameters& p, const SwitchbotSimOptions& o);

}  // namespace rapid::robots
