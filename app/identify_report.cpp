#include "app/identify_report.h"

#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include "base/error.h"
#include "base/format.h"
#include "ident/disc_loads.h"

namespace rapid::app {

namespace {

/// The metadata value `key` as a number, if present. @throws std::invalid_argument otherwise.
std::optional<double> metadataNumber(const daq::Trial& trial, const char* key, const char* unit) {
  const auto text = trial.metadata.get(key);
  if (!text) return std::nullopt;
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(*text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text->size() || !std::isfinite(value)) {
    throw std::invalid_argument("metadata " + std::string(key) + " = " + base::quote(*text) +
                                ": expected a number (" + unit + ")");
  }
  return value;
}

}  // namespace

ident::FitOptions fitOptionsForTrial(const daq::Trial& trial, ident::FitOptions base,
                                     bool filter_hz_given) {
  if (!filter_hz_given) {
    if (const auto hz = metadataNumber(trial, "current_filter_hz", "Hz")) {
      base.current_filter_hz = *hz;
    }
  }
  if (!base.inductance_h) base.inductance_h = metadataNumber(trial, "motor_inductance_h", "H");
  if (const auto drive = trial.metadata.get("drive")) {
    if (*drive == "current") {
      base.torque_only = true;
    } else if (*drive != "voltage") {
      throw std::invalid_argument("metadata drive = " + base::quote(*drive) +
                                  ": expected voltage (PWM duty into the armature) or current "
                                  "(a current-controlled drive)");
    }
  }
  return base;
}

ident::FitInput fitInputOf(const daq::Trial& trial) {
  ident::FitInput input{trial.time_s,
                        trial.duty,
                        trial.supply_v,
                        trial.current_a,
                        trial.encoder_counts,
                        trial.metadata.sampleRateHz(),
                        trial.metadata.encoderCpr()};
  if (const auto axis = trial.metadata.get("axis")) {
    if (*axis == "linear") {
      const auto scale = metadataNumber(trial, "scale_m_per_count", "m");
      if (!scale || !(*scale > 0.0)) {
        throw std::invalid_argument(
            "metadata axis = linear: expected scale_m_per_count as well (the linear scale's "
            "metres per count, > 0)");
      }
      input.units_per_count = *scale;
    } else if (*axis != "rotary") {
      throw std::invalid_argument("metadata axis = " + base::quote(*axis) +
                                  ": expected rotary or linear");
    }
  }
  return input;
}

namespace {

void requireSweep(const daq::Trial& trial) {
  if (trial.metadata.trialKind() != daq::TrialKind::kSweep) {
    throw std::invalid_argument(
        "this is a spin-down trial (trial_kind: spindown); identify needs a sweep trial with the "
        "motor installed (calibrate the rig with 'rapid spindown')");
  }
}

}  // namespace

void requireTrialDiscLoad(int bolts, int nuts) {
  try {
    ident::requireDiscLoad(bolts, nuts);
  } catch (const base::InvalidValue& e) {
    throw std::invalid_argument("metadata disc_" + e.field() + ": expected " + e.constraint() +
                                ", got " + e.value());
  }
}

void requireCompleteTrial(const daq::Trial& trial) {
  if (const auto reason = trial.metadata.aborted()) {
    throw ident::IdentificationRefused(
        "the run was aborted (" + *reason +
        "): an aborted trial is not identified (its sweep is cut short; its numbers would pass "
        "for a motor's); re-run the sweep");
  }
}

IdentifyResult identifyTrial(const daq::Trial& trial, const ident::FitOptions& options,
                             const ident::RigCalibration* rig, ident::FitSeries* series) {
  requireSweep(trial);
  requireCompleteTrial(trial);
  if (options.torque_only && !options.known_k_nm_per_a) {
    throw ident::IdentificationRefused(
        "a torque-only identification (the trial says drive: current, or --torque-only was "
        "given) needs the torque constant: identify it with 'rapid identify --k-nm-per-a K' (the "
        "torque balance alone cannot fix the scale of k, J_S, b and c_S; rapid batch, run and "
        "replay identify voltage-driven trials only)");
  }
  const ident::FitInput input = fitInputOf(trial);
  IdentifyResult result;
  result.disc_bolts = trial.metadata.discBolts();
  result.disc_nuts = trial.metadata.discNuts();
  requireTrialDiscLoad(result.disc_bolts, result.disc_nuts);
  result.time_gaps = trial.gaps.size();
  if (series != nullptr) {
    ident::FitWorkspace workspace;  // a report's one fit: the per-thread one stays as it was
    result.fit = ident::identifyMotor(input, options, workspace, series);
  } else {
    result.fit = ident::identifyMotor(input, options);
  }
  if (rig != nullptr) {
    result.own = ident::recoverMotorOwn(result.fit, *rig, result.disc_bolts, result.disc_nuts);
  }
  return result;
}

void validateOnTrial(IdentifyResult& result, const ident::FitOptions& options,
                     const daq::Trial& estimation, const daq::Trial& validation,
                     const std::string& validation_source) {
  requireSweep(validation);
  result.validation =
      ident::validateMotor(result.fit, options, fitInputOf(estimation), fitInputOf(validation));
  result.validation_source = validation_source;
}

Json identifyReportJson(const IdentifyResult& r, const std::string& source) {
  Json j = Json::object();
  j["source"] = source;
  j["method"] = std::string(ident::toString(r.fit.method));
  putEstimate(j, "r_ohm", r.fit.r_ohm);
  putEstimate(j, "k_nm_per_a", r.fit.k_nm_per_a);
  j["k_given"] = r.fit.k_was_given;
  putEstimate(j, "js_kgm2", r.fit.js_kgm2);
  putEstimate(j, "b_nm_s", r.fit.b_nm_s);
  putEstimate(j, "cs_nm", r.fit.cs_nm);
  putEstimate(j, "je_kgm2", r.own ? std::optional(r.own->je_kgm2) : std::nullopt);
  putEstimate(j, "cm_nm", r.own ? std::optional(r.own->cm_nm) : std::nullopt);
  if (r.fit.offset_nm) putEstimate(j, "offset_nm", *r.fit.offset_nm);
  if (r.fit.current_lag_s) putEstimate(j, "current_lag_s", *r.fit.current_lag_s);
  j["torque_only"] = r.fit.torque_only;
  j["not_identified"] = r.fit.not_identified;
  j["rmse_v"] = numberOrNull(r.fit.rmse_v);
  j["rmse_nm"] = r.fit.rmse_nm;
  j["mse_v2"] = numberOrNull(r.fit.mse_v2);
  j["mse_nm2"] = r.fit.mse_nm2;
  j["r2"] = r.fit.r2;
  j["n_used"] = r.fit.n_used;
  j["n_rows"] = r.fit.n_rows;
  j["n_total"] = r.fit.n_total;
  j["n_still"] = r.fit.n_still;
  j["n_edge"] = r.fit.n_edge;
  j["condition_number"] = r.fit.condition_number;
  j["disc_bolts"] = r.disc_bolts;
  j["disc_nuts"] = r.disc_nuts;
  j["time_gaps"] = r.time_gaps;
  j["electrical_tau_s"] = r.fit.electrical_tau_s;
  j["current_filter_tau_s"] = r.fit.current_filter_tau_s;
  j["supply_r_ohm"] = r.fit.supply_r_ohm;
  j["warnings"] = r.fit.warnings;
  if (r.validation) j["validation"] = validationJson(*r.validation, r.validation_source);
  return j;
}

Json validationJson(const ident::ValidationReport& v, const std::string& source) {
  Json j = Json::object();
  j["source"] = source;
  j["n_samples"] = v.n_samples;
  j["speed_fit_pct"] = numberOrNull(v.speed_fit_pct);
  j["current_fit_pct"] = numberOrNull(v.current_fit_pct);
  j["estimation_speed_fit_pct"] = numberOrNull(v.estimation_speed_fit_pct);
  j["estimation_current_fit_pct"] = numberOrNull(v.estimation_current_fit_pct);
  j["voltage_rmse_v"] = numberOrNull(v.voltage_rmse_v);
  j["torque_rmse_nm"] = numberOrNull(v.torque_rmse_nm);
  j["poor"] = v.poor;
  j["reason"] = v.reason;
  return j;
}

namespace {

std::string row(const char* name, const char* unit, const ident::ParameterEstimate& e) {
  char buf[160];
  std::snprintf(buf, sizeof buf, "  %-5s %12.5g  ± %-10.3g  [%.5g, %.5g]  %s\n", name, e.value,
                e.se, e.ci95Low(), e.ci95High(), unit);
  return buf;
}

}  // namespace

std::string identifyReportText(const IdentifyResult& r, const std::string& source) {
  std::string out;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s  (method %s, %zu of %zu samples used)\n", source.c_str(),
                std::string(ident::toString(r.fit.method)).c_str(), r.fit.n_used, r.fit.n_total);
  out += buf;
  out += "  param        value  ± std.err    95 % interval                   unit\n";
  if (r.fit.torque_only) {
    out += "  r       not identified (torque balance alone: the log holds no voltage)\n";
  } else {
    out += row("r", "ohm", r.fit.r_ohm);
  }
  if (r.fit.k_was_given) {
    std::snprintf(buf, sizeof buf, "  %-5s %12.5g  (given)                                   %s\n",
                  "k", r.fit.k_nm_per_a.value, "N*m/A");
    out += buf;
  } else {
    out += row("k", "N*m/A", r.fit.k_nm_per_a);
  }
  out += row("J_S", "kg*m^2", r.fit.js_kgm2);
  out += row("b", "N*m*s", r.fit.b_nm_s);
  out += row("c_S", "N*m", r.fit.cs_nm);
  if (r.fit.offset_nm) out += row("tau0", "N*m (offset)", *r.fit.offset_nm);
  if (r.fit.current_lag_s) out += row("lag", "s (drive current lag)", *r.fit.current_lag_s);
  if (r.own) {
    out += row("J_E", "kg*m^2 (motor+gearbox, eq. 2.9)", r.own->je_kgm2);
    out += row("c_M", "N*m (motor, eq. 2.11)", r.own->cm_nm);
  } else {
    out += "  J_E, c_M: give --rig RIG.json (from 'rapid spindown') to recover them\n";
  }
  if (!r.fit.torque_only) {
    std::snprintf(buf, sizeof buf, "  voltage balance: MSE %.4g V^2, RMSE %.4g V\n", r.fit.mse_v2,
                  r.fit.rmse_v);
    out += buf;
  }
  std::snprintf(buf, sizeof buf,
                "  torque balance:  MSE %.4g (N*m)^2, RMSE %.4g N*m\n"
                "  R^2 %.6f   condition number %.3g   disc: %d bolts, %d nuts\n",
                r.fit.mse_nm2, r.fit.rmse_nm, r.fit.r2, r.fit.condition_number, r.disc_bolts,
                r.disc_nuts);
  out += buf;
  std::snprintf(buf, sizeof buf, "  excluded: %zu not moving, %zu at stencil edges/reversals\n",
                r.fit.n_still, r.fit.n_edge);
  out += buf;
  if (r.time_gaps > 0) {
    std::snprintf(buf, sizeof buf,
                  "  warning: %zu time gaps > 1.5 sample periods in the trial (rows around them "
                  "are excluded)\n",
                  r.time_gaps);
    out += buf;
  }
  for (const std::string& w : r.fit.warnings) out += "  warning: " + w + "\n";
  if (r.validation) {
    const ident::ValidationReport& v = *r.validation;
    std::snprintf(buf, sizeof buf,
                  "  validation on %s (%zu samples, free-run simulation):\n"
                  "    speed fit   %7.2f %%  (estimation trial %.2f %%)\n",
                  r.validation_source.c_str(), v.n_samples, v.speed_fit_pct,
                  v.estimation_speed_fit_pct);
    out += buf;
    if (std::isfinite(v.current_fit_pct)) {
      std::snprintf(buf, sizeof buf, "    current fit %7.2f %%  (estimation trial %.2f %%)\n",
                    v.current_fit_pct, v.estimation_current_fit_pct);
      out += buf;
    }
    if (std::isfinite(v.voltage_rmse_v)) {
      std::snprintf(buf, sizeof buf, "    one-step voltage balance RMSE %.4g V\n",
                    v.voltage_rmse_v);
      out += buf;
    }
    std::snprintf(buf, sizeof buf, "    one-step torque balance RMSE  %.4g N*m\n",
                  v.torque_rmse_nm);
    out += buf;
    if (v.poor) out += "    POOR VALIDATION: " + v.reason + "\n";
  }
  return out;
}

}  // namespace rapid::app
