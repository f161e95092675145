#pragma once
// A realistic simulated sweep trial of the default bench plant (daq/bench_model.h): A-max 22
// 64:1 on a disc with 4 bolts, 5 mA current noise behind the 93 Hz RC filter, 1.65 mA ADC steps,
// 10 mV supply noise, 0.2 Ω supply sag, stick/slip, 2500-CPR quadrature quantisation.

#include <cmath>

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

/// A current-controlled axis under position control: a PD loop on the encoder (speed by a
/// filtered difference) tracks θ_ref = a1·sin(2π·0.5·t) + a1/5·sin(2π·1.7·t) (units of the axis),
/// writing current set-points (or forces) to the plant at `rate_hz`.
inline daq::Trial simulatePositionControl(const daq::BenchPlantParameters& p, std::uint64_t seed,
                                          double seconds, double rate_hz, double kp, double kd,
                                          double a1) {
  daq::BenchPlant plant(p, seed);
  const double h = 1.0 / rate_hz;
  const double unit =
      p.scale_per_count > 0.0 ? p.scale_per_count : 2.0 * 3.141592653589793 / (4.0 * p.encoder_cpr);
  double previous = 0.0, speed = 0.0;
  const auto control = [&](const daq::Sample& s, std::size_t k) {
    const double t = static_cast<double>(k) * h;
    const double x = static_cast<double>(s.encoder_counts) * unit;
    speed += 0.2 * ((k == 0 ? 0.0 : (x - previous) / h) - speed);
    previous = x;
    const double w1 = 2.0 * 3.141592653589793 * 0.5, w2 = 2.0 * 3.141592653589793 * 1.7;
    const double ref = a1 * std::sin(w1 * t) + 0.2 * a1 * std::sin(w2 * t);
    const double ref_speed = a1 * w1 * std::cos(w1 * t) + 0.2 * a1 * w2 * std::cos(w2 * t);
    return kp * (ref - x) + kd * (ref_speed - speed);
  };
  return daq::simulateClosedLoop(plant, static_cast<std::size_t>(seconds * rate_hz), rate_hz,
                                 control);
}

/// The default disc on a current drive: 1 kHz current loop (τ = 0.16 ms), current measured
/// behind a 2 kHz filter with 2 mA noise. Position control: simulatePositionControl(p, seed,
/// seconds, 1000, 8, 0.15, 3) (gains in A/rad and A·s/rad, amplitude in rad).
inline daq::BenchPlantParameters currentDriveDisc() {
  daq::BenchPlantParameters p;
  p.current_drive = true;
  p.current_loop_tau_s = 1.6e-4;
  p.current_filter_hz = 2000.0;
  p.current_noise_a = 0.002;
  return p;
}

/// A 2 kg carriage on a 1 µm linear scale, driven by a force command (k = 1 N per unit of the
/// current column), viscous 5 N·s/m, Coulomb 3 N, static 4 N. Position control:
/// simulatePositionControl(p, seed, seconds, 1000, 4000, 60, 0.05) (N/m, N·s/m, m).
inline daq::BenchPlantParameters linearCarriage() {
  daq::BenchPlantParameters p = currentDriveDisc();
  p.scale_per_count = 1e-6;
  p.k_nm_per_a = 1.0;
  p.js_kgm2 = 2.0;
  p.b_nm_s = 5.0;
  p.cs_nm = 3.0;
  p.stiction_nm = 4.0;
  p.max_current_a = 200.0;
  p.current_noise_a = 0.05;
  p.current_lsb_a = 0.01;
  return p;
}

inline double relErr(double estimate, double truth) {
  return (estimate - truth) / truth;
}

}  // namespace rapid::ident::testing
