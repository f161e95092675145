#pragma once
// The trial reader's one conversion of a decimal to a double (internal to daq/trial_file.cpp and
// daq/trial_rows_vector.cpp, which both read data rows): the first two of fast_float's three
// steps, on a mantissa and a power of ten the caller has already scanned. Both row kernels call
// it, so that they give the same doubles by construction. Needs fast_float's headers (a private
// include of rapid_daq).

#include <fast_float/fast_float.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace rapid::daq::detail {

/// Powers of ten a double holds exactly (10^22 is the largest: 5^22 < 2^53).
inline constexpr std::array<double, 23> kExactPowersOf10 = [] {
  std::array<double, 23> p{};
  p[0] = 1.0;
  for (std::size_t i = 1; i < p.size(); ++i) p[i] = p[i - 1] * 10.0;
  return p;
}();

/// `value` = ±mantissa × 10^power, correctly rounded, as fast_float::from_chars reads the same
/// decimal (mantissa < 10^19). A mantissa up to 2^53 times or divided by an exact power of ten up
/// to 10^22 is one correctly rounded IEEE operation in the default rounding mode, which rapid
/// never changes (Clinger's fast path); otherwise Eisel-Lemire (fast_float::compute_float).
/// Returns false when that does not decide (it then needs fast_float's slow exact comparison,
/// which needs the text: the caller's) or when the value is infinite; `value` is then
/// unspecified.
[[gnu::always_inline]] inline bool decimalToDouble(bool negative, std::uint64_t mantissa, int power,
                                                   double& value) {
  if (mantissa <= (std::uint64_t{1} << 53U) && power >= -22 && power <= 22) {
    const auto m = static_cast<double>(mantissa);
    const double magnitude = power < 0 ? m / kExactPowersOf10[static_cast<std::size_t>(-power)]
                                       : m * kExactPowersOf10[static_cast<std::size_t>(power)];
    value = negative ? -magnitude : magnitude;
    return true;  // |mantissa| <= 2^53 times at most 10^22 is finite
  }
  const fast_float::adjusted_mantissa am =
      fast_float::compute_float<fast_float::binary_format<double>>(power, mantissa);
  if (am.power2 < 0) return false;
  fast_float::to_float(negative, am, value);
  return std::isfinite(value);
}

}  // namespace rapid::daq::detail
