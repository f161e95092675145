#pragma once
// The stages of identifyMotor (ident/motor_fit.h), each a function of its own so that it can be
// tested alone. identifyMotor is their composition:
//   1. computeSignals             angle, speeds, acceleration, motion flags, gap exclusions, the
//                                 lags in force (sensor RC, electrical L/r)
//   2. computeRegressorSignals    what the current sample and the interval-mean current answer
//                                 to: the held voltage through the lags, the speed through the
//                                 lags, and the duty-step kinks (per unit κ)
//   3. voltageBalance, torqueBalance  each balance's smoothed components at its usable rows,
//                                     reduced to a triangular factor
//   4. StackedSystem, solveAndRefine  assembly of eq. 4.3 for given κ, ρ, 1/r and weights;
//                                     pre-fits, weighting, stacked solve and refinement passes
//   5. makeReport                 covariance (inflated for the smoothing, mapped to r, k, J_S, b,
//                                 c_S), refusals, metrics
// The stages communicate through FitWorkspace::Buffers (per-sample signals) and the small
// structs below. Not part of the stable interface: use identifyMotor.
//
// The model between samples (docs/identification.md, "What a sample answers to"). Within hold
// interval j = [t_j, t_{j+1}) the duty is held, V̄_j = duty_j·supply_{j+1}. The armature obeys
// τ_e·i' + i = (V − k·ω)/r (τ_e = L/r), the current sensor τ_f·y' + y = i, so the sample
// y_k = (H·(V − k·ω))(t_k)/r with H = 1/((1 + τ_e·s)(1 + τ_f·s)):
//   voltage balance   P_k = r·y_k + k·W_k,    P_k = (H·V̄)(t_k) exactly (lagged staircase),
//                                             W_k = (H·ω)(t_k)
//   torque balance    J_S·(ω_{j+1} − ω_j)/h = k·ī_j − b·ω̄_j − c_S·sgn ω̄_j (eq. 2.10 integrated
//                     over the interval), ī_j = y_{j+1} + (Q_j − P_{j+1})/r + ρ·(W_{j+1} − M_j)
// with Q_j the interval mean of the voltage through the electrical lag, M_j that of the speed,
// ρ = k/r. Speeds through the lags use the Taylor expansion of H on the smooth part of ω (4th-
// order stencils on θ) plus the exact response of H to the kinks each duty step puts in ω
// (acceleration step κ·ΔV̄_m, κ = k/(J_S·r), rising with τ_e).

#include <cstddef>
#include <memory>
#include <new>
#include <optional>
#include <span>
#include <type_traits>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "ident/least_squares.h"
#include "ident/motor_fit.h"

namespace rapid::ident {

/// std::allocator, except that growing a vector with resize(n) leaves the new elements
/// default-initialised (for double: not written) instead of zero-filled. The workspace's buffers
/// are resized to each trial's length and then written in full, so zero-filling every growth
/// (each trial longer than the one before) was a pass over memory for nothing.
template <typename T>
struct NoFillAllocator : std::allocator<T> {
  using std::allocator<T>::allocator;
  template <typename U>
  struct rebind {
    using other = NoFillAllocator<U>;
  };
  template <typename U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};

/// Every per-sample buffer of identifyMotor, kept between calls so that identifying a lot of
/// trials allocates nothing once the largest trial has been seen (docs/benchmarks.md,
/// "Identification": fresh heap pages per trial cost more than the arithmetic).
struct FitWorkspace::Buffers {
  /// Each buffer is written in full before it is read (so resize need not zero-fill it).
  using Vec = std::vector<double, NoFillAllocator<double>>;
  Vec theta, omega5, smoothed_omega5, alpha;
  Vec omega_point;                  // speed at the sample instants used in the regressors
  std::vector<signed char> motion;  // sgn ω5 where |ω5| ≥ threshold, else 0
  Vec vbar;                         // V̄_j, the voltage held over interval j
  Vec dv;                           // ΔV̄_m at dv[dv_pad + m], dv_pad zeros on either side
  std::size_t dv_pad = 0;           // how far the kink convolutions reach beyond the samples
  Vec kink_e, w_read0, w_read1, he0, he1;
  Vec v_read, ve_read, q_mean;       // P_k, P^e_k (through the electrical lag alone), Q_j
  Vec v, i;                          // voltage balance components before smoothing
  Vec i0, i1, i2, a0, a1, b, s, qp;  // torque balance components before smoothing
  std::vector<signed char> torque_motion;
  Vec scratch;
  // smoothAtUsableRows
  std::vector<std::size_t> volt_rows, torque_rows;
  std::vector<unsigned char> has_nan;
  /// The per-sample flags of stages::usableRows (one byte each).
  struct RowFlags {
    std::vector<unsigned char> bad, any_nan, any_bad, ok, scratch;
  };
  RowFlags row_flags;
  Vec interleaved, components;
  /// Keep each balance's smoothed components before their reduction (rows × components, the
  /// rows' samples in volt_rows / torque_rows), for FitSeries.
  bool keep_rows = false;
  Eigen::MatrixXd kept_voltage, kept_torque;
};

namespace stages {

/// Fewer moving rows than this cannot support five parameters with useful standard errors.
inline constexpr std::size_t kMinRowsPerEquation = 50;
/// Regression rows (after the row stride) needed per fitted parameter: fewer, and the standard
/// errors are no longer a fair measure of the spread (issue 17's 2-second aborted trial had 42
/// rows for 5 parameters).
inline constexpr std::size_t kMinRowsPerParameter = 10;
/// Column-scaled condition number above which the excitation is judged insufficient. A section-4.5
/// sweep gives about 3; a constant-speed run about 3e4 and a slow square wave about 1e4, both with
/// meaningless J_S, b, c_S (measured with the bench model; see docs/identification.md).
inline constexpr double kMaxConditionNumber = 1e3;

/// Unknown layout: r, k, J_S, b, c_S, [offset]; k is absent when given, r (and k) when the torque
/// balance is fitted alone.
struct Layout {
  bool k_given = false;
  bool offset = false;
  bool torque_only = false;
  /// lag: torque-only fits also estimate the drive's current lag λ (see torqueCurrentRows).
  int r = 0, k = -1, js = 1, b = 2, cs = 3, off = -1, lag = -1, count = 4;
  static Layout make(bool k_given, bool offset, bool torque_only = false);
};

// --- 1. Signals ---------------------------------------------------------------------------------

struct Signals {
  double h_s = 0.0;             ///< sample period
  double tau_s = 0.0;           ///< current-sensor RC time constant τ_f (0 when not modelled)
  double tau_e_s = 0.0;         ///< electrical time constant L/r (0 without an inductance)
  double rad_per_count = 0.0;   ///< encoder resolution (quadrature, 4 per CPR line)
  double supply_r_ohm = 0.0;    ///< supply internal resistance R_S (0 when not modelled)
  double r_quick_ohm = 0.0;     ///< the quick unsmoothed estimate of r (NaN if none)
  FitOptions::Sampled sampled;  ///< smoothing window, σ and row stride in samples
  std::vector<double> kernel;   ///< the Gaussian smoothing window (section 4.2.2)
  std::size_t still = 0;        ///< samples not moving (before the gap exclusions)
  bool torque_only = false;     ///< no voltage balance; the kinks come from the current steps
};

/// Fills ws.theta (rad), ws.omega5 (eq. 4.2), ws.smoothed_omega5, ws.alpha (dω/dt by eq. 4.2 on
/// the smoothed ω5), ws.omega_point (4th-order stencil with `point_speed`, else ω5) and
/// ws.motion (sgn ω5 where |ω5| reaches the speed threshold, else 0; zero on both sides of a time
/// step more than half a period off the nominal). τ_e = L/r uses `r_for_tau_e_ohm` when given
/// (a previous pass), else a quick unsmoothed voltage-balance estimate. `in` must be consistent
/// (identifyMotor checks).
Signals computeSignals(const FitInput& in, const FitOptions& options, const Corrections& fix,
                       FitWorkspace::Buffers& ws, std::optional<double> r_for_tau_e_ohm = {});

// --- 2. Regressor signals -----------------------------------------------------------------------

/// Whether the duty-step kink correction is in force (it needs point speeds).
[[nodiscard]] bool correctsKinks(const Corrections& fix);

/// The responses, per unit κ·ΔV̄_m, to the duty step at t_m of the speed regressors at sample
/// k = m + n, for n = lo … lo + size − 1 (the speed step response is κ·G with G the unit ramp
/// through the electrical lag):
///   e   the 4th-order stencil's misreading of ω(t_k) (ω(t_k) = S4·θ − κ·Σ e·ΔV̄)
///   cw  (H·ω)(t_k) minus its smooth-part estimate from θ (W1 = Σ cw·ΔV̄)
///   ce  the same through the electrical lag alone
struct KinkKernels {
  int lo = -1;
  std::vector<double> e, cw, ce;
};
/// Kernels for sample period `h_s`, electrical lag `tau_e_s`, sensor lag `tau_f_s`; long enough
/// that the next entry would be below 1e-15 of the largest.
[[nodiscard]] KinkKernels kinkKernels(double h_s, double tau_e_s, double tau_f_s);

/// Fills the per-sample regressor signals (with point speeds; the older approximations without).
/// With `sig.torque_only` only the kinks matter: the current is the drive's, so ΔV̄ is replaced by
/// the current steps Δi_m = i_{m+1} − i_m (κ = k/J_S) and the voltage signals are zero:
///   ws.vbar     V̄_j = duty_j·supply_{j+1} (NaN for the last row)
///   ws.dv       ΔV̄_m = V̄_m − V̄_{m−1}, the voltage step at t_m (0 without kinks), at
///               ws.dv[ws.dv_pad + m], padded with ws.dv_pad zeros on either side for the kink
///               convolutions
///   ws.v_read   P_k = (H·V̄)(t_k), what the current sample at t_k answers to (with
///               `align_duty`; else duty_k·supply_k as the plain pipeline pairs them)
///   ws.q_mean   Q_j, the mean of V̄ through the electrical lag over interval j (ws.ve_read and
///               ws.q_mean stay empty with `align_duty` and point speeds but no electrical lag:
///               then P^e_{j+1} = Q_j = V̄_j)
///   ws.w_read0, ws.w_read1  W_k = (H·ω)(t_k) = w_read0 + κ·w_read1
///   ws.he0, ws.he1          (H_e·ω)(t_k), the speed through the electrical lag alone (he0
///                           empty without an electrical lag, sig.tau_e_s = 0: it is ω_point)
///   ws.kink_e   Σ e·ΔV̄ (ω(t_k) = ω_point − κ·kink_e)
void computeRegressorSignals(const FitInput& in, const Signals& sig, const Corrections& fix,
                             FitWorkspace::Buffers& ws);

// --- 3. Balances --------------------------------------------------------------------------------

/// One balance as smoothed components over its usable rows, reduced to their triangular factor
/// `r` (orthogonalReduction):
///   voltage [P, Y, W0, W1]:  P = r·Y + k·(W0 + κ·W1)
///   torque  [I0, I1, I2, A0, A1, B, S, QP, (1)]:  0 = −k·(I0 + ρ·I1 + ρκ·I2 + QP/r)
///           + J_S·(A0 + κ·A1) + b·B + c_S·S (− τ_offset)
struct BalanceComponents {
  std::size_t eligible = 0;  ///< rows passing every exclusion, before the row stride
  std::size_t rows = 0;      ///< rows used (after the row stride)
  Eigen::MatrixXd r;
};
enum VoltageComponent : Eigen::Index { kP, kY, kW0, kW1 };
enum TorqueComponent : Eigen::Index { kI0, kI1, kI2, kA0, kA1, kB, kS, kQP, kOne };

/// The rows a balance can use: every `stride`-th sample k (k ≡ 0 mod stride) that moves
/// (motion[k] ≠ 0), whose kernel window [k − half, k + half] holds no sample flagged in `has_nan`
/// and, with guard > 0, whose guard window moves in one direction: motion[k − guard] = motion[k]
/// and no sample j in [k − guard + 1, k + guard] still or moving opposite to sample j − 1. Rows
/// lie in [max(half, guard), n − max(half, guard)). Fills `rows` (ascending) and returns the
/// number of samples eligible before the stride. `has_nan` and `motion` have n entries; `flags`
/// is scratch, kept between calls.
std::size_t usableRows(std::span<const unsigned char> has_nan, std::span<const signed char> motion,
                       std::size_t half, std::size_t guard, std::size_t stride,
                       FitWorkspace::Buffers::RowFlags& flags, std::vector<std::size_t>& rows);

/// The row stride in force: the sampled stride on smoothed balances, 1 on unsmoothed ones.
[[nodiscard]] std::size_t balanceRowStride(const Signals& sig, const Corrections& fix);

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

/// The coefficients of the corrections, from the previous pass: κ = k/(J_S·r) (duty-step kinks),
/// ρ = k/r and 1/r (interval-mean current).
struct Refinement {
  double kappa = 0.0;
  double rho = 0.0;
  double inv_r = 0.0;
  double current_lag = 0.0;  ///< λ of a torque-only fit (ī = I0 − λ·QP)
};

/// How the parameters are estimated.
///   kStacked        the seed's eq. 4.3: V = r·i + k·ω and the torque balance stacked, one
///                   (weighted) least squares in [r, k, J_S, b, c_S, τ_0].
///   kCurrentOutput  two stages with the measured current as the output of each, so that its
///                   noise biases nothing (a noisy regressor attenuates its coefficient): the
///                   voltage balance as i = (1/r)·V − (k/r)·ω for [1/r, k/r], then the torque
///                   balance as ī = (J_S/k)·α + (b/k)·ω̄ + (c_S/k)·sgn − τ_0/k.
enum class Estimator { kStacked, kCurrentOutput };

/// The stacked system A·x = b (eq. 4.3) of the two reduced balances. Every regressor and
/// right-hand side is a linear combination of a balance's components, with the refinement
/// coefficients and the weights as coefficients, so every solve (pre-fits, weighting, refinement
/// passes, metrics) runs on the triangular factors, with exactly the solution, residual sum of
/// squares, covariance and condition number of the full stacked system.
class StackedSystem {
 public:
  /// `k_known` is used when `layout.k_given`. The balances must outlive the system.
  StackedSystem(const BalanceComponents& voltage, const BalanceComponents& torque,
                const Layout& layout, double k_known);
  /// Physical rows, P = r·Y + k·W, over the layout's unknowns.
  [[nodiscard]] Rows voltageRows(const Refinement& c, double weight) const;
  /// Current-output rows, Y = (1/r)·P − (k/r)·W: columns [1/r, k/r], or [1/r] with k given.
  [[nodiscard]] Rows voltageCurrentRows(const Refinement& c) const;
  /// Physical rows, 0 = −k·ī + J_S·α + b·ω̄ + c_S·s − τ_0, over the layout's unknowns.
  [[nodiscard]] Rows torqueRows(const Refinement& c, double weight) const;
  /// Current-output rows, ī = (J_S/k)·α + (b/k)·ω̄ + (c_S/k)·s − τ_0/k: columns
  /// [J_S/k, b/k, c_S/k, (τ_0/k)]. Torque-only, the sampled current of a current drive lags its
  /// interval mean: ī_j = i_{j+1} − λ·(i_{j+1} − i_j) (λ ≈ the current loop's time constant over
  /// h), so a last column QP = i_{j+1} − i_j estimates λ with them.
  [[nodiscard]] Rows torqueCurrentRows(const Refinement& c) const;
  /// Both sides of each voltage row at the physical estimate `x` (layout order): the measured
  /// P and the model r·Y + k·W (weight 1). On a system over kept components (not reduced), one
  /// entry per row used.
  void voltageSides(const Refinement& c, const Eigen::VectorXd& x, std::vector<double>& measured,
                    std::vector<double>& estimated) const;
  /// The same for the torque rows: the electrical side k·ī and the mechanical side
  /// J_S·α + b·ω̄ + c_S·s (− τ_0).
  void torqueSides(const Refinement& c, const Eigen::VectorXd& x, std::vector<double>& measured,
                   std::vector<double>& estimated) const;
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
  Estimator estimator = Estimator::kStacked;
  LeastSquaresResult fit;          ///< kStacked: the stacked fit
  LeastSquaresResult voltage_fit;  ///< kCurrentOutput: [1/r, (k/r)]
  LeastSquaresResult torque_fit;   ///< kCurrentOutput: [J_S/k, b/k, c_S/k, (τ_0/k)]
  Refinement refinement;           ///< of the last pass
  double weight_v = 1.0, weight_t = 1.0;
  double condition_number = 0.0;  ///< of the (worse) column-scaled regressor matrix
};

/// The physical parameters in the layout's order [r, k, J_S, b, c_S, τ_0] (k absent when given)
/// of a solution, and their covariance (the delta method for kCurrentOutput).
struct PhysicalEstimate {
  Eigen::VectorXd x;
  Eigen::MatrixXd covariance;
};
[[nodiscard]] PhysicalEstimate physicalEstimate(const StackedSolution& solution,
                                                const StackedSystem& system);

/// kStacked: pre-fit of the voltage balance alone (k, r, hence ρ, and its residual scale), the
/// torque residual scale with that k held (weights 1/scale with `weight_balances`), the weighted
/// stacked solve, and two refinement passes with the stacked ρ = k/r, 1/r and κ = k/(J_S·r).
/// kCurrentOutput (`current_as_output`): three passes of the voltage stage, then the torque stage
/// with the ρ, 1/r of that voltage stage and the κ of the pass before.
StackedSolution solveAndRefine(const StackedSystem& system, const Corrections& fix);

// --- 5. Report ----------------------------------------------------------------------------------

/// The factor by which smoothing every row with `kernel` (normalised) and keeping every
/// `stride`-th row inflates the variance of the estimates over the i.i.d. formula, for slowly
/// varying regressors: Σ_{l ≡ 0 mod stride} (g⋆g)(l) / Σg² (1/Σg² at stride 1).
[[nodiscard]] double smoothingVarianceInflation(std::span<const double> kernel, std::size_t stride);

/// The report of a solved system: estimates with standard errors (inflated for the smoothing),
/// row counts, and the metrics in physical units. Throws IdentificationRefused for an
/// ill-conditioned system, a negative k or a non-positive r.
FitReport makeReport(const StackedSystem& system, const StackedSolution& solution,
                     const Signals& sig, std::size_t n_total, const FitOptions& options,
                     const Corrections& fix, const BalanceComponents& voltage,
                     const BalanceComponents& torque);

}  // namespace stages
}  // namespace rapid::ident
