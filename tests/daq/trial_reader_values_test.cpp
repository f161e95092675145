// The trial reader's values against the decimal parsers it must agree with, bit for bit
// (issue 15, seventh pass): random files whose fields sit in and at the edges of the tokens'
// grammar (daq/trial_tokens.h) and just outside it: 17-19 significant digits, mantissas around
// 2^53 and powers around ±22 (the edges of Clinger's exact path), subnormals and the smallest
// and largest doubles, "-0" in its forms, exponents of 1 to 5 digits, leading zeros, more than
// 18 significant digits, LF and CRLF files. Every double the reader returns must be the one
// fast_float::from_chars and std::from_chars (two independent implementations of correct
// rounding) read from the same field, every count std::from_chars', and a file the reader
// tokenised must come back byte for byte from its tokens.

#include <fast_float/fast_float.h>
#include <gtest/gtest.h>

#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <system_error>
#include <vector>

#include "base/format.h"
#include "daq/trial_file.h"
#include "daq/trial_tokens.h"
#include "tests/daq/random_digits.h"

namespace rapid::daq {
namespace reader_values_test {

const std::string kHeadLf =
    "# rapid-trial: 1\n# sample_rate_hz: 100\ntime_s,duty,supply_v,current_a,encoder_counts\n";

std::string exponentPart(std::mt19937_64& rng, int value, int width) {
  std::string s(1, rng() % 5 == 0 ? 'E' : 'e');
  if (value < 0) {
    s += '-';
  } else if (rng() % 3 == 0) {
    s += '+';
  }
  std::string d = std::to_string(std::abs(value));
  while (static_cast<int>(d.size()) < width) d.insert(d.begin(), '0');
  return s + d;
}

/// `significant` digits with the point after `integer` of them (0: "0." first, with `zeros`
/// zeros after the point), as the grammar writes them.
std::string decimal(std::mt19937_64& rng, int significant, int integer, int zeros) {
  const std::string d = testing::randomDigits(rng, significant, true);
  if (integer <= 0) return "0." + std::string(static_cast<std::size_t>(zeros), '0') + d;
  if (integer >= significant) return d;
  return d.substr(0, static_cast<std::size_t>(integer)) + "." +
         d.substr(static_cast<std::size_t>(integer));
}

/// A random real field: mostly in the grammar, at its edges, some just outside it (never with
/// `grammar_only`).
std::string randomRealField(std::mt19937_64& rng, bool grammar_only) {
  std::string sign = rng() % 3 == 0 ? "-" : "";
  auto kind = rng() % 12;
  if (grammar_only && (kind == 9 || kind == 10)) kind = 2;
  switch (kind) {
    case 0:  // shortest round trip of a random double: 15-17 digits, the writer's form
    case 1: {
      return sign + base::shortestDecimal(
                        std::ldexp(static_cast<double>(rng() >> 11U) / 9007199254740992.0,
                                   static_cast<int>(rng() % 80) - 60));
    }
    case 2:  // 17 to 19 significant digits (19: outside the grammar), the point anywhere
      return sign + decimal(rng, 17 + static_cast<int>(rng() % (grammar_only ? 2 : 3)),
                            static_cast<int>(rng() % 20) - 1, static_cast<int>(rng() % 4));
    case 3: {  // mantissas around 2^53 with powers around +-22: Clinger's edges
      const std::uint64_t m = 9007199254740992U - 3U + rng() % 7U;
      const int power = static_cast<int>(rng() % 50) - 25;
      return sign + std::to_string(m) + exponentPart(rng, power, 1 + static_cast<int>(rng() % 2));
    }
    case 4: {  // subnormals and the smallest normal, below the smallest subnormal
      const int e = -300 - static_cast<int>(rng() % 45);
      return sign + decimal(rng, 1 + static_cast<int>(rng() % 17), 1, 0) + exponentPart(rng, e, 3);
    }
    case 5: {  // the largest doubles (finite ones: an infinite field refuses the whole file)
      static const std::vector<std::string> kLarge{"1.7976931348623157e308",
                                                   "1.7976931348623158e+308",
                                                   "1.797693134862315e308",
                                                   "8.98846567431158e307",
                                                   "1e308",
                                                   "9.9999999999999999e307"};
      return sign + kLarge[rng() % kLarge.size()];
    }
    case 6: {  // zeros in their forms
      static const std::vector<std::string> kZeros{"0", "0.0", "0.000", "0e0", "0e-5", "0.00E+12"};
      return (rng() % 2 == 0 ? "-" : "") + kZeros[rng() % kZeros.size()];
    }
    case 7: {  // short fixed point, as supply_v and current_a
      const int sig = 1 + static_cast<int>(rng() % 6);
      return sign + decimal(rng, sig, static_cast<int>(rng() % 3), static_cast<int>(rng() % 3));
    }
    case 8: {  // exponents of 1 to 4 digits (5: outside the grammar)
      const int width = 1 + static_cast<int>(rng() % (grammar_only ? 4 : 5));
      const int e = static_cast<int>(rng() % 40) - 20;
      return sign + decimal(rng, 1 + static_cast<int>(rng() % 18), 1, 0) +
             exponentPart(rng, e, width);
    }
    case 9:  // more than 18 significant digits: outside the grammar
      return sign + decimal(rng, 19 + static_cast<int>(rng() % 8), static_cast<int>(rng() % 5),
                            static_cast<int>(rng() % 3));
    case 10:  // a leading zero: outside the grammar, a number all the same
      return sign + "0" + decimal(rng, 1 + static_cast<int>(rng() % 8), 1, 0);
    default: {  // halfway cases: 2^53 + 1 and neighbours scaled
      const std::uint64_t m = 9007199254740993U + 2U * (rng() % 4U);
      return sign + std::to_string(m) + exponentPart(rng, static_cast<int>(rng() % 9) - 4, 1);
    }
  }
}

/// A real field in fixed point, as the writer prints most values and the vector rows take them
/// (daq/trial_rows_vector.h): 1-18 significant digits with the point anywhere, up to 24 digits
/// with the zeros of "0.000…", mantissas about 2^53, powers of ten beyond ±22.
std::string randomFixedPointField(std::mt19937_64& rng) {
  const std::string sign = rng() % 3 == 0 ? "-" : "";
  switch (rng() % 6) {
    case 0: {  // mantissas about 2^53 with the point anywhere: Clinger's edge
      const std::string m = std::to_string(9007199254740992U - 3U + rng() % 7U);
      const std::size_t at = 1 + rng() % (m.size() - 1);
      return sign + m.substr(0, at) + "." + m.substr(at);
    }
    case 1: {  // 22-24 digits, powers -21..-25 (beyond -22: Eisel-Lemire)
      const int zeros = 18 + static_cast<int>(rng() % 5);
      return sign + "0." + std::string(static_cast<std::size_t>(zeros), '0') +
             testing::randomDigits(rng, 1 + static_cast<int>(rng() % 2), true);
    }
    case 2:  // short, as supply_v and current_a
      return sign + decimal(rng, 1 + static_cast<int>(rng() % 6), static_cast<int>(rng() % 2),
                            static_cast<int>(rng() % 3));
    default: {  // 1-18 significant digits, up to 6 zeros after "0."
      const int significant = 1 + static_cast<int>(rng() % 18);
      return sign + decimal(rng, significant, static_cast<int>(rng() % 4) - 1,
                            static_cast<int>(rng() % 7));
    }
  }
}

std::string randomCountsField(std::mt19937_64& rng, bool grammar_only) {
  std::string sign = rng() % 3 == 0 ? "-" : "";
  switch (rng() % (grammar_only ? 3 : 4)) {
    case 0:
      return sign + "0";
    case 1:
      return sign + testing::randomDigits(rng, 1 + static_cast<int>(rng() % 6), true);
    case 2:
      return sign + testing::randomDigits(rng, 18, true);  // the grammar's largest
    default:
      return sign + "1" +
             testing::randomDigits(rng, 18, false);  // 19 digits: outside, inside int64
  }
}

/// The double both reference parsers read from `field`; false when either refuses it or the
/// value is not finite (the reader refuses such a file).
bool referenceValue(const std::string& field, double& value) {
  double ff = 0.0, sd = 0.0;
  const auto r1 = fast_float::from_chars(field.data(), field.data() + field.size(), ff);
  const auto r2 = std::from_chars(field.data(), field.data() + field.size(), sd);
  if (r1.ec != std::errc() || r1.ptr != field.data() + field.size()) return false;
  if (r2.ec != std::errc() || r2.ptr != field.data() + field.size()) {
    // libstdc++ calls a result below the smallest subnormal out of range; fast_float (and the
    // reader, as strtod) read it as zero.
    if (r2.ec != std::errc::result_out_of_range || ff != 0.0) return false;
    sd = ff;
  }
  EXPECT_EQ(std::bit_cast<std::uint64_t>(ff), std::bit_cast<std::uint64_t>(sd)) << field;
  value = ff;
  return std::isfinite(ff);
}

struct RandomFile {
  std::string bytes;
  std::vector<std::array<double, 4>> values;
  std::vector<std::int64_t> counts;
};

/// A valid file of `rows` random rows: time_s increasing, |duty| <= 1 (the reader's rules), the
/// fields drawn until they fit them.
RandomFile randomFile(std::mt19937_64& rng, int rows, bool crlf, bool final_line_end,
                      bool grammar_only) {
  RandomFile f;
  f.bytes = kHeadLf;
  if (crlf) {
    f.bytes.clear();
    for (const char c : kHeadLf) f.bytes += c == '\n' ? std::string("\r\n") : std::string(1, c);
  }
  double previous_time_s = -1e12;
  for (int r = 0; r < rows; ++r) {
    std::array<std::string, 5> field;
    std::array<double, 4> v{};
    for (std::size_t c = 0; c < 4; ++c) {
      for (int attempt = 0;; ++attempt) {
        field[c] = randomRealField(rng, grammar_only);
        if (attempt > 20) {  // a time step in the writer's form, or a duty of 0.5
          field[c] = c == 0 ? base::shortestDecimal(previous_time_s +
                                                    0.37 * static_cast<double>(1 + rng() % 9))
                            : "0.5";
        }
        if (!referenceValue(field[c], v[c])) continue;
        if (c == 0 && !(v[c] > previous_time_s && v[c] < 1e12)) continue;
        if (c == 1 && std::abs(v[c]) > 1.0) continue;
        break;
      }
    }
    previous_time_s = v[0];
    field[4] = randomCountsField(rng, grammar_only);
    std::int64_t counts = 0;
    const auto rc = std::from_chars(field[4].data(), field[4].data() + field[4].size(), counts);
    EXPECT_EQ(rc.ec, std::errc()) << field[4];
    f.bytes += field[0] + "," + field[1] + "," + field[2] + "," + field[3] + "," + field[4];
    if (r + 1 < rows || final_line_end) f.bytes += crlf ? "\r\n" : "\n";
    f.values.push_back(v);
    f.counts.push_back(counts);
  }
  return f;
}

void expectValues(const Trial& trial, const RandomFile& f) {
  ASSERT_EQ(trial.size(), f.values.size());
  const std::vector<double>* columns[] = {&trial.time_s, &trial.duty, &trial.supply_v,
                                          &trial.current_a};
  for (std::size_t r = 0; r < trial.size(); ++r) {
    for (std::size_t c = 0; c < 4; ++c) {
      ASSERT_EQ(std::bit_cast<std::uint64_t>((*columns[c])[r]),
                std::bit_cast<std::uint64_t>(f.values[r][c]))
          << "row " << r << " column " << c << " of\n"
          << f.bytes;
    }
    ASSERT_EQ(trial.encoder_counts[r], f.counts[r]) << "row " << r;
  }
}

/// Each test on each row kernel the CPU has (daq/trial_file.h: the scalar rows everywhere, the
/// vector rows on AVX-512 VBMI2), selected for the test and restored after it.
class TrialReaderValues : public ::testing::TestWithParam<TrialRowKernel> {
 protected:
  void SetUp() override {
    before_ = trialRowKernel();
    ASSERT_TRUE(setTrialRowKernel(GetParam()));
  }
  void TearDown() override { setTrialRowKernel(before_); }

 private:
  TrialRowKernel before_ = TrialRowKernel::kPortable;
};

std::vector<TrialRowKernel> kernelsOfThisCpu() {
  std::vector<TrialRowKernel> kernels{TrialRowKernel::kPortable};
  const TrialRowKernel before = trialRowKernel();
  if (setTrialRowKernel(TrialRowKernel::kVector)) kernels.push_back(TrialRowKernel::kVector);
  setTrialRowKernel(before);
  return kernels;
}

INSTANTIATE_TEST_SUITE_P(RowKernels, TrialReaderValues, ::testing::ValuesIn(kernelsOfThisCpu()),
                         [](const ::testing::TestParamInfo<TrialRowKernel>& kernel) {
                           return kernel.param == TrialRowKernel::kVector ? "Vector" : "Portable";
                         });

TEST_P(TrialReaderValues, EveryValueIsFastFloatsAndFromCharsBitForBit) {
  std::mt19937_64 rng(20261217);
  std::size_t fields = 0, tokenised = 0, general = 0;
  for (int file = 0; file < 600; ++file) {
    const bool crlf = file % 7 == 3;
    // Half the files in the grammar's forms only, half with fields outside it as well.
    const RandomFile f =
        randomFile(rng, 1 + static_cast<int>(rng() % 60), crlf, file % 5 != 0, file % 2 == 0);
    TrialTokens tokens;
    Trial with_tokens;
    ASSERT_NO_THROW(with_tokens = parseTrial(f.bytes, "r.csv", tokens)) << f.bytes;
    expectValues(with_tokens, f);
    expectValues(parseTrial(f.bytes, "r.csv"), f);
    if (tokens.valid) {
      ASSERT_EQ(formatTrialTokens(tokens), f.bytes);
      ++tokenised;
    } else {
      ++general;
    }
    fields += 5 * f.values.size();
  }
  // Both ways through the reader were taken: the grammar's (tokens) and the general one.
  EXPECT_GT(tokenised, 250U);
  EXPECT_GT(general, 250U);
  EXPECT_GT(fields, 80000U);
  RecordProperty("fields", std::to_string(fields));
  RecordProperty("files_tokenised", std::to_string(tokenised));
}

TEST_P(TrialReaderValues, LongFilesInTheGrammarAreTokenisedAndReadBitForBit) {
  // Grammar forms only, so that every file is tokenised: the grammar's own path over many rows
  // (a field outside it sends the rest of its file the general way).
  std::mt19937_64 rng(15);
  std::size_t fields = 0;
  for (int file = 0; file < 200; ++file) {
    const RandomFile f = randomFile(rng, 200, file % 4 == 1, file % 3 != 0, true);
    TrialTokens tokens;
    const Trial t = parseTrial(f.bytes, "g.csv", tokens);
    EXPECT_TRUE(tokens.valid) << f.bytes;
    expectValues(t, f);
    if (tokens.valid) {
      EXPECT_EQ(formatTrialTokens(tokens), f.bytes);
    }
    fields += 5 * t.size();
  }
  EXPECT_EQ(fields, 200U * 200U * 5U);
  RecordProperty("fields", std::to_string(fields));
}

TEST_P(TrialReaderValues, FixedPointRowsAreReadBitForBit) {
  // Rows the vector kernel takes, most of them (fixed point, short enough for its 64 bytes):
  // every value against both reference parsers, every file back from its tokens.
  std::mt19937_64 rng(64);
  std::size_t fields = 0;
  for (int file = 0; file < 300; ++file) {
    std::string bytes = kHeadLf;
    std::vector<std::array<double, 4>> values;
    std::vector<std::int64_t> counts;
    double previous_time_s = -1e12;
    for (int r = 0; r < 100; ++r) {
      std::array<std::string, 5> field;
      std::array<double, 4> v{};
      for (std::size_t c = 0; c < 4; ++c) {
        for (int attempt = 0;; ++attempt) {
          field[c] = randomFixedPointField(rng);
          if (attempt > 20) {  // a time step in the writer's form, or a duty of 0.5
            field[c] = c == 0 ? base::shortestDecimal(previous_time_s +
                                                      0.01 * static_cast<double>(1 + rng() % 9))
                              : "0.5";
          }
          ASSERT_TRUE(referenceValue(field[c], v[c])) << field[c];
          if ((c != 0 || v[c] > previous_time_s) && (c != 1 || std::abs(v[c]) <= 1.0)) break;
        }
      }
      previous_time_s = v[0];
      field[4] = randomCountsField(rng, true);
      std::int64_t n = 0;
      ASSERT_EQ(std::from_chars(field[4].data(), field[4].data() + field[4].size(), n).ec,
                std::errc());
      bytes += field[0] + "," + field[1] + "," + field[2] + "," + field[3] + "," + field[4] + "\n";
      values.push_back(v);
      counts.push_back(n);
    }
    TrialTokens tokens;
    const Trial t = parseTrial(bytes, "f.csv", tokens);
    ASSERT_EQ(t.size(), values.size());
    for (std::size_t r = 0; r < t.size(); ++r) {
      const std::array<double, 4> got{t.time_s[r], t.duty[r], t.supply_v[r], t.current_a[r]};
      for (std::size_t c = 0; c < 4; ++c) {
        ASSERT_EQ(std::bit_cast<std::uint64_t>(got[c]), std::bit_cast<std::uint64_t>(values[r][c]))
            << "row " << r << " column " << c << " of\n"
            << bytes;
      }
      ASSERT_EQ(t.encoder_counts[r], counts[r]);
    }
    ASSERT_TRUE(tokens.valid);
    EXPECT_EQ(formatTrialTokens(tokens), bytes);
    fields += 5 * t.size();
  }
  EXPECT_EQ(fields, 300U * 100U * 5U);
}

TEST_P(TrialReaderValues, AnInfiniteFieldIsRefusedWithItsPosition) {
  const std::string bytes = kHeadLf + "0,0,1.7976931348623159e308,0,0\n";
  try {
    (void)parseTrial(bytes, "inf.csv");
    FAIL() << "an infinite supply_v was read";
  } catch (const TrialFormatError& e) {
    EXPECT_STREQ(e.what(),
                 "inf.csv:4:5: supply_v \"1.7976931348623159e308\" is out of the range of a "
                 "double");
  }
}

}  // namespace reader_values_test
}  // namespace rapid::daq
