// Scratch: identification accuracy on simulated sweeps (replaced by the documented study).
#include <cstdio>
#include <cstdlib>

#include "daq/bench_model.h"
#include "daq/sweep.h"
#include "ident/motor_fit.h"

using namespace rapid;

int main(int argc, char** argv) {
  const int seeds = argc > 1 ? std::atoi(argv[1]) : 3;
  daq::BenchPlantParameters p;
  if (std::getenv("NONOISE")) {
    p.current_noise_a = 0;
    p.current_lsb_a = 0;
    p.supply_noise_v = 0;
    p.supply_lsb_v = 0;
  }
  if (std::getenv("NOSAG")) p.supply_internal_ohm = 0;
  if (std::getenv("NOSTICK")) p.stiction_nm = p.cs_nm;
  if (std::getenv("FASTRC")) p.current_filter_hz = 1e5;
  if (std::getenv("NOCOUL")) {
    p.cs_nm = 0;
    p.stiction_nm = 0;
  }
  if (std::getenv("LTINY")) p.inductance_h = 1e-7;
  if (std::getenv("SUB")) p.substep_s = std::atof(std::getenv("SUB"));
  daq::SweepOptions so;
  const auto duties = daq::Sweep(so).duties();
  struct Case {
    const char* name;
    ident::Corrections c;
  };
  ident::Corrections none{false, false, false, false, false, false, false, false};
  std::vector<Case> cases;
  cases.push_back({"paper", none});
  auto c = none;
  c.align_duty = true;
  cases.push_back({"+align", c});
  c.consistent_smoothing = true;
  cases.push_back({"+smooth", c});
  c.point_speed = true;
  cases.push_back({"+point", c});
  c.duty_step_kinks = true;
  cases.push_back({"+kinks", c});
  c.current_filter_lag = true;
  cases.push_back({"+rc", c});
  c.interval_current = true;
  cases.push_back({"+interval", c});
  c.reversal_guard = true;
  cases.push_back({"+guard", c});
  c.weight_balances = true;
  cases.push_back({"+weights", c});
  for (int seed = 1; seed <= seeds; ++seed) {
    daq::BenchPlant plant(p, static_cast<std::uint64_t>(seed));
    const daq::Trial t = daq::simulateTrial(plant, duties, so.sample_rate_hz);
    ident::FitInput in{t.time_s, t.duty, t.supply_v, t.current_a, t.encoder_counts, 100.0, 2500};
    for (const auto& cs : cases) {
      ident::FitOptions o;
      o.corrections = cs.c;
      if (std::getenv("FASTRC")) o.current_filter_hz = 1e5;
      if (std::getenv("WIN")) o.smoothing_window_samples = std::atoi(std::getenv("WIN"));
      if (std::getenv("SIG")) o.smoothing_sigma_samples = std::atof(std::getenv("SIG"));
      try {
        const auto r = ident::identifyMotor(in, o);
        const auto pct = [](double a, double b) { return 100.0 * (a - b) / b; };
        std::printf(
            "seed %d %-10s r %+7.3f%% k %+7.3f%% J %+7.3f%% b %+7.2f%% c %+7.2f%% n %zu cond %.0f "
            "rmseV %.4f rmseT %.2e\n",
            seed, cs.name, pct(r.r_ohm.value, p.r_ohm), pct(r.k_nm_per_a.value, p.k_nm_per_a),
            pct(r.js_kgm2.value, p.js_kgm2), pct(r.b_nm_s.value, p.b_nm_s),
            pct(r.cs_nm.value, p.cs_nm), r.n_used, r.condition_number, r.rmse_v, r.rmse_nm);
      } catch (const std::exception& e) {
        std::printf("seed %d %-10s refused: %s\n", seed, cs.name, e.what());
      }
    }
  }
}
