#include "base/numeric.h"

#include <gtest/gtest.h>

#include <time.h>

#include <cmath>

namespace rapid::base {
namespace {

TEST(SignOf, SignsAndZeros) {
  EXPECT_EQ(signOf(3.5), 1.0);
  EXPECT_EQ(signOf(-1e-300), -1.0);
  EXPECT_EQ(signOf(0.0), 0.0);
  EXPECT_EQ(signOf(-0.0), 0.0);
  EXPECT_EQ(signOf(std::nan("")), 0.0);
  static_assert(signOf(-2.0) == -1.0);
}

// Against a second reading of the clock: a 20 ms sleep measured by monotonicS() lies between
// what clock_gettime says before and after it.
TEST(MonotonicS, AgreesWithClockGettime) {
  auto now = [] {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
  };
  const double before = now();
  const double t0 = monotonicS();
  const timespec pause{0, 20'000'000};
  nanosleep(&pause, nullptr);
  const double t1 = monotonicS();
  const double after = now();
  EXPECT_GE(t0, before);
  EXPECT_LE(t1, after);
  EXPECT_GE(t1 - t0, 0.020);
}

}  // namespace
}  // namespace rapid::base
