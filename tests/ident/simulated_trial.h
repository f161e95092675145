#pragma once
// A realistic simulated sweep trial of the default bench plant (daq/bench_model.h): A-max 22
// 64:1 on a disc with 4 bolts, 5 mA current noise behind the 93 Hz RC filter, 1.65 mA ADC steps,
// 10 mV supply noise, 0.2 Ω supply sag, stick/slip, 2500-CPR quadrature quantisation.

#include "daq/bench_model.h"
#include "daq/sweep.h"
#include "daq/trial.h"
#include "ident/motor_fit.h"

namespace rapid::ident::testing {

inline daq::Trial simulateSweep(const daq::BenchPlantParameters& p, std::uint64_t seed,
                                daq::SweepOptions sweep = {}) {
  daq::BenchPlant plant(p, seed);
  sweep.supply_nominal_v = p.supply_nominal_v;
  return daq::simulateTrial(plant, daq::Sweep(sweep).duties(), sweep.sample_rate_hz);
}

inline FitInput inputOf(const daq::Trial& t, double rate_hz = 100.0, int cpr = 2500) {
  return FitInput{t.time_s, t.duty, t.supply_v, t.current_a, t.encoder_counts, rate_hz, cpr};
}

inline double relErr(double estimate, double truth) {
  return (estimate - truth) / truth;
}

}  // namespace rapid::ident::testing
