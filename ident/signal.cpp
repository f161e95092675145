#include "ident/signal.h"

#include "base/check.h"
#include "base/numeric.h"
#include "ident/simd_clones.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>

namespace rapid::ident {
namespace {
using base::kNaN;

void requireSameSize(std::span<const double> in, std::span<double> out, const char* what) {
  if (in.size() != out.size()) {
    throw std::invalid_argument(std::string(what) + ": output has " + std::to_string(out.size()) +
                                " entries, expected " + std::to_string(in.size()));
  }
}
}  // namespace

namespace {

/// out[k] = scale·Σ_j c_j·in[k−2+j] for the five-tap stencil `c`; NaN where it leaves the signal.
/// Compiled for baseline x86-64 and AVX2 (ident/simd_clones.h): the same operations either way.
RAPID_SIMD_CLONES void fiveTap(std::span<const double> in, std::span<double> out,
                               const double (&c)[5], double scale, const char* what) {
  requireSameSize(in, out, what);
  const std::size_t n = in.size();
  // Edges outside the loop so that it vectorises.
  for (std::size_t k = 0; k < std::min<std::size_t>(2, n); ++k) {
    out[k] = kNaN;
    out[n - 1 - k] = kNaN;
  }
  const double* x = in.data();
  double* y = out.data();
  for (std::size_t k = 2; k + 2 < n; ++k) {
    y[k] = (c[0] * x[k - 2] + c[1] * x[k - 1] + c[2] * x[k] + c[3] * x[k + 1] + c[4] * x[k + 2]) *
           scale;
  }
}

double inverse12h(double h_s, const char* what) {
  if (!(h_s > 0.0)) throw std::invalid_argument(std::string(what) + ": h must be > 0");
  return 1.0 / (12.0 * h_s);
}

}  // namespace

void fivePointDerivative(std::span<const double> in, double h_s, std::span<double> out) {
  static constexpr double kEq42[5] = {-1.0, -4.0, 0.0, 4.0, 1.0};  // eq. 4.2
  fiveTap(in, out, kEq42, inverse12h(h_s, "fivePointDerivative"), "fivePointDerivative");
}

void fourthOrderDerivative(std::span<const double> in, double h_s, std::span<double> out) {
  static constexpr double kClassical[5] = {1.0, -8.0, 0.0, 8.0, -1.0};
  fiveTap(in, out, kClassical, inverse12h(h_s, "fourthOrderDerivative"), "fourthOrderDerivative");
}

void fivePointCompanion(std::span<const double> in, std::span<double> out) {
  static constexpr double kTwiceSmoothed[5] = {1.0, 8.0, 18.0, 8.0, 1.0};  // (1/6, 2/3, 1/6)²
  fiveTap(in, out, kTwiceSmoothed, 1.0 / 36.0, "fivePointCompanion");
}

std::vector<double> gaussianKernel(int width, double sigma) {
  base::requireThat(width >= 1 && width % 2 == 1, "gaussianKernel width", width,
                    "an odd number >= 1");
  base::require("gaussianKernel sigma", sigma, base::Range::positive());
  const int half = width / 2;
  std::vector<double> kernel(static_cast<std::size_t>(width));
  double sum = 0.0;
  for (int j = -half; j <= half; ++j) {
    const double w = std::exp(-0.5 * (j * j) / (sigma * sigma));
    kernel[static_cast<std::size_t>(j + half)] = w;
    sum += w;
  }
  for (double& w : kernel) w /= sum;
  return kernel;
}

RAPID_SIMD_CLONES void smoothCentered(std::span<const double> in, std::span<const double> kernel,
                                      std::span<double> out) {
  requireSameSize(in, out, "smoothCentered");
  if (kernel.empty() || kernel.size() % 2 == 0) {
    throw std::invalid_argument("smoothCentered: kernel size must be odd");
  }
  const std::size_t n = in.size();
  const std::size_t half = kernel.size() / 2;
  if (n <= 2 * half) {
    std::fill(out.begin(), out.end(), kNaN);
    return;
  }
  // Tap-major loop: the inner loop runs over independent outputs, so it vectorises (a per-output
  // dot product is a serial dependency chain and runs ~10x slower). NaN inputs still propagate.
  const std::size_t m = n - 2 * half;
  double* o = out.data() + half;
  std::fill(o, o + m, 0.0);
  for (std::size_t j = 0; j < kernel.size(); ++j) {
    const double w = kernel[j];
    const double* x = in.data() + j;
    for (std::size_t k = 0; k < m; ++k) o[k] += w * x[k];
  }
  std::fill(out.begin(), out.begin() + static_cast<std::ptrdiff_t>(half), kNaN);
  std::fill(out.end() - static_cast<std::ptrdiff_t>(half), out.end(), kNaN);
}

}  // namespace rapid::ident
