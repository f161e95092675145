#pragma once
// The one place a trial becomes an identification: `rapid identify`, `rapid run`/`replay` and
// `rapid batch` all call identifyTrial() and print with the functions below.

#include <optional>
#include <string>

#include "app/cli_json.h"
#include "daq/trial.h"
#include "ident/motor_fit.h"
#include "ident/rig.h"

namespace rapid::app {

struct IdentifyResult {
  ident::FitReport fit;
  std::optional<ident::MotorOwnParameters> own;  ///< J_E, c_M: only with a rig calibration
  int disc_bolts = 0;
  int disc_nuts = 0;
  std::size_t time_gaps = 0;  ///< gaps > 1.5 sample periods the reader reported
};

/// FitOptions for a trial: `base` with the current-filter cut-off taken from the trial's
/// `current_filter_hz` metadata when present and `base` did not override it.
ident::FitOptions fitOptionsForTrial(const daq::Trial& trial, ident::FitOptions base,
                                     bool filter_hz_given);

/// Identifies a sweep trial (and recovers J_E, c_M with a rig, eqs. 2.9 and 2.11).
/// @throws ident::IdentificationRefused when the data cannot support the fit;
///         std::invalid_argument for a spin-down trial or inconsistent metadata.
IdentifyResult identifyTrial(const daq::Trial& trial, const ident::FitOptions& options,
                             const ident::RigCalibration* rig);

/// The report's keys (docs/cli-json.md, "rapid identify"): `source`, `method`, r_ohm, k_nm_per_a,
/// js_kgm2, b_nm_s, cs_nm, je_kgm2, cm_nm (null without a rig), offset_nm (when fitted), each
/// with a `*_se`; rmse_v, rmse_nm, mse_v2, mse_nm2, r2, sample counts, condition_number, loads.
/// No schema keys: `rapid identify` adds them, `run`/`replay` nest this under "identification",
/// and the store keeps it with the result.
Json identifyReportJson(const IdentifyResult& result, const std::string& source);

/// A readable table with units, standard errors and 95 % intervals.
std::string identifyReportText(const IdentifyResult& result, const std::string& source);

}  // namespace rapid::app
