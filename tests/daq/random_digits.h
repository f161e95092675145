#pragma once
// Seeded random decimal digits for the trial reader's randomized tests.

#include <random>
#include <string>

namespace rapid::daq::testing {

/// `n` random decimal digits, the first of them not '0' when `first_nonzero`.
inline std::string randomDigits(std::mt19937_64& rng, int n, bool first_nonzero) {
  std::string s;
  for (int i = 0; i < n; ++i) {
    s += static_cast<char>(i == 0 && first_nonzero ? '1' + rng() % 9 : '0' + rng() % 10);
  }
  return s;
}

}  // namespace rapid::daq::testing
