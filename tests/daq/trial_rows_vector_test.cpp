// The trial reader's vector row kernel (daq/trial_rows_vector.h, issue 15, ninth session)
// against its scalar rows, which tests/daq/trial_reader_values_test.cpp checks against
// fast_float and std::from_chars: on random files of the kernel's form, at its edges and just
// outside them, and on those files with random edits, both kernels must give the same doubles
// bit for bit, the same counts, gaps and tokens (down to the encoded layout), or the same error
// message at the same line and column. And the kernel must take the rows of its form and leave
// each row that is not, which is checked on the kernel itself.
//
// On a CPU without AVX-512 VBMI2 there is no vector kernel: the tests then check that the reader
// refuses to select it.

#include <fast_float/fast_float.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "base/format.h"
#include "daq/trial_file.h"
#include "daq/trial_rows_vector.h"
#include "daq/trial_tokens.h"
#include "tests/daq/random_digits.h"
#include "tests/daq/random_edits.h"

namespace rapid::daq {
namespace rows_vector_test {

const std::string kHead =
    "# rapid-trial: 1\n# sample_rate_hz: 100\ntime_s,duty,supply_v,current_a,encoder_counts\n";

/// Selects a row kernel for the scope, then restores the one before.
class KernelScope {
 public:
  explicit KernelScope(TrialRowKernel kernel) : before_(trialRowKernel()) {
    selected_ = setTrialRowKernel(kernel);
  }
  ~KernelScope() { setTrialRowKernel(before_); }
  KernelScope(const KernelScope&) = delete;
  KernelScope& operator=(const KernelScope&) = delete;
  [[nodiscard]] bool selected() const { return selected_; }

 private:
  TrialRowKernel before_;
  bool selected_ = false;
};

/// What reading a file gave: the trial and tokens, or the error.
struct Outcome {
  std::optional<Trial> trial;
  TrialTokens tokens;
  std::string error;
};

Outcome readWith(TrialRowKernel kernel, const std::string& bytes, bool with_tokens) {
  const KernelScope scope(kernel);
  EXPECT_TRUE(scope.selected());
  Outcome o;
  try {
    o.trial = with_tokens ? parseTrial(bytes, "v.csv", o.tokens) : parseTrial(bytes, "v.csv");
  } catch (const TrialFormatError& e) {
    o.error = e.what();
  }
  return o;
}

void expectSameColumn(const std::vector<double>& a, const std::vector<double>& b, const char* name,
                      const std::string& bytes) {
  ASSERT_EQ(a.size(), b.size()) << name;
  for (std::size_t r = 0; r < a.size(); ++r) {
    ASSERT_EQ(std::bit_cast<std::uint64_t>(a[r]), std::bit_cast<std::uint64_t>(b[r]))
        << name << " row " << r << " of\n"
        << bytes;
  }
}

/// Both kernels read `bytes` alike, with and without tokens. Returns whether the file parsed.
bool expectSameOutcome(const std::string& bytes) {
  bool parsed = false;
  for (const bool with_tokens : {true, false}) {
    const Outcome scalar = readWith(TrialRowKernel::kPortable, bytes, with_tokens);
    const Outcome vector = readWith(TrialRowKernel::kVector, bytes, with_tokens);
    EXPECT_EQ(vector.error, scalar.error) << bytes;
    EXPECT_EQ(vector.trial.has_value(), scalar.trial.has_value()) << bytes;
    if (!scalar.trial || !vector.trial) continue;
    parsed = true;
    const Trial& s = *scalar.trial;
    const Trial& v = *vector.trial;
    expectSameColumn(v.time_s, s.time_s, "time_s", bytes);
    expectSameColumn(v.duty, s.duty, "duty", bytes);
    expectSameColumn(v.supply_v, s.supply_v, "supply_v", bytes);
    expectSameColumn(v.current_a, s.current_a, "current_a", bytes);
    EXPECT_EQ(v.encoder_counts, s.encoder_counts) << bytes;
    EXPECT_EQ(v.gaps.size(), s.gaps.size()) << bytes;
    for (std::size_t g = 0; g < std::min(v.gaps.size(), s.gaps.size()); ++g) {
      EXPECT_EQ(v.gaps[g].row, s.gaps[g].row);
      EXPECT_EQ(v.gaps[g].line, s.gaps[g].line);
      EXPECT_EQ(std::bit_cast<std::uint64_t>(v.gaps[g].gap_s),
                std::bit_cast<std::uint64_t>(s.gaps[g].gap_s));
    }
    if (!with_tokens) continue;
    EXPECT_EQ(vector.tokens.valid, scalar.tokens.valid) << bytes;
    if (!scalar.tokens.valid || !vector.tokens.valid) continue;
    EXPECT_EQ(vector.tokens.head, scalar.tokens.head);
    EXPECT_EQ(vector.tokens.crlf, scalar.tokens.crlf);
    EXPECT_EQ(vector.tokens.final_line_end, scalar.tokens.final_line_end);
    std::string scalar_layout, vector_layout;
    scalar_layout.resize(encodeTrialTokens(scalar.tokens, scalar_layout));
    vector_layout.resize(encodeTrialTokens(vector.tokens, vector_layout));
    EXPECT_EQ(vector_layout, scalar_layout) << bytes;
    EXPECT_EQ(formatTrialTokens(vector.tokens), bytes);
  }
  return parsed;
}

/// A real field mostly of the kernel's form, at its edges (18 and 19 significant digits, 24 and
/// 25 digits, powers of ten beyond Clinger's ±22, mantissas about 2^53), some just outside.
std::string randomField(std::mt19937_64& rng) {
  const std::string sign = rng() % 3 == 0 ? "-" : "";
  switch (rng() % 9) {
    case 0:  // the writer's shortest form of a value about the lot's: fixed point mostly
    case 1:
      return sign + base::shortestDecimal(
                        std::ldexp(static_cast<double>(rng() >> 11U) / 9007199254740992.0,
                                   static_cast<int>(rng() % 24) - 14));
    case 2: {  // 1-19 significant digits, the point anywhere, up to 8 zeros after "0."
      const int significant = 1 + static_cast<int>(rng() % 19);
      const int integer = static_cast<int>(rng() % static_cast<unsigned>(significant + 1));
      const std::string d = testing::randomDigits(rng, significant, true);
      if (integer == 0) {
        return sign + "0." + std::string(rng() % 9, '0') + d;
      }
      if (integer == significant) return sign + d;
      return sign + d.substr(0, static_cast<std::size_t>(integer)) + "." +
             d.substr(static_cast<std::size_t>(integer));
    }
    case 3: {  // zeros, and digits ending in zeros
      static const std::vector<std::string> kZeros{"0", "0.0", "0.000000", "10", "0.10", "100.00"};
      return sign + kZeros[rng() % kZeros.size()];
    }
    case 4: {  // 22-24 digits: zeros after "0." then 1-3 digits (powers -23..-25: Eisel-Lemire)
      const int zeros = 19 + static_cast<int>(rng() % 4);
      const int tail = 1 + static_cast<int>(rng() % 3);
      return sign + "0." + std::string(static_cast<std::size_t>(zeros), '0') +
             testing::randomDigits(rng, tail, true);
    }
    case 5: {  // mantissas about 2^53, the point anywhere
      const std::string m = std::to_string(9007199254740992U - 3U + rng() % 7U);
      const std::size_t at = 1 + rng() % (m.size() - 1);
      return sign + m.substr(0, at) + "." + m.substr(at);
    }
    case 6: {  // 17-18 significant digits, as the time column writes them
      const std::string d = testing::randomDigits(rng, 17 + static_cast<int>(rng() % 2), true);
      const std::size_t at = 1 + rng() % 3;
      return sign + d.substr(0, at) + "." + d.substr(at);
    }
    case 7:  // outside the kernel's form: an exponent, a leading zero, ".5"
      return sign + (rng() % 3 == 0 ? "1.5e-06" : rng() % 2 == 0 ? "05.5" : ".5");
    default:  // short fixed point, as supply_v and current_a
      return sign + std::to_string(rng() % 20) + "." +
             testing::randomDigits(rng, 1 + static_cast<int>(rng() % 5), false);
  }
}

std::string randomCounts(std::mt19937_64& rng) {
  const std::string sign = rng() % 3 == 0 ? "-" : "";
  switch (rng() % 4) {
    case 0:
      return sign + "0";
    case 1:
      return sign +
             testing::randomDigits(rng, 18, true);  // the most the kernel and the tokens take
    case 2:
      return sign + "1" +
             testing::randomDigits(rng, 18, false);  // 19 digits: the scalar rows' (int64)
    default:
      return sign + testing::randomDigits(rng, 1 + static_cast<int>(rng() % 6), true);
  }
}

/// `rows` rows of random fields: time increasing and |duty| <= 1 unless `unruly`.
std::string randomFile(std::mt19937_64& rng, int rows, bool unruly) {
  std::string s = kHead;
  double time_s = 0.0;
  for (int r = 0; r < rows; ++r) {
    time_s += rng() % 50 == 0 ? 0.5 : 0.01;  // and now and then a gap
    const std::string t =
        unruly && rng() % 8 == 0 ? randomField(rng) : base::shortestDecimal(time_s);
    std::string duty = randomField(rng);
    if (!unruly && (duty.find_first_of("123456789") < duty.find('.') ||
                    duty.find_first_of("eE") != std::string::npos)) {
      duty = "0." + testing::randomDigits(rng, 1 + static_cast<int>(rng() % 17), false);
    }
    // supply_v and current_a mostly short, as a bench writes them: so that most rows fit the
    // kernel's 64 bytes
    const auto short_or_random = [&rng] {
      return rng() % 3 == 0
                 ? randomField(rng)
                 : (rng() % 3 == 0 ? "-" : "") + std::to_string(rng() % 10) + "." +
                       testing::randomDigits(rng, 1 + static_cast<int>(rng() % 5), false);
    };
    s += t + "," + duty + "," + short_or_random() + "," + short_or_random() + "," +
         randomCounts(rng) + "\n";
  }
  return s;
}

/// The rows of `bytes` (a file with kHead) the kernel takes when it is handed every row it left
/// the row after (its time check then against no previous row).
std::size_t rowsTheKernelTakes(const std::string& bytes) {
  Trial trial;
  detail::RowLoop loop{trial, nullptr, 1.0, 4};
  const char* p = bytes.data() + kHead.size();
  const char* const end = bytes.data() + bytes.size();
  std::size_t taken = 0;
  while (p < end) {
    const std::size_t before = trial.size();
    p = detail::parseRowsVector(p, end, loop);
    taken += trial.size() - before;
    if (p < end) {  // the row it left: the next one starts the kernel afresh
      p = std::find(p, end, '\n') + (p == end ? 0 : 1);
      trial = Trial{};
    }
  }
  return taken;
}

TEST(TrialRowsVector, SameValuesTokensAndErrorsAsTheScalarRows) {
  if (!detail::vectorRowsSupported()) {
    EXPECT_FALSE(setTrialRowKernel(TrialRowKernel::kVector));
    EXPECT_EQ(trialRowKernel(), TrialRowKernel::kPortable);
    return;
  }
  std::mt19937_64 rng(20261217);
  const std::string alphabet = "0123456789.,-+eE\r\n";
  std::size_t parsed = 0, refused = 0, edited_parsed = 0, rows = 0, rows_taken = 0;
  for (int file = 0; file < 4000; ++file) {
    std::string bytes = randomFile(rng, 1 + static_cast<int>(rng() % 40), file % 10 == 4);
    // Every other file with one to three random edits in its rows (after the head).
    const bool edited = file % 2 == 1;
    if (edited) {
      testing::randomEdits(bytes, rng, alphabet, kHead.size());
    } else {
      rows += static_cast<std::size_t>(std::count(bytes.begin(), bytes.end(), '\n')) - 3;
      rows_taken += rowsTheKernelTakes(bytes);
    }
    if (file % 5 == 0 && bytes.back() == '\n') bytes.pop_back();  // no final line end
    const bool ok = expectSameOutcome(bytes);

    parsed += ok ? 1 : 0;
    refused += ok ? 0 : 1;
    edited_parsed += ok && edited ? 1 : 0;
    if (::testing::Test::HasFailure()) break;
  }
  // Both outcomes were compared many times, also on edited files that still parse.
  EXPECT_GT(parsed, 1500U);
  EXPECT_GT(refused, 1000U);
  EXPECT_GT(edited_parsed, 150U);
  // Most rows of the files without edits are of the kernel's form (the others: exponents, ".5",
  // leading zeros, 19 significant digits, more than 24 digits).
  EXPECT_GT(rows_taken, rows / 4) << rows_taken << " of " << rows;
  RecordProperty("rows_taken", std::to_string(rows_taken) + " of " + std::to_string(rows));
  RecordProperty("parsed", std::to_string(parsed));
  RecordProperty("refused", std::to_string(refused));
}

TEST(TrialRowsVector, ErrorsInRowsOfItsFormAreTheScalarReadersMessages) {
  if (!detail::vectorRowsSupported()) {
    EXPECT_FALSE(setTrialRowKernel(TrialRowKernel::kVector));
    return;
  }
  // The row checks the kernel leaves to the scalar rows: each message and position unchanged.
  for (const std::string rows :
       {"0.01,0.5,9,0.1,3\n0.01,0.5,9,0.1,3\n", "0.02,0.5,9,0.1,3\n0.01,0.5,9,0.1,3\n",
        "0.01,1.0000000000000002,9,0.1,3\n", "0.01,-1.5,9,0.1,3\n", "0.01,0.5,9,0.1\n",
        "0.01,0.5,9,0.1,3,4\n", "0.01,0.5,9,,3\n", "0.01,0.5,9,0.1,3.5\n", "0.01,0.5,9,-,3\n",
        "0.01,0.5,9,0.1,3\r0.02,0.5,9,0.1,3\n"}) {
    EXPECT_FALSE(expectSameOutcome(kHead + "0,0,9,0,0\n" + rows)) << rows;
  }
  // A CRLF row after LF rows parses (outside the tokens' grammar), as it did.
  EXPECT_TRUE(expectSameOutcome(kHead + "0,0,9,0,0\n0.01,0.5,9,0.1,3\r\n0.02,0.5,9,0.1,3\n"));
}

/// How many rows of `rows` (whole lines, after one of the kernel's form) the kernel takes.
std::size_t rowsTaken(const std::string& rows) {
  const std::string bytes = kHead + "0,0,9,0,0\n" + rows;
  Trial trial;
  TrialTokens tokens;
  tokens.valid = true;
  detail::RowLoop loop{trial, &tokens, 1.0, 4};
  const char* const begin = bytes.data() + kHead.size();  // row 0, on line 4
  const char* const end = bytes.data() + bytes.size();
  const char* const stop = detail::parseRowsVector(begin, end, loop);
  EXPECT_EQ(tokens.size(), trial.size());
  const char* after_taken = begin;  // where the rows it parsed end
  for (std::size_t r = 0; r < trial.size(); ++r)
    after_taken = std::find(after_taken, end, '\n') + 1;
  EXPECT_EQ(stop, after_taken);
  if (trial.size() == 0) {
    ADD_FAILURE() << "the kernel left its own form's first row before: " << rows;
    return 0;
  }
  return trial.size() - 1;
}

TEST(TrialRowsVector, TakesTheRowsOfItsFormAndLeavesEveryOther) {
  if (!detail::vectorRowsSupported()) {
    EXPECT_FALSE(setTrialRowKernel(TrialRowKernel::kVector));
    return;
  }
  // In its form: 18 significant digits, 24 digits with the zeros, "-0" forms, 63 bytes and '\n'.
  for (const std::string row :
       {"0.060000000000000005,0.5408263887941257,8.99346,-0.01155,-1949",
        "29.910000000001876,-0.5737427340989566,8.97644,0.27225,12345678",  // 63 bytes
        "1,0,0,0,-123456789012345678",
        "0.00000000000000000000012,0.5,9,0,0",  // 24 digits: Eisel-Lemire on 12 × 10^-24
        "1,-0,-0.000,0.0,-0", "123456789012345678,0,0,0,0",
        "1.00000000000000000,0.5,9,0.1,0",  // 18 digits, the last 17 zeros
        "12345678901234.5678,0.123456789012345678,1.5,0,123",
        "99999999.9,0.5,12345678.12345678,-1234.12345678,-0"}) {
    ASSERT_LE(row.size(), 63U) << row;
    EXPECT_EQ(rowsTaken(row + "\n"), 1U) << row;
    EXPECT_TRUE(expectSameOutcome(kHead + row + "\n")) << row;
  }
  // Outside it, each left to the scalar rows (which read or refuse it).
  for (const std::string row :
       {"1.5e-06,0.5,9,0,0",
        "1,0.5E3,9,0,0",
        "1,0.5,9,0,+3",
        "1,0.5,9,0,0\r",
        "1,0.5,9,0.1234567890123456789,0",        // 19 significant digits
        "1,0.5,9,0.0000000000000000000000012,0",  // 25 digits
        "1,0.5,9,10000000000000000000000005,0",   // 26: the first beyond the 24 gathered
        "1,0.5,9,0,1234567890123456789",          // 19-digit counts
        "1,0.5,09,0,0",
        "1,0.5,9,0,0,0",
        "1,0.5,9,0",
        "1,.5,9,0,0",
        "1,0.5,9,0,0.0",
        "1,0.5,9,0,-",
        "1,0.5,9,--1,0",
        "1,0.5,9 ,0,0",
        "1,0.5,9,0,0.",
        "1,0.5,9.1.2,0,0",
        "0,0.5,9,0,0",  // time not above the row before's
        "1,1.5,9,0,0",  // |duty| > 1
        "1,0.5,9,0.0000000000000000000000000000000000000000000000000001,0",  // 64 bytes
        "1,0.5,9,0,0"}) {  // the last row without its line end
    const bool last = row == "1,0.5,9,0,0";
    EXPECT_EQ(rowsTaken(last ? row : row + "\n"), 0U) << row;
    expectSameOutcome(kHead + "0,0,9,0,0\n" + row + (last ? "" : "\n"));
  }
}

/// A field of 16-18 significant digits (Clinger's path takes none above 2^53: the kernel's
/// Eisel-Lemire on eight lanes), the point anywhere within 24 digits, or one of the cases where
/// Eisel-Lemire rounds to even, carries into the exponent or needs its second product.
std::string longField(std::mt19937_64& rng) {
  static const std::vector<std::string> kEdges{
      "9007199254740993",          "9007199254740995",     "18014398509481985",  // halfway: to even
      "4503599627370497.5",        "0.999999999999999999", "9.99999999999999999",  // carries
      "0.30000000000000004",       "0.100000000000000005", "123456789012345678",
      "0.00000012345678901234567", "7.2057594037927933",   "1.7976931348623157"};
  if (rng() % 8 == 0) return kEdges[rng() % kEdges.size()];
  const int significant = 16 + static_cast<int>(rng() % 3);
  const std::string d = testing::randomDigits(rng, significant, true);
  const int integer = static_cast<int>(rng() % static_cast<unsigned>(significant + 1));
  if (integer == 0) {
    const auto zeros = static_cast<std::size_t>(rng() % static_cast<unsigned>(24 - significant));
    return "0." + std::string(zeros, '0') + d;
  }
  if (integer == significant) return d;
  return d.substr(0, static_cast<std::size_t>(integer)) + "." +
         d.substr(static_cast<std::size_t>(integer));
}

TEST(TrialRowsVector, LongFieldsAreFastFloatsAndTheStandardLibrarysDoubles) {
  if (!detail::vectorRowsSupported()) {
    EXPECT_FALSE(setTrialRowKernel(TrialRowKernel::kVector));
    return;
  }
  // Rows of the lot's form with every real field of 16-18 digits, mostly above 2^53: the
  // kernel's vector Eisel-Lemire (and its fallback to the scalar conversion) against both
  // the scalar rows and two independent correctly rounded readers.
  std::mt19937_64 rng(20261218);
  std::size_t rows_taken = 0, values = 0;
  for (int file = 0; file < 300; ++file) {
    std::string bytes = kHead;
    std::vector<std::string> fields;
    const int rows = 16 + static_cast<int>(rng() % 40);
    for (int r = 0; r < rows; ++r) {
      // The time increasing, the duty below 1, the other two anything; fields made short from
      // the first on while the row is longer than the kernel's one load.
      std::array<std::string, 4> f{
          std::to_string(r + 1) + "." +
              testing::randomDigits(rng, 15 + static_cast<int>(rng() % 2), false),
          (rng() % 2 == 0 ? "-0." : "0.") +
              testing::randomDigits(rng, 16 + static_cast<int>(rng() % 2), false),
          longField(rng), (rng() % 3 == 0 ? "-" : "") + longField(rng)};
      const std::array<std::string, 4> short_form{std::to_string(r + 1) + ".5", "0.5", "9.5",
                                                  "0.25"};
      const auto rowOf = [&f] { return f[0] + "," + f[1] + "," + f[2] + "," + f[3] + ",1\n"; };
      for (std::size_t k = 0; k < 4 && rowOf().size() > 64; ++k) {
        if (rng() % 2 == 0 || k >= 2) f[k] = short_form[k];
      }
      const std::string row = rowOf();
      bytes += row;
      fields.insert(fields.end(), f.begin(), f.end());
    }
    rows_taken += rowsTheKernelTakes(bytes);
    ASSERT_TRUE(expectSameOutcome(bytes)) << bytes;
    const Outcome vector = readWith(TrialRowKernel::kVector, bytes, false);
    ASSERT_TRUE(vector.trial.has_value()) << vector.error;
    const Trial& t = *vector.trial;
    ASSERT_EQ(t.size(), static_cast<std::size_t>(rows));
    for (std::size_t r = 0; r < t.size(); ++r) {
      const std::array<double, 4> got{t.time_s[r], t.duty[r], t.supply_v[r], t.current_a[r]};
      for (std::size_t k = 0; k < 4; ++k) {
        const std::string& text = fields[4 * r + k];
        const char* const last = text.data() + text.size();
        double ff = 0.0, sd = 0.0;
        ASSERT_EQ(fast_float::from_chars(text.data(), last, ff).ec, std::errc());
        ASSERT_EQ(std::from_chars(text.data(), last, sd).ec, std::errc());
        ASSERT_EQ(std::bit_cast<std::uint64_t>(ff), std::bit_cast<std::uint64_t>(sd)) << text;
        ASSERT_EQ(std::bit_cast<std::uint64_t>(got[k]), std::bit_cast<std::uint64_t>(ff)) << text;
        ++values;
      }
    }
  }
  // Nearly all rows taken by the kernel (its first row of each file has no row before it).
  EXPECT_GT(rows_taken, values / 4 * 9 / 10);
  RecordProperty("rows_taken", std::to_string(rows_taken));
}

}  // namespace rows_vector_test
}  // namespace rapid::daq
