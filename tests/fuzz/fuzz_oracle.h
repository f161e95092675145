#pragma once
// What every fuzz target checks beyond "no crash, no sanitizer report": a reader either returns
// a value or throws one of the two documented bad-input kinds (base::InputError,
// base::InvalidValue) with a non-empty message. Any other exception escapes, and libFuzzer
// reports it as a finding ("deadly signal" from std::terminate): a reader that leaks
// nlohmann::json::type_error, std::out_of_range or std::bad_variant_access is a bug, since the
// CLI maps only the documented kinds to exit code 3.

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "base/error.h"

namespace rapid::fuzz {

inline std::string_view asText(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// Aborts (a libFuzzer finding) with `what` when `ok` is false.
inline void check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "fuzz oracle violated: %s\n", what);
    std::abort();
  }
}

/// Runs `parse`; returns whether it succeeded. A documented error must say something.
template <typename Parse>
bool parsesOrRefuses(Parse&& parse) {
  try {
    parse();
    return true;
  } catch (const base::InputError& e) {
    check(e.what()[0] != '\0', "InputError with an empty message");
  } catch (const base::InvalidValue& e) {
    check(e.what()[0] != '\0', "InvalidValue with an empty message");
  }
  return false;
}

}  // namespace rapid::fuzz
