#pragma once
// The identification excitation of section 4.5: a sinusoid whose amplitude (to a maximum average
// motor voltage) and frequency (f_start → f_peak) ramp linearly up, then back down, discretised
// at the sample rate. duty = voltage / nominal supply, never beyond the driver limit.

#include <cstddef>
#include <functional>
#include <span>
#include <utility>
#include <vector>

namespace rapid::daq {

/// The longest sweep a run accepts: an hour (360 001 ticks at 100 Hz). The section 4.5 sweep
/// takes 60 s; a longer one adds nothing the identification needs.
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

/// The duties of a run, one per tick, produced when the session asks for tick k: a sweep is
/// generated tick by tick, so a run needs no memory proportional to its length (issue 17). A
/// sequence held in memory (a replay, a test) converts implicitly; it must outlive the run.
class DutySequence {
 public:
  DutySequence(std::span<const double> held)  // NOLINT(google-explicit-constructor)
      : ticks_(held.size()), at_([held](std::size_t k) { return held[k]; }) {}
  DutySequence(const std::vector<double>& held)  // NOLINT(google-explicit-constructor)
      : DutySequence(std::span<const double>(held)) {}
  DutySequence(std::size_t ticks, std::function<double(std::size_t)> at)
      : ticks_(ticks), at_(std::move(at)) {}
  [[nodiscard]] std::size_t size() const { return ticks_; }
  [[nodiscard]] double operator[](std::size_t k) const { return at_(k); }
  /// The whole sequence in memory (for a device fed ahead of time: Backend::planDuties).
  [[nodiscard]] std::vector<double> held() const {
    std::vector<double> out(ticks_);
    for (std::size_t k = 0; k < ticks_; ++k) out[k] = at_(k);
    return out;
  }

 private:
  std::size_t ticks_;
  std::function<double(std::size_t)> at_;
};

/// The continuous sweep; the acquisition samples it with dutyAt() (or duties(), all at once).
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
  [[nodiscard]] double dutyAt(std::size_t k) const;
  /// Every dutyAt(k), k < tickCount(), in memory (tests and studies; a run streams sequence()).
  [[nodiscard]] std::vector<double> duties() const;
  /// The sweep as a sequence generated tick by tick (holds a copy of the sweep, not its duties).
  [[nodiscard]] DutySequence sequence() const;
  [[nodiscard]] const SweepOptions& options() const { return o_; }

 private:
  SweepOptions o_;
};

}  // namespace rapid::daq
