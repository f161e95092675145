// Stencils and smoothing against analytic truth (section 4.2.2, eq. 4.2).
#include "ident/signal.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace rapid::ident {
namespace {

std::vector<double> sampled(std::size_t n, double h, double (*f)(double)) {
  std::vector<double> out(n);
  for (std::size_t k = 0; k < n; ++k) out[k] = f(static_cast<double>(k) * h);
  return out;
}

TEST(FivePointDerivative, ExactForQuadratics) {
  const double h = 0.01;
  const auto theta = sampled(50, h, [](double t) { return 1.5 - 2.0 * t + 7.0 * t * t; });
  std::vector<double> w(theta.size());
  fivePointDerivative(theta, h, w);
  for (std::size_t k = 2; k + 2 < w.size(); ++k) {
    const double t = static_cast<double>(k) * h;
    EXPECT_NEAR(w[k], -2.0 + 14.0 * t, 1e-10) << k;
  }
}

TEST(FivePointDerivative, IsTheSmoothingStencilNotTheClassicalFourthOrderOne) {
  // For θ = t³ at t = 0 the true derivative is 0. Eq. 4.2 gives
  // (8h³ + 4h³ + 4h³ + 8h³)/12h = 2h²; the classical (1, −8, 8, −1)/12h stencil gives 0.
  const double h = 0.01;
  const std::vector<double> theta{-8 * h * h * h, -h * h * h, 0.0, h * h * h, 8 * h * h * h};
  std::vector<double> w(5), w4(5);
  fivePointDerivative(theta, h, w);
  fourthOrderDerivative(theta, h, w4);
  EXPECT_NEAR(w[2], 2.0 * h * h, 1e-15);
  EXPECT_NEAR(w4[2], 0.0, 1e-15);
}

TEST(FivePointDerivative, FrequencyResponseIsThatOfASmoothedCentralDifference) {
  // Response of eq. 4.2 to sin(Ωt): (8 sin x + 2 sin 2x)/(12h) with x = Ωh, i.e. Ω(1 − x²/3 + …).
  const double h = 0.01;
  const double omega = 2.0 * std::numbers::pi * 7.0;  // 7 Hz at 100 Hz
  std::vector<double> theta(400);
  for (std::size_t k = 0; k < theta.size(); ++k) theta[k] = std::sin(omega * k * h);
  std::vector<double> w(theta.size());
  fivePointDerivative(theta, h, w);
  const double x = omega * h;
  const double gain = (8.0 * std::sin(x) + 2.0 * std::sin(2.0 * x)) / (12.0 * h);
  for (std::size_t k = 2; k + 2 < w.size(); ++k) {
    EXPECT_NEAR(w[k], gain * std::cos(omega * k * h), 1e-9);
  }
  EXPECT_LT(gain, omega * (1.0 - x * x / 3.0) + omega * std::pow(x, 4));
  EXPECT_GT(gain, omega * (1.0 - x * x / 3.0) - omega * std::pow(x, 4));
}

TEST(FivePointDerivative, EdgesAreNaN) {
  std::vector<double> theta(6, 1.0), w(6);
  fivePointDerivative(theta, 0.01, w);
  EXPECT_TRUE(std::isnan(w[0]) && std::isnan(w[1]) && std::isnan(w[4]) && std::isnan(w[5]));
  EXPECT_NEAR(w[2], 0.0, 1e-12);
}

TEST(FourthOrderDerivative, ExactForQuartics) {
  const double h = 0.02;
  const auto theta = sampled(30, h, [](double t) { return t * t * t * t - 3 * t * t * t + t; });
  std::vector<double> w(theta.size());
  fourthOrderDerivative(theta, h, w);
  for (std::size_t k = 2; k + 2 < w.size(); ++k) {
    const double t = static_cast<double>(k) * h;
    EXPECT_NEAR(w[k], 4 * t * t * t - 9 * t * t + 1, 1e-9) << k;
  }
}

TEST(FivePointCompanion, MatchesTheStencilSmoothingToSecondOrder) {
  // (1, 8, 18, 8, 1)/36 has response (2/3 + cos(x)/3)² = 1 − x²/3 + O(x⁴), like eq. 4.2's gain.
  const double h = 0.01, omega = 2.0 * std::numbers::pi * 3.0;
  std::vector<double> y(200), out(200);
  for (std::size_t k = 0; k < y.size(); ++k) y[k] = std::cos(omega * k * h);
  fivePointCompanion(y, out);
  const double x = omega * h;
  const double gain = std::pow(2.0 / 3.0 + std::cos(x) / 3.0, 2);
  for (std::size_t k = 2; k + 2 < y.size(); ++k) EXPECT_NEAR(out[k], gain * y[k], 1e-12);
  EXPECT_NEAR(gain, 1.0 - x * x / 3.0, std::pow(x, 4));
}

TEST(GaussianKernel, NormalisedAndSymmetric) {
  const auto g = gaussianKernel(21, 3.5);
  ASSERT_EQ(g.size(), 21u);
  double sum = 0.0;
  for (double w : g) sum += w;
  EXPECT_NEAR(sum, 1.0, 1e-14);
  for (std::size_t j = 0; j < 10; ++j) EXPECT_DOUBLE_EQ(g[j], g[20 - j]);
  EXPECT_GT(g[10], g[9]);
  EXPECT_THROW(gaussianKernel(20, 3.5), std::invalid_argument);
  EXPECT_THROW(gaussianKernel(21, 0.0), std::invalid_argument);
}

TEST(SmoothCentered, PreservesConstantsAndRampsWithoutPhaseDelay) {
  const auto g = gaussianKernel(21, 3.5);
  std::vector<double> ramp(100), out(100);
  for (std::size_t k = 0; k < ramp.size(); ++k) ramp[k] = 4.0 + 0.3 * static_cast<double>(k);
  smoothCentered(ramp, g, out);
  for (std::size_t k = 10; k + 10 < ramp.size(); ++k) EXPECT_NEAR(out[k], ramp[k], 1e-12);
  for (std::size_t k = 0; k < 10; ++k) {
    EXPECT_TRUE(std::isnan(out[k]));
    EXPECT_TRUE(std::isnan(out[99 - k]));
  }
}

TEST(SmoothCentered, ANaNInTheWindowMakesTheOutputNaN) {
  const auto g = gaussianKernel(5, 1.0);
  std::vector<double> y(20, 1.0), out(20);
  y[10] = std::nan("");
  smoothCentered(y, g, out);
  for (std::size_t k = 8; k <= 12; ++k) EXPECT_TRUE(std::isnan(out[k])) << k;
  EXPECT_NEAR(out[7], 1.0, 1e-15);
  EXPECT_NEAR(out[13], 1.0, 1e-15);
}

}  // namespace
}  // namespace rapid::ident
