#include "ident/spindown.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "daq/spindown_sim.h"

namespace rapid::ident {
namespace {

using ::testing::HasSubstr;

// Truth: the seed's rig (section 2.1) with the bolt/nut inertia of mechanical/rapid_params.scad.
constexpr double kJb = 3.37e-5, kAlpha = 1.72e-3, kBeta = 2.68;
constexpr double kJbolt = 8.4671e-5, kJnut = 2.4914e-5;

double truthSlope(int bolts, int nuts) {
  const double j = kJb + bolts * kJbolt + nuts * kJnut;
  return -(kAlpha / j + kBeta);
}

CoastDownFit fitTrial(const daq::Trial& trial, const SpindownOptions& options = {}) {
  return fitCoastDown({trial.time_s, trial.encoder_counts, trial.metadata.encoderCpr()}, options);
}

daq::SpindownSimOptions sim(int bolts, int nuts) {
  daq::SpindownSimOptions o;
  o.jb_kgm2 = kJb;
  o.alpha_nm = kAlpha;
  o.beta_per_s2 = kBeta;
  o.jbolt_kgm2 = kJbolt;
  o.jnut_kgm2 = kJnut;
  o.bolts = bolts;
  o.nuts = nuts;
  return o;
}

TEST(SpindownSim, StopsAtTheAnalyticAngle) {
  // Independent of the fitter: a rectangular impulse τ0 = J·ω_p/d + c over d from rest reaches
  // ω_p after turning ω_p·d/2, then coasts ω_p²/(2|s|) with s = −c/J: the final count is known.
  for (int direction : {1, -1}) {
    auto o = sim(4, 12);
    o.impulse = daq::HandImpulse::kRectangle;
    o.direction = direction;
    const daq::Trial t = daq::simulateSpindown(o);
    EXPECT_EQ(t.metadata.trialKind(), daq::TrialKind::kSpindown);
    EXPECT_EQ(t.metadata.discBolts(), 4);
    EXPECT_EQ(t.metadata.discNuts(), 12);
    const double s = truthSlope(4, 12);
    const double turned_rad = o.peak_speed_rad_s * o.impulse_duration_s / 2.0 +
                              o.peak_speed_rad_s * o.peak_speed_rad_s / (2.0 * -s);
    const double counts = direction * turned_rad * 4.0 * 2500 / (2.0 * std::numbers::pi);
    ASSERT_GT(t.size(), 100U);
    EXPECT_EQ(t.encoder_counts.front(), 0);
    EXPECT_NEAR(static_cast<double>(t.encoder_counts.back()), counts, 1.5);
    EXPECT_EQ(t.encoder_counts.back(), t.encoder_counts[t.size() - 20]);  // at rest at the end
    EXPECT_NEAR(daq::spindownSlopeRadS2(o), s, 1e-9);
  }
}

TEST(Spindown, FitsBothDirectionsAndEveryImpulseShape) {
  for (int direction : {1, -1}) {
    for (auto shape :
         {daq::HandImpulse::kRectangle, daq::HandImpulse::kHalfSine, daq::HandImpulse::kRampDown}) {
      for (auto [bolts, nuts] : {std::pair{0, 0}, std::pair{4, 12}, std::pair{8, 24}}) {
        auto o = sim(bolts, nuts);
        o.direction = direction;
        o.impulse = shape;
        o.impulse_duration_s = 0.3;
        o.peak_speed_rad_s = 25.0;
        const CoastDownFit f = fitTrial(daq::simulateSpindown(o));
        const double truth = truthSlope(bolts, nuts);
        SCOPED_TRACE(::testing::Message() << "direction " << direction << " shape "
                                          << static_cast<int>(shape) << " bolts " << bolts);
        EXPECT_EQ(f.direction, direction);
        EXPECT_NEAR(f.slope_rad_s2, truth, 0.01 * std::abs(truth));
        EXPECT_GT(f.r2, 0.999);
        EXPECT_FALSE(f.low_r2);
        EXPECT_TRUE(f.stopped);
        EXPECT_GT(f.start_speed_rad_s, 0.5 * 25.0);
        EXPECT_LT(f.end_speed_rad_s, 0.1 * 25.0);
        EXPECT_GE(f.n_points, 10U);
      }
    }
  }
}

TEST(Spindown, NoSpinOrTooShortACoastIsRefused) {
  std::vector<double> t;
  std::vector<std::int64_t> c;
  for (int k = 0; k < 300; ++k) {
    t.push_back(0.01 * k);
    c.push_back(k % 3 == 0 ? 1 : 0);  // encoder jitter at rest
  }
  EXPECT_THAT(
      [&] {
        fitCoastDown({t, c, 2500});
      },
      ::testing::ThrowsMessage<SpindownRefused>(HasSubstr("no detectable coast-down")));
  // A disc stopped by hand right after the spin: a few samples of coast only.
  for (int k = 100; k < 300; ++k) c[static_cast<std::size_t>(k)] = k < 105 ? (k - 100) * 400 : 2000;
  EXPECT_THAT(
      [&] {
        fitCoastDown({t, c, 2500});
      },
      ::testing::ThrowsMessage<SpindownRefused>(HasSubstr("no detectable coast-down")));
  std::vector<double> bad_t = t;
  bad_t[50] = bad_t[49];
  EXPECT_THROW(fitCoastDown({bad_t, c, 2500}), std::invalid_argument);
  EXPECT_THROW(fitCoastDown({std::span<const double>(t).first(10), c, 2500}),
               std::invalid_argument);
}

TEST(Spindown, ViscousDragLowersRSquaredAndIsFlagged) {
  auto o = sim(8, 24);
  o.viscous_nm_s = 2e-4;  // time constant J/b ≈ 6.5 s: visibly exponential
  o.peak_speed_rad_s = 40.0;
  SpindownOptions opt;
  opt.r2_warning = 0.999;
  const CoastDownFit f = fitTrial(daq::simulateSpindown(o), opt);
  EXPECT_LT(f.r2, 0.999);
  EXPECT_TRUE(f.low_r2);
}

// Eq. 2.3 against the exact solution: slopes generated from known J_B, α, β and J_N.
TEST(Spindown, ClosedFormOfEq23RecoversTheTruthExactly) {
  const double jn = 4 * kJbolt + 12 * kJnut;
  const double x = -(kAlpha / kJb + kBeta);
  const double y = -(kAlpha / (kJb + jn) + kBeta);
  const double z = -(kAlpha / (kJb + 2 * jn) + kBeta);
  const RigSolution s = solveRigClosedForm(x, y, z, jn);
  EXPECT_NEAR(s.jb_kgm2.value, kJb, 1e-9 * kJb);
  EXPECT_NEAR(s.alpha_nm.value, kAlpha, 1e-9 * kAlpha);
  EXPECT_NEAR(s.beta_per_s2.value, kBeta, 1e-9 * kBeta);
  EXPECT_THROW(solveRigClosedForm(-3, -2, -1, jn), SpindownRefused);  // x − 2y + z = 0
}

std::vector<ConfigurationSlope> exactConfigs(const std::vector<std::pair<int, int>>& loads,
                                             double se) {
  std::vector<TrialSlope> trials;
  for (auto [b, n] : loads) trials.push_back({b, n, truthSlope(b, n), se});
  return groupByConfiguration(trials, kJbolt, kJnut);
}

TEST(Spindown, LeastSquaresEqualsClosedFormOnThreeConfigsAndTruthOnMore) {
  const auto three = exactConfigs({{0, 0}, {4, 12}, {8, 24}}, 0.01);
  const RigSolution ls = solveRig(three);
  const RigSolution cf = solveRigClosedForm(three[0].mean_slope_rad_s2, three[1].mean_slope_rad_s2,
                                            three[2].mean_slope_rad_s2, three[1].added_kgm2);
  EXPECT_NEAR(ls.jb_kgm2.value, cf.jb_kgm2.value, 1e-7 * kJb);
  EXPECT_NEAR(ls.alpha_nm.value, cf.alpha_nm.value, 1e-7 * kAlpha);
  EXPECT_NEAR(ls.beta_per_s2.value, cf.beta_per_s2.value, 1e-7 * kBeta);
  EXPECT_EQ(ls.dof, 0);
  EXPECT_GT(ls.jb_kgm2.se, 0.0);  // propagated from the slopes' errors

  const auto five = exactConfigs({{0, 0}, {2, 0}, {2, 6}, {6, 6}, {8, 24}}, 0.01);
  const RigSolution s5 = solveRig(five);
  EXPECT_NEAR(s5.jb_kgm2.value, kJb, 1e-6 * kJb);
  EXPECT_NEAR(s5.alpha_nm.value, kAlpha, 1e-6 * kAlpha);
  EXPECT_NEAR(s5.beta_per_s2.value, kBeta, 1e-6 * kBeta);
  EXPECT_EQ(s5.dof, 2);
  EXPECT_NEAR(s5.chi2, 0.0, 1e-8);
  ASSERT_EQ(s5.predicted_slope_rad_s2.size(), 5U);
  EXPECT_NEAR(s5.predicted_slope_rad_s2[4], truthSlope(8, 24), 1e-9);
}

TEST(Spindown, RefusesTooFewConfigurationsAndNamesTheContradictoryOne) {
  EXPECT_THAT(
      [] {
        solveRig(exactConfigs({{0, 0}, {8, 24}, {0, 0}}, 0.01));
      },
      ::testing::ThrowsMessage<SpindownRefused>(
          HasSubstr("need at least 3 disc configurations of different inertia, got 2")));
  // The half-load trials were run fully loaded but labelled 4/12: non-monotone slopes.
  auto swapped = exactConfigs({{0, 0}, {4, 12}, {8, 24}}, 0.01);
  swapped[1].mean_slope_rad_s2 = truthSlope(8, 24) * 0.95;
  EXPECT_THAT([&] { solveRig(swapped); },
              ::testing::ThrowsMessage<SpindownRefused>(HasSubstr("(8 bolts, 24 nuts)")));
  // Monotone but not convex: the middle configuration decelerates too little.
  auto bent = exactConfigs({{0, 0}, {4, 12}, {8, 24}}, 0.01);
  bent[1].mean_slope_rad_s2 = 0.55 * (bent[0].mean_slope_rad_s2 + bent[2].mean_slope_rad_s2);
  EXPECT_THAT([&] { solveRig(bent); },
              ::testing::ThrowsMessage<SpindownRefused>(
                  AllOf(HasSubstr("contradictory"), HasSubstr("(4 bolts, 12 nuts)"))));
  auto straight = exactConfigs({{0, 0}, {4, 12}, {8, 24}}, 0.01);
  straight[1].mean_slope_rad_s2 =
      0.5 * (straight[0].mean_slope_rad_s2 + straight[2].mean_slope_rad_s2);
  EXPECT_THAT([&] { solveRig(straight); },
              ::testing::ThrowsMessage<SpindownRefused>(HasSubstr("(4 bolts, 12 nuts)")));
  auto positive = exactConfigs({{0, 0}, {4, 12}, {8, 24}}, 0.01);
  positive[2].mean_slope_rad_s2 = 0.1;
  EXPECT_THAT([&] { solveRig(positive); },
              ::testing::ThrowsMessage<SpindownRefused>(HasSubstr("not a deceleration")));
}

TEST(Spindown, GroupingAveragesWithSpread) {
  const std::vector<TrialSlope> trials{
      {0, 0, -50.0, 0.1}, {4, 12, -5.0, 0.01}, {0, 0, -52.0, 0.1}, {0, 0, -54.0, 0.1}};
  const auto g = groupByConfiguration(trials, kJbolt, kJnut);
  ASSERT_EQ(g.size(), 2U);
  EXPECT_EQ(g[0].bolts, 0);
  EXPECT_DOUBLE_EQ(g[0].mean_slope_rad_s2, -52.0);
  EXPECT_NEAR(g[0].spread_rad_s2, 2.0, 1e-12);
  EXPECT_NEAR(g[0].se_rad_s2, 2.0 / std::sqrt(3.0), 1e-12);
  EXPECT_EQ(g[0].trials, (std::vector<std::size_t>{0, 2, 3}));
  EXPECT_NEAR(g[1].se_rad_s2, 0.01, 1e-12);  // one trial: its regression error
  EXPECT_NEAR(g[1].added_kgm2, 4 * kJbolt + 12 * kJnut, 1e-15);
}

// The issue's evidence: simulated spin-down campaigns like the seed's (44 trials, three
// configurations, both directions, several initial speeds, varied impulses, 2500 CPR x4).
struct Campaign {
  std::vector<TrialSlope> slopes;
  double min_r2 = 1.0;
};
Campaign runCampaign(const std::vector<std::pair<int, int>>& loads, int trials_per_load,
                     unsigned seed, double friction_variation = 0.005,
                     double integration_step_s = 1e-4) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> speed(10.0, 45.0), phase(0.0, 1.0), dur(0.08, 0.4),
      rest(0.2, 1.5);
  std::uniform_int_distribution<int> shape(0, 2);
  std::normal_distribution<double> friction(1.0, friction_variation);  // trial to trial
  Campaign c;
  for (auto [bolts, nuts] : loads) {
    for (int k = 0; k < trials_per_load; ++k) {
      auto o = sim(bolts, nuts);
      o.direction = k % 2 == 0 ? 1 : -1;
      o.peak_speed_rad_s = speed(rng);
      o.encoder_phase = phase(rng);
      o.impulse_duration_s = dur(rng);
      o.rest_before_s = rest(rng);
      o.rest_after_s = rest(rng);
      o.impulse = static_cast<daq::HandImpulse>(shape(rng));
      o.friction_scale = friction(rng);
      o.integration_step_s = integration_step_s;
      const CoastDownFit f = fitTrial(daq::simulateSpindown(o));
      c.slopes.push_back({bolts, nuts, f.slope_rad_s2, f.slope_se_rad_s2});
      c.min_r2 = std::min(c.min_r2, f.r2);
    }
  }
  return c;
}

TEST(Spindown, SeedCampaignRecoversRigWithinTheIssuesTolerances) {
  const Campaign c = runCampaign({{0, 0}, {4, 12}, {8, 24}}, 15, 20141);
  EXPECT_GT(c.min_r2, 0.98);
  const auto configs = groupByConfiguration(c.slopes, kJbolt, kJnut);
  ASSERT_EQ(configs.size(), 3U);
  const RigSolution s = solveRig(configs);
  EXPECT_NEAR(s.jb_kgm2.value, kJb, 0.03 * kJb);
  EXPECT_NEAR(s.alpha_nm.value, kAlpha, 0.05 * kAlpha);
  EXPECT_NEAR(s.beta_per_s2.value, kBeta, 0.05 * kBeta);
  // The closed form on the same averaged slopes agrees with least squares (3 configurations).
  const RigSolution cf =
      solveRigClosedForm(configs[0].mean_slope_rad_s2, configs[1].mean_slope_rad_s2,
                         configs[2].mean_slope_rad_s2, configs[1].added_kgm2);
  EXPECT_NEAR(cf.jb_kgm2.value, s.jb_kgm2.value, 1e-6 * kJb);
  // Reported uncertainty covers the error.
  EXPECT_LT(std::abs(s.jb_kgm2.value - kJb), 4.0 * s.jb_kgm2.se + 1e-3 * kJb);
}

TEST(Spindown, AnyThreeOrMoreConfigurationsWorkByLeastSquares) {
  const Campaign c = runCampaign({{0, 0}, {2, 0}, {2, 6}, {6, 12}, {8, 24}}, 6, 7);
  const RigSolution s = solveRig(groupByConfiguration(c.slopes, kJbolt, kJnut));
  EXPECT_NEAR(s.jb_kgm2.value, kJb, 0.03 * kJb);
  EXPECT_NEAR(s.alpha_nm.value, kAlpha, 0.05 * kAlpha);
  EXPECT_NEAR(s.beta_per_s2.value, kBeta, 0.05 * kBeta);
  EXPECT_EQ(s.dof, 2);
  EXPECT_TRUE(s.warnings.empty());
}

// The reported standard errors mean what they say: over repeated campaigns with 2 % trial-to-trial
// friction variation, the scatter of the estimates matches the mean reported error.
TEST(Spindown, ReportedUncertaintyMatchesTheScatterOfRepeatedCampaigns) {
  constexpr int kRuns = 12;
  std::vector<double> jb, alpha, beta;
  double jb_se = 0.0, alpha_se = 0.0, beta_se = 0.0;
  for (int run = 0; run < kRuns; ++run) {
    const Campaign c =
        runCampaign({{0, 0}, {4, 12}, {8, 24}}, 6, 1000U + static_cast<unsigned>(run), 0.02, 5e-4);
    const RigSolution s = solveRig(groupByConfiguration(c.slopes, kJbolt, kJnut));
    jb.push_back(s.jb_kgm2.value);
    alpha.push_back(s.alpha_nm.value);
    beta.push_back(s.beta_per_s2.value);
    jb_se += s.jb_kgm2.se / kRuns;
    alpha_se += s.alpha_nm.se / kRuns;
    beta_se += s.beta_per_s2.se / kRuns;
  }
  auto sd = [](const std::vector<double>& v) {
    double m = 0.0, ss = 0.0;
    for (double x : v) m += x / static_cast<double>(v.size());
    for (double x : v) ss += (x - m) * (x - m);
    return std::sqrt(ss / static_cast<double>(v.size() - 1));
  };
  // With 12 runs the sample sd itself is uncertain by ~20 %: allow a factor of 2 either way.
  EXPECT_GT(sd(jb), 0.5 * jb_se);
  EXPECT_LT(sd(jb), 2.0 * jb_se);
  EXPECT_GT(sd(alpha), 0.5 * alpha_se);
  EXPECT_LT(sd(alpha), 2.0 * alpha_se);
  EXPECT_GT(sd(beta), 0.5 * beta_se);
  EXPECT_LT(sd(beta), 2.0 * beta_se);
}

}  // namespace
}  // namespace rapid::ident
