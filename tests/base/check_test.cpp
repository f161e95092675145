#include "base/check.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace rapid::base {
namespace {

using ::testing::ThrowsMessage;

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(Range, ContainsFollowsTheEndsAndRefusesNonFinite) {
  EXPECT_TRUE(Range::positive().contains(1e-300));
  EXPECT_FALSE(Range::positive().contains(0.0));
  EXPECT_FALSE(Range::positive().contains(kInf));
  EXPECT_FALSE(Range::positive().contains(std::nan("")));
  EXPECT_TRUE(Range::nonNegative().contains(0.0));
  EXPECT_FALSE(Range::nonNegative().contains(-1e-300));
  EXPECT_TRUE(Range::leftOpen(0.0, 1.0).contains(1.0));
  EXPECT_FALSE(Range::leftOpen(0.0, 1.0).contains(0.0));
  EXPECT_TRUE(Range::closed(1, 8).integer().contains(8.0));
  EXPECT_FALSE(Range::closed(1, 8).integer().contains(2.5));
  EXPECT_FALSE(Range::finite().contains(-kInf));
  EXPECT_TRUE(Range::below(2.0).contains(-1e300));
  EXPECT_FALSE(Range::atMost(2.0).contains(2.0000000000000004));
}

TEST(Range, DescribesItselfAsMessagesSayIt) {
  EXPECT_EQ(Range::finite().describe(), "a finite number");
  EXPECT_EQ(Range::positive().describe(), "a finite number > 0");
  EXPECT_EQ(Range::nonNegative().describe(), "a finite number >= 0");
  EXPECT_EQ(Range::atMost(1e-9).describe(), "a finite number <= 1e-09");
  EXPECT_EQ(Range::leftOpen(0, 1).describe(), "a number in (0, 1]");
  EXPECT_EQ(Range::closed(1, 8).integer().describe(), "an integer in [1, 8]");
  EXPECT_EQ(Range::atLeast(1).integer().describe(), "an integer >= 1");
}

TEST(Require, ReturnsTheValueOrNamesFieldConstraintAndValue) {
  EXPECT_EQ(require("x", 2.5, Range::positive()), 2.5);
  EXPECT_THAT([] { (void)require("SweepOptions.duration_s", -1e-9, Range::positive()); },
              ThrowsMessage<InvalidValue>(
                  "SweepOptions.duration_s: expected a finite number > 0, got -1e-09"));
  EXPECT_THAT([] { (void)require("n", 9, Range::closed(1, 8).integer()); },
              ThrowsMessage<InvalidValue>("n: expected an integer in [1, 8], got 9"));
  EXPECT_THAT([] { (void)require("t", std::nan(""), Range::finite()); },
              ThrowsMessage<InvalidValue>("t: expected a finite number, got nan"));
  EXPECT_THAT([] { requireThat(false, "peak_hz", 20.0, "<= sample_rate_hz / 10"); },
              ThrowsMessage<InvalidValue>("peak_hz: expected <= sample_rate_hz / 10, got 20"));
  EXPECT_NO_THROW(requireThat(true, "peak_hz", 20.0, "anything"));
}

TEST(Require, InvalidValueKeepsItsParts) {
  try {
    (void)require("k", -0.3, Range::positive());
    FAIL() << "expected InvalidValue";
  } catch (const InvalidValue& e) {
    EXPECT_EQ(e.field(), "k");
    EXPECT_EQ(e.constraint(), "a finite number > 0");
    EXPECT_EQ(e.value(), "-0.3");
  }
}

TEST(Require, IntegersPrintExactly) {
  const long long big = 9007199254740993LL;  // 2^53 + 1: not a double
  EXPECT_THAT([&] { (void)require("id", big, Range::atMost(10).integer()); },
              ThrowsMessage<InvalidValue>("id: expected an integer <= 10, got 9007199254740993"));
}

}  // namespace
}  // namespace rapid::base
