#include "daq/sweep.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "base/check.h"

namespace rapid::daq {

void SweepOptions::validate() const {
  using base::Range;
  base::require("SweepOptions.duration_s", duration_s, Range::leftOpen(0.0, kMaxSweepDurationS));
  base::require("SweepOptions.sample_rate_hz", sample_rate_hz, Range::positive());
  base::require("SweepOptions.max_voltage_v", max_voltage_v, Range::nonNegative());
  base::require("SweepOptions.freq_start_hz", freq_start_hz, Range::positive());
  base::require("SweepOptions.freq_peak_hz", freq_peak_hz, Range::atLeast(freq_start_hz));
  // Stay well below Nyquist so the 100 Hz duty staircase does not alias (section 5.3.2).
  base::requireThat(freq_peak_hz <= sample_rate_hz / 10.0, "SweepOptions.freq_peak_hz",
                    freq_peak_hz, "<= sample_rate_hz / 10");
  base::require("SweepOptions.supply_nominal_v", supply_nominal_v, Range::positive());
  base::require("SweepOptions.max_duty", max_duty, Range::leftOpen(0.0, 1.0));
}

Sweep::Sweep(const SweepOptions& options) : o_(options) {
  o_.validate();
}

double Sweep::rampAt(double t_s) const {
  const double x = std::clamp(t_s / o_.duration_s, 0.0, 1.0);
  return 1.0 - std::abs(2.0 * x - 1.0);
}

double Sweep::amplitudeVAt(double t_s) const {
  return o_.max_voltage_v * rampAt(t_s);
}

double Sweep::frequencyHzAt(double t_s) const {
  return o_.freq_start_hz + (o_.freq_peak_hz - o_.freq_start_hz) * rampAt(t_s);
}

double Sweep::phaseRadAt(double t_s) const {
  // ∫₀ᵗ ramp = t²/T on the way up; by symmetry the area of the first half is T/4.
  const double T = o_.duration_s;
  const double t = std::clamp(t_s, 0.0, T);
  const double half = T / 2.0;
  const double ramp_area =
      t <= half ? t * t / T : T / 4.0 + 2.0 * (t - half) - (t * t - half * half) / T;
  const double cycles = o_.freq_start_hz * t + (o_.freq_peak_hz - o_.freq_start_hz) * ramp_area;
  return 2.0 * std::numbers::pi * cycles;
}

double Sweep::voltageAt(double t_s) const {
  return amplitudeVAt(t_s) * std::sin(phaseRadAt(t_s));
}

std::size_t Sweep::tickCount() const {
  return static_cast<std::size_t>(std::floor(o_.duration_s * o_.sample_rate_hz + 1e-9)) + 1;
}

double Sweep::dutyAt(std::size_t k) const {
  const double t = static_cast<double>(k) / o_.sample_rate_hz;
  return std::clamp(voltageAt(t) / o_.supply_nominal_v, -o_.max_duty, o_.max_duty);
}

std::vector<double> Sweep::duties() const {
  std::vector<double> out(tickCount());
  for (std::size_t k = 0; k < out.size(); ++k) out[k] = dutyAt(k);
  return out;
}

DutySequence Sweep::sequence() const {
  return DutySequence(tickCount(), [sweep = *this](std::size_t k) { return sweep.dutyAt(k); });
}

}  // namespace rapid::daq
