#pragma once
// Backlash (section 2.6) on any motor-to-load joint: one switched constraint between the motor
// coordinate and the load coordinate with total gap 2δ (robots/lagrangian_switched.h has the
// coupling/uncoupling rules and the momentum-conserving engagement). Applied here to the MIP:
// q = (γ, x, φ, θ) with the no-slip constraint always and the no-backlash row γ̇ − φ̇ = 0 of
// eq. 2.21 replaced by the gap γ − φ ∈ [−δ, δ]; the controller of Appendix B, designed without
// backlash, sees the wheel through the motor-side encoder (φ̂ = γ), as on the real robot.

#include <string>

#include <Eigen/Dense>

#include "robots/lagrangian_switched.h"
#include "robots/mip.h"
#include "robots/switched_sim.h"

namespace rapid::robots {

/// A backlash entry for the joint whose motor and load coordinates are `motor_index` and
/// `load_index` of an n-coordinate system: gap g = q_motor − q_load, |g| <= half_gap_rad.
SwitchedConstraint backlashJoint(int dof, int motor_index, int load_index, double half_gap_rad,
                                 std::string name = "backlash");

/// The MIP plant with backlash δ between motor shaft γ and wheel φ.
SwitchedSystem mipBacklashPlant(const MipModel& model, double half_gap_rad);

struct MipBacklashOptions {
  double half_gap_rad = 0.0;  ///< δ at the wheel (rad)
  double duration_s = 20.0;
  double initial_tilt_rad = 2.0 * 3.14159265358979323846 / 180.0;
  double window_s = 10.0;  ///< the limit cycle is measured over the last window_s seconds
  bool integral_action = true;
};

struct MipBacklashResult {
  ClosedLoopResult run;
  double theta_rms_rad = 0.0;           ///< over the window
  double theta_peak_to_peak_rad = 0.0;  ///< over the window
  double phi_peak_to_peak_rad = 0.0;    ///< wheel, over the window
  double frequency_hz = 0.0;            ///< from the θ mean crossings in the window
  double impacts_per_s = 0.0;           ///< engagements in the whole run per second
  bool fell = false;
};

/// Tilt recovery with backlash; q of the samples is (γ, x, φ, θ).
MipBacklashResult simulateMipBacklash(const MipModel& plant, const MipController& controller,
                                      const MipBacklashOptions& options);

}  // namespace rapid::robots
