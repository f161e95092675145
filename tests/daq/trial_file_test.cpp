#include "daq/trial_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include "tests/daq/random_edits.h"
#include "tests/temp_dir.h"

namespace rapid::daq {
namespace {

using rapid::testing::TempDir;
using ::testing::HasSubstr;

constexpr std::string_view kHeaderLine = "time_s,duty,supply_v,current_a,encoder_counts\n";

const std::string kExample =
    "# rapid-trial: 1\n"
    "# trial_kind: sweep\n"
    "# motor: Maxon A-max 22 64:1\n"
    "# motor_serial: A22-003\n"
    "# sample_rate_hz: 100\n"
    "# encoder_cpr: 2500\n"
    "# disc_bolts: 4\n"
    "# disc_nuts: 0\n"
    "# supply_nominal_v: 9.0\n"
    "time_s,duty,supply_v,current_a,encoder_counts\n"
    "0.000,0.000000,9.012,0.0021,0\n"
    "0.010,0.001300,9.011,0.0034,0\n";

/// A file with the minimal metadata, header, then `rows` (each without newline).
std::string fileWith(std::initializer_list<std::string_view> rows) {
  std::string s = "# rapid-trial: 1\n";
  s += kHeaderLine;
  for (auto r : rows) {
    s += r;
    s += '\n';
  }
  return s;
}

/// Parses and expects a TrialFormatError at line:column whose message contains `text`.
void expectError(const std::string& bytes, std::size_t line, std::size_t column,
                 const std::string& text) {
  try {
    (void)parseTrial(bytes, "t.csv");
    ADD_FAILURE() << "no error; expected " << line << ":" << column << ": " << text;
  } catch (const TrialFormatError& e) {
    EXPECT_EQ(e.source(), "t.csv");
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.column(), column) << e.what();
    EXPECT_THAT(e.message(), HasSubstr(text));
    EXPECT_EQ(std::string(e.what()),
              "t.csv:" + std::to_string(line) + ":" + std::to_string(column) + ": " + e.message());
  }
}

TEST(TrialFile, ParsesTheDocumentedExample) {
  const Trial t = parseTrial(kExample, "example.csv");
  ASSERT_EQ(t.size(), 2U);
  EXPECT_DOUBLE_EQ(t.time_s[1], 0.01);
  EXPECT_DOUBLE_EQ(t.duty[1], 0.0013);
  EXPECT_DOUBLE_EQ(t.supply_v[0], 9.012);
  EXPECT_DOUBLE_EQ(t.current_a[1], 0.0034);
  EXPECT_EQ(t.encoder_counts[1], 0);
  EXPECT_EQ(t.metadata.trialKind(), TrialKind::kSweep);
  EXPECT_EQ(t.metadata.motor(), "Maxon A-max 22 64:1");
  EXPECT_EQ(t.metadata.motorSerial(), "A22-003");
  EXPECT_DOUBLE_EQ(t.metadata.sampleRateHz(), 100.0);
  EXPECT_EQ(t.metadata.encoderCpr(), 2500);
  EXPECT_EQ(t.metadata.discBolts(), 4);
  EXPECT_EQ(t.metadata.discNuts(), 0);
  ASSERT_TRUE(t.metadata.supplyNominalV().has_value());
  EXPECT_DOUBLE_EQ(*t.metadata.supplyNominalV(), 9.0);
  EXPECT_FALSE(t.metadata.aborted().has_value());
  EXPECT_TRUE(t.gaps.empty());
  EXPECT_FALSE(t.metadata.get("rapid-trial").has_value()) << "the version is not metadata";
}

TEST(TrialMetadata, DefaultsWhenAbsent) {
  const TrialMetadata m;
  EXPECT_EQ(m.trialKind(), TrialKind::kSweep);
  EXPECT_DOUBLE_EQ(m.sampleRateHz(), 100.0);
  EXPECT_EQ(m.encoderCpr(), 2500);
  EXPECT_EQ(m.discBolts(), 0);
  EXPECT_EQ(m.discNuts(), 0);
  EXPECT_FALSE(m.supplyNominalV().has_value());
  EXPECT_EQ(m.motor(), "");
  EXPECT_EQ(m.motorSerial(), "");
  EXPECT_FALSE(m.aborted().has_value());
}

TEST(TrialMetadata, BadValuesThrowNamingKeyAndValue) {
  auto expectBad = [](const char* key, const char* value, auto accessor) {
    TrialMetadata m;
    m.set(key, value);
    try {
      accessor(m);
      ADD_FAILURE() << key << "=" << value << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_THAT(e.what(), HasSubstr(key));
      EXPECT_THAT(e.what(), HasSubstr(std::string("\"") + value + "\""));
    }
  };
  expectBad("trial_kind", "ramp", [](const TrialMetadata& m) { (void)m.trialKind(); });
  expectBad("sample_rate_hz", "0", [](const TrialMetadata& m) { (void)m.sampleRateHz(); });
  expectBad("sample_rate_hz", "100 Hz", [](const TrialMetadata& m) { (void)m.sampleRateHz(); });
  expectBad("sample_rate_hz", "inf", [](const TrialMetadata& m) { (void)m.sampleRateHz(); });
  expectBad("encoder_cpr", "2500.5", [](const TrialMetadata& m) { (void)m.encoderCpr(); });
  expectBad("encoder_cpr", "-1", [](const TrialMetadata& m) { (void)m.encoderCpr(); });
  expectBad("disc_bolts", "9", [](const TrialMetadata& m) { (void)m.discBolts(); });
  expectBad("disc_nuts", "-2", [](const TrialMetadata& m) { (void)m.discNuts(); });
  expectBad("supply_nominal_v", "-9", [](const TrialMetadata& m) { (void)m.supplyNominalV(); });
}

TEST(TrialMetadata, SetReplacesInPlaceAndEraseRemoves) {
  TrialMetadata m;
  m.set("a", "1");
  m.set("b", "2");
  m.set("a", "3");
  ASSERT_EQ(m.entries().size(), 2U);
  EXPECT_EQ(m.entries()[0].first, "a");
  EXPECT_EQ(m.entries()[0].second, "3");
  m.erase("a");
  ASSERT_EQ(m.entries().size(), 1U);
  EXPECT_EQ(m.entries()[0].first, "b");
  EXPECT_EQ(m.get("a"), std::nullopt);
  m.set("trial_kind", "spindown");
  EXPECT_EQ(m.trialKind(), TrialKind::kSpindown);
}

TEST(TrialFile, UnknownKeysAreCarriedThroughInOrder) {
  const std::string in =
      "# rapid-trial: 1\n# zeta: last letter\n# motor: M\n# alpha.beta-x: 1, 2: 3\n# empty:\n" +
      std::string(kHeaderLine) + "0,0,9,0,0\n";
  const Trial t = parseTrial(in, "t.csv");
  const auto& e = t.metadata.entries();
  ASSERT_EQ(e.size(), 4U);
  EXPECT_EQ(e[0], (std::pair<std::string, std::string>{"zeta", "last letter"}));
  EXPECT_EQ(e[1].first, "motor");
  EXPECT_EQ(e[2], (std::pair<std::string, std::string>{"alpha.beta-x", "1, 2: 3"}));
  EXPECT_EQ(e[3], (std::pair<std::string, std::string>{"empty", ""}));
  const std::string out = formatTrial(t);
  EXPECT_THAT(out, HasSubstr("# zeta: last letter\n# motor: M\n# alpha.beta-x: 1, 2: 3\n"));
  EXPECT_EQ(formatTrial(parseTrial(out, "out")), out);
}

TEST(TrialFile, AcceptsCrlfBomNoFinalNewlineAndTrailingBlankLines) {
  const Trial ref = parseTrial(kExample, "lf");
  std::string crlf;
  for (char c : kExample) {
    if (c == '\n') crlf += '\r';
    crlf += c;
  }
  const std::string variants[] = {
      crlf,
      "\xEF\xBB\xBF" + kExample,
      "\xEF\xBB\xBF" + crlf,
      kExample.substr(0, kExample.size() - 1),  // no final newline
      crlf.substr(0, crlf.size() - 2),
      kExample + "\n\n",
      crlf + "\r\n\r\n",
  };
  for (const auto& v : variants) {
    const Trial t = parseTrial(v, "variant");
    EXPECT_EQ(formatTrial(t), formatTrial(ref));
    EXPECT_EQ(t.metadata.motor(), "Maxon A-max 22 64:1") << "no stray \\r in values";
  }
}

TEST(TrialFile, ADecimalBelowTheSmallestSubnormalReadsAsZero) {
  // As strtod rounds it (the reader's fast_float does; std::from_chars would call it out of
  // range). Subnormals themselves are kept exactly; overflow is refused.
  const Trial t =
      parseTrial(fileWith({"0,1e-400,9,-1e-400,0", "0.01,4.9406564584124654e-324,9,0,0"}), "t.csv");
  EXPECT_EQ(t.duty[0], 0.0);
  EXPECT_EQ(t.current_a[0], -0.0);
  EXPECT_TRUE(std::signbit(t.current_a[0]));
  EXPECT_EQ(t.duty[1], std::numeric_limits<double>::denorm_min());
  expectError(fileWith({"0,1e400,9,0,0"}), 3, 3, "duty \"1e400\" is out of the range of a double");
}

TEST(TrialFile, HeaderWithoutRowsIsAnEmptyTrial) {
  const Trial t = parseTrial(fileWith({}), "t.csv");
  EXPECT_EQ(t.size(), 0U);
}

TEST(TrialFile, ReportsGapsLargerThanOneAndAHalfPeriodsWithoutFillingThem) {
  // 100 Hz: limit 15 ms. 0.03 - 0.02 = 10 ms is fine, 0.02 → 0.05 is a gap, 0.05 → 0.064 is not.
  const std::string in = fileWith({"0,0,9,0,0", "0.01,0,9,0,0", "0.02,0,9,0,0", "0.05,0,9,0,0",
                                   "0.064,0,9,0,0", "0.1,0,9,0,0"});
  const Trial t = parseTrial(in, "t.csv");
  ASSERT_EQ(t.size(), 6U);
  ASSERT_EQ(t.gaps.size(), 2U);
  EXPECT_EQ(t.gaps[0].row, 3U);
  EXPECT_EQ(t.gaps[0].line, 6U);  // line 1 version, 2 header, rows from line 3
  EXPECT_NEAR(t.gaps[0].gap_s, 0.03, 1e-12);
  EXPECT_EQ(t.gaps[1].row, 5U);
  EXPECT_NEAR(t.gaps[1].gap_s, 0.036, 1e-12);
  // At 45 Hz the limit is 33.3 ms: only the 36 ms step is a gap.
  std::string slow = in;
  slow.insert(slow.find('\n') + 1, "# sample_rate_hz: 45\n");
  const Trial s = parseTrial(slow, "t.csv");
  ASSERT_EQ(s.gaps.size(), 1U);
  EXPECT_EQ(s.gaps[0].row, 5U);
  EXPECT_EQ(s.gaps[0].line, 9U);
}

// ---- one test per rejection kind: line, column and message -------------------------------

TEST(TrialFileRejects, EmptyFile) {
  expectError("", 1, 1, "empty file");
  expectError("\xEF\xBB\xBF\r\n\n", 1, 1, "empty file");
}

TEST(TrialFileRejects, MetadataOnly) {
  expectError("# rapid-trial: 1\n# motor: M\n", 3, 1, "metadata only: expected the header row");
  expectError("# rapid-trial: 1\n# motor: M", 3, 1, "metadata only");
}

TEST(TrialFileRejects, MissingVersionLine) {
  expectError(std::string(kHeaderLine) + "0,0,9,0,0\n", 1, 1,
              "expected '# rapid-trial: 1' as the first line");
  expectError("# motor: M\n# rapid-trial: 1\n", 1, 1, "as the first line");
}

TEST(TrialFileRejects, UnknownVersion) {
  expectError("# rapid-trial: 2\n" + std::string(kHeaderLine), 1, 16,
              "unsupported trial format version \"2\", expected 1");
}

TEST(TrialFileRejects, MalformedMetadataLine) {
  const std::string h = "# rapid-trial: 1\n";
  expectError(h + "#motor: M\n" + std::string(kHeaderLine), 2, 2, "expected '# key: value'");
  expectError(h + "# motor M\n" + std::string(kHeaderLine), 2, 8, "':' after the key");
  expectError(h + "# : M\n" + std::string(kHeaderLine), 2, 3, "with a key of letters");
}

TEST(TrialFileRejects, CarriageReturnInsideAMetadataValue) {
  expectError("# rapid-trial: 1\n# motor: A\rB\n" + std::string(kHeaderLine), 2, 11,
              "stray carriage return");
}

TEST(TrialFileRejects, DuplicatedMetadataKey) {
  expectError("# rapid-trial: 1\n# motor: A\n# motor: B\n" + std::string(kHeaderLine), 3, 3,
              "duplicated metadata key \"motor\" (first on line 2)");
  expectError("# rapid-trial: 1\n# rapid-trial: 1\n" + std::string(kHeaderLine), 2, 3,
              "duplicated metadata key \"rapid-trial\"");
}

TEST(TrialFileRejects, BadValueOfAKnownKey) {
  expectError("# rapid-trial: 1\n# sample_rate_hz: fast\n" + std::string(kHeaderLine), 2, 19,
              "sample_rate_hz: expected a positive finite number, got \"fast\"");
  expectError("# rapid-trial: 1\n# trial_kind: ramp\n" + std::string(kHeaderLine), 2, 15,
              "trial_kind: expected 'sweep' or 'spindown', got \"ramp\"");
}

TEST(TrialFileRejects, MissingColumn) {
  expectError("# rapid-trial: 1\ntime_s,duty,supply_v,current_a\n", 2, 31,
              "missing column 'encoder_counts'; expected exactly 'time_s,duty,");
}

TEST(TrialFileRejects, ExtraColumn) {
  expectError("# rapid-trial: 1\ntime_s,duty,supply_v,current_a,encoder_counts,temp_c\n", 2, 47,
              "unknown column \"temp_c\"");
}

TEST(TrialFileRejects, DuplicatedColumn) {
  expectError("# rapid-trial: 1\ntime_s,duty,duty,supply_v,current_a,encoder_counts\n", 2, 13,
              "duplicated column \"duty\" (also at column 8)");
}

TEST(TrialFileRejects, ColumnsOutOfOrder) {
  expectError("# rapid-trial: 1\nduty,time_s,supply_v,current_a,encoder_counts\n", 2, 1,
              "column \"duty\" out of order: field 1 must be 'time_s'");
}

TEST(TrialFileRejects, BlankLineInsteadOfHeader) {
  expectError("# rapid-trial: 1\n\n" + std::string(kHeaderLine), 2, 1, "got a blank line");
}

TEST(TrialFileRejects, TooFewFields) {
  expectError(fileWith({"0,0,9,0,0", "0.01,0,9"}), 4, 9, "row has 3 fields, expected 5");
  expectError(fileWith({"0.01"}), 3, 5, "row has 1 field, expected 5");
}

TEST(TrialFileRejects, TooManyFields) {
  expectError(fileWith({"0,0,9,0.1,0,7,8"}), 3, 13, "row has 7 fields, expected 5");
}

TEST(TrialFileRejects, NonNumber) {
  expectError(fileWith({"0,abc,9,0.1,0"}), 3, 3, "expected a number for duty, got \"abc\"");
  expectError(fileWith({"0,0,9 ,0.1,0"}), 3, 5, "expected a number for supply_v, got \"9 \"");
  expectError(fileWith({"0,+0.5,9,0.1,0"}), 3, 3, "expected a number for duty, got \"+0.5\"");
}

TEST(TrialFileRejects, EmptyField) {
  expectError(fileWith({"0,0,,0.1,0"}), 3, 5, "empty supply_v field");
}

TEST(TrialFileRejects, NanAndInfinity) {
  expectError(fileWith({"0,0,nan,0.1,0"}), 3, 5,
              "expected a finite number for supply_v, got \"nan\"");
  expectError(fileWith({"0,0,9,-inf,0"}), 3, 7, "expected a finite number for current_a");
  expectError(fileWith({"0,0,9,1e400,0"}), 3, 7, "current_a \"1e400\" is out of the range");
}

TEST(TrialFileRejects, TimeGoingBackwards) {
  expectError(fileWith({"0.02,0,9,0,0", "0.01,0,9,0,0"}), 4, 1,
              "time_s goes backwards: \"0.01\" (line 3 has 0.02)");
}

TEST(TrialFileRejects, DuplicatedTime) {
  expectError(fileWith({"0,0,9,0,0", "0.01,0,9,0,0", "0.010,0,9,0,0"}), 5, 1,
              "duplicated time_s \"0.010\" (line 4 has 0.01)");
}

TEST(TrialFileRejects, DutyOutOfRange) {
  expectError(fileWith({"0,1.5,9,0,0"}), 3, 3, "duty \"1.5\" outside [-1, 1]");
  expectError(fileWith({"0,-1.0000001,9,0,0"}), 3, 3, "outside [-1, 1]");
}

TEST(TrialFileRejects, NonIntegerCounts) {
  expectError(fileWith({"0,0,9,0.1,12.5"}), 3, 11,
              "expected an integer for encoder_counts, got \"12.5\"");
  expectError(fileWith({"0,0,9,0.1,1e3"}), 3, 11, "got \"1e3\"");
  expectError(fileWith({"0,0,9,0.1,x"}), 3, 11, "got \"x\"");
  expectError(fileWith({"0,0,9,0.1,99999999999999999999"}), 3, 11, "64-bit integer range");
}

TEST(TrialFileRejects, MetadataAfterHeader) {
  expectError(fileWith({"0,0,9,0,0", "# aborted: late"}), 4, 1, "metadata line after the header");
}

TEST(TrialFileRejects, DataAfterBlankLine) {
  expectError(fileWith({"0,0,9,0,0", "", "0.01,0,9,0,0"}), 5, 1,
              "data after a blank line (line 4)");
}

TEST(TrialFileRejects, StrayCarriageReturn) {
  expectError("# rapid-trial: 1\n" + std::string(kHeaderLine) + "0,0,9,0,0\r0.01,0,9,0,0\n", 3, 9,
              "expected an integer for encoder_counts");
}

TEST(TrialFileRejects, UnreadableFile) {
  try {
    (void)readTrialFile("/nonexistent/dir/trial.csv");
    ADD_FAILURE() << "no error";
  } catch (const TrialFormatError& e) {
    EXPECT_EQ(e.line(), 0U);
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/dir/trial.csv: cannot open"));
  }
}

// ---- canonical writer -----------------------------------------------------------------------

bool sameBits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

void expectBitExact(const Trial& a, const Trial& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(sameBits(a.time_s[i], b.time_s[i])) << "row " << i << " " << a.time_s[i];
    EXPECT_TRUE(sameBits(a.duty[i], b.duty[i])) << "row " << i << " " << a.duty[i];
    EXPECT_TRUE(sameBits(a.supply_v[i], b.supply_v[i])) << "row " << i << " " << a.supply_v[i];
    EXPECT_TRUE(sameBits(a.current_a[i], b.current_a[i])) << "row " << i << " " << a.current_a[i];
    EXPECT_EQ(a.encoder_counts[i], b.encoder_counts[i]) << "row " << i;
  }
}

TEST(TrialFileWriter, AwkwardDoublesRoundTripBitExact) {
  Trial t;
  t.metadata.set("motor", "M");
  const double awkward[] = {0.0,
                            -0.0,
                            1e-300,
                            -1e-300,
                            0.1 + 0.2,
                            std::numeric_limits<double>::denorm_min(),
                            -std::numeric_limits<double>::denorm_min(),
                            2.2250738585072009e-308,  // largest subnormal
                            std::numeric_limits<double>::min(),
                            std::numeric_limits<double>::max(),
                            -std::numeric_limits<double>::max(),
                            1.0 / 3.0,
                            123456789.123456789};
  double time_s = -1e-300;
  for (double v : awkward) {
    t.append({time_s, std::clamp(v, -1.0, 1.0), v, -v, std::numeric_limits<std::int64_t>::min()});
    time_s = std::nextafter(time_s, 1.0);
  }
  t.append({1e300, -1.0, 0, 0, std::numeric_limits<std::int64_t>::max()});
  const std::string text = formatTrial(t);
  const Trial back = parseTrial(text, "awkward");
  expectBitExact(t, back);
  EXPECT_EQ(formatTrial(back), text);
  EXPECT_THAT(text, HasSubstr("\n-1e-300,0,0,-0,-9223372036854775808\n"));
}

TEST(TrialFileWriter, RandomDoublesRoundTripBitExactAndFormatIsAFixedPoint) {
  std::mt19937_64 rng(20260101);
  std::uniform_real_distribution<double> duty(-1.0, 1.0);
  std::uniform_int_distribution<std::int64_t> counts(std::numeric_limits<std::int64_t>::min(),
                                                     std::numeric_limits<std::int64_t>::max());
  auto anyFinite = [&rng]() {
    for (;;) {
      const double d = std::bit_cast<double>(rng());
      if (std::isfinite(d)) return d;
    }
  };
  Trial t;
  double time_s = 0.0;
  for (int i = 0; i < 5000; ++i) {
    time_s += std::ldexp(1.0 + duty(rng), -7);  // random positive steps
    t.append({time_s, duty(rng), anyFinite(), anyFinite(), counts(rng)});
  }
  const std::string first = formatTrial(t);
  const Trial back = parseTrial(first, "random");
  expectBitExact(t, back);
  const std::string second = formatTrial(back);
  EXPECT_EQ(second, first);
  // And from a non-canonical file: read → write → read → write is stable.
  const std::string canonical = formatTrial(parseTrial(kExample, "ex"));
  EXPECT_EQ(formatTrial(parseTrial(canonical, "c")), canonical);
  EXPECT_THAT(canonical, HasSubstr("\n0.01,0.0013,9.011,0.0034,0\n"));
}

TEST(TrialFileWriter, RefusesWhatTheReaderWouldRefuse) {
  auto base = []() {
    Trial t;
    t.append({0.0, 0.0, 9.0, 0.0, 0});
    t.append({0.01, 0.5, 9.0, 0.1, 3});
    return t;
  };
  auto expectRefused = [](const Trial& t, const std::string& text) {
    try {
      (void)formatTrial(t);
      ADD_FAILURE() << "accepted; expected " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_THAT(e.what(), HasSubstr(text));
    }
  };
  Trial t = base();
  t.current_a[1] = std::nan("");
  expectRefused(t, "trial row 1: current_a is not finite");
  t = base();
  t.duty[0] = 1.01;
  expectRefused(t, "trial row 0: duty");
  t = base();
  t.time_s[1] = 0.0;
  expectRefused(t, "does not increase");
  t = base();
  t.duty.pop_back();
  expectRefused(t, "columns differ in length");
  t = base();
  t.metadata.set("note", "two\nlines");
  expectRefused(t, "must fit on one line");
  t = base();
  t.metadata.set("bad key", "x");
  expectRefused(t, "trial metadata key \"bad key\"");
  t = base();
  t.metadata.set("rapid-trial", "2");
  expectRefused(t, "not the format version the writer writes");
  t = base();
  t.metadata.set("rapid-trial", "1");  // tolerated: written once, as the first line
  t.metadata.set("motor", "M");
  EXPECT_EQ(formatTrial(t).substr(0, 28), "# rapid-trial: 1\n# motor: M\n");
  t = base();
  t.metadata.set("disc_bolts", "many");
  expectRefused(t, "disc_bolts: expected an integer from 0 to 8, got \"many\"");
}

TEST(TrialFileReader, RandomCorruptionEitherParsesOrIsATrialFormatError) {
  // Seeded byte-level mutations of a valid file: the reader must never crash or throw anything
  // else, every error must carry a position inside the file, and whatever it accepts must be a
  // fixed point of write→read.
  std::mt19937_64 rng(777);
  const std::string base = formatTrial(parseTrial(kExample + "0.02,-0.5,9.01,-0.25,-3\n", "b"));
  const std::string alphabet = "0123456789.,-+eE#: \r\nnaif";
  std::size_t accepted = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string s = base;
    testing::randomEdits(s, rng, alphabet);
    try {
      const Trial t = parseTrial(s, "fuzz");
      const std::string once = formatTrial(t);
      EXPECT_EQ(formatTrial(parseTrial(once, "again")), once);
      ++accepted;
    } catch (const TrialFormatError& e) {
      const auto lines = static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n')) + 1;
      EXPECT_GE(e.line(), 1U) << e.what();
      EXPECT_LE(e.line(), lines + 1) << e.what();
      EXPECT_GE(e.column(), 1U) << e.what();
    }
  }
  EXPECT_GT(accepted, 100U) << "mutations inside numbers often stay valid";
}

// ---- files: atomic write and the streaming writer -------------------------------------------

class TrialFileOnDisk : public ::testing::Test {
 protected:
  static std::string slurp(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  static Trial sampleTrial(int rows) {
    Trial t;
    t.metadata.set("motor", "Maxon A-max 22 64:1");
    t.metadata.set("custom", "kept");
    for (int i = 0; i < rows; ++i) {
      t.append({i * 0.01, std::sin(i * 0.1) * 0.9, 9.0 - i * 1e-4, 0.01 * i, 3 * i});
    }
    return t;
  }
  const TempDir scratch_{"trial-file"};
  const std::filesystem::path& dir_ = scratch_.path();
};

TEST_F(TrialFileOnDisk, WriteThenReadLeavesNoTemporary) {
  const Trial t = sampleTrial(50);
  const auto path = dir_ / "trial.csv";
  writeTrialFile(path, t);
  expectBitExact(t, readTrialFile(path));
  EXPECT_EQ(slurp(path), formatTrial(t));
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir_), {}), 1);
  writeTrialFile(path, sampleTrial(3));  // replaces
  EXPECT_EQ(readTrialFile(path).size(), 3U);
}

TEST_F(TrialFileOnDisk, AReaderReusedAcrossFilesGivesWhatReadTrialFileGives) {
  // Long, short, malformed, then long again: each result equals readTrialFile's bit for bit
  // (metadata, columns, gaps), and an error leaves an empty trial, not the previous one.
  const auto long_path = dir_ / "long.csv";
  const auto short_path = dir_ / "short.csv";
  const auto bad_path = dir_ / "bad.csv";
  Trial with_gap = sampleTrial(400);
  for (std::size_t i = 200; i < with_gap.size(); ++i) with_gap.time_s[i] += 0.05;
  writeTrialFile(long_path, with_gap);
  Trial other = sampleTrial(7);
  other.metadata.set("motor", "Pololu 37D");
  writeTrialFile(short_path, other);
  {
    std::ofstream bad(bad_path, std::ios::binary);
    bad << formatTrial(sampleTrial(5)) << "0.05,2.5,9,0,0\n";
  }
  TrialFileReader reader;
  for (const auto* path : {&long_path, &short_path, &long_path, &short_path}) {
    const Trial& t = reader.read(*path);
    const Trial expected = readTrialFile(*path);
    expectBitExact(expected, t);
    EXPECT_EQ(reader.bytes(), slurp(*path));  // the buffer is reused, its extent is the file's
    EXPECT_EQ(t.metadata.get("motor"), expected.metadata.get("motor"));
    ASSERT_EQ(t.gaps.size(), expected.gaps.size());
    if (!t.gaps.empty()) {
      EXPECT_EQ(t.gaps[0].line, expected.gaps[0].line);
    }
  }
  EXPECT_EQ(readTrialFile(long_path).gaps.size(), 1U);
  EXPECT_THROW((void)reader.read(bad_path), TrialFormatError);
  // An unreadable path: the same error as readTrialFile's (line 0, the OS's reason).
  for (const auto& unreadable : {dir_ / "missing.csv", dir_}) {
    std::string expected_message;
    try {
      (void)readTrialFile(unreadable);
    } catch (const TrialFormatError& e) {
      expected_message = e.what();
    }
    EXPECT_FALSE(expected_message.empty());
    try {
      (void)reader.read(unreadable);
      ADD_FAILURE() << "read " << unreadable;
    } catch (const TrialFormatError& e) {
      EXPECT_EQ(e.what(), expected_message);
      EXPECT_EQ(e.line(), 0U);
    }
  }
  expectBitExact(readTrialFile(long_path), reader.read(long_path));
  EXPECT_EQ(reader.bytes(), slurp(long_path));
}

TEST_F(TrialFileOnDisk, WriteOfAnInvalidTrialLeavesTheOldFile) {
  const auto path = dir_ / "trial.csv";
  writeTrialFile(path, sampleTrial(5));
  Trial bad = sampleTrial(5);
  bad.duty[2] = 2.0;
  EXPECT_THROW(writeTrialFile(path, bad), std::invalid_argument);
  EXPECT_EQ(readTrialFile(path).size(), 5U);
  EXPECT_THROW(writeTrialFile(dir_ / "no" / "such" / "dir.csv", sampleTrial(1)),
               std::runtime_error);
}

TEST_F(TrialFileOnDisk, StreamWriterFinishGivesTheCanonicalFile) {
  const Trial t = sampleTrial(300);
  const auto out = dir_ / "run.csv";
  {
    TrialStreamWriter w(out, t.metadata);
    EXPECT_TRUE(std::filesystem::exists(w.partialPath()));
    EXPECT_FALSE(std::filesystem::exists(out));
    for (std::size_t i = 0; i < t.size(); ++i) {
      w.append(t.sample(i));
      if (i % 100 == 99) w.flush();
    }
    EXPECT_EQ(w.rows(), 300U);
    w.finish();
    EXPECT_TRUE(w.finished());
    EXPECT_THROW(w.append(t.sample(0)), std::logic_error);
  }
  EXPECT_EQ(slurp(out), formatTrial(t));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "run.csv.partial"));
}

TEST_F(TrialFileOnDisk, StreamWriterAbortPutsTheMarkerInTheMetadata) {
  const Trial t = sampleTrial(120);
  const auto out = dir_ / "run.csv";
  {
    TrialStreamWriter w(out, t.metadata);
    for (std::size_t i = 0; i < t.size(); ++i) w.append(t.sample(i));
    w.flush();
    w.finishAborted("current limit: 2.1 A > 1.5 A\nat t=1.2 s");
  }
  const Trial back = readTrialFile(out);
  ASSERT_TRUE(back.metadata.aborted().has_value());
  EXPECT_EQ(*back.metadata.aborted(), "current limit: 2.1 A > 1.5 A at t=1.2 s");
  EXPECT_EQ(back.metadata.get("custom"), "kept");
  expectBitExact(t, back);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "run.csv.partial"));
  EXPECT_FALSE(std::filesystem::exists(dir_ / "run.csv.tmp"));
  Trial expected = t;
  expected.metadata.set("aborted", "current limit: 2.1 A > 1.5 A at t=1.2 s");
  EXPECT_EQ(slurp(out), formatTrial(expected));
}

TEST_F(TrialFileOnDisk, StreamWriterAbortBeforeAnyRowIsAValidEmptyTrial) {
  const auto out = dir_ / "run.csv";
  TrialStreamWriter w(out, {});
  w.finishAborted("device error: open failed");
  const Trial back = readTrialFile(out);
  EXPECT_EQ(back.size(), 0U);
  EXPECT_EQ(back.metadata.aborted(), "device error: open failed");
}

TEST_F(TrialFileOnDisk, CrashLeavesARecoverablePartial) {
  const Trial t = sampleTrial(250);
  const auto out = dir_ / "run.csv";
  {
    TrialStreamWriter w(out, t.metadata);
    for (std::size_t i = 0; i < 200; ++i) w.append(t.sample(i));
    w.flush();
    // Destroyed unfinished: what a crash would leave (the destructor hands over buffered rows,
    // a real crash would lose them; either way at most one flush interval).
  }
  const auto partial = dir_ / "run.csv.partial";
  ASSERT_TRUE(std::filesystem::exists(partial));
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_EQ(parseTrial(slurp(partial), "p").size(), 200U) << "the partial is a valid trial file";
  {
    std::ofstream torn(partial, std::ios::app | std::ios::binary);
    torn << "2.00,0.5,9.0";  // a row cut by the crash
  }
  const Trial r = recoverPartialTrial(partial);
  ASSERT_EQ(r.size(), 200U);
  EXPECT_EQ(r.metadata.aborted(), "recovered after a crash");
  Trial head;
  head.metadata = t.metadata;
  for (std::size_t i = 0; i < 200; ++i) head.append(t.sample(i));
  expectBitExact(head, r);
}

TEST_F(TrialFileOnDisk, StreamWriterRefusesRowsTheReaderWouldRefuse) {
  TrialStreamWriter w(dir_ / "run.csv", {});
  w.append({0.0, 0.0, 9.0, 0.0, 0});
  EXPECT_THROW(w.append({0.0, 0.0, 9.0, 0.0, 0}), std::invalid_argument);
  EXPECT_THROW(w.append({0.01, 1.5, 9.0, 0.0, 0}), std::invalid_argument);
  EXPECT_THROW(w.append({0.01, 0.0, std::nan(""), 0.0, 0}), std::invalid_argument);
  w.append({0.01, 0.0, 9.0, 0.0, 0});
  w.finish();
  EXPECT_EQ(readTrialFile(dir_ / "run.csv").size(), 2U);
}

TEST(GearRatio, FromMetadataElseModelNameElseUnknown) {
  TrialMetadata md;
  md.set("motor", "Maxon A-max 22 64:1");
  EXPECT_NEAR(gearRatioOf(md).value(), 64.0, 1e-12);
  md.set("motor", "Pololu 9.7:1 Metal Gearmotor");
  EXPECT_NEAR(gearRatioOf(md).value(), 9.7, 1e-12);
  md.set("gear_ratio", "19.2");
  EXPECT_NEAR(gearRatioOf(md).value(), 19.2, 1e-12);
  md.set("gear_ratio", "fast");
  EXPECT_THROW((void)gearRatioOf(md), std::invalid_argument);
  md.set("gear_ratio", "-64");
  EXPECT_THROW((void)gearRatioOf(md), std::invalid_argument);
  md.erase("gear_ratio");
  md.set("motor", "Mabuchi RS-385, built 12:30");  // a time is not a ratio: no ":1"
  EXPECT_FALSE(gearRatioOf(md));
  md.set("motor", "direct drive");
  EXPECT_FALSE(gearRatioOf(md));
}

}  // namespace
}  // namespace rapid::daq
