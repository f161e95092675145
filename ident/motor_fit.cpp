#include "ident/motor_fit.h"

#include <cmath>
#include <memory>
#include <string>

#include "ident/motor_fit_stages.h"

namespace rapid::ident {
namespace {

void requireOption(bool ok, const char* field, double value, const char* constraint) {
  if (!ok) {
    throw std::invalid_argument(std::string("FitOptions.") + field + " = " + std::to_string(value) +
                                ": expected " + constraint);
  }
}

}  // namespace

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
  requireOption(smoothing_window_samples >= 1 && smoothing_window_samples % 2 == 1,
                "smoothing_window_samples", smoothing_window_samples, "an odd number >= 1");
  requireOption(std::isfinite(smoothing_sigma_samples) && smoothing_sigma_samples > 0.0,
                "smoothing_sigma_samples", smoothing_sigma_samples, "a finite number > 0");
  requireOption(std::isfinite(min_speed_counts_per_sample) && min_speed_counts_per_sample > 0.0,
                "min_speed_counts_per_sample", min_speed_counts_per_sample, "> 0");
  requireOption(std::isfinite(current_filter_hz) && current_filter_hz > 0.0, "current_filter_hz",
                current_filter_hz, "> 0");
  requireOption(row_stride >= 1 && row_stride <= 8, "row_stride", row_stride, "in [1, 8]");
  if (known_k_nm_per_a) {
    requireOption(std::isfinite(*known_k_nm_per_a) && *known_k_nm_per_a > 0.0, "known_k_nm_per_a",
                  *known_k_nm_per_a, "> 0");
  }
}

Corrections FitOptions::effectiveCorrections() const {
  if (corrections) return *corrections;
  if (method == FitMethod::kPaper)
    return Corrections{false, false, false, false, false, false, false, false};
  return Corrections{};
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options) {
  // Fresh buffers cost more than the identification itself (first-touch page faults of a few MB:
  // docs/benchmarks.md, "Identification"), so callers without a workspace share one per thread.
  thread_local FitWorkspace workspace;
  return identifyMotor(in, options, workspace);
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options, FitWorkspace& workspace) {
  FitWorkspace::Buffers& ws = *workspace.buffers_;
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
  if (n < 2 * stages::kMinRowsPerEquation) {
    throw IdentificationRefused("the trial has " + std::to_string(n) + " samples; at least " +
                                std::to_string(2 * stages::kMinRowsPerEquation) + " are needed");
  }
  const Corrections fix = options.effectiveCorrections();
  const stages::Signals sig = stages::computeSignals(in, options, fix, ws);
  stages::computeRegressorCorrections(in, sig, fix, ws);
  const stages::BalanceComponents volt = stages::voltageBalance(in, sig, options, fix, ws);
  const stages::BalanceComponents tq = stages::torqueBalance(in, sig, options, fix, ws);
  const stages::StackedSystem system(
      volt, tq, stages::Layout::make(options.known_k_nm_per_a.has_value(), options.fit_offset),
      options.known_k_nm_per_a.value_or(0.0));
  return stages::makeReport(system, stages::solveAndRefine(system, fix), sig, n, options, fix, volt,
                            tq);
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
  return own;
}

}  // namespace rapid::ident
