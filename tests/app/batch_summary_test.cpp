// The lot summary (section 5.3.3, Table 5.2): per-motor statistics, lot statistics, the robust
// outlier rule and the deviation from a specification, against hand-computed values.

#include "app/lot_summary.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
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

TEST(LotSummary, EmptyLotIsAnError) {
  EXPECT_THROW(summarizeLot("L", {}), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::app
