// First-order lags in series (ident/lag_model.h) against closed forms and a fine-step
// integration of the differential equations.
#include "ident/lag_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace rapid::ident {
namespace {

/// τ_i·x_i' + x_i = x_{i−1} (x_0 = u) integrated with tiny steps (midpoint rule), sampled every
/// h: the reference the exact discretisation must match.
std::vector<double> integrateStaircase(const std::vector<double>& taus,
                                       const std::vector<double>& u, double h) {
  std::vector<double> x(taus.size(), u.front());
  std::vector<double> out(u.size(), u.front());
  const int sub = 20000;
  const double dt = h / sub;
  for (std::size_t j = 0; j + 1 < u.size(); ++j) {
    for (int s = 0; s < sub; ++s) {
      std::vector<double> mid = x;
      double in = u[j];
      for (std::size_t i = 0; i < taus.size(); ++i) {
        mid[i] = x[i] + 0.5 * dt * (in - x[i]) / taus[i];
        in = x[i];
      }
      in = u[j];
      for (std::size_t i = 0; i < taus.size(); ++i) {
        x[i] += dt * (in - mid[i]) / taus[i];
        in = mid[i];
      }
    }
    out[j + 1] = x.back();
  }
  return out;
}

TEST(LagChain, MomentsAreTheCompleteHomogeneousPolynomials) {
  const LagChain chain({2.0, 0.0, 3.0});  // the zero is dropped
  EXPECT_EQ(chain.taus().size(), 2u);
  EXPECT_DOUBLE_EQ(chain.moment(0), 1.0);
  EXPECT_DOUBLE_EQ(chain.moment(1), 5.0);
  EXPECT_DOUBLE_EQ(chain.moment(2), 4.0 + 6.0 + 9.0);
  EXPECT_DOUBLE_EQ(chain.moment(3), 8.0 + 12.0 + 18.0 + 27.0);
  EXPECT_DOUBLE_EQ(LagChain({}).moment(2), 0.0);
  EXPECT_THROW(LagChain({-1.0}), std::invalid_argument);
  EXPECT_THROW((void)chain.moment(4), std::invalid_argument);
}

TEST(LagChain, StaircaseMatchesAFineIntegration) {
  const double h = 0.01;
  std::vector<double> u;
  for (int j = 0; j < 12; ++j) u.push_back(std::sin(0.7 * j) + (j % 3 == 0 ? 0.5 : 0.0));
  for (const std::vector<double>& taus :
       {std::vector<double>{0.0017}, std::vector<double>{0.005, 0.0017},
        std::vector<double>{0.004, 0.004}, std::vector<double>{0.02, 0.0017}}) {
    const LagChain chain(taus);
    std::vector<double> out(u.size()), mean(u.size());
    chain.staircase(u, h, out, mean);
    const std::vector<double> ref = integrateStaircase(taus, u, h);
    for (std::size_t k = 0; k < u.size(); ++k) {
      EXPECT_NEAR(out[k], ref[k], 1e-9) << "tau " << taus.front() << " k " << k;
    }
    // The first lag's interval mean: u + (x_1(t_j) − u)·(τ/h)·(1 − e^{−h/τ}).
    std::vector<double> first(u.size());
    LagChain({taus.front()}).staircase(u, h, first);
    for (std::size_t j = 0; j + 1 < u.size(); ++j) {
      const double tau = taus.front();
      const double expect = u[j] + (first[j] - u[j]) * tau / h * (1.0 - std::exp(-h / tau));
      EXPECT_NEAR(mean[j], expect, 1e-12) << j;
    }
    EXPECT_TRUE(std::isnan(mean.back()));
  }
}

TEST(LagChain, NoLagsSampleTheStaircaseBeforeEachStep) {
  const std::vector<double> u{1.0, 2.0, 3.0};
  std::vector<double> out(3), mean(3);
  LagChain({}).staircase(u, 0.01, out, mean);
  EXPECT_EQ(out, (std::vector<double>{1.0, 1.0, 2.0}));
  EXPECT_EQ(mean[1], 2.0);
}

TEST(LagChain, NaNInputsRestartTheChain) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<double> u{1.0, nan, 2.0, 2.0};
  std::vector<double> out(4);
  LagChain({0.001}).staircase(u, 0.01, out);
  EXPECT_TRUE(std::isnan(out[2]));
  EXPECT_DOUBLE_EQ(out[3], 2.0);  // restarted in the steady state of 2
}

TEST(LagChain, NonFiniteInputsAnywhereRestartTheChainAsAFreshOne) {
  // The recursion takes the inputs run by run of finite entries (eight at a time for the test):
  // ±∞ and NaN at random places, alone and in clusters, at every offset within a block. Each
  // output after a non-finite input must be NaN, and each run of finite inputs must give exactly
  // what the chain gives on that run alone (restarted in the steady state of its first input),
  // for one and two lags, with and without the interval means.
  const double bad_values[3] = {std::numeric_limits<double>::quiet_NaN(),
                                std::numeric_limits<double>::infinity(),
                                -std::numeric_limits<double>::infinity()};
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> value(-5.0, 5.0);
  std::uniform_int_distribution<int> pick(0, 2);
  const double h = 0.01;
  for (const std::vector<double>& taus :
       {std::vector<double>{0.004}, std::vector<double>{0.004, 0.0015}}) {
    const LagChain chain(taus);
    for (int trial = 0; trial < 40; ++trial) {
      std::vector<double> u(3 + rng() % 90);
      for (double& x : u) x = value(rng);
      const int bad = static_cast<int>(rng() % 6);
      for (int b = 0; b < bad; ++b) u[rng() % u.size()] = bad_values[pick(rng)];
      const std::size_t n = u.size();
      std::vector<double> out(n), mean(n), plain(n);
      chain.staircase(u, h, out, mean);
      chain.staircase(u, h, plain);
      for (std::size_t k = 0; k < n; ++k) {
        if (std::isnan(out[k])) {
          EXPECT_TRUE(std::isnan(plain[k])) << trial << ", " << k;
        } else {
          EXPECT_EQ(out[k], plain[k]) << trial << ", " << k;
        }
      }
      EXPECT_TRUE(std::isnan(mean[n - 1]));
      for (std::size_t j = 0; j + 1 < n; ++j) {
        if (!std::isfinite(u[j])) {
          EXPECT_TRUE(std::isnan(out[j + 1])) << trial << ", " << j;
          EXPECT_TRUE(std::isnan(mean[j])) << trial << ", " << j;
          continue;
        }
        if (j > 0 && std::isfinite(u[j - 1])) continue;
        // A run starts at j: [j, end) finite, then the chain on u[j … end] alone.
        std::size_t end = j;
        while (end + 1 < n && std::isfinite(u[end])) ++end;
        const std::vector<double> run(u.begin() + static_cast<std::ptrdiff_t>(j),
                                      u.begin() + static_cast<std::ptrdiff_t>(end) + 1);
        std::vector<double> run_out(run.size()), run_mean(run.size());
        chain.staircase(run, h, run_out, run_mean);
        for (std::size_t i = 1; i < run.size(); ++i) {
          EXPECT_EQ(out[j + i], run_out[i]) << trial << ", " << j + i;
          EXPECT_EQ(mean[j + i - 1], run_mean[i - 1]) << trial << ", " << j + i - 1;
        }
        if (j == 0) {
          EXPECT_EQ(out[0], u[0]);
        }
      }
    }
  }
}

TEST(LagChain, PolynomialResponsesMatchClosedForms) {
  const double tau = 0.003, h = 0.001;
  const LagChain one({tau});
  const std::vector<double> step = one.polynomialResponse(0, h, 10);
  const std::vector<double> ramp = one.polynomialResponse(1, h, 10);
  const std::vector<double> parabola = one.polynomialResponse(2, h, 10);
  for (int i = 0; i < 10; ++i) {
    const double t = i * h;
    const double e = std::exp(-t / tau);
    EXPECT_NEAR(step[i], 1.0 - e, 1e-14);
    EXPECT_NEAR(ramp[i], t - tau * (1.0 - e), 1e-14);
    EXPECT_NEAR(parabola[i], t * t / 2.0 - tau * t + tau * tau * (1.0 - e), 1e-14);
  }
  // Two equal lags: the ramp response is t − 2τ + (t + 2τ)·e^{−t/τ}.
  const std::vector<double> twice = LagChain({tau, tau}).polynomialResponse(1, h, 10);
  for (int i = 0; i < 10; ++i) {
    const double t = i * h;
    EXPECT_NEAR(twice[i], t - 2.0 * tau + (t + 2.0 * tau) * std::exp(-t / tau), 1e-14);
  }
  // No lags: the input itself.
  EXPECT_NEAR(LagChain({}).polynomialResponse(2, h, 5)[4], 0.5 * 16.0 * h * h, 1e-18);
}

}  // namespace
}  // namespace rapid::ident
