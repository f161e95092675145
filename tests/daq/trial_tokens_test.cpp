// The trial reader's tokens (daq/trial_tokens.h): a file inside their grammar comes back byte
// for byte from its tokens and from their encoded layout; a file outside it is still read as
// before and only says so (not `valid`); every value the tokenising reader returns is the double
// strtod reads from the same field.

#include "daq/trial_tokens.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "daq/trial_file.h"
#include "tests/daq/random_edits.h"

namespace rapid::daq {
namespace {

const std::string kHead =
    "# rapid-trial: 1\n"
    "# sample_rate_hz: 100\n"
    "time_s,duty,supply_v,current_a,encoder_counts\n";

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// The tokens of `bytes`, checked: when valid, the tokens and their encoded layout both give
/// back exactly `bytes`. Returns whether they were valid.
bool tokensRoundTrip(const std::string& bytes) {
  TrialTokens tokens;
  const Trial trial = parseTrial(bytes, "t.csv", tokens);
  if (!tokens.valid) return false;
  EXPECT_EQ(tokens.size(), trial.size());
  EXPECT_EQ(formatTrialTokens(tokens), bytes);
  std::string layout;
  layout.resize(encodeTrialTokens(tokens, layout));
  const auto back = decodeTrialTokens(layout);
  EXPECT_TRUE(back.has_value());
  if (back) {
    EXPECT_EQ(formatTrialTokens(*back), bytes);
  }
  return true;
}

/// Each value of the trial against strtod of its field (the reader's contract, whichever way
/// it read the field).
void expectValuesAsStrtod(const std::string& bytes, const Trial& trial) {
  std::istringstream in(bytes);
  std::string line;
  std::size_t row = 0;
  bool in_rows = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (!in_rows) {
      in_rows = line.starts_with("time_s,");
      continue;
    }
    if (line.empty()) break;
    std::vector<std::string> field;
    std::stringstream fs(line);
    for (std::string f; std::getline(fs, f, ',');) field.push_back(f);
    ASSERT_EQ(field.size(), 5U) << line;
    ASSERT_LT(row, trial.size());
    const std::vector<double>* columns[] = {&trial.time_s, &trial.duty, &trial.supply_v,
                                            &trial.current_a};
    for (std::size_t c = 0; c < 4; ++c) {
      const double expected = std::strtod(field[c].c_str(), nullptr);
      EXPECT_EQ(std::bit_cast<std::uint64_t>((*columns[c])[row]),
                std::bit_cast<std::uint64_t>(expected))
          << "field " << field[c];
    }
    EXPECT_EQ(trial.encoder_counts[row], std::strtoll(field[4].c_str(), nullptr, 10));
    ++row;
  }
  EXPECT_EQ(row, trial.size());
}

TEST(TrialTokens, EveryFixtureTrialIsInTheGrammarAndComesBackExactly) {
  std::size_t files = 0;
  for (const char* dir : {"fixtures/trials", "fixtures/spindown"}) {
    for (const auto& e :
         std::filesystem::directory_iterator(std::string(RAPID_SOURCE_DIR) + "/" + dir)) {
      if (e.path().extension() != ".csv") continue;
      EXPECT_TRUE(tokensRoundTrip(slurp(e.path()))) << e.path();
      ++files;
    }
  }
  EXPECT_GE(files, 9U);
}

TEST(TrialTokens, TheFormsRapidAndEditorsWriteAreInTheGrammar) {
  const std::string rows =
      "0,0,9,0,0\n0.01,1.747347463187947e-06,9.00036,-0.00165,-12\n"
      "0.1,-0,-0.0,1E+05,7\n0.11,0.50,1.50,2.5e-0,0\n0.12,5e-1,5e3,0,0\n";
  for (const std::string& bytes :
       {kHead + rows,                             // LF
        "\xEF\xBB\xBF" + kHead + rows,            // a byte-order mark (in the head)
        kHead + rows.substr(0, rows.size() - 1),  // no final line end
        kHead,                                    // no rows
        kHead.substr(0, kHead.size() - 1),        // header only, no line end
        std::string("# rapid-trial: 1\r\n# sample_rate_hz: 100\r\n"
                    "time_s,duty,supply_v,current_a,encoder_counts\r\n"
                    "0,0.5,9,0,1\r\n0.01,0.25,9,0,2\r\n"),  // CRLF
        kHead + "0,-1e-0005,9,0.000000000000000000000000001,-0\n",
        kHead + "0,0.123456789012345678,999999999999999999,-0.5E-22,999999999999999999\n"}) {
    EXPECT_TRUE(tokensRoundTrip(bytes)) << bytes;
    TrialTokens tokens;
    expectValuesAsStrtod(bytes, parseTrial(bytes, "t.csv", tokens));
  }
}

TEST(TrialTokens, AFileOutsideTheGrammarIsReadAsBeforeAndOnlyNotTokenised) {
  for (const std::string_view row :
       {"0,00.5,9,0,0\n",                      // a leading zero
        "0,0.5,09,0,0\n", "0,0.5,9,0,007\n",   // leading zeros, counts too
        "0,.5,9,0,0\n",                        // no integer digit
        "0,0.5,5.,0,0\n",                      // a point without decimals
        "0,0.5,9,1.0000000000000000001,0\n",   // 19 significant digits
        "0,0.5,9,1e00001,0\n",                 // a 5-digit exponent
        "0,0.5,9,0,0\n\n",                     // a blank line at the end
        "0,0.5,9,0,0\r",                       // a CR ending the file
        "0,0.5,9,0,0\r\n0.01,0.5,9,0,0\n"}) {  // mixed line ends
    const std::string bytes = kHead + std::string(row);
    TrialTokens tokens;
    const Trial t = parseTrial(bytes, "t.csv", tokens);
    EXPECT_FALSE(tokens.valid) << row;
    EXPECT_GE(t.size(), 1U) << row;
    expectValuesAsStrtod(bytes, t);
  }
}

TEST(TrialTokens, ARefusedFileLeavesNoTokens) {
  TrialTokens tokens;
  EXPECT_THROW((void)parseTrial(kHead + "0,0.5,+9,0,0\n", "t.csv", tokens), TrialFormatError)
      << "a leading '+' is refused by the reader itself";
  EXPECT_FALSE(tokens.valid);
  EXPECT_THROW((void)parseTrial(kHead + "0,0.5,9,0,0\n0,0.5,9,0,0\n", "t.csv", tokens),
               TrialFormatError);
  EXPECT_FALSE(tokens.valid);
  EXPECT_EQ(tokens.size(), 0U);
}

/// A random field in the grammar: sign, digits, decimals and exponent forms of every kind.
std::string randomField(std::mt19937_64& rng, bool integer) {
  std::string f;
  if (rng() % 3 == 0) f += '-';
  const int int_digits = static_cast<int>(rng() % 8);
  if (int_digits == 0) {
    f += '0';
  } else {
    f += static_cast<char>('1' + rng() % 9);
    for (int i = 1; i < int_digits; ++i) f += static_cast<char>('0' + rng() % 10);
  }
  if (integer) return f;
  if (rng() % 2 == 0) {
    f += '.';
    const int decimals = 1 + static_cast<int>(rng() % (int_digits == 0 ? 20 : 18 - int_digits));
    for (int i = 0; i < decimals; ++i) f += static_cast<char>('0' + rng() % 10);
  }
  if (rng() % 3 == 0) {
    f += rng() % 4 == 0 ? 'E' : 'e';
    if (const auto s = rng() % 3; s != 0) f += s == 1 ? '+' : '-';
    const int width = 1 + static_cast<int>(rng() % 3);
    for (int i = 0; i < width; ++i) f += static_cast<char>('0' + rng() % (i == 0 ? 3 : 10));
  }
  return f;
}

TEST(TrialTokens, RandomFieldsInTheGrammarComeBackExactlyAndReadAsStrtod) {
  std::mt19937_64 rng(1515);
  std::size_t tokenised = 0;
  for (int file = 0; file < 300; ++file) {
    std::string bytes = kHead;
    for (int r = 0; r < 20; ++r) {
      // time_s increasing and |duty| <= 1 keep the file valid; the rest are free.
      bytes += std::to_string(r) + "." + std::to_string(rng() % 10) + ",";
      bytes += rng() % 2 == 0 ? "-0." + std::to_string(rng() % 1000) : "0";
      for (int c = 0; c < 2; ++c) bytes += "," + randomField(rng, false);
      bytes += "," + randomField(rng, true) + "\n";
    }
    TrialTokens tokens;
    Trial t;
    try {
      t = parseTrial(bytes, "t.csv", tokens);
    } catch (const TrialFormatError&) {
      continue;  // an exponent too large for a double: refused, as before
    }
    expectValuesAsStrtod(bytes, t);
    tokenised += tokensRoundTrip(bytes) ? 1 : 0;
  }
  EXPECT_GT(tokenised, 200U);  // more than 18 significant digits after "0." are outside
}

TEST(TrialTokens, RandomMutationsEitherComeBackExactlyOrAreNotTokenised) {
  // Byte-level mutations of a valid file (as the reader's own corruption test): whatever the
  // reader accepts either round-trips exactly through the tokens or is marked outside the
  // grammar, and its values are strtod's.
  std::mt19937_64 rng(1516);
  const std::string base = kHead +
                           "0,0,9.012,0.0021,0\n0.01,-0.0013,9.011,0.0034,-3\n"
                           "0.02,1.5e-05,9.01,-0.25,12\n";
  const std::string alphabet = "0123456789.,-+eE \r\n";
  std::size_t exact = 0;
  for (int m = 0; m < 3000; ++m) {
    std::string s = base;
    testing::randomEdits(s, rng, alphabet, kHead.size());
    TrialTokens tokens;
    Trial t;
    try {
      t = parseTrial(s, "t.csv", tokens);
    } catch (const TrialFormatError&) {
      EXPECT_FALSE(tokens.valid);
      continue;
    }
    expectValuesAsStrtod(s, t);
    exact += tokensRoundTrip(s) ? 1 : 0;
  }
  EXPECT_GT(exact, 300U);
}

/// A trial whose columns change character after the first rows the encoder guesses the
/// residuals' order from (256), so that each way of encoding a column is taken (checked on
/// the layout by hand when the test was written): duty a ramp (second differences zero: the
/// guess is order 2), then a random walk (first differences smaller: order 1 on all rows);
/// supply_v fixed-point until row 1000, an 18-digit value that cannot be scaled to the
/// column's decimals (raw, after a scaled first 256 rows); current_a 17 random digits (plain
/// 8 bytes, order 0); the counts alternate small and large steps (order 1).
std::string columnsThatChangeAfterTheirFirstRows(int rows, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::string bytes = kHead;
  std::int64_t counts = 0, walk = 400000;
  for (int r = 0; r < rows; ++r) {
    bytes += std::to_string(r) + "." + std::to_string(r % 10) + "5,";
    if (r < 300) {
      bytes += "0." + std::to_string(100000 + 1000 * r);
    } else {
      walk += static_cast<std::int64_t>(rng() % 121) - 60;
      bytes += "0." + std::to_string(walk);
    }
    bytes += r == 1000 ? ",123456789012345678" : ",9." + std::to_string(rng() % 100000000);
    bytes += ",0." + std::to_string(10000000000000000ULL + rng() % 89999999999999999ULL);
    counts += r % 2 == 0 ? 1 : static_cast<std::int64_t>(rng() % 100000);
    bytes += "," + std::to_string(counts) + "\n";
  }
  return bytes;
}

std::string layoutOf(const TrialTokens& tokens) {
  std::string layout;
  layout.resize(encodeTrialTokens(tokens, layout));
  return layout;
}

TEST(TrialTokens, ColumnsThatChangeAfterTheFirstRowsComeBackExactly) {
  const std::string bytes = columnsThatChangeAfterTheirFirstRows(2000, 1518);
  EXPECT_TRUE(tokensRoundTrip(bytes));
  TrialTokens tokens;
  expectValuesAsStrtod(bytes, parseTrial(bytes, "t.csv", tokens));
}

TEST(TrialTokens, ReusedTokensAndScratchGiveTheLayoutOfFreshOnes) {
  // The reader's tokens and the encoder's per-thread arrays are reused without being cleared:
  // a short trial after a long one must give exactly the layout it gives on its own, in a
  // fresh thread (fresh arrays), from a copy of its tokens, and back through the decoder.
  const std::string long_trial = columnsThatChangeAfterTheirFirstRows(3000, 1519);
  const std::string short_trial = columnsThatChangeAfterTheirFirstRows(1200, 1520);
  std::string fresh_layout;
  std::thread([&] {
    TrialTokens fresh;
    (void)parseTrial(short_trial, "t.csv", fresh);
    fresh_layout = layoutOf(fresh);
  }).join();
  TrialTokens reused;
  (void)parseTrial(long_trial, "t.csv", reused);
  ASSERT_TRUE(reused.valid);
  (void)layoutOf(reused);
  (void)parseTrial(short_trial, "t.csv", reused);
  ASSERT_TRUE(reused.valid);
  EXPECT_EQ(reused.size(), 1200U);
  EXPECT_EQ(layoutOf(reused), fresh_layout);
  const TrialTokens copy = reused;
  EXPECT_EQ(layoutOf(copy), fresh_layout);
  const auto back = decodeTrialTokens(fresh_layout);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(formatTrialTokens(*back), short_trial);
  EXPECT_EQ(layoutOf(*back), fresh_layout);  // the decoder's tokens carry the same summaries
}

TEST(TrialTokens, ADamagedLayoutIsRefusedNeverReadPast) {
  const std::string bytes =
      slurp(std::string(RAPID_SOURCE_DIR) + "/fixtures/trials/amax22-sim-01.csv");
  TrialTokens tokens;
  (void)parseTrial(bytes, "t.csv", tokens);
  ASSERT_TRUE(tokens.valid);
  std::string layout;
  layout.resize(encodeTrialTokens(tokens, layout));
  // Every truncation is refused (ASan would see a read past the end).
  for (std::size_t n = 0; n < layout.size(); n += 1 + n / 64) {
    EXPECT_FALSE(decodeTrialTokens(std::string_view(layout).substr(0, n)).has_value()) << n;
  }
  // Flipped bytes: refused, or decoded to some text that is not the file (the store then
  // finds the SHA-256 wrong); never a crash.
  std::mt19937_64 rng(1517);
  for (int i = 0; i < 200; ++i) {
    std::string damaged = layout;
    damaged[rng() % damaged.size()] ^= static_cast<char>(1U << (rng() % 8));
    if (const auto back = decodeTrialTokens(damaged)) (void)formatTrialTokens(*back);
  }
}

TEST(TrialTokens, TheLowResidualBytesAreATailWhoseLengthTheLayoutStates) {
  // Layout 2: the residuals' low bytes (the noise the store leaves out of zstd) follow the rest,
  // their length in the 8 bytes after the version; a length off by one is refused.
  const std::string bytes =
      slurp(std::string(RAPID_SOURCE_DIR) + "/fixtures/trials/amax22-sim-01.csv");
  TrialTokens tokens;
  (void)parseTrial(bytes, "t.csv", tokens);
  ASSERT_TRUE(tokens.valid);
  const std::string layout = layoutOf(tokens);
  const std::size_t tail = trialTokensLowTail(layout);
  // The noise of supply_v and current_a (a byte each) and the low digits of duty, at least.
  EXPECT_GE(tail, 3 * tokens.size());
  EXPECT_LT(tail, layout.size());
  EXPECT_EQ(layout[0], '\x02');
  EXPECT_EQ(trialTokensLowTail("x"), 0U);
  EXPECT_EQ(trialTokensLowTail(std::string_view(layout).substr(0, 8)), 0U);
  for (const int delta : {-1, 1}) {
    std::string wrong = layout;
    wrong[1] = static_cast<char>(static_cast<unsigned char>(wrong[1]) + delta);
    EXPECT_FALSE(decodeTrialTokens(wrong).has_value()) << delta;
  }
  const auto back = decodeTrialTokens(layout);
  ASSERT_TRUE(back.has_value());
  EXPECT_EQ(formatTrialTokens(*back), bytes);
}

TEST(TrialTokens, ColumnArraysAndFoldSummariesGiveWhatSetGives) {
  // The vector rows' bulk writes (daq/trial_rows_vector.cpp): the same fields and summaries,
  // so the same layout, as set() field by field. Forms with an exponent, so that the forms'
  // summary is not trivially zero.
  std::mt19937_64 rng(2026121711);
  const std::size_t rows = 37;
  TrialTokens by_set, by_column;
  by_set.valid = by_column.valid = true;
  by_set.resize(rows);
  by_column.reserve(rows);
  std::vector<FieldToken> fields(rows * kTokenColumns);
  for (FieldToken& f : fields) {
    f.mantissa = static_cast<std::int64_t>(rng() % 2000000) - 1000000;
    f.fraction_digits = static_cast<std::uint8_t>(rng() % 9);
    if (rng() % 7 == 0) {
      f.exponent = static_cast<std::int16_t>(static_cast<int>(rng() % 20) - 10);
      f.form = static_cast<std::uint8_t>(FieldToken::kFormExponent |
                                         (f.exponent < 0 ? FieldToken::kFormExponentMinus : 0) |
                                         (1U << FieldToken::kFormWidthShift));
    }
  }
  for (std::size_t k = 0; k < kTokenColumns; ++k) {
    const TrialTokens::ColumnArrays at = by_column.columnArrays(0, k);
    std::uint8_t most = 0, forms = 0;
    for (std::size_t r = 0; r < rows; ++r) {
      const FieldToken& f = fields[r * kTokenColumns + k];
      by_set.set(r, k, f);
      at.mantissa[r] = f.mantissa;
      at.exponent[r] = f.exponent;
      at.fraction_digits[r] = f.fraction_digits;
      at.form[r] = f.form;
      most = std::max(most, f.fraction_digits);
      forms = static_cast<std::uint8_t>(forms | f.form);
    }
    by_column.foldSummaries(k, most, forms);
  }
  by_column.resize(rows);
  for (std::size_t k = 0; k < kTokenColumns; ++k) {
    EXPECT_EQ(by_column.maxFractionDigits(k), by_set.maxFractionDigits(k));
    EXPECT_EQ(by_column.forms(k), by_set.forms(k));
    for (std::size_t r = 0; r < rows; ++r) {
      EXPECT_EQ(by_column.field(r, k).mantissa, by_set.field(r, k).mantissa);
      EXPECT_EQ(by_column.field(r, k).exponent, by_set.field(r, k).exponent);
      EXPECT_EQ(by_column.field(r, k).fraction_digits, by_set.field(r, k).fraction_digits);
      EXPECT_EQ(by_column.field(r, k).form, by_set.field(r, k).form);
    }
  }
  std::string a, b;
  a.resize(encodeTrialTokens(by_set, a));
  b.resize(encodeTrialTokens(by_column, b));
  EXPECT_EQ(b, a);
}

// The encoder's two kernels (issue 15, twelfth session): the vector loops must write the bytes the
// portable ones write, whatever the tokens. On a CPU without AVX-512 both calls run the portable
// loops and this only checks the round trip.

/// The token of a field printed inside the grammar (the reader's tokenisation, for fields made
/// here with std::to_chars).
FieldToken tokenOf(std::string_view s) {
  FieldToken f;
  std::size_t i = 0;
  const bool negative = !s.empty() && s[0] == '-';
  if (negative) ++i;
  std::int64_t m = 0;
  for (; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i) m = 10 * m + (s[i] - '0');
  if (i < s.size() && s[i] == '.') {
    for (++i; i < s.size() && s[i] >= '0' && s[i] <= '9'; ++i) {
      m = 10 * m + (s[i] - '0');
      ++f.fraction_digits;
    }
  }
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    f.form |= FieldToken::kFormExponent;
    if (s[i] == 'E') f.form |= FieldToken::kFormUpperE;
    ++i;
    bool minus = false;
    if (s[i] == '+') f.form |= FieldToken::kFormExponentPlus;
    if (s[i] == '-') {
      f.form |= FieldToken::kFormExponentMinus;
      minus = true;
    }
    if (s[i] == '+' || s[i] == '-') ++i;
    const auto width = static_cast<unsigned>(s.size() - i);
    int e = 0;
    for (; i < s.size(); ++i) e = 10 * e + (s[i] - '0');
    f.exponent = static_cast<std::int16_t>(minus ? -e : e);
    f.form |= static_cast<std::uint8_t>(width << FieldToken::kFormWidthShift);
  }
  f.mantissa = negative ? -m : m;
  if (negative && m == 0) f.form |= FieldToken::kFormNegativeZero;
  return f;
}

std::string shortest(double v) {
  char text[40];
  const auto r = std::to_chars(text, text + sizeof text, v);
  return std::string(text, r.ptr);
}

constexpr std::int64_t kMaxMantissa = 999'999'999'999'999'999;

/// A column of `rows` fields of one awkward kind (each kind a path of the encoder: scaled or
/// raw, uniform or not, residuals of every width up to all 64 bits, every low-byte count, a
/// scaling that overflows in the first, a middle or the last rows, trailing zeros, "-0").
std::vector<FieldToken> awkwardColumn(unsigned kind, std::size_t rows, std::mt19937_64& rng) {
  std::vector<FieldToken> column(rows);
  const auto uniformIn = [&rng](std::int64_t lo, std::int64_t hi) {
    return std::uniform_int_distribution<std::int64_t>(lo, hi)(rng);
  };
  const auto clampMantissa = [](std::int64_t m) {
    return std::clamp<std::int64_t>(m, -kMaxMantissa, kMaxMantissa);
  };
  const int width = static_cast<int>(uniformIn(0, 60));  // the noise's bits
  const auto noise = [&] {
    return width == 0
               ? std::int64_t{0}
               : uniformIn(-(std::int64_t{1} << (width - 1)), (std::int64_t{1} << (width - 1)));
  };
  const auto decimals = static_cast<std::uint8_t>(uniformIn(0, 8));
  std::int64_t m = uniformIn(-1'000'000, 1'000'000);
  double t = 0.0;
  const double step = 0.01 * static_cast<double>(uniformIn(1, 3));
  const std::size_t special =
      rows == 0 ? 0 : static_cast<std::size_t>(uniformIn(0, static_cast<std::int64_t>(rows) - 1));
  for (std::size_t r = 0; r < rows; ++r) {
    FieldToken& f = column[r];
    switch (kind) {
      case 0:  // scaled: a walk of `width`-bit steps, some multiples of 10, zeros and "-0"
      case 1:  // the same with the decimals printed varying (scaled to the largest)
        m = clampMantissa(m + noise());
        f.mantissa = m;
        f.fraction_digits = kind == 0 ? decimals : static_cast<std::uint8_t>(uniformIn(0, 12));
        if (uniformIn(0, 7) == 0) f.mantissa = f.mantissa / 10 * 10;
        if (uniformIn(0, 15) == 0) {
          f.mantissa = 0;
          if (uniformIn(0, 1) == 0) f.form = FieldToken::kFormNegativeZero;
        }
        break;
      case 2:  // raw: decimals 0..20 and exponents mixed (both ways of aligning, and past 10^18)
        m = clampMantissa(m + noise());
        f.mantissa = m;
        f.fraction_digits = static_cast<std::uint8_t>(uniformIn(0, 20));
        if (uniformIn(0, 3) == 0) {
          const auto e = static_cast<std::int16_t>(uniformIn(0, 9) == 0 ? uniformIn(-9999, 9999)
                                                                        : uniformIn(-30, 30));
          const int digits = std::abs(e) >= 1000  ? 4
                             : std::abs(e) >= 100 ? 3
                             : std::abs(e) >= 10  ? 2
                                                  : 1;
          f = tokenOf("1e" +
                      std::string(e < 0                  ? "-"
                                  : uniformIn(0, 1) == 0 ? "+"
                                                         : "") +
                      std::string(static_cast<std::size_t>(uniformIn(digits, 4) - digits), '0') +
                      std::to_string(std::abs(e)));
          f.mantissa = m;
          f.fraction_digits = static_cast<std::uint8_t>(uniformIn(0, 20));
          if (uniformIn(0, 1) == 0) f.form |= FieldToken::kFormUpperE;
        }
        break;
      case 3:  // huge mantissas at random decimals: a scaling that overflows, 64-bit residuals
        f.mantissa = uniformIn(-kMaxMantissa, kMaxMantissa);
        f.fraction_digits = static_cast<std::uint8_t>(uniformIn(0, 18));
        break;
      case 4:  // scaled, but one field (anywhere, the last rows included) overflows the scale
        m = clampMantissa(m + noise());
        f.mantissa = m;
        f.fraction_digits = 18;
        if (r == special) {
          f.mantissa = uniformIn(10, kMaxMantissa);
          f.fraction_digits = 0;
        }
        break;
      case 5:  // a double accumulator's shortest forms (time_s: raw, decimals per row)
        t += step;
        f = tokenOf(shortest(t));
        break;
      case 6:  // 17 significant digits, sometimes with an exponent (duty: raw)
        f = tokenOf(shortest(std::ldexp(static_cast<double>(uniformIn(1, 1LL << 52)),
                                        static_cast<int>(uniformIn(-80, -50)))));
        break;
      case 7:  // constant
        f.mantissa = kind == 7 && r == 0 ? uniformIn(-5, 5) : column[0].mantissa;
        f.fraction_digits = decimals;
        break;
      default:  // order 2 at full width: alternating extremes (wrapping residuals)
        f.mantissa = (r % 2 == 0 ? 1 : -1) * (kMaxMantissa - uniformIn(0, 1000));
        f.fraction_digits = static_cast<std::uint8_t>(uniformIn(0, 1) * 18);
        break;
    }
  }
  return column;
}

TrialTokens awkwardTokens(std::size_t rows, std::uint64_t seed,
                          const std::array<unsigned, kTokenColumns>& kinds) {
  std::mt19937_64 rng(seed);
  TrialTokens tokens;
  tokens.valid = true;
  tokens.head = kHead;
  tokens.resize(rows);
  for (std::size_t c = 0; c < kTokenColumns; ++c) {
    const std::vector<FieldToken> column = awkwardColumn(kinds[c], rows, rng);
    for (std::size_t r = 0; r < rows; ++r) tokens.set(r, c, column[r]);
  }
  return tokens;
}

std::string layoutWith(const TrialTokens& tokens, TokenEncoderKernel kernel) {
  std::string layout;
  layout.resize(encodeTrialTokens(tokens, layout, kernel));
  return layout;
}

/// Where two layouts first differ (their common length if one is a prefix of the other), or
/// npos when they are equal: a readable failure instead of two binary strings.
std::size_t firstDifference(const std::string& a, const std::string& b) {
  if (a == b) return std::string::npos;
  const auto [ia, ib] = std::mismatch(a.begin(), a.end(), b.begin(), b.end());
  return static_cast<std::size_t>(ia - a.begin());
}

TEST(TrialTokens, TheVectorAndPortableEncodersWriteTheSameBytes) {
  constexpr unsigned kKinds = 9;
  std::size_t cases = 0;
  for (const std::size_t rows : {0,  1,  2,  3,  7,  8,  9,    10,   15,   16,   17,   18,
                                 23, 24, 25, 63, 64, 65, 1000, 2047, 2048, 2049, 4100, 9001}) {
    for (std::uint64_t seed = 0; seed < (rows < 100 ? 40U : 10U); ++seed) {
      std::mt19937_64 pick(seed * 7919 + rows);
      std::array<unsigned, kTokenColumns> kinds{};
      for (unsigned& k : kinds) k = static_cast<unsigned>(pick() % kKinds);
      if (seed < kKinds) kinds[0] = static_cast<unsigned>(seed);  // every kind in column 0
      const TrialTokens tokens = awkwardTokens(rows, seed + 1000 * rows, kinds);
      const std::string portable = layoutWith(tokens, TokenEncoderKernel::kPortable);
      ASSERT_EQ(firstDifference(layoutWith(tokens, TokenEncoderKernel::kVector), portable),
                std::string::npos)
          << rows << " rows, seed " << seed << ", kinds " << kinds[0] << kinds[1] << kinds[2]
          << kinds[3] << kinds[4];
      const auto back = decodeTrialTokens(portable);
      ASSERT_TRUE(back.has_value()) << rows << " rows, seed " << seed;
      EXPECT_EQ(formatTrialTokens(*back), formatTrialTokens(tokens))
          << rows << " rows, seed " << seed;
      ++cases;
    }
  }
  EXPECT_EQ(cases, 18U * 40U + 6U * 10U);
}

TEST(TrialTokens, TheVectorAndPortableEncodersWriteTheSameBytesForEveryFixtureTrial) {
  std::size_t files = 0;
  for (const char* dir : {"fixtures/trials", "fixtures/spindown"}) {
    for (const auto& e :
         std::filesystem::directory_iterator(std::string(RAPID_SOURCE_DIR) + "/" + dir)) {
      if (e.path().extension() != ".csv") continue;
      TrialTokens tokens;
      (void)parseTrial(slurp(e.path()), "t.csv", tokens);
      ASSERT_TRUE(tokens.valid) << e.path();
      EXPECT_EQ(firstDifference(layoutWith(tokens, TokenEncoderKernel::kVector),
                                layoutWith(tokens, TokenEncoderKernel::kPortable)),
                std::string::npos)
          << e.path();
      ++files;
    }
  }
  EXPECT_GE(files, 9U);
}

TEST(TrialTokens, TheEncoderKernelCanBeChosenAndTheDefaultIsThatKernel) {
  const TokenEncoderKernel before = tokenEncoderKernel();
  ASSERT_TRUE(setTokenEncoderKernel(TokenEncoderKernel::kPortable));
  EXPECT_EQ(tokenEncoderKernel(), TokenEncoderKernel::kPortable);
  const TrialTokens tokens = awkwardTokens(100, 3, {5, 6, 0, 1, 7});
  std::string layout;
  layout.resize(encodeTrialTokens(tokens, layout));
  EXPECT_EQ(layout, layoutWith(tokens, TokenEncoderKernel::kPortable));
  if (setTokenEncoderKernel(TokenEncoderKernel::kVector)) {
    EXPECT_EQ(tokenEncoderKernel(), TokenEncoderKernel::kVector);
  } else {
    EXPECT_EQ(tokenEncoderKernel(), TokenEncoderKernel::kPortable);  // unchanged
  }
  ASSERT_TRUE(setTokenEncoderKernel(before) || before == TokenEncoderKernel::kPortable);
}

}  // namespace
}  // namespace rapid::daq
