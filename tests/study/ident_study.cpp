// The identification studies behind docs/identification.md, on simulated sweeps of plants with
// known parameters. Each prints Markdown tables.
//
//   build/tests/ident_study [SEEDS [STICTION_OVER_CS [ROW_STRIDE]]]
//       (defaults 10, 1.3, the default stride) The bias study: the paper's plain method, the
//       corrections added one at a time, and each correction removed from the default; relative
//       errors (mean ± standard deviation over seeds) and the reported standard errors.
//   build/tests/ident_study axes [SEEDS [AXIS]]
//       (default 10 seeds, every axis) The benches of tests/study/bench_axes.h: bias, spread,
//       reported standard error and 95 % interval coverage of every parameter, per bench, and a
//       coverage table per parameter.
//   build/tests/ident_study torque [SEEDS]
//       (default 10 seeds) Torque-only identification (FitOptions::torque_only) of current-
//       controlled axes under position control at 1 kHz, a rotary disc and a linear carriage:
//       bias, spread, standard error and coverage of J_S, b, c_S.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "../ident/simulated_trial.h"
#include "bench_axes.h"
#include "daq/bench_model.h"
#include "daq/sweep.h"
#include "ident/motor_fit.h"

namespace {

using rapid::ident::Corrections;

struct Case {
  std::string name;
  Corrections corrections;
};

struct Stats {
  double sum = 0, sum2 = 0;
  int n = 0;
  void add(double x) {
    sum += x;
    sum2 += x * x;
    ++n;
  }
  [[nodiscard]] double mean() const { return n ? sum / n : std::nan(""); }
  [[nodiscard]] double sd() const {
    return n > 1 ? std::sqrt(std::max(0.0, (sum2 - sum * sum / n) / (n - 1))) : 0.0;
  }
};

}  // namespace

int correctionsStudy(int argc, char** argv) {
  using namespace rapid;
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 10;
  daq::BenchPlantParameters p;
  // Optional: stiction as a multiple of c_S (default plant: 1.3).
  if (argc > 2) p.stiction_nm = std::atof(argv[2]) * p.cs_nm;
  // Optional: FitOptions::row_stride (default: FitOptions::row_spacing_s).
  const int stride = argc > 3 ? std::atoi(argv[3]) : 0;
  const daq::SweepOptions sweep;
  const auto duties = daq::Sweep(sweep).duties();

  const Corrections none = Corrections::none();
  std::vector<Case> cases{{"paper (plain pipeline)", none}};
  Corrections c = none;
  c.align_duty = true;
  cases.push_back({"+ duty/sensor alignment", c});
  c.consistent_smoothing = true;
  cases.push_back({"+ consistent smoothing", c});
  c.current_filter_lag = true;
  cases.push_back({"+ current RC lag", c});
  c.interval_current = true;
  cases.push_back({"+ interval torque balance", c});
  c.point_speed = true;
  cases.push_back({"+ 4th-order point speeds", c});
  c.duty_step_kinks = true;
  cases.push_back({"+ duty-step kinks", c});
  c.reversal_guard = true;
  cases.push_back({"+ reversal guard", c});
  c.weight_balances = true;
  cases.push_back({"+ weighting", c});
  c.current_as_output = true;
  cases.push_back({"+ current as output = **default**", c});
  const Corrections all = c;
  const auto without = [&](const char* name, bool Corrections::*flag) {
    Corrections d = all;
    d.*flag = false;
    cases.push_back({std::string("default without ") + name, d});
  };
  without("alignment", &Corrections::align_duty);
  without("consistent smoothing", &Corrections::consistent_smoothing);
  without("RC lag", &Corrections::current_filter_lag);
  without("interval balance", &Corrections::interval_current);
  without("point speeds", &Corrections::point_speed);
  without("kinks", &Corrections::duty_step_kinks);
  without("reversal guard", &Corrections::reversal_guard);
  without("weighting", &Corrections::weight_balances);
  without("current as output", &Corrections::current_as_output);

  std::vector<std::vector<Stats>> err(cases.size(), std::vector<Stats>(6));
  std::vector<std::vector<Stats>> se(cases.size(), std::vector<Stats>(5));
  std::vector<int> refused(cases.size(), 0);
  for (int seed = 1; seed <= seeds; ++seed) {
    daq::BenchPlant plant(p, static_cast<std::uint64_t>(seed));
    const daq::Trial t = daq::simulateTrial(plant, duties, sweep.sample_rate_hz);
    const ident::FitInput in{t.time_s,     t.duty,           t.supply_v,
                             t.current_a,  t.encoder_counts, sweep.sample_rate_hz,
                             p.encoder_cpr};
    for (std::size_t i = 0; i < cases.size(); ++i) {
      ident::FitOptions o;
      o.corrections = cases[i].corrections;
      if (stride > 0) o.row_stride = stride;
      o.inductance_h = p.inductance_h;  // the motor file's, as `rapid run` records it
      try {
        const auto r = ident::identifyMotor(in, o);
        const auto pct = [](double a, double b) { return 100.0 * (a - b) / b; };
        err[i][0].add(pct(r.r_ohm.value, p.r_ohm));
        err[i][1].add(pct(r.k_nm_per_a.value, p.k_nm_per_a));
        err[i][2].add(pct(r.js_kgm2.value, p.js_kgm2));
        err[i][3].add(pct(r.b_nm_s.value, p.b_nm_s));
        err[i][4].add(pct(r.cs_nm.value, p.cs_nm));
        err[i][5].add(static_cast<double>(r.n_used));
        se[i][0].add(100.0 * r.r_ohm.se / p.r_ohm);
        se[i][1].add(100.0 * r.k_nm_per_a.se / p.k_nm_per_a);
        se[i][2].add(100.0 * r.js_kgm2.se / p.js_kgm2);
        se[i][3].add(100.0 * r.b_nm_s.se / p.b_nm_s);
        se[i][4].add(100.0 * r.cs_nm.se / p.cs_nm);
      } catch (const std::exception&) {
        ++refused[i];
      }
    }
  }
  std::printf("| method | r | k | J_S | b | c_S | rows used |\n|---|---|---|---|---|---|---|\n");
  for (std::size_t i = 0; i < cases.size(); ++i) {
    std::printf("| %s |", cases[i].name.c_str());
    for (int j = 0; j < 5; ++j) {
      std::printf(" %+.2f ± %.2f %% |", err[i][j].mean(), err[i][j].sd());
    }
    std::printf(" %.0f |", err[i][5].mean());
    if (refused[i]) std::printf(" (%d refused)", refused[i]);
    std::printf("\n");
  }
  std::printf(
      "\nReported standard error (mean over seeds, %% of truth) vs. the seed-to-seed "
      "spread above:\n\n| method | r | k | J_S | b | c_S |\n|---|---|---|---|---|---|\n");
  for (std::size_t i = 0; i < cases.size(); ++i) {
    if (cases[i].name.find("default") == std::string::npos &&
        cases[i].name.find("paper") == std::string::npos) {
      continue;
    }
    std::printf("| %s |", cases[i].name.c_str());
    for (int j = 0; j < 5; ++j) std::printf(" %.3f %% |", se[i][j].mean());
    std::printf("\n");
  }
  std::printf("\n%d seeds; relative error (estimate − truth)/truth, mean ± std over seeds.\n",
              seeds);
  return 0;
}

namespace {

using rapid::study::BenchCase;

constexpr int kParams = 5;
constexpr const char* kParamNames[kParams] = {"r", "k", "J_S", "b", "c_S"};

struct CaseResult {
  std::vector<Stats> err = std::vector<Stats>(kParams);  // % of truth
  std::vector<Stats> se = std::vector<Stats>(kParams);   // % of truth
  std::vector<int> covered = std::vector<int>(kParams, 0);
  int trials = 0;
  int refused = 0;
  std::string refusal;
};

CaseResult runCase(const BenchCase& c, int seeds) {
  using namespace rapid;
  CaseResult res;
  const auto duties = daq::Sweep(c.sweep).duties();
  const double truth[kParams] = {c.plant.r_ohm, c.plant.k_nm_per_a, c.plant.js_kgm2, c.plant.b_nm_s,
                                 c.plant.cs_nm};
  for (int seed = 1; seed <= seeds; ++seed) {
    daq::BenchPlant plant(c.plant, static_cast<std::uint64_t>(seed));
    const daq::Trial t = daq::simulateTrial(plant, duties, c.sweep.sample_rate_hz);
    const ident::FitInput in{t.time_s,           t.duty,           t.supply_v,
                             t.current_a,        t.encoder_counts, c.sweep.sample_rate_hz,
                             c.plant.encoder_cpr};
    ident::FitOptions o;  // what `rapid identify` uses: the defaults and the trial's metadata
    o.current_filter_hz = c.plant.current_filter_hz;
    o.inductance_h = c.plant.inductance_h;
    try {
      const ident::FitReport r = ident::identifyMotor(in, o);
      const ident::ParameterEstimate* e[kParams] = {&r.r_ohm, &r.k_nm_per_a, &r.js_kgm2, &r.b_nm_s,
                                                    &r.cs_nm};
      for (int j = 0; j < kParams; ++j) {
        res.err[j].add(100.0 * (e[j]->value - truth[j]) / truth[j]);
        res.se[j].add(100.0 * e[j]->se / truth[j]);
        if (e[j]->ci95Low() <= truth[j] && truth[j] <= e[j]->ci95High()) ++res.covered[j];
      }
      ++res.trials;
    } catch (const std::exception& ex) {
      ++res.refused;
      res.refusal = ex.what();
    }
  }
  return res;
}

int axesStudy(int argc, char** argv) {
  const int seeds = argc > 2 ? std::atoi(argv[2]) : 10;
  const std::string only = argc > 3 ? argv[3] : "";
  std::vector<BenchCase> cases;
  for (const BenchCase& c : rapid::study::benchAxes()) {
    if (only.empty() || c.axis == only || c.axis == "default") cases.push_back(c);
  }
  std::vector<CaseResult> results;
  std::printf(
      "| axis | bench | r | k | J_S | b | c_S | trials |\n|---|---|---|---|---|---|---|---|\n");
  for (const BenchCase& c : cases) {
    results.push_back(runCase(c, seeds));
    const CaseResult& r = results.back();
    std::printf("| %s | %s |", c.axis.c_str(), c.value.c_str());
    for (int j = 0; j < kParams; ++j) {
      std::printf(" %+.2f ± %.2f %% (SE %.2f %%) |", r.err[j].mean(), r.err[j].sd(),
                  r.se[j].mean());
    }
    std::printf(" %d", r.trials);
    if (r.refused) std::printf(", %d refused: %s", r.refused, r.refusal.c_str());
    std::printf(" |\n");
    std::fflush(stdout);
  }
  std::printf("\n95 %% interval coverage of the truth (trials whose interval holds it):\n\n");
  std::printf("| axis | bench |");
  for (const char* name : kParamNames) std::printf(" %s |", name);
  std::printf("\n|---|---|---|---|---|---|---|\n");
  std::vector<int> covered(kParams, 0);
  int trials = 0;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    std::printf("| %s | %s |", cases[i].axis.c_str(), cases[i].value.c_str());
    for (int j = 0; j < kParams; ++j) {
      std::printf(" %d/%d |", results[i].covered[j], results[i].trials);
      covered[j] += results[i].covered[j];
    }
    trials += results[i].trials;
    std::printf("\n");
  }
  std::printf("| **all** | |");
  for (int j = 0; j < kParams; ++j) {
    std::printf(" **%.1f %%** |", trials ? 100.0 * covered[j] / trials : 0.0);
  }
  std::printf(
      "\n\n%d seeds per bench; relative error (estimate − truth)/truth, mean ± std over "
      "seeds, and the mean reported standard error.\n",
      seeds);
  return 0;
}

}  // namespace

namespace {

/// The drives of tests/ident/torque_only_test.cpp (tests/ident/simulated_trial.h) with their
/// position-control gains and amplitude.
struct TorqueCase {
  const char* name;
  rapid::daq::BenchPlantParameters plant;
  double kp, kd, amplitude;
};

std::vector<TorqueCase> torqueCases() {
  using rapid::ident::testing::currentDriveDisc;
  using rapid::ident::testing::linearCarriage;
  return {
      {"rotary disc, current drive", currentDriveDisc(), 8.0, 0.15, 3.0},
      {"linear carriage, force drive (SI: kg, N*s/m, N)", linearCarriage(), 4000.0, 60.0, 0.05}};
}

int torqueStudy(int argc, char** argv) {
  using namespace rapid;
  const int seeds = argc > 2 ? std::atoi(argv[2]) : 10;
  std::printf(
      "| axis | J_S | b | c_S | coverage J_S, b, c_S | trials |\n|---|---|---|---|---|---|\n");
  for (const TorqueCase& c : torqueCases()) {
    const double truth[3] = {c.plant.js_kgm2, c.plant.b_nm_s, c.plant.cs_nm};
    std::vector<Stats> err(3), se(3);
    int covered[3] = {0, 0, 0};
    int trials = 0, refused = 0;
    for (int seed = 1; seed <= seeds; ++seed) {
      const daq::Trial t = ident::testing::simulatePositionControl(
          c.plant, static_cast<std::uint64_t>(seed), 30.0, 1000.0, c.kp, c.kd, c.amplitude);
      ident::FitInput in{t.time_s,         t.duty, t.supply_v,         t.current_a,
                         t.encoder_counts, 1000.0, c.plant.encoder_cpr};
      in.units_per_count = c.plant.scale_per_count;
      ident::FitOptions o;
      o.torque_only = true;
      o.known_k_nm_per_a = c.plant.k_nm_per_a;
      o.current_filter_hz = c.plant.current_filter_hz;
      try {
        const ident::FitReport r = ident::identifyMotor(in, o);
        const ident::ParameterEstimate* e[3] = {&r.js_kgm2, &r.b_nm_s, &r.cs_nm};
        for (int j = 0; j < 3; ++j) {
          err[j].add(100.0 * (e[j]->value - truth[j]) / truth[j]);
          se[j].add(100.0 * e[j]->se / truth[j]);
          covered[j] += e[j]->ci95Low() <= truth[j] && truth[j] <= e[j]->ci95High();
        }
        ++trials;
      } catch (const std::exception&) {
        ++refused;
      }
    }
    std::printf("| %s |", c.name);
    for (int j = 0; j < 3; ++j) {
      std::printf(" %+.2f ± %.2f %% (SE %.2f %%) |", err[j].mean(), err[j].sd(), se[j].mean());
    }
    std::printf(" %d/%d, %d/%d, %d/%d | %d", covered[0], trials, covered[1], trials, covered[2],
                trials, trials);
    if (refused) std::printf(", %d refused", refused);
    std::printf(" |\n");
  }
  std::printf(
      "\n%d seeds, 30 s of position control at 1 kHz each; relative error, mean ± std over "
      "seeds, and the mean reported standard error.\n",
      seeds);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "axes") return axesStudy(argc, argv);
  if (argc > 1 && std::string(argv[1]) == "torque") return torqueStudy(argc, argv);
  return correctionsStudy(argc, argv);
}
