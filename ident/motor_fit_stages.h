#pragma once
// The stages of identifyMotor (ident/motor_fit.h), each a function of its own so that it can be
// tested alone. identifyMotor is their composition:
//   1. computeSignals               angle, speeds, acceleration, motion flags, gap exclusions
//   2. computeRegressorCorrections  duty steps, duty-step kink errors, RC-lag read speeds
//   3. voltageBalance, torqueBalance  each balance's smoothed components at its usable rows,
//                                     reduced to a triangular factor
//   4. StackedSystem, solveAndRefine  assembly of eq. 4.3 for given κ, ρ and weights; pre-fits,
//                                     weighting, stacked solve and refinement passes
//   5. makeReport                   covariance inflation, estimates, refusals, metrics
// The stages communicate through FitWorkspace::Buffers (per-sample signals) and the small
// structs below. Not part of the stable interface: use identifyMotor.

#include <cstddef>
#include <span>
#include <vector>

#include <Eigen/Dense>

#include "ident/least_squares.h"
#include "ident/motor_fit.h"

namespace rapid::ident {

/// Every per-sample buffer of identifyMotor, kept between calls so that identifying a lot of
/// trials allocates nothing once the largest trial has been seen (docs/benchmarks.md,
/// "Identification": fresh heap pages per trial cost more than the arithmetic).
struct FitWorkspace::Buffers {
  using Vec = std::vector<double>;
  Vec theta, omega5, smoothed_omega5, alpha;
  Vec omega_point;                  // speed at the sample instants used in the regressors
  std::vector<signed char> motion;  // sgn ω5 where |ω5| ≥ threshold, else 0
  Vec dv, kink_e, w_read0, w_read1;
  Vec v, i;                      // voltage balance components before smoothing
  Vec i0, i1, i2, a0, a1, b, s;  // torque balance components before smoothing
  std::vector<signed char> torque_motion;
  Vec scratch;
  // smoothAtUsableRows
  std::vector<std::size_t> nan_prefix, bad_prefix, volt_rows, torque_rows;
  std::vector<unsigned char> has_nan;
  Vec interleaved, components;
};

namespace stages {

/// Fewer moving rows than this cannot support five parameters with useful standard errors.
inline constexpr std::size_t kMinRowsPerEquation = 50;
/// Column-scaled condition number above which the excitation is judged insufficient. A section-4.5
/// sweep gives about 3; a constant-speed run about 3e4 and a slow square wave about 1e4, both with
/// meaningless J_S, b, c_S (measured with the bench model; see docs/identification.md).
inline constexpr double kMaxConditionNumber = 1e3;

/// Unknown layout: r, k, J_S, b, c_S, [offset]; k is absent when given.
struct Layout {
  bool k_given = false;
  bool offset = false;
  int r = 0, k = -1, js = 1, b = 2, cs = 3, off = -1, count = 4;
  static Layout make(bool k_given, bool offset);
};

// --- 1. Signals ---------------------------------------------------------------------------------

struct Signals {
  double h_s = 0.0;            ///< sample period
  double tau_s = 0.0;          ///< current-sensor RC time constant (0 when not compensated)
  double rad_per_count = 0.0;  ///< encoder resolution (quadrature, 4 per CPR line)
  std::vector<double> kernel;  ///< the Gaussian smoothing window (section 4.2.2)
  std::size_t still = 0;       ///< samples not moving (before the gap exclusions)
};

/// Fills ws.theta (rad), ws.omega5 (eq. 4.2), ws.smoothed_omega5, ws.alpha (dω/dt by eq. 4.2 on
/// the smoothed ω5), ws.omega_point (4th-order stencil with `point_speed`, else ω5) and
/// ws.motion (sgn ω5 where |ω5| reaches the speed threshold, else 0; zero on both sides of a time
/// step more than half a period off the nominal). `in` must be consistent (identifyMotor checks).
Signals computeSignals(const FitInput& in, const FitOptions& options, const Corrections& fix,
                       FitWorkspace::Buffers& ws);

// --- 2. Regressor corrections -------------------------------------------------------------------

/// Whether the duty-step kink correction is in force (it needs point speeds).
[[nodiscard]] bool correctsKinks(const Corrections& fix);

/// Fills the per-sample corrections, all linear in κ = k/(J_S·r):
///   ws.dv      ΔV̄_m = V̄_m − V̄_{m−1}, the voltage step at t_m (0 without kinks)
///   ws.kink_e  E_k = (h/24)·(4ΔV̄_k − ΔV̄_{k−1} − ΔV̄_{k+1}), the stencil's misreading of the kinks
///              per unit κ (0 without kinks)
///   ws.w_read0, ws.w_read1  the speed the current sample balances (RC lag τ), ω_read = w_read0 +
///              κ·w_read1 = ω_point − τ·α + κ·(τ·ΔV̄/2 − E)
void computeRegressorCorrections(const FitInput& in, const Signals& sig, const Corrections& fix,
                                 FitWorkspace::Buffers& ws);

// --- 3. Balances --------------------------------------------------------------------------------

/// One balance as smoothed components over its usable rows, reduced to their triangular factor
/// `r` (orthogonalReduction):
///   voltage [V, I, W0, W1]:  rhs = V,  col_r = I,  col_k = W0 + κ·W1
///   torque  [I0, I1, I2, A0, A1, B, S, (1)]:  rhs = 0,  col_k = −(I0 + ρ·I1 + ρκ·I2),
///           col_J = A0 + κ·A1,  col_b = B,  col_c = S,  col_offset = −1
struct BalanceComponents {
  std::size_t eligible = 0;  ///< rows passing every exclusion, before the row stride
  std::size_t rows = 0;      ///< rows used (after the row stride)
  Eigen::MatrixXd r;
};
enum VoltageComponent : Eigen::Index { kV, kI, kW0, kW1 };
enum TorqueComponent : Eigen::Index { kI0, kI1, kI2, kA0, kA1, kB, kS, kOne };

/// The row stride in force: options.row_stride on smoothed balances, 1 on unsmoothed ones.
[[nodiscard]] std::size_t balanceRowStride(const FitOptions& options, const Corrections& fix);

/// Voltage balance V̄ = r·i + k·ω (eq. 2.7) on the sample grid. Throws IdentificationRefused when
/// too few samples are usable.
BalanceComponents voltageBalance(const FitInput& in, const Signals& sig, const FitOptions& options,
                                 const Corrections& fix, FitWorkspace::Buffers& ws);

/// Torque balance J_S·dω/dt = k·i − b·ω − c_S·sgn ω (eq. 2.10), written as the row of eq. 4.3
/// 0 = −k·i + J_S·dω/dt + b·ω + c_S·sgn ω (− τ_offset); with `interval_current` integrated over
/// each hold interval. Throws IdentificationRefused when too few samples are usable.
BalanceComponents torqueBalance(const FitInput& in, const Signals& sig, const FitOptions& options,
                                const Corrections& fix, FitWorkspace::Buffers& ws);

// --- 4. Assembly and refinement -----------------------------------------------------------------

struct Rows {
  Eigen::MatrixXd a;
  Eigen::VectorXd rhs;
};

/// The stacked system A·x = b (eq. 4.3) of the two reduced balances. Every regressor and
/// right-hand side is a linear combination of a balance's components, with κ, ρ and the weights
/// as coefficients, so every solve (pre-fits, weighting, refinement passes, metrics) runs on the
/// triangular factors, with exactly the solution, residual sum of squares, covariance and
/// condition number of the full stacked system.
class StackedSystem {
 public:
  /// `k_known` is used when `layout.k_given`. The balances must outlive the system.
  StackedSystem(const BalanceComponents& voltage, const BalanceComponents& torque,
                const Layout& layout, double k_known);
  [[nodiscard]] Rows voltageRows(double kappa, double weight) const;
  [[nodiscard]] Rows torqueRows(double kappa, double rho, double weight) const;
  [[nodiscard]] const Layout& layout() const { return lay_; }
  [[nodiscard]] double kKnown() const { return k_known_; }
  [[nodiscard]] Eigen::Index voltageObservations() const { return m_volt_; }
  [[nodiscard]] Eigen::Index torqueObservations() const { return m_tq_; }

 private:
  const Eigen::MatrixXd& volt_r_;
  const Eigen::MatrixXd& tq_r_;
  Layout lay_;
  double k_known_;
  Eigen::Index m_volt_, m_tq_;
};

struct StackedSolution {
  LeastSquaresResult fit;
  double kappa = 0.0;  ///< κ = k/(J_S·r) of the last pass (0 without kinks)
  double rho = 0.0;    ///< ρ = k/r of the last pass (0 without the interval balance)
  double weight_v = 1.0, weight_t = 1.0;
};

/// Pre-fit of the voltage balance alone (k, r, hence ρ, and its residual scale), the torque
/// residual scale with that k held (weights 1/scale with `weight_balances`), the weighted stacked
/// solve, and two refinement passes with the stacked ρ = k/r and κ = k/(J_S·r).
StackedSolution solveAndRefine(const StackedSystem& system, const Corrections& fix);

// --- 5. Report ----------------------------------------------------------------------------------

/// The factor by which smoothing every row with `kernel` (normalised) and keeping every
/// `stride`-th row inflates the variance of the estimates over the i.i.d. formula, for slowly
/// varying regressors: Σ_{l ≡ 0 mod stride} (g⋆g)(l) / Σg² (1/Σg² at stride 1).
[[nodiscard]] double smoothingVarianceInflation(std::span<const double> kernel, std::size_t stride);

/// The report of a solved system: estimates with standard errors (inflated for the smoothing),
/// row counts, and the metrics in physical units. Throws IdentificationRefused for an
/// ill-conditioned system, a negative k or a non-positive r.
FitReport makeReport(const StackedSystem& system, StackedSolution solution, const Signals& sig,
                     std::size_t n_total, const FitOptions& options, const Corrections& fix,
                     const BalanceComponents& voltage, const BalanceComponents& torque);

}  // namespace stages
}  // namespace rapid::ident
