// Every double of every FitReport, in hexadecimal floating point (%a, exact), for the fixture
// trials and a set of simulated trials under the option combinations the CLI offers. Run it
// before and after a change that must not move any result (a refactoring) and diff the outputs:
//
//   build/tests/fit_digest > before.txt; (change, rebuild); build/tests/fit_digest | diff
//   before.txt -
//
// A refusal prints its message instead, so refusals are compared too.

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "daq/bench_model.h"
#include "daq/sweep.h"
#include "daq/trial_file.h"
#include "ident/motor_fit.h"

namespace {

using namespace rapid;

void printEstimate(const char* name, const ident::ParameterEstimate& e) {
  std::printf(" %s=%a±%a", name, e.value, e.se);
}

void digest(const std::string& label, const daq::Trial& t, const ident::FitOptions& o) {
  const ident::FitInput in{t.time_s,
                           t.duty,
                           t.supply_v,
                           t.current_a,
                           t.encoder_counts,
                           t.metadata.sampleRateHz(),
                           t.metadata.encoderCpr()};
  std::printf("%s:", label.c_str());
  try {
    const ident::FitReport r = ident::identifyMotor(in, o);
    printEstimate("r", r.r_ohm);
    printEstimate("k", r.k_nm_per_a);
    printEstimate("J", r.js_kgm2);
    printEstimate("b", r.b_nm_s);
    printEstimate("c", r.cs_nm);
    if (r.offset_nm) printEstimate("off", *r.offset_nm);
    std::printf(" mse_v=%a rmse_v=%a mse_t=%a rmse_t=%a r2=%a cond=%a", r.mse_v2, r.rmse_v,
                r.mse_nm2, r.rmse_nm, r.r2, r.condition_number);
    std::printf(" n=%zu used=%zu rows=%zu still=%zu edge=%zu given=%d\n", r.n_total, r.n_used,
                r.n_rows, r.n_still, r.n_edge, r.k_was_given ? 1 : 0);
  } catch (const std::exception& e) {
    std::printf(" refused: %s\n", e.what());
  }
}

/// The option combinations: default, paper, each correction off, k given, offset, strides,
/// a wider window, no RC-lag filter frequency change.
std::vector<std::pair<std::string, ident::FitOptions>> optionSets() {
  std::vector<std::pair<std::string, ident::FitOptions>> sets;
  sets.emplace_back("default", ident::FitOptions{});
  ident::FitOptions paper;
  paper.method = ident::FitMethod::kPaper;
  sets.emplace_back("paper", paper);
  const std::vector<std::pair<const char*, bool ident::Corrections::*>> flags{
      {"no-align", &ident::Corrections::align_duty},
      {"no-point", &ident::Corrections::point_speed},
      {"no-kinks", &ident::Corrections::duty_step_kinks},
      {"no-smooth", &ident::Corrections::consistent_smoothing},
      {"no-lag", &ident::Corrections::current_filter_lag},
      {"no-interval", &ident::Corrections::interval_current},
      {"no-guard", &ident::Corrections::reversal_guard},
      {"no-weight", &ident::Corrections::weight_balances}};
  for (const auto& [name, flag] : flags) {
    ident::FitOptions o;
    ident::Corrections c;
    c.*flag = false;
    o.corrections = c;
    sets.emplace_back(name, o);
  }
  ident::FitOptions k_given;
  k_given.known_k_nm_per_a = 0.361;
  sets.emplace_back("k-given", k_given);
  ident::FitOptions offset;
  offset.fit_offset = true;
  sets.emplace_back("offset", offset);
  ident::FitOptions both = k_given;
  both.fit_offset = true;
  sets.emplace_back("k-given+offset", both);
  for (int stride : {1, 3}) {
    ident::FitOptions o;
    o.row_stride = stride;
    sets.emplace_back("stride" + std::to_string(stride), o);
  }
  ident::FitOptions wide;
  wide.smoothing_window_samples = 41;
  wide.smoothing_sigma_samples = 7.0;
  wide.current_filter_hz = 120.0;
  wide.min_speed_counts_per_sample = 2.0;
  sets.emplace_back("wide", wide);
  return sets;
}

}  // namespace

int main() {
  std::vector<std::pair<std::string, daq::Trial>> trials;
  const std::filesystem::path fixtures = std::filesystem::path(RAPID_SOURCE_DIR) / "fixtures";
  for (const char* name : {"amax22-sim-01.csv", "amax22-sim-02.csv", "amax22-sim-03.csv"}) {
    trials.emplace_back(name, daq::readTrialFile(fixtures / "trials" / name));
  }
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    daq::BenchPlantParameters p;
    if (seed == 2) p.offset_nm = 0.004;
    if (seed == 3) p.stiction_nm = 3.0 * p.cs_nm;
    daq::SweepOptions sweep;
    if (seed == 3) sweep.sample_rate_hz = 200.0;
    sweep.supply_nominal_v = p.supply_nominal_v;
    daq::BenchPlant plant(p, seed);
    trials.emplace_back(
        "sim-seed" + std::to_string(seed),
        daq::simulateTrial(plant, daq::Sweep(sweep).duties(), sweep.sample_rate_hz));
  }
  for (const auto& [trial_name, trial] : trials) {
    for (const auto& [option_name, options] : optionSets()) {
      digest(trial_name + " " + option_name, trial, options);
    }
  }
  return 0;
}
