#include "ident/signal.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>

namespace rapid::ident {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

void requireSameSize(std::span<const double> in, std::span<double> out, const char* what) {
  if (in.size() != out.size()) {
    throw std::invalid_argument(std::string(what) + ": output has " + std::to_string(out.size()) +
                                " entries, expected " + std::to_string(in.size()));
  }
}
}  // namespace

void fivePointDerivative(std::span<const double> in, double h_s, std::span<double> out) {
  requireSameSize(in, out, "fivePointDerivative");
  if (!(h_s > 0.0)) throw std::invalid_argument("fivePointDerivative: h must be > 0");
  const std::size_t n = in.size();
  const double scale = 1.0 / (12.0 * h_s);
  for (std::size_t k = 0; k < n; ++k) {
    if (k < 2 || k + 2 >= n) {
      out[k] = kNaN;
      continue;
    }
    out[k] = (-in[k - 2] - 4.0 * in[k - 1] + 4.0 * in[k + 1] + in[k + 2]) * scale;
  }
}

void fourthOrderDerivative(std::span<const double> in, double h_s, std::span<double> out) {
  requireSameSize(in, out, "fourthOrderDerivative");
  if (!(h_s > 0.0)) throw std::invalid_argument("fourthOrderDerivative: h must be > 0");
  const std::size_t n = in.size();
  const double scale = 1.0 / (12.0 * h_s);
  for (std::size_t k = 0; k < n; ++k) {
    if (k < 2 || k + 2 >= n) {
      out[k] = kNaN;
      continue;
    }
    out[k] = (in[k - 2] - 8.0 * in[k - 1] + 8.0 * in[k + 1] - in[k + 2]) * scale;
  }
}

void fivePointCompanion(std::span<const double> in, std::span<double> out) {
  requireSameSize(in, out, "fivePointCompanion");
  const std::size_t n = in.size();
  for (std::size_t k = 0; k < n; ++k) {
    if (k < 2 || k + 2 >= n) {
      out[k] = kNaN;
      continue;
    }
    out[k] = (in[k - 2] + 8.0 * in[k - 1] + 18.0 * in[k] + 8.0 * in[k + 1] + in[k + 2]) / 36.0;
  }
}

std::vector<double> gaussianKernel(int width, double sigma) {
  if (width < 1 || width % 2 == 0) {
    throw std::invalid_argument("gaussianKernel: width = " + std::to_string(width) +
                                ": expected an odd number >= 1");
  }
  if (!(sigma > 0.0) || !std::isfinite(sigma)) {
    throw std::invalid_argument("gaussianKernel: sigma = " + std::to_string(sigma) +
                                ": expected a finite number > 0");
  }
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

void smoothCentered(std::span<const double> in, std::span<const double> kernel,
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
