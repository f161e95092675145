#pragma once
// The one place a trial becomes an identification: `rapid identify`, `rapid run`/`replay` and
// `rapid batch` all call identifyTrial() and print with the functions below.

#include <optional>
#include <string>

#include "app/cli_json.h"
#include "daq/trial.h"
#include "ident/motor_fit.h"
#include "ident/rig.h"
#include "ident/validation.h"

namespace rapid::app {

struct IdentifyResult {
  ident::FitReport fit;
  std::optional<ident::MotorOwnParameters> own;  ///< J_E, c_M: only with a rig calibration
  int disc_bolts = 0;
  int disc_nuts = 0;
  std::size_t time_gaps = 0;  ///< gaps > 1.5 sample periods the reader reported
  /// The model checked on a second trial (`--validate`), when one was given.
  std::optional<ident::ValidationReport> validation;
  std::string validation_source;  ///< that trial's file name
};

/// FitOptions for a trial: `base` completed from what the trial says of itself, each only where
/// `base` did not set it: the current sensor's cut-off (`current_filter_hz`, unless
/// `filter_hz_given`), the armature inductance (`motor_inductance_h`), and `drive: current` (a
/// current-controlled drive, whose log holds no voltage) turns on torque_only.
/// @throws std::invalid_argument for a metadata value that is not a number, or an unknown drive.
ident::FitOptions fitOptionsForTrial(const daq::Trial& trial, ident::FitOptions base,
                                     bool filter_hz_given);

/// The columns of a sweep trial as the identification reads them; `axis: linear` with
/// `scale_m_per_count` makes the position SI metres (docs/identification.md, "Linear axes").
/// The trial must outlive the result (it holds spans of its columns).
ident::FitInput fitInputOf(const daq::Trial& trial);

/// A trial's disc_bolts/disc_nuts checked against the disc's rule (ident::requireDiscLoad).
/// @throws std::invalid_argument "metadata disc_nuts: expected ..., got 13".
void requireTrialDiscLoad(int bolts, int nuts);

/// The one policy for aborted trials (issue 17), in `identify`, `run`, `replay` and `batch` alike:
/// a trial whose metadata says `aborted: <reason>` (a run cut short, its replay, a recovered
/// .partial) is refused, never identified with a warning: a cut-short sweep's numbers look like
/// a motor's. @throws ident::IdentificationRefused naming the reason.
void requireCompleteTrial(const daq::Trial& trial);

/// Identifies a sweep trial (and recovers J_E, c_M with a rig, eqs. 2.9 and 2.11): refuses an
/// aborted trial first (requireCompleteTrial). With `series`, also the balances as fitted
/// (ident::FitSeries, what `rapid report` draws).
/// @throws ident::IdentificationRefused when the data cannot support the fit;
///         std::invalid_argument for a spin-down trial or inconsistent metadata.
IdentifyResult identifyTrial(const daq::Trial& trial, const ident::FitOptions& options,
                             const ident::RigCalibration* rig, ident::FitSeries* series = nullptr);

/// Checks `result` (identified from `estimation` with `options`) on a second trial of the same
/// motor and stores the report in `result.validation` (ident::validateMotor).
/// @throws ident::IdentificationRefused when `validation` cannot be evaluated;
///         std::invalid_argument for a spin-down trial.
void validateOnTrial(IdentifyResult& result, const ident::FitOptions& options,
                     const daq::Trial& estimation, const daq::Trial& validation,
                     const std::string& validation_source);

/// The validation as JSON: source, speed_fit_pct, current_fit_pct, voltage_rmse_v,
/// torque_rmse_nm, estimation_speed_fit_pct, estimation_current_fit_pct, n_samples, poor,
/// reason (NaN figures, e.g. the current of a torque-only model, are null).
Json validationJson(const ident::ValidationReport& v, const std::string& source);

/// The report's keys (docs/cli-json.md, "rapid identify"): `source`, `method`, r_ohm, k_nm_per_a,
/// js_kgm2, b_nm_s, cs_nm, je_kgm2, cm_nm (null without a rig), offset_nm (when fitted), each
/// with a `*_se`; rmse_v, rmse_nm, mse_v2, mse_nm2, r2, sample counts, condition_number, loads;
/// `validation` (validationJson) with --validate.
/// No schema keys: `rapid identify` adds them, `run`/`replay` nest this under "identification",
/// and the store keeps it with the result.
Json identifyReportJson(const IdentifyResult& result, const std::string& source);

/// A readable table with units, standard errors and 95 % intervals.
std::string identifyReportText(const IdentifyResult& result, const std::string& source);

}  // namespace rapid::app
