#pragma once
// Whether this test binary is the ASan+UBSan build (scripts/test.sh --sanitize). GCC defines
// __SANITIZE_ADDRESS__; clang, which compiles that pass, does not, and says it through
// __has_feature. Tests use it only to run less of a workload that another test of the same pass
// already runs instrumented (each use says which), never to leave a check out.

namespace rapid::testing {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kSanitizedBuild = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kSanitizedBuild = true;
#else
inline constexpr bool kSanitizedBuild = false;
#endif
#else
inline constexpr bool kSanitizedBuild = false;
#endif

}  // namespace rapid::testing
