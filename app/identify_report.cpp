#include "app/identify_report.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace rapid::app {

ident::FitOptions fitOptionsForTrial(const daq::Trial& trial, ident::FitOptions base,
                                     bool filter_hz_given) {
  if (!filter_hz_given) {
    if (const auto hz = trial.metadata.get("current_filter_hz")) {
      try {
        base.current_filter_hz = std::stod(*hz);
      } catch (const std::exception&) {
        throw std::invalid_argument("metadata current_filter_hz = '" + *hz +
                                    "': expected a number (Hz)");
      }
    }
  }
  return base;
}

IdentifyResult identifyTrial(const daq::Trial& trial, const ident::FitOptions& options,
                             const ident::RigCalibration* rig) {
  if (trial.metadata.trialKind() != daq::TrialKind::kSweep) {
    throw std::invalid_argument(
        "this is a spin-down trial (trial_kind: spindown); identify needs a sweep trial with the "
        "motor installed (calibrate the rig with 'rapid spindown')");
  }
  const ident::FitInput input{trial.time_s,
                              trial.duty,
                              trial.supply_v,
                              trial.current_a,
                              trial.encoder_counts,
                              trial.metadata.sampleRateHz(),
                              trial.metadata.encoderCpr()};
  IdentifyResult result;
  result.disc_bolts = trial.metadata.discBolts();
  result.disc_nuts = trial.metadata.discNuts();
  result.time_gaps = trial.gaps.size();
  result.fit = ident::identifyMotor(input, options);
  if (rig != nullptr) {
    result.own = ident::recoverMotorOwn(result.fit, *rig, result.disc_bolts, result.disc_nuts);
  }
  return result;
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
  j["rmse_v"] = r.fit.rmse_v;
  j["rmse_nm"] = r.fit.rmse_nm;
  j["mse_v2"] = r.fit.mse_v2;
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
  out += row("r", "ohm", r.fit.r_ohm);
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
  if (r.own) {
    out += row("J_E", "kg*m^2 (motor+gearbox, eq. 2.9)", r.own->je_kgm2);
    out += row("c_M", "N*m (motor, eq. 2.11)", r.own->cm_nm);
  } else {
    out += "  J_E, c_M: give --rig RIG.json (from 'rapid spindown') to recover them\n";
  }
  std::snprintf(buf, sizeof buf,
                "  voltage balance: MSE %.4g V^2, RMSE %.4g V\n"
                "  torque balance:  MSE %.4g (N*m)^2, RMSE %.4g N*m\n"
                "  R^2 %.6f   condition number %.3g   disc: %d bolts, %d nuts\n",
                r.fit.mse_v2, r.fit.rmse_v, r.fit.mse_nm2, r.fit.rmse_nm, r.fit.r2,
                r.fit.condition_number, r.disc_bolts, r.disc_nuts);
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
  return out;
}

}  // namespace rapid::app
