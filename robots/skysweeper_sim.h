#pragma once
// SkySweeper on the cable in closed loop (section 3.3): the switched plant of section 2.5
// integrated with RK4, a state machine of robots/skysweeper_fsm.h at the controller rate, the
// potentiometers and grasp sensors of section 5.6.2 (robots/sensors.h) or ideal sensors, and the
// clamps: a commanded change takes effect after the clamp delay (50 ms); a clamp that closes
// with the cable within its grasp seats it (the robot is moved onto the constraint by a
// mass-weighted least-squares step, at most the grasp window) and the new constraint is an
// inelastic collision keeping 85 % of the momentum; a clamp that closes on nothing holds
// nothing; opening releases without an impulse. Every sample reports the clamp forces from the
// multipliers and eq. 2.68's reaction beside the exact force along the holding link.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "robots/sensors.h"
#include "robots/skysweeper.h"
#include "robots/skysweeper_fsm.h"

namespace rapid::robots {

struct SkySimOptions {
  SkyManeuver maneuver = SkyManeuver::kInchworm;
  int cycles = 1;
  SkyManeuverTuning tuning;
  double control_period_s = 0.01;  ///< the controller's loop (assumed 100 Hz, docs/skysweeper.md)
  double rk4_step_s = 0.001;
  double max_duration_s = 120.0;  ///< no end condition by then: the maneuver failed
  double end_hold_s = 0.5;        ///< simulated after the machine's end, before the check
  bool ideal_sensors = false;     ///< feed the true angles and grasp to the machine
  /// The two joint potentiometers read by the Arduino Uno's 10-bit ADC (section 5.6.2); travel
  /// and noise are assumptions (robots/params/skysweeper.json).
  PotentiometerModel potentiometer{300.0 * 3.14159265358979323846 / 180.0, 10, 1.0, 0.0};
  std::uint32_t seed = 1;
  bool drift_correction = true;  ///< project q, q̇ back onto the constraints once per period
  /// "At rest" for the swing & roll end condition.
  double rest_kinetic_energy_j = 2e-3;
  double rest_clamp_speed_mps = 0.005;

  /// @throws std::invalid_argument naming the field.
  void validate() const;
};

/// One control period.
struct SkySample {
  double t_s = 0.0;
  SkyVec q = SkyVec::Zero();
  SkyVec qd = SkyVec::Zero();
  ClampConfig config;     ///< the clamps actually holding the cable (the dynamics' configuration)
  ClampConfig commanded;  ///< what the machine commands (takes effect after the clamp delay)
  int state = 0;          ///< machine state
  MotorCommand motor;
  double motor_torque_nm = 0.0;
  std::array<double, 4> lambda_n{};  ///< multipliers in the seed's row order; NaN past the count
  std::array<double, 2> clamp_force_n{};  ///< magnitude of each clamp's force on the robot
  double printed_reaction_n = 0.0;        ///< eq. 2.68; NaN unless one clamp holds and one is open
  double link_force_n = 0.0;  ///< the exact force along the holding link, from λ; NaN as above
  double energy_j = 0.0;      ///< T + V
  double electrical_energy_j = 0.0;  ///< drawn from the battery so far
  SkySensed sensed;
};

struct SkySimResult {
  std::string machine;
  std::vector<std::string> state_names;
  std::vector<SkySample> samples;
  bool reached = false;  ///< the maneuver's end condition
  std::string reason;    ///< why not
  int cycles_completed = 0;
  double duration_s = 0.0;
  int direction = 0;      ///< +1: travels towards +x, −1: towards −x, 0: does not travel
  double travel_m = 0.0;  ///< centre-of-mass displacement along `direction`
  double travel_per_cycle_m = 0.0;
  double electrical_energy_j = 0.0;  ///< battery energy, regeneration not credited
  double motor_work_j = 0.0;         ///< mechanical work of the motor on the robot
  /// While one clamp holds and the other is open ("during swinging", section 3.3):
  double peak_swing_clamp_force_n = 0.0;       ///< |λ|
  double peak_swing_printed_reaction_n = 0.0;  ///< eq. 2.68
  double max_reaction_difference_n = 0.0;      ///< max |eq. 2.68 − exact force along the link|
  double peak_clamp_force_n = 0.0;             ///< any configuration
  double peak_friction_ratio = 0.0;      ///< max |horizontal|/|vertical| force at a pivoting clamp
  double max_position_residual_m = 0.0;  ///< constraint residual before each projection
  double max_velocity_residual_mps = 0.0;
  int switches = 0;
  double max_seat_offset_m = 0.0;
};

/// Runs the maneuver from its starting pose (both clamps pivoting in a V at the tuning's start
/// separation; swing-up hanging from clamp 1). @throws std::invalid_argument for bad options.
SkySimResult simulateSkySweeper(const SkySweeperModel& model, const SkySimOptions& options);

}  // namespace rapid::robots
