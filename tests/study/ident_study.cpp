// The identification bias study behind docs/identification.md: identifies simulated sweeps of a
// plant with known parameters with the paper's plain method, with the corrections added one at a
// time, and with each correction removed from the default, and prints a Markdown table of the
// relative errors (mean ± standard deviation over seeds).
//
//   build/tests/ident_study [SEEDS [STICTION_OVER_CS [ROW_STRIDE]]]  (defaults 10, 1.3, the default stride)

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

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

int main(int argc, char** argv) {
  using namespace rapid;
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 10;
  daq::BenchPlantParameters p;
  // Optional: stiction as a multiple of c_S (default plant: 1.3).
  if (argc > 2) p.stiction_nm = std::atof(argv[2]) * p.cs_nm;
  // Optional: FitOptions::row_stride.
  const int stride = argc > 3 ? std::atoi(argv[3]) : ident::FitOptions{}.row_stride;
  const daq::SweepOptions sweep;
  const auto duties = daq::Sweep(sweep).duties();

  const Corrections none{false, false, false, false, false, false, false, false};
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
  cases.push_back({"+ weighting = **default**", c});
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
      o.row_stride = stride;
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
