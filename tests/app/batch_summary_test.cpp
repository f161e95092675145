// The lot summary (section 5.3.3, Table 5.2): per-motor statistics, lot statistics, the robust
// outlier rule and the deviation from a specification, against hand-computed values.

#include "app/lot_summary.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

namespace rapid::app {
namespace {

using store::ResultRow;

ResultRow row(const std::string& serial, double r, double k, double je, double b, double cm,
              bool with_rig = true) {
  ResultRow x;
  x.motor_serial = serial;
  x.motor_model = "Maxon A-max 22 64:1";
  x.r_ohm = {r, 0.01};
  x.k_nm_per_a = {k, 0.001};
  x.js_kgm2 = {je + 3.7e-4, 1e-5};
  x.b_nm_s = {b, 1e-5};
  x.cs_nm = {cm + 2.7e-3, 1e-4};
  if (with_rig) {
    x.je_kgm2 = ident::ParameterEstimate{je, 1e-5};
    x.cm_nm = ident::ParameterEstimate{cm, 1e-4};
  }
  x.mse_v2 = 0.01;
  x.mse_nm2 = 6e-8;
  x.r2 = 0.994;
  return x;
}

std::size_t q(LotQuantity x) {
  return static_cast<std::size_t>(x);
}

// Table 5.2 of the dissertation: five Maxon A-max 22 motors, one (averaged) row each.
std::vector<ResultRow> table52() {
  return {row("1", 4.054, 0.363, 1.7e-3, 8.7e-4, 3.7e-3),
          row("2", 3.718, 0.362, 1.7e-3, 9.9e-4, 4.9e-3),
          row("3", 3.745, 0.357, 1.7e-3, 1.1e-3, 6.2e-3),
          row("4", 3.749, 0.359, 1.7e-3, 8.4e-4, 5.1e-3),
          row("5", 3.991, 0.365, 1.7e-3, 9.5e-4, 5.5e-3)};
}

TEST(LotSummary, PerMotorMeanAndSampleStd) {
  // M1: k = 0.36, 0.37, 0.38 -> mean 0.37, sample std 0.01. M2: one trial -> std undefined.
  std::vector<ResultRow> rows{
      row("M1", 3.8, 0.36, 1.7e-3, 9e-4, 5e-3), row("M1", 3.9, 0.37, 1.7e-3, 9e-4, 5e-3),
      row("M1", 4.0, 0.38, 1.7e-3, 9e-4, 5e-3), row("M2", 3.7, 0.35, 1.6e-3, 8e-4, 4e-3)};
  const LotSummary s = summarizeLot("L", rows);
  ASSERT_EQ(s.motors.size(), 2u);
  EXPECT_TRUE(s.motor_own);
  const MotorSummary& m1 = s.motors[0];
  EXPECT_EQ(m1.serial, "M1");
  EXPECT_EQ(m1.trials, 3u);
  EXPECT_NEAR(m1.stats[q(LotQuantity::kK)].mean, 0.37, 1e-12);
  EXPECT_NEAR(m1.stats[q(LotQuantity::kK)].std, 0.01, 1e-12);
  EXPECT_NEAR(m1.stats[q(LotQuantity::kR)].std, 0.1, 1e-12);
  EXPECT_TRUE(std::isnan(s.motors[1].stats[q(LotQuantity::kK)].std));
  // Lot statistics are over the motor means (one vote per motor): (0.37 + 0.35) / 2.
  EXPECT_NEAR(s.across[q(LotQuantity::kK)].mean, 0.36, 1e-12);
  EXPECT_NEAR(s.across[q(LotQuantity::kK)].std, std::sqrt(2.0) * 0.01, 1e-12);
  EXPECT_NEAR(s.across[q(LotQuantity::kK)].min, 0.35, 1e-12);
  EXPECT_NEAR(s.across[q(LotQuantity::kK)].max, 0.37, 1e-12);
}

TEST(LotSummary, Table52LotMeansAndOutliers) {
  const LotSummary s = summarizeLot("table-5.2", table52());
  // Means of the printed columns, computed by hand.
  EXPECT_NEAR(s.across[q(LotQuantity::kR)].mean, (4.054 + 3.718 + 3.745 + 3.749 + 3.991) / 5,
              1e-12);
  EXPECT_NEAR(s.across[q(LotQuantity::kK)].mean, 0.3612, 1e-12);
  EXPECT_NEAR(s.across[q(LotQuantity::kC)].mean, 5.08e-3, 1e-12);
  EXPECT_NEAR(s.across[q(LotQuantity::kK)].median, 0.362, 1e-12);
  // |k − 0.362|: 0.001, 0, 0.005, 0.003, 0.003 -> MAD 0.003.
  EXPECT_NEAR(s.across[q(LotQuantity::kK)].mad, 0.003, 1e-12);
  // Motor 3's k: z = 0.6745 (0.357 − 0.362) / 0.003 = −1.124.
  ASSERT_TRUE(s.motors[2].robust_z[q(LotQuantity::kK)]);
  EXPECT_NEAR(*s.motors[2].robust_z[q(LotQuantity::kK)], -1.1241666666666668, 1e-9);
  // r is bimodal in the table: median 3.749, |r − median| = 0.305, 0.031, 0.004, 0, 0.242, so
  // MAD = 0.031 and motors 1 and 5 stand out (z = +6.64, +5.27). k, b, c_M do not (max |z|
  // 1.12, 1.26, 2.36). J_E is identical for all: MAD 0, no z.
  ASSERT_EQ(s.outliers.size(), 2u);
  EXPECT_EQ(s.outliers[0].serial, "1");
  EXPECT_EQ(s.outliers[0].quantity, LotQuantity::kR);
  EXPECT_NEAR(s.outliers[0].z, 0.6745 * 0.305 / 0.031, 1e-9);
  EXPECT_EQ(s.outliers[1].serial, "5");
  EXPECT_NEAR(s.outliers[1].z, 0.6745 * 0.242 / 0.031, 1e-9);
  EXPECT_FALSE(s.motors[0].robust_z[q(LotQuantity::kJ)]);
}

TEST(LotSummary, FlagsAMotorFarFromTheMedianOnly) {
  auto rows = table52();
  for (auto& r : rows) r.r_ohm.value = 3.8;                      // take r out of the picture
  rows.push_back(row("6", 3.8, 0.330, 1.7e-3, 9.5e-4, 5.0e-3));  // k 9 % low
  const LotSummary s = summarizeLot("L", rows);
  // k: median of {0.363,0.362,0.357,0.359,0.365,0.330} = 0.3605; MAD = median of
  // {0.0025,0.0015,0.0035,0.0015,0.0045,0.0305} = 0.003; z6 = 0.6745·(−0.0305)/0.003 = −6.857.
  ASSERT_EQ(s.outliers.size(), 1u);
  EXPECT_EQ(s.outliers[0].serial, "6");
  EXPECT_EQ(s.outliers[0].quantity, LotQuantity::kK);
  EXPECT_NEAR(s.outliers[0].z, 0.6745 * -0.0305 / 0.003, 1e-9);
  const std::string text = formatLotSummaryText(s);
  EXPECT_NE(text.find("6: k = 0.33 N*m/A (z = -6.9)"), std::string::npos) << text;
}

TEST(LotSummary, SystemInertiaWhenAnyResultLacksARig) {
  auto rows = table52();
  rows[1] = row("2", 3.718, 0.362, 1.7e-3, 9.9e-4, 4.9e-3, /*with_rig=*/false);
  const LotSummary s = summarizeLot("L", rows);
  EXPECT_FALSE(s.motor_own);
  EXPECT_EQ(quantityInfo(LotQuantity::kJ, s.motor_own).name, "J_S");
  EXPECT_NEAR(s.motors[0].stats[q(LotQuantity::kJ)].mean, 1.7e-3 + 3.7e-4, 1e-15);
  // Also for the motors whose results came after the one without a rig (the summarizer learns
  // that the lot is not motor-own only then).
  EXPECT_NEAR(s.motors[4].stats[q(LotQuantity::kJ)].mean, 1.7e-3 + 3.7e-4, 1e-15);
  EXPECT_NEAR(s.motors[4].stats[q(LotQuantity::kC)].mean, 5.5e-3 + 2.7e-3, 1e-15);
}

TEST(LotSummary, DeviationFromSpecInPercent) {
  robots::MotorParameters spec;
  spec.r_ohm.value = 4.0;
  spec.k_nm_per_a.value = 0.377;  // the catalogue k of section 5.3.3
  spec.je_kgm2.value = 1.7e-3;
  spec.b_nm_s.value = 1e-3;
  spec.cm_nm.value = 5e-3;
  const LotSummary s = summarizeLot("L", table52(), &spec, "spec.json");
  ASSERT_TRUE(s.motors[0].spec_deviation_pct[q(LotQuantity::kK)]);
  EXPECT_NEAR(*s.motors[0].spec_deviation_pct[q(LotQuantity::kK)], 100 * (0.363 - 0.377) / 0.377,
              1e-9);
  // Section 5.3.3 says every k is "within 5 %" of 0.377; by its own Table 5.2 motor 3 is
  // 100·(0.357 − 0.377)/0.377 = −5.31 % (the claim holds for the other four).
  EXPECT_NEAR(*s.motors[2].spec_deviation_pct[q(LotQuantity::kK)], -5.3050397877984, 1e-9);
  for (const auto& m : s.motors) {
    EXPECT_LT(std::abs(*m.spec_deviation_pct[q(LotQuantity::kK)]), 5.4) << m.serial;
  }
  EXPECT_FALSE(s.motors[0].spec_deviation_pct[q(LotQuantity::kR2)]);
  const auto j = lotSummaryJson(s);
  EXPECT_NEAR(j["motors"][0]["k_nm_per_a"]["spec_deviation_pct"].get<double>(),
              100 * (0.363 - 0.377) / 0.377, 1e-9);
}

TEST(LotSummary, CsvHasOneRowPerMotorAndQuantity) {
  const LotSummary s = summarizeLot("L", table52());
  const std::string csv = formatLotSummaryCsv(s);
  std::size_t lines = 0;
  for (const char c : csv) lines += c == '\n';
  EXPECT_EQ(lines, 1 + 5 * kLotQuantities);
  EXPECT_NE(csv.find("L,3,k_nm_per_a,N*m/A,1,0.35699999999999998,"), std::string::npos) << csv;
}

std::vector<std::string> linesOf(const std::string& text) {
  std::vector<std::string> lines;
  std::size_t start = 0;
  for (std::size_t end; (end = text.find('\n', start)) != std::string::npos; start = end + 1) {
    lines.push_back(text.substr(start, end - start));
  }
  return lines;
}

/// The text table's row of `serial` (the line that starts with it), empty if none.
std::string rowOf(const std::string& text, const std::string& serial) {
  for (const auto& line : linesOf(text)) {
    if (line.rfind(serial + " ", 0) == 0) return line;
  }
  return {};
}

TEST(LotSummaryText, ALotOf200MotorsIsOneRowPerMotorWithin100Columns) {
  std::vector<ResultRow> rows;
  for (int m = 0; m < 200; ++m) {
    const std::string serial = "AMAX-22-" + std::to_string(10000 + m);  // 14 characters
    for (int t = 0; t < 2; ++t) {
      rows.push_back(row(serial, 3.8 + 0.001 * m + 0.0001 * t, 0.36, 1.7e-3, 9.5e-4, 5e-3));
    }
  }
  const std::string text = formatLotSummaryText(summarizeLot("big", rows));
  const auto lines = linesOf(text);
  std::size_t motor_rows = 0;
  for (const auto& line : lines) {
    EXPECT_LE(line.size(), 100u) << line;
    motor_rows += line.rfind("AMAX-22-", 0) == 0;
  }
  EXPECT_EQ(motor_rows, 200u);
  EXPECT_LT(lines.size(), 200u + 30u);  // the motors, plus a fixed head and foot
  // One parameter per column: motor 10042's row holds its n and its r.
  const std::string r = rowOf(text, "AMAX-22-10042");
  EXPECT_NE(r.find(" 2 "), std::string::npos) << r;
  EXPECT_NE(r.find("3.842"), std::string::npos) << r;
  // The lot statistics are at the bottom, below every motor.
  std::size_t last_motor = 0, stats = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].rfind("AMAX-22-", 0) == 0) last_motor = i;
    if (lines[i].rfind("lot mean", 0) == 0) stats = i;
  }
  EXPECT_GT(stats, last_motor);
  for (const char* label : {"lot std", "lot min", "lot max", "trial std %"}) {
    EXPECT_NE(text.find(std::string("\n") + label), std::string::npos) << label;
  }
}

TEST(LotSummaryText, AMotorWithOneTrialShowsItsValueAlone) {
  auto rows = table52();                                           // one trial per motor
  rows.push_back(row("1", 4.056, 0.363, 1.7e-3, 8.7e-4, 3.7e-3));  // motor 1: two trials
  const std::string text = formatLotSummaryText(summarizeLot("L", rows));
  EXPECT_EQ(text.find("n/a"), std::string::npos) << text;
  EXPECT_EQ(text.find("+-"), std::string::npos) << text;
  EXPECT_NE(rowOf(text, "3").find("3.745"), std::string::npos) << text;
  EXPECT_NE(rowOf(text, "1").find("4.055"), std::string::npos) << text;  // the mean of two
}

TEST(LotSummaryText, RSquaredShowsEnoughDigitsToTellItFromOne) {
  auto rows = table52();
  rows[0].r2 = 0.99998;
  rows[1].r2 = 1.0;
  rows[2].r2 = 0.9935;
  const std::string text = formatLotSummaryText(summarizeLot("L", rows));
  EXPECT_NE(rowOf(text, "1").find("0.999980"), std::string::npos) << text;
  EXPECT_NE(rowOf(text, "2").find("1.0000"), std::string::npos) << text;
  EXPECT_EQ(rowOf(text, "2").find("0.9999"), std::string::npos) << text;
  EXPECT_NE(rowOf(text, "3").find("0.9935"), std::string::npos) << text;
}

TEST(LotSummaryText, AOneMotorLotPrintsNoNan) {
  for (const std::size_t trials : {1u, 3u}) {
    std::vector<ResultRow> rows;
    for (std::size_t t = 0; t < trials; ++t) {
      rows.push_back(row("only", 3.8 + 0.01 * static_cast<double>(t), 0.36, 1.7e-3, 9.5e-4, 5e-3));
    }
    const std::string text = formatLotSummaryText(summarizeLot("L", rows));
    std::string lower = text;
    for (auto& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    EXPECT_EQ(lower.find("nan"), std::string::npos) << text;
    EXPECT_EQ(lower.find("inf"), std::string::npos) << text;
    EXPECT_EQ(text.find("n/a"), std::string::npos) << text;
    EXPECT_NE(rowOf(text, "lot std").find(" -"), std::string::npos) << text;
  }
}

TEST(LotSummaryText, EveryMotorOverTheThresholdOnAnyPrintedQuantityIsListed) {
  // Eight motors alike but for: 6 (k low), 7 (voltage MSE ten times the others'), 8 (R² low).
  std::vector<ResultRow> rows;
  for (int m = 1; m <= 8; ++m) {
    ResultRow x =
        row(std::to_string(m), 3.8 + 0.01 * m, 0.36 + 0.001 * m, 1.7e-3, 9.5e-4, 5e-3 + 1e-5 * m);
    x.mse_v2 = 0.01 + 1e-4 * m;
    x.mse_nm2 = 6e-8 + 1e-10 * m;
    x.r2 = 0.9995 - 1e-6 * m;
    rows.push_back(x);
  }
  rows[5].k_nm_per_a.value = 0.33;
  rows[6].mse_v2 = 0.1;
  rows[7].r2 = 0.95;
  const LotSummary s = summarizeLot("L", rows);
  std::vector<std::pair<std::string, LotQuantity>> flagged;
  for (const auto& o : s.outliers) flagged.emplace_back(o.serial, o.quantity);
  EXPECT_EQ(flagged,
            (std::vector<std::pair<std::string, LotQuantity>>{
                {"6", LotQuantity::kK}, {"7", LotQuantity::kMseV}, {"8", LotQuantity::kR2}}));
  // The same list, with a z of each above the threshold, is printed and in the JSON.
  for (const auto& m : s.motors) {
    for (std::size_t k = 0; k < kLotQuantities; ++k) {
      const bool listed = std::find(flagged.begin(), flagged.end(),
                                    std::pair{m.serial, LotQuantity(k)}) != flagged.end();
      EXPECT_EQ(m.robust_z[k] && std::abs(*m.robust_z[k]) > kOutlierThreshold, listed)
          << m.serial << " " << k;
    }
  }
  const std::string text = formatLotSummaryText(s);
  EXPECT_NE(text.find("  6: k = 0.33 N*m/A"), std::string::npos) << text;
  EXPECT_NE(text.find("  7: MSE (voltage) = 0.1 V^2"), std::string::npos) << text;
  EXPECT_NE(text.find("  8: R^2 = 0.9500 1"), std::string::npos) << text;
  EXPECT_EQ(lotSummaryJson(s)["outliers"].size(), 3u);
}

// rapid batch stores a lot in the order its workers finish, which changes from run to run; the
// summary of the same results must be the same to the last digit in any order. Values chosen so
// that summing them in another order rounds differently (checked below), else the test could
// not fail.
TEST(LotSummary, TheSameResultsInAnotherOrderGiveTheSameSummaryToTheLastDigit) {
  std::vector<ResultRow> rows;
  const std::vector<double> k{0.1, 0.2, 0.3, 0.7, 0.11, 0.13, 0.17, 0.19, 0.23, 0.29};
  for (std::size_t i = 0; i < k.size(); ++i) {
    rows.push_back(row("M1", 3.7 + 0.01 * static_cast<double>(i), k[i], 1.7e-3, 9e-4, 5e-3));
    rows.push_back(row("M2", 3.9 - 0.01 * static_cast<double>(i), k[i] * 1.01, 1.7e-3, 9e-4, 5e-3));
  }
  double forward = 0.0, backward = 0.0;
  for (const double v : k) forward += v;
  for (auto v = k.rbegin(); v != k.rend(); ++v) backward += *v;
  ASSERT_NE(forward, backward) << "the values must round differently by order";

  const std::string json = lotSummaryJson(summarizeLot("L", rows)).dump();
  std::vector<ResultRow> reversed(rows.rbegin(), rows.rend());
  EXPECT_EQ(lotSummaryJson(summarizeLot("L", reversed)).dump(), json);
  std::vector<ResultRow> rotated = rows;
  std::rotate(rotated.begin(), rotated.begin() + 7, rotated.end());
  EXPECT_EQ(lotSummaryJson(summarizeLot("L", rotated)).dump(), json);
  EXPECT_EQ(formatLotSummaryCsv(summarizeLot("L", rotated)),
            formatLotSummaryCsv(summarizeLot("L", rows)));
}

TEST(LotSummary, EmptyLotIsAnError) {
  EXPECT_THROW(summarizeLot("L", {}), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::app
