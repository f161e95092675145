#pragma once
// Small numerics shared by the libraries.

#include <ctime>
#include <limits>
#include <numbers>

namespace rapid::base {

/// π, and the radians in one degree (the seed states many angles in degrees).
inline constexpr double kPi = std::numbers::pi;
inline constexpr double kRadPerDeg = kPi / 180.0;

/// The quiet NaN that marks a value the data cannot give.
inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// -1, 0 or +1 as the sign of `x` (0 for ±0 and NaN).
[[nodiscard]] constexpr double signOf(double x) {
  return static_cast<double>((x > 0.0) - (x < 0.0));
}

/// Seconds on CLOCK_MONOTONIC (never steps back, unaffected by wall-clock changes): for
/// durations, deadlines and sample times, never for dates.
[[nodiscard]] inline double monotonicS() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

}  // namespace rapid::base
