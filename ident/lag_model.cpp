#include "ident/lag_model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include <unsupported/Eigen/MatrixFunctions>

#include "base/check.h"

namespace rapid::ident {
namespace {
constexpr int kMaxLags = 4;
}  // namespace

LagChain::LagChain(std::vector<double> taus_s) {
  for (double tau : taus_s) {
    base::require("LagChain time constant (s)", tau, base::Range::nonNegative());
    if (tau > 0.0) taus_.push_back(tau);
  }
}

double LagChain::moment(int n) const {
  if (n < 0 || n > 3) throw std::invalid_argument("LagChain::moment: n must be in [0, 3]");
  // Complete homogeneous symmetric polynomials, one variable at a time: h'_m = Σ_j τʲ·h_{m−j}.
  double h[4] = {1.0, 0.0, 0.0, 0.0};
  for (double tau : taus_) {
    for (int m = 3; m >= 1; --m) {
      double sum = 0.0, power = 1.0;
      for (int j = 0; j <= m; ++j) {
        sum += power * h[m - j];
        power *= tau;
      }
      h[m] = sum;
    }
  }
  return h[n];
}

namespace {

/// The chain's state matrix: x_1' = (u − x_1)/τ_1, x_i' = (x_{i−1} − x_i)/τ_i, input column
/// separate.
void chainMatrices(const std::vector<double>& taus, Eigen::MatrixXd& a, Eigen::VectorXd& b) {
  const auto n = static_cast<Eigen::Index>(taus.size());
  a = Eigen::MatrixXd::Zero(n, n);
  b = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const double rate = 1.0 / taus[static_cast<std::size_t>(i)];
    a(i, i) = -rate;
    if (i == 0) {
      b(0) = rate;
    } else {
      a(i, i - 1) = rate;
    }
  }
}

/// The coefficients of one or two lags' zero-order-hold recursion (LagChain::staircase).
struct Recursion {
  double p00, g0, p10, p11, g1;  ///< Φ and Γ of expm([[A, B], [0, 0]]·h)
  double mean_factor;            ///< the first lag's interval mean, from x_1(t_j)
};

/// The end of the run of finite entries of u starting at `from` (the first index ≥ from whose
/// entry is not finite, or `to`). Eight entries at a time by a probe that vectorises: x − x is 0
/// for a finite x and NaN for ±∞ and NaN, so a block's sum of them is NaN exactly when an entry
/// is not finite; that block is then searched entry by entry.
std::size_t finiteRunEnd(const double* u, std::size_t from, std::size_t to) {
  using Quad = double __attribute__((vector_size(4 * sizeof(double))));
  std::size_t k = from;
  for (; k + 8 <= to; k += 8) {
    Quad q0, q1;
    std::memcpy(&q0, u + k, sizeof q0);
    std::memcpy(&q1, u + k + 4, sizeof q1);
    const Quad probe = (q0 - q0) + (q1 - q1);
    const double sum = (probe[0] + probe[1]) + (probe[2] + probe[3]);
    if (sum != sum) break;
  }
  while (k < to && std::isfinite(u[k])) ++k;
  return k;
}

/// LagChain::staircase's loop for `kLags` = 1 or 2 lags, with (`kMean`) or without the first
/// lag's interval means: the state in scalars and the options resolved at compile time (the
/// general loop, with both tested in every sample, took about 30 instructions a sample). The
/// inputs are taken run by run of finite entries (finiteRunEnd), so that the recursion's loop
/// tests nothing but its count: the same operations in the same order as sample by sample.
template <int kLags, bool kMean>
[[gnu::noinline]] void staircaseRecursion(const Recursion& r, std::span<const double> u,
                                          std::span<double> out, std::span<double> first_mean) {
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  const std::size_t count = u.size();
  // Raw pointers, so that the stores do not make the compiler reload the spans.
  const double* in = u.data();
  double* __restrict y = out.data();
  double* __restrict mean = first_mean.data();
  const double p00 = r.p00, g0 = r.g0, p10 = r.p10, p11 = r.p11, g1 = r.g1;
  const double mean_factor = r.mean_factor;
  double x0 = in[0], x1 = in[0];
  bool running = std::isfinite(in[0]);
  y[0] = running ? in[0] : kNaN;
  const std::size_t intervals = count - 1;  // inputs j < count − 1 drive the recursion
  std::size_t j = 0;
  while (j < intervals) {
    const std::size_t end = finiteRunEnd(in, j, intervals);
    if (end > j && !running) {
      x0 = x1 = in[j];  // restart in the steady state of the first finite input
      running = true;
    }
#pragma GCC unroll 4
    for (; j < end; ++j) {
      const double input = in[j];
      if constexpr (kMean) mean[j] = input + (x0 - input) * mean_factor;
      if constexpr (kLags == 1) {
        x0 = p00 * x0 + g0 * input;
        y[j + 1] = x0;
      } else {
        const double previous = x0;
        x0 = p00 * previous + g0 * input;
        x1 = p10 * previous + p11 * x1 + g1 * input;
        y[j + 1] = x1;
      }
    }
    if (j < intervals) {  // in[j] is not finite
      running = false;
      y[j + 1] = kNaN;
      if constexpr (kMean) mean[j] = kNaN;
      ++j;
    }
  }
  if constexpr (kMean) mean[count - 1] = kNaN;
}

}  // namespace

void LagChain::staircase(std::span<const double> u, double h_s, std::span<double> out,
                         std::span<double> first_mean) const {
  const std::size_t count = u.size();
  if (out.size() != count || (!first_mean.empty() && first_mean.size() != count)) {
    throw std::invalid_argument("LagChain::staircase: spans differ in size");
  }
  if (!(h_s > 0.0)) throw std::invalid_argument("LagChain::staircase: h must be > 0");
  if (taus_.size() > static_cast<std::size_t>(kMaxLags)) {
    throw std::invalid_argument("LagChain::staircase: more than " + std::to_string(kMaxLags) +
                                " lags");
  }
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  if (count == 0) return;
  if (taus_.empty()) {
    out[0] = u[0];
    for (std::size_t k = 1; k < count; ++k) out[k] = u[k - 1];
    if (!first_mean.empty()) {
      std::copy(u.begin(), u.end(), first_mean.begin());
      first_mean[count - 1] = kNaN;
    }
    return;
  }
  // Exact zero-order hold over one interval: expm([[A, B], [0, 0]]·h).
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  chainMatrices(taus_, a, b);
  const Eigen::Index n = a.rows();
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n + 1, n + 1);
  m.topLeftCorner(n, n) = a * h_s;
  m.topRightCorner(n, 1) = b * h_s;
  const Eigen::MatrixXd e = m.exp();
  // At most a few lags: fixed-capacity storage, so the per-sample recursion allocates nothing.
  using Small = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxLags, kMaxLags>;
  using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxLags, 1>;
  const Small phi = e.topLeftCorner(n, n);
  const SmallVec gamma = e.topRightCorner(n, 1);
  // Mean of the first lag over an interval from x_1(t_j): u + (x_1 − u)·(τ/h)·(1 − e^{−h/τ}).
  const double x = h_s / taus_.front();
  const double mean_factor = -std::expm1(-x) / x;

  // One or two lags (the armature and the sensor) in scalar code; more through the matrices.
  if (n <= 2) {
    const Recursion r{phi(0, 0),
                      gamma(0),
                      n > 1 ? phi(1, 0) : 0.0,
                      n > 1 ? phi(1, 1) : 0.0,
                      n > 1 ? gamma(1) : 0.0,
                      mean_factor};
    if (n == 1) {
      if (first_mean.empty()) {
        staircaseRecursion<1, false>(r, u, out, first_mean);
      } else {
        staircaseRecursion<1, true>(r, u, out, first_mean);
      }
    } else if (first_mean.empty()) {
      staircaseRecursion<2, false>(r, u, out, first_mean);
    } else {
      staircaseRecursion<2, true>(r, u, out, first_mean);
    }
    return;
  }
  SmallVec state = SmallVec::Constant(n, u[0]);
  SmallVec next(n);
  bool running = std::isfinite(u[0]);
  out[0] = running ? u[0] : kNaN;
  for (std::size_t j = 0; j + 1 < count; ++j) {
    const double input = u[j];
    if (!std::isfinite(input)) {
      running = false;
      out[j + 1] = kNaN;
      if (!first_mean.empty()) first_mean[j] = kNaN;
      continue;
    }
    if (!running) {
      state.setConstant(input);  // restart in the steady state of the first finite input
      running = true;
    }
    if (!first_mean.empty()) first_mean[j] = input + (state(0) - input) * mean_factor;
    next.noalias() = phi * state;
    state = next + gamma * input;
    out[j + 1] = state(n - 1);
  }
  if (!first_mean.empty()) first_mean[count - 1] = kNaN;
}

std::vector<double> LagChain::polynomialResponse(int power, double h_s, int count) const {
  if (power < 0 || power > 3) {
    throw std::invalid_argument("LagChain::polynomialResponse: power must be in [0, 3]");
  }
  if (!(h_s > 0.0) || count < 0) {
    throw std::invalid_argument("LagChain::polynomialResponse: expected h > 0 and count >= 0");
  }
  // Generator states g_0 = 1, g_i' = g_{i−1} (so g_p = tᵖ/p!), driving the chain.
  Eigen::MatrixXd a;
  Eigen::VectorXd b;
  chainMatrices(taus_, a, b);
  const Eigen::Index lags = a.rows();
  const Eigen::Index gens = power + 1;
  const Eigen::Index dim = gens + lags;
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(dim, dim);
  for (Eigen::Index i = 1; i < gens; ++i) m(i, i - 1) = 1.0;
  if (lags > 0) {
    m.bottomRightCorner(lags, lags) = a;
    m.block(gens, gens - 1, lags, 1) = b;
  }
  const Eigen::MatrixXd phi = (m * h_s).exp();
  Eigen::VectorXd z = Eigen::VectorXd::Unit(dim, 0);
  std::vector<double> response(static_cast<std::size_t>(count));
  for (int i = 0; i < count; ++i) {
    response[static_cast<std::size_t>(i)] = z(dim - 1);
    z = phi * z;
  }
  return response;
}

}  // namespace rapid::ident
