#include "base/format.h"

#include <gtest/gtest.h>

#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>

namespace rapid::base {
namespace {

double readBack(const std::string& s) {
  double v = 0.0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  EXPECT_EQ(r.ec, std::errc()) << s;
  EXPECT_EQ(r.ptr, s.data() + s.size()) << s;
  return v;
}

/// Significant digits of a decimal in %g or to_chars form ("1.25e-07" -> 3).
int significantDigits(const std::string& s) {
  const std::string mantissa = s.substr(0, s.find_first_of("eE"));
  std::string digits;
  for (const char c : mantissa) {
    if (c >= '0' && c <= '9') digits += c;
  }
  const auto first = digits.find_first_not_of('0');
  if (first == std::string::npos) return 1;
  digits = digits.substr(first);
  if (mantissa.find('.') == std::string::npos) {  // "3e+20": trailing zeros hold places
    while (digits.size() > 1 && digits.back() == '0') digits.pop_back();
  }
  return static_cast<int>(digits.size());
}

TEST(ShortestDecimal, KnownValues) {
  EXPECT_EQ(shortestDecimal(0.1), "0.1");
  EXPECT_EQ(shortestDecimal(1e-9), "1e-09");  // the reason it exists: to_string gives 0.000000
  EXPECT_EQ(shortestDecimal(64.0), "64");
  EXPECT_EQ(shortestDecimal(-0.3), "-0.3");
  EXPECT_EQ(shortestDecimal(1.0 / 3.0), "0.3333333333333333");
  EXPECT_EQ(shortestDecimal(std::numeric_limits<double>::infinity()), "inf");
  EXPECT_EQ(shortestDecimal(std::nan("")), "nan");
}

// Round trip, and shortest: with one significant digit fewer (printf %.*g, an independent
// formatter) no decimal reads back to the same double.
TEST(ShortestDecimal, RoundTripsAndIsShortestOnRandomDoubles) {
  std::mt19937_64 rng(20240611);
  std::uniform_int_distribution<std::uint64_t> bits;
  int checked = 0;
  while (checked < 20000) {
    const std::uint64_t b = bits(rng);
    double v = 0.0;
    static_assert(sizeof v == sizeof b);
    std::memcpy(&v, &b, sizeof v);
    if (!std::isfinite(v)) continue;
    ++checked;
    const std::string s = shortestDecimal(v);
    ASSERT_EQ(readBack(s), v) << s;
    // A whole number may print in full ("2577404796788113408"): to_chars prefers fixed form
    // when it is no longer than scientific, so only fractions and exponents have minimal digits.
    if (s.find_first_of(".e") == std::string::npos) continue;
    const int digits = significantDigits(s);
    if (digits > 1) {
      char buf[400];
      std::snprintf(buf, sizeof buf, "%.*g", digits - 1, v);
      EXPECT_NE(readBack(buf), v) << s << " is not the shortest: " << buf << " reads back too";
    }
  }
}

TEST(Quote, EscapesAndCuts) {
  EXPECT_EQ(quote("abc"), "\"abc\"");
  EXPECT_EQ(quote("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(quote("line\nnext\t\x01"), "\"line\\nnext\\t\\u0001\"");
  const std::string long_text(100, 'x');
  EXPECT_EQ(quote(long_text), "\"" + std::string(kQuoteMaxBytes, 'x') + "\"...");
  EXPECT_EQ(quote(std::string(kQuoteMaxBytes, 'y')),
            "\"" + std::string(kQuoteMaxBytes, 'y') + "\"");
}

TEST(Quote, NeverCutsInsideAUtf8Character) {
  // 39 ASCII bytes, then "é" (2 bytes) straddles the 40-byte cut: it goes whole or not at all.
  const std::string s = std::string(39, 'a') + "\xC3\xA9" + "tail";
  EXPECT_EQ(quote(s), "\"" + std::string(39, 'a') + "\"...");
}

TEST(Quote, KeepsUtf8CharactersAndShowsOtherBytesAsHex) {
  // A PNG's first line (a binary file named .csv): the 0x89 byte is no UTF-8 character.
  EXPECT_EQ(quote("\x89PNG"), "\"\\x89PNG\"");
  // Well-formed characters of 2, 3 and 4 bytes pass as they are.
  EXPECT_EQ(quote("\xC3\xA9 \xE2\x84\xA6 \xF0\x9F\x94\xA7"),
            "\"\xC3\xA9 \xE2\x84\xA6 \xF0\x9F\x94\xA7\"");
  // Latin-1 text, a lone continuation byte, a truncated sequence, an overlong form, a
  // surrogate and a code point past U+10FFFF: each offending byte as \xNN, the rest as it is.
  EXPECT_EQ(quote("caf\xE9"), "\"caf\\xe9\"");
  EXPECT_EQ(quote("a\x80"
                  "b"),
            "\"a\\x80b\"");
  EXPECT_EQ(quote("\xE2\x84"), "\"\\xe2\\x84\"");
  EXPECT_EQ(quote("\xC0\xAF"), "\"\\xc0\\xaf\"");
  EXPECT_EQ(quote("\xED\xA0\x80"), "\"\\xed\\xa0\\x80\"");
  EXPECT_EQ(quote("\xF4\x90\x80\x80"), "\"\\xf4\\x90\\x80\\x80\"");
}

TEST(Quote, BinaryBytesAreCutAtTheSameLengthAsText) {
  // Continuation bytes that belong to no character must not pull the cut back to nothing.
  const std::string binary(100, '\x80');
  std::string shown;
  for (std::size_t i = 0; i < kQuoteMaxBytes; ++i) shown += "\\x80";
  EXPECT_EQ(quote(binary), "\"" + shown + "\"...");
}

TEST(TextPosition, LinesAndColumnsOfHandPlacedOffsets) {
  const std::string text = "ab\ncd\n\nxyz";
  //                        0123 456 7 8
  EXPECT_EQ(textPosition(text, 0).line, 1U);
  EXPECT_EQ(textPosition(text, 0).column, 1U);
  EXPECT_EQ(textPosition(text, 1).column, 2U);
  EXPECT_EQ(textPosition(text, 3).line, 2U);
  EXPECT_EQ(textPosition(text, 3).column, 1U);
  EXPECT_EQ(textPosition(text, 7).line, 4U);
  EXPECT_EQ(textPosition(text, 9).column, 3U);
  // End of input: just after the last character.
  EXPECT_EQ(textPosition(text, text.size()).line, 4U);
  EXPECT_EQ(textPosition(text, text.size()).column, 4U);
  EXPECT_EQ(textPosition(text, text.size() + 5).column, 4U);
}

TEST(TextPosition, ColumnsCountCharactersNotBytes) {
  const std::string text = "\xC3\xA9t\xC3\xA9 x";  // "été x": x is the 5th character, byte 6
  EXPECT_EQ(textPosition(text, 6).column, 5U);
}

}  // namespace
}  // namespace rapid::base
