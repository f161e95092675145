#pragma once
// First-order lags in series, H(s) = Π 1/(1 + τ_i·s), as the bench applies them to its signals:
// the armature's electrical time constant τ_e = L/r between the average voltage and the current
// (L·di/dt + r·i = V − k·ω, eq. 2.4), and the current sensor's RC filter τ_f after it. Exact
// where the input is piecewise constant (the held duty) or polynomial (the kink shapes of
// ident/motor_fit_stages.h), so the identification can model the lags without truncation error.

#include <span>
#include <vector>

#include <Eigen/Dense>

namespace rapid::ident {

class LagChain {
 public:
  /// Time constants in seconds; zeros are identities and dropped. Throws std::invalid_argument
  /// for a negative or non-finite time constant.
  explicit LagChain(std::vector<double> taus_s);

  [[nodiscard]] const std::vector<double>& taus() const { return taus_; }

  /// T_n of the expansion H(s) = Σ_n (−s)ⁿ·T_n (T_0 = 1, T_1 = Στ, T_2 = Σ_{i≤j} τ_i·τ_j, …,
  /// the complete homogeneous symmetric polynomials), so that for a smooth input
  /// (H·x)(t) = x − T_1·x' + T_2·x'' − T_3·x''' + …. n in [0, 3].
  [[nodiscard]] double moment(int n) const;

  /// The staircase u (u[j] held on [t_j, t_j + h)) through the lags (at most 4), sampled: out[k] =
  /// (H·u)(t_k) for k ≥ 1, starting at t_0 in the steady state of u[0] (out[0] = u[0]).
  /// `first_mean`, if not empty, receives the mean of the first lag's output over each interval
  /// [t_j, t_j + h) (first_mean[j], the last entry NaN). NaN inputs propagate forward until a
  /// finite input restarts the chain at its steady state. Spans must have u's size.
  void staircase(std::span<const double> u, double h_s, std::span<double> out,
                 std::span<double> first_mean = {}) const;

  /// The response at t = steps[i]·h of the lags at rest to the input tᵖ/p! switched on at t = 0
  /// (p = 1: unit ramp, p = 2: its integral), for i = 0 … count − 1. p in [0, 3].
  [[nodiscard]] std::vector<double> polynomialResponse(int power, double h_s, int count) const;

 private:
  std::vector<double> taus_;
};

}  // namespace rapid::ident
