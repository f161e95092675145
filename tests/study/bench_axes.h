#pragma once
// The benches of the identification study (docs/identification.md, "Any bench"): the default
// RAPID bench, and along each axis of issue 14 one plant per value, everything else default.
// Shared by the study program (tests/study/ident_study.cpp) and its fast ctest part
// (tests/ident/bench_axes_test.cpp).

#include <cstdio>
#include <string>
#include <vector>

#include "daq/bench_model.h"
#include "daq/sweep.h"

namespace rapid::study {

struct BenchCase {
  std::string axis;   ///< e.g. "sample rate"
  std::string value;  ///< e.g. "1000 Hz"
  daq::BenchPlantParameters plant;
  daq::SweepOptions sweep;
};

/// The default bench: Maxon A-max 22 64:1 on a disc with 4 bolts, 9 V, 100 Hz, 2500 CPR, the
/// 60 s section-4.5 sweep (daq/bench_model.h, daq/sweep.h).
inline BenchCase defaultBench() {
  BenchCase c{"default", "A-max 22, 9 V, 100 Hz, 2500 CPR", {}, {}};
  c.sweep.supply_nominal_v = c.plant.supply_nominal_v;
  return c;
}

/// A motor wound for `supply_v` (k ∝ V, r and L ∝ V², so the speeds stay those of the default
/// bench), measured by the default bench's current sensor; the supply divider and the sweep
/// amplitude scale with the supply.
inline BenchCase supplyCase(double supply_v) {
  BenchCase c = defaultBench();
  const double s = supply_v / c.plant.supply_nominal_v;
  c.axis = "supply";
  c.value = std::to_string(static_cast<int>(supply_v)) + " V";
  c.plant.supply_nominal_v = supply_v;
  c.plant.k_nm_per_a *= s;
  c.plant.r_ohm *= s * s;
  c.plant.inductance_h *= s * s;
  c.plant.supply_internal_ohm *= s * s;
  c.plant.supply_noise_v *= s;
  c.plant.supply_lsb_v *= s;
  c.sweep.supply_nominal_v = supply_v;
  c.sweep.max_voltage_v *= s;
  return c;
}

/// Motors whose sweep currents peak near 0.1 A and near 20 A, each with a current sensor of
/// matching range (noise and ADC step scaled from the ACS712-05B with the range).
inline BenchCase smallCurrentCase() {
  BenchCase c = defaultBench();
  c.axis = "current";
  c.value = "0.1 A (60 ohm coreless, 0.5 A sensor)";
  c.plant.r_ohm = 60.0;
  c.plant.k_nm_per_a = 0.2;
  c.plant.inductance_h = 1.5e-3;
  c.plant.js_kgm2 = 4.0e-4;
  c.plant.b_nm_s = 2.0e-4;
  c.plant.cs_nm = 1.2e-3;
  c.plant.stiction_nm = 1.3 * c.plant.cs_nm;
  c.plant.current_noise_a = 0.0005;
  c.plant.current_lsb_a = 0.000165;
  return c;
}

inline BenchCase largeCurrentCase() {
  BenchCase c = defaultBench();
  c.axis = "current";
  c.value = "20 A (0.25 ohm, 30 A sensor)";
  c.plant.r_ohm = 0.25;
  c.plant.k_nm_per_a = 0.1;
  c.plant.inductance_h = 2.5e-5;
  c.plant.js_kgm2 = 2.0e-2;
  c.plant.b_nm_s = 2.0e-3;
  c.plant.cs_nm = 0.04;
  c.plant.stiction_nm = 1.3 * c.plant.cs_nm;
  c.plant.supply_internal_ohm = 0.02;
  c.plant.current_noise_a = 0.03;
  c.plant.current_lsb_a = 0.0046;
  return c;
}

inline BenchCase rateCase(double rate_hz) {
  BenchCase c = defaultBench();
  c.axis = "sample rate";
  c.value = std::to_string(static_cast<int>(rate_hz)) + " Hz";
  c.sweep.sample_rate_hz = rate_hz;
  return c;
}

inline BenchCase encoderCase(int cpr) {
  BenchCase c = defaultBench();
  c.axis = "encoder";
  c.value = std::to_string(cpr) + " CPR";
  c.plant.encoder_cpr = cpr;
  return c;
}

/// Electrical time constant L/r as a fraction of the sample period.
inline BenchCase inductanceCase(double tau_over_h, double rate_hz = 100.0) {
  BenchCase c = rateCase(rate_hz);
  c.axis = "L/r";
  char label[64];
  std::snprintf(label, sizeof label, "%.2g sample at %d Hz", tau_over_h, static_cast<int>(rate_hz));
  c.value = label;
  c.plant.inductance_h = c.plant.r_ohm * tau_over_h / rate_hz;
  return c;
}

inline BenchCase stictionCase(double over_cs) {
  BenchCase c = defaultBench();
  c.axis = "stiction";
  char label[32];
  std::snprintf(label, sizeof label, "%.2g x c_S", over_cs);
  c.value = label;
  c.plant.stiction_nm = over_cs * c.plant.cs_nm;
  return c;
}

inline BenchCase durationCase(double seconds) {
  BenchCase c = defaultBench();
  c.axis = "sweep";
  c.value = std::to_string(static_cast<int>(seconds)) + " s";
  c.sweep.duration_s = seconds;
  return c;
}

/// Every axis of issue 14, one plant per value (the default bench's own values left out).
inline std::vector<BenchCase> benchAxes() {
  std::vector<BenchCase> cases{defaultBench()};
  for (double rate : {50.0, 200.0, 500.0, 1000.0}) cases.push_back(rateCase(rate));
  for (int cpr : {500, 10000}) cases.push_back(encoderCase(cpr));
  for (double v : {6.0, 24.0, 48.0}) cases.push_back(supplyCase(v));
  cases.push_back(smallCurrentCase());
  cases.push_back(largeCurrentCase());
  for (double f : {0.1, 0.25, 0.5}) cases.push_back(inductanceCase(f));
  cases.push_back(inductanceCase(0.5, 1000.0));
  for (double s : {1.0, 2.0, 3.0}) cases.push_back(stictionCase(s));
  for (double d : {20.0, 180.0, 600.0}) cases.push_back(durationCase(d));
  return cases;
}

}  // namespace rapid::study
