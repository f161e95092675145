#pragma once
// Seeded byte-level corruption for the trial reader's tests: one to three random edits (replace,
// erase or insert one byte of `alphabet`) at or after byte `from` of `s`.

#include <cstddef>
#include <random>
#include <string>
#include <string_view>

namespace rapid::daq::testing {

inline void randomEdits(std::string& s, std::mt19937_64& rng, std::string_view alphabet,
                        std::size_t from = 0) {
  const int edits = 1 + static_cast<int>(rng() % 3);
  for (int e = 0; e < edits && s.size() > from; ++e) {
    const std::size_t pos = from + rng() % (s.size() - from);
    switch (rng() % 3) {
      case 0:
        s[pos] = alphabet[rng() % alphabet.size()];
        break;
      case 1:
        s.erase(pos, 1);
        break;
      default:
        s.insert(pos, 1, alphabet[rng() % alphabet.size()]);
    }
  }
}

}  // namespace rapid::daq::testing
