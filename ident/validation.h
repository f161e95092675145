#pragma once
// Validation of an identified motor model on a second trial (issue 14, part 3): the model is
// simulated free-running from that trial's input (the held average voltage V̄_j = duty_j ·
// supply_{j+1}, or for a torque-only fit the measured current) and its speed and current are
// compared with the measurements the way MATLAB's `compare` does,
//   fit % = 100·(1 − ‖y − ŷ‖ / ‖y − mean(y)‖),
// and each balance's one-step-ahead residual (the balance evaluated on the second trial's
// measurements with the model's parameters) is reported as an RMS, comparable to the
// identification's own rmse_v and rmse_nm.

#include <cstddef>
#include <span>
#include <string>
#include <vector>

#include "ident/motor_fit.h"

namespace rapid::ident {

/// The model the simulation runs: eqs. 2.4 and 2.10 with the identified parameters, stick/slip
/// at ω = 0 with breakaway at c_S (the identification has no separate stiction), the current
/// sensor's RC lag, and the armature inductance when it was given (else quasi-static current).
struct MotorModel {
  double r_ohm = 0.0;  ///< unused (NaN) for torque-only models
  double k_nm_per_a = 0.0;
  double js_kgm2 = 0.0;
  double b_nm_s = 0.0;
  double cs_nm = 0.0;
  double offset_nm = 0.0;
  double inductance_h = 0.0;          ///< 0: the current follows the voltage at once
  double current_filter_tau_s = 0.0;  ///< the current sensor's RC time constant
  bool torque_only = false;           ///< driven by the measured current instead of the voltage
  /// The model of an identification (and the options it ran with: inductance, sensor lag).
  static MotorModel fromFit(const FitReport& fit, const FitOptions& options);
};

struct SimulatedResponse {
  std::vector<double> speed_rad_s;  ///< at each sample instant (before that row's duty)
  std::vector<double> current_a;    ///< what the current sensor would read (NaN: torque-only)
};

/// Free-run simulation of `model` on the input columns of `in` (time, duty, supply or current),
/// from the trial's first measured state. Each hold interval is propagated exactly (matrix
/// exponential of the linear plant in 16 sub-steps); a reversal or breakaway is placed at the
/// sub-step where it happens. Throws std::invalid_argument for an unusable model (J_S <= 0,
/// r <= 0 for a voltage model).
SimulatedResponse simulateMotor(const MotorModel& model, const FitInput& in);

/// MATLAB `compare` fit: 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) over the samples where both are finite
/// (NaN when fewer than two, or y is constant). 100 is perfect; it is negative when ŷ is worse
/// than the mean.
double compareFitPercent(std::span<const double> measured, std::span<const double> simulated);

/// A validation fit below this (speed, %) is poor.
inline constexpr double kPoorSpeedFitPercent = 90.0;
/// A validation fit this many points below the estimation trial's own is poor.
inline constexpr double kPoorFitDropPercent = 10.0;

struct ValidationReport {
  std::size_t n_samples = 0;                ///< samples of the validation trial
  double speed_fit_pct = 0.0;               ///< free-run speed fit on the validation trial
  double current_fit_pct = 0.0;             ///< free-run current fit (NaN for torque-only fits)
  double estimation_speed_fit_pct = 0.0;    ///< the same on the estimation trial
  double estimation_current_fit_pct = 0.0;  ///< (NaN for torque-only fits)
  double voltage_rmse_v = 0.0;  ///< one-step-ahead voltage-balance RMS (NaN for torque-only)
  double torque_rmse_nm = 0.0;  ///< one-step-ahead torque-balance RMS
  bool poor = false;            ///< below kPoorSpeedFitPercent, or far below the estimation fit
  std::string reason;           ///< why it is poor (empty when not)
};

/// Validates `fit` (identified from `estimation` with `options`) on `validation`. Throws
/// IdentificationRefused when the validation trial cannot be evaluated (too few moving samples),
/// std::invalid_argument for inconsistent columns.
ValidationReport validateMotor(const FitReport& fit, const FitOptions& options,
                               const FitInput& estimation, const FitInput& validation);

}  // namespace rapid::ident
