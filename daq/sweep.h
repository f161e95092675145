#pragma once
// The identification excitation of section 4.5: a sinusoid whose amplitude (to a maximum average
// motor voltage) and frequency (f_start → f_peak) ramp linearly up, then back down, discretised
// at the sample rate. duty = voltage / nominal supply, never beyond the driver limit.

#include <cstddef>
#include <vector>

namespace rapid::daq {

/// The longest sweep a run accepts: an hour (360 001 ticks at 100 Hz, 2.9 MB of duties). The
/// section 4.5 sweep takes 60 s; a longer one adds nothing the identification needs.
inline constexpr double kMaxSweepDurationS = 3600.0;

struct SweepOptions {
  double duration_s = 60.0;
  double sample_rate_hz = 100.0;
  double max_voltage_v = 6.0;     ///< peak average motor voltage at mid-sweep
  double freq_start_hz = 0.125;   ///< at the start and the end
  double freq_peak_hz = 1.0;      ///< at mid-sweep
  double supply_nominal_v = 9.0;  ///< duty = voltage / supply_nominal_v
  double max_duty = 1.0;          ///< driver limit, |duty| never exceeds it
  /// Throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

/// The continuous sweep; the acquisition samples it with duties().
class Sweep {
 public:
  explicit Sweep(const SweepOptions& options);
  /// Triangular ramp 0 → 1 → 0 over the duration.
  [[nodiscard]] double rampAt(double t_s) const;
  [[nodiscard]] double amplitudeVAt(double t_s) const;
  /// Instantaneous frequency f(t) = f_start + (f_peak − f_start)·ramp(t).
  [[nodiscard]] double frequencyHzAt(double t_s) const;
  /// Phase 2π∫f dt in closed form (continuous, so the discretised sweep has no phase jumps).
  [[nodiscard]] double phaseRadAt(double t_s) const;
  [[nodiscard]] double voltageAt(double t_s) const;
  /// Number of ticks: floor(duration · rate) + 1 (includes t = 0 and t = duration).
  [[nodiscard]] std::size_t tickCount() const;
  /// duty[k] = clamp(voltage(k/rate) / supply, ±max_duty).
  [[nodiscard]] std::vector<double> duties() const;
  [[nodiscard]] const SweepOptions& options() const { return o_; }

 private:
  SweepOptions o_;
};

}  // namespace rapid::daq
