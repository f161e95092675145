#pragma once
// Switchblade maneuvers in closed loop (sections 3.2.1-3.2.3, 5.5): each a named scenario with
// its end condition (robots/switched_sim.h).
//
//   upright     Fig. 3.1: from lying (α = 90°, θ = −15°, tread on the ground) to V-balanced at
//               α = θ = 0 with the LQR of section 3.2.1 alone
//   c-rotate    C-balancing: the chassis rotated from θ = 0 to `c_target_rad` (default π) along
//               a smooth reference while balancing, with the gain schedule of section 3.2.2
//   perch-hold  Table 5.3: balancing horizontally on a narrow beam (α* = θ* = π/2, ρ = 0.011 m)
//               with stiction, integral action, the φ̇ gain cut 40 % and the friction
//               compensator of eq. 3.10 (a_S selectable, b_S = b_T = 0.04, a_T = 0)
//   perch-climb the step-edge climb of section 3.2.3: w from 0.02 to 0.12 m at α* = 120° over
//               10 s with a 5-point gain schedule along φ* (at α* = 150° over the whole
//               feasible tread the robot falls: the feedforward of eq. 3.5 eats the authority,
//               as section 5.5.3 found on the prototype)

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "robots/switchblade.h"
#include "robots/switched_sim.h"

namespace rapid::robots {

enum class SwitchbladeScenario { kUpright, kCRotate, kPerchHold, kPerchClimb };

/// "upright" | "c-rotate" | "perch-hold" | "perch-climb". @throws listing the names.
SwitchbladeScenario parseSwitchbladeScenario(std::string_view name);
const char* scenarioName(SwitchbladeScenario s);
/// One line per scenario: name, what it does, its end condition (for --help).
std::string switchbladeScenarioHelp();

struct SwitchbladeSimOptions {
  SwitchbladeScenario scenario = SwitchbladeScenario::kUpright;
  double duration_s = 0.0;  ///< 0: the scenario's default (long enough for its end condition)
  double c_target_rad = 3.14159265358979323846;
  double c_rotation_s = 6.0;  ///< duration of the chassis rotation reference
  /// Friction compensator of eq. 3.10 (perching): a_S, a_T and the bands b_S, b_T.
  double a_s = 0.06, a_t = 0.0, b_s = 0.04, b_t = 0.04;
  double phid_gain_scale = 0.6;  ///< perch-hold: the φ̇ gain cut 40 % (section 5.5.3)
  double climb_alpha_rad = 120.0 * 3.14159265358979323846 / 180.0;
  double climb_w_start_m = 0.02, climb_w_end_m = 0.12;  ///< a 10 cm traverse, as Fig. 5.13
  double climb_s = 10.0;         ///< duration of the climb reference (Fig. 5.13: 10 s)
  double tread_length_m = 0.30;  ///< L_0: the contact must stay on the tread
  /// Sensors of section 5.5 through robots/sensors.h, in every scenario: the 5000 CPR tread
  /// encoder on φ − α (quantised, rate by backward difference), the rotation encoder on α − θ
  /// taken as exact (behind 192:1), the IMU on the chassis. Balancing (upright, c-rotate) fuses
  /// the IMU as the prototype does: accelerometer and gyro with white noise and bias through the
  /// complementary filter and the gyro low-pass of section 4.1 (`balanceImu`); perching keeps
  /// the white-noise tilt and gyro of Table 5.3's runs. true feeds back the true state
  /// (`--ideal-sensors`).
  bool ideal_sensors = false;
  std::uint32_t seed = 1;

  [[nodiscard]] double defaultDuration() const;
  /// @throws std::invalid_argument naming the field.
  void validate() const;
};

/// Runs the scenario: `v` is used by upright, `c` by c-rotate (with L_0), `perch` by perch-*.
ScenarioResult simulateSwitchblade(const SwitchbladeParameters& v, const SwitchbladeParameters& c,
                                   const SwitchbladeParameters& perch,
                                   const SwitchbladeSimOptions& options);

}  // namespace rapid::robots
