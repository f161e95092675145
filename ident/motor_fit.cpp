#include "ident/motor_fit.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "base/check.h"
#include "base/error.h"
#include "base/format.h"
#include "ident/motor_fit_stages.h"

namespace rapid::ident {

FitWorkspace::FitWorkspace() : buffers_(std::make_unique<Buffers>()) {}
FitWorkspace::~FitWorkspace() = default;
FitWorkspace::FitWorkspace(FitWorkspace&&) noexcept = default;
FitWorkspace& FitWorkspace::operator=(FitWorkspace&&) noexcept = default;

std::string_view toString(FitMethod m) {
  switch (m) {
    case FitMethod::kPaper:
      return "paper";
    case FitMethod::kWeighted:
      return "weighted";
  }
  return "unknown";
}

FitMethod fitMethodFromString(std::string_view s) {
  if (s == "paper") return FitMethod::kPaper;
  if (s == "weighted") return FitMethod::kWeighted;
  throw std::invalid_argument("unknown identification method '" + std::string(s) +
                              "': expected 'weighted' or 'paper'");
}

void FitOptions::validate() const {
  using base::Range;
  base::require("FitOptions.smoothing_window_s", smoothing_window_s, Range::nonNegative());
  base::require("FitOptions.smoothing_sigma_s", smoothing_sigma_s, Range::positive());
  if (smoothing_window_samples) {
    base::requireThat(*smoothing_window_samples >= 1 && *smoothing_window_samples % 2 == 1,
                      "FitOptions.smoothing_window_samples", *smoothing_window_samples,
                      "an odd number >= 1");
  }
  if (smoothing_sigma_samples) {
    base::require("FitOptions.smoothing_sigma_samples", *smoothing_sigma_samples,
                  Range::positive());
  }
  base::require("FitOptions.min_speed_counts_per_sample", min_speed_counts_per_sample,
                Range::positive());
  base::require("FitOptions.current_filter_hz", current_filter_hz, Range::positive());
  if (inductance_h) base::require("FitOptions.inductance_h", *inductance_h, Range::nonNegative());
  base::require("FitOptions.row_spacing_s", row_spacing_s, Range::nonNegative());
  if (row_stride) {
    base::require("FitOptions.row_stride", *row_stride, Range::closed(1, 1000).integer());
  }
  if (known_k_nm_per_a) {
    base::require("FitOptions.known_k_nm_per_a", *known_k_nm_per_a, Range::positive());
  }
  if (torque_only && !known_k_nm_per_a) {
    throw base::InvalidValue("FitOptions.torque_only",
                             "known_k_nm_per_a as well (the torque balance alone cannot fix the "
                             "scale of k, J_S, b, c_S)",
                             "true without it");
  }
}

Corrections FitOptions::effectiveCorrections() const {
  if (corrections) return *corrections;
  if (method == FitMethod::kPaper) return Corrections::none();
  return Corrections{};
}

FitOptions::Sampled FitOptions::sampledAt(double sample_rate_hz) const {
  Sampled s;
  // The nearest odd number of taps to the window in seconds.
  s.window =
      smoothing_window_samples
          ? *smoothing_window_samples
          : 2 * static_cast<int>(std::lround((smoothing_window_s * sample_rate_hz - 1.0) / 2.0)) +
                1;
  s.window = std::max(s.window, 1);
  s.sigma = smoothing_sigma_samples ? *smoothing_sigma_samples : smoothing_sigma_s * sample_rate_hz;
  s.stride = row_stride
                 ? *row_stride
                 : std::max(1, static_cast<int>(std::lround(row_spacing_s * sample_rate_hz)));
  return s;
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options) {
  // Fresh buffers cost more than the identification itself (first-touch page faults of a few MB:
  // docs/benchmarks.md, "Identification"), so callers without a workspace share one per thread.
  thread_local FitWorkspace workspace;
  return identifyMotor(in, options, workspace);
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options, FitWorkspace& workspace) {
  return identifyMotor(in, options, workspace, nullptr);
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options, FitWorkspace& workspace,
                        FitSeries* series) {
  FitWorkspace::Buffers& ws = *workspace.buffers_;
  // Only this call keeps rows, however it ends (a refusal throws from any stage).
  struct KeepRows {
    FitWorkspace::Buffers& ws;
    ~KeepRows() { ws.keep_rows = false; }
  } const keep{ws};
  ws.keep_rows = series != nullptr;
  options.validate();
  const std::size_t n = in.time_s.size();
  if (in.duty.size() != n || in.supply_v.size() != n || in.current_a.size() != n ||
      in.encoder_counts.size() != n) {
    throw std::invalid_argument("identifyMotor: the five columns differ in length");
  }
  if (!(in.sample_rate_hz > 0.0) || !std::isfinite(in.sample_rate_hz)) {
    throw std::invalid_argument("identifyMotor: sample_rate_hz must be > 0");
  }
  if (in.encoder_cpr <= 0) throw std::invalid_argument("identifyMotor: encoder_cpr must be > 0");
  if (!(in.units_per_count >= 0.0) || !std::isfinite(in.units_per_count)) {
    throw std::invalid_argument("identifyMotor: units_per_count must be >= 0");
  }
  if (n < 2 * stages::kMinRowsPerEquation) {
    throw IdentificationRefused("the trial has " + std::to_string(n) + " samples; at least " +
                                std::to_string(2 * stages::kMinRowsPerEquation) + " are needed");
  }
  const Corrections fix = options.effectiveCorrections();
  if (!options.torque_only &&
      std::all_of(in.duty.begin(), in.duty.end(), [](double d) { return d == 0.0; })) {
    throw IdentificationRefused(
        "the duty column is all zero: the trial carries no voltage excitation (a log of a "
        "current-controlled drive?); identify the torque balance alone with --torque-only and "
        "--k-nm-per-a K (FitOptions::torque_only)");
  }
  const stages::Layout layout = stages::Layout::make(options.known_k_nm_per_a.has_value(),
                                                     options.fit_offset, options.torque_only);
  std::optional<double> r_for_tau_e;
  for (int pass = 0;; ++pass) {
    const stages::Signals sig = stages::computeSignals(in, options, fix, ws, r_for_tau_e);
    stages::computeRegressorSignals(in, sig, fix, ws);
    const stages::BalanceComponents volt = options.torque_only
                                               ? stages::BalanceComponents{}
                                               : stages::voltageBalance(in, sig, options, fix, ws);
    const stages::BalanceComponents tq = stages::torqueBalance(in, sig, options, fix, ws);
    const stages::StackedSystem system(volt, tq, layout, options.known_k_nm_per_a.value_or(0.0));
    const stages::StackedSolution solution = stages::solveAndRefine(system, fix);
    FitReport report = stages::makeReport(system, solution, sig, n, options, fix, volt, tq);
    // The first pass took τ_e = L/r from a quick estimate of r. An error δ in τ_e moves r by
    // about δ·k²/J_S (the lag trades against the resistance), so pass again with the fitted r
    // when that shift would exceed 1e-5 of r.
    if (pass == 0 && sig.tau_e_s > 0.0) {
      const double tau_fit = *options.inductance_h / report.r_ohm.value;
      const double shift = std::abs(tau_fit - sig.tau_e_s) * report.k_nm_per_a.value *
                           report.k_nm_per_a.value / (report.js_kgm2.value * report.r_ohm.value);
      if (shift > 1e-5) {
        r_for_tau_e = report.r_ohm.value;
        continue;
      }
    }
    if (series != nullptr) {
      // The same rows, unreduced: a system over the kept components evaluates each of them.
      stages::BalanceComponents full_volt, full_tq;
      if (!options.torque_only) full_volt.r = std::move(ws.kept_voltage);
      full_volt.rows = volt.rows;
      full_tq.r = std::move(ws.kept_torque);
      full_tq.rows = tq.rows;
      const stages::StackedSystem full(full_volt, full_tq, layout,
                                       options.known_k_nm_per_a.value_or(0.0));
      const Eigen::VectorXd x = stages::physicalEstimate(solution, system).x;
      *series = FitSeries{};
      series->weight_v = solution.weight_v;
      series->weight_t = solution.weight_t;
      series->interval_torque = fix.interval_current;
      if (!options.torque_only) {
        full.voltageSides(solution.refinement, x, series->voltage.measured,
                          series->voltage.estimated);
        series->voltage.sample = ws.volt_rows;
      }
      full.torqueSides(solution.refinement, x, series->torque.measured, series->torque.estimated);
      series->torque.sample = ws.torque_rows;
    }
    return report;
  }
}

MotorOwnParameters recoverMotorOwn(const FitReport& fit, const RigCalibration& rig, int bolts,
                                   int nuts) {
  if (bolts < 0 || nuts < 0) {
    throw std::invalid_argument("recoverMotorOwn: negative bolt or nut count");
  }
  const double disc = rig.discInertiaKgm2(bolts, nuts);
  MotorOwnParameters own;
  // eq. 2.9: J_S = J_B + n_b·J_bolt + n_n·J_nut + J_E; the rig terms are taken as exact.
  own.je_kgm2 = {fit.js_kgm2.value - disc, fit.js_kgm2.se};
  // eq. 2.11: c_S = α + β·(J_S − J_E) + c_M, and J_S − J_E is the disc-side inertia.
  own.cm_nm = {fit.cs_nm.value - rig.alpha_nm - rig.beta_per_s2 * disc, fit.cs_nm.se};
  // The motor's own inertia is what the data must support: the disc's is subtracted exactly, so
  // a J_E at or below zero (or within its error of it) means the loads or the rig are wrong.
  if (!(own.je_kgm2.value > own.je_kgm2.se)) {
    throw IdentificationRefused(
        "recovered J_E = " + base::shortestDecimal(own.je_kgm2.value) + " ± " +
        base::shortestDecimal(own.je_kgm2.se) + " (J_S " +
        base::shortestDecimal(fit.js_kgm2.value) + " minus the disc's " +
        base::shortestDecimal(disc) + " with " + std::to_string(bolts) + " bolts, " +
        std::to_string(nuts) +
        " nuts) is not supported above zero: check the trial's disc_bolts/disc_nuts and the rig "
        "file");
  }
  return own;
}

}  // namespace rapid::ident
