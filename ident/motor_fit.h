#pragma once
// Motor identification (sections 2.1, 4.2.2, 4.5): voltage balance V̄ = r·i + k·ω (eq. 2.7) and
// torque balance J_S·dω/dt = k·i − b·ω − c_S·sgn ω (eq. 2.10), stacked as A(n)x = b(n) (eq. 4.3)
// and solved by least squares for x = [r, k, J_S, b, c_S].

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ident/rig.h"

namespace rapid::ident {

enum class FitMethod {
  kPaper,     ///< the seed's plain method: unweighted stacked least squares, no bias corrections
  kWeighted,  ///< bias-corrected regressors, each balance weighted by its residual scale
};
std::string_view toString(FitMethod m);
/// "paper" or "weighted"; throws std::invalid_argument otherwise.
FitMethod fitMethodFromString(std::string_view s);

/// The biases of the plain pipeline, each removable on its own (for the before/after study in
/// docs/identification.md). kPaper turns all of them off, kWeighted all on.
struct Corrections {
  bool align_duty = true;            ///< row k's current and speed answer to duty k−1
  bool point_speed = true;           ///< regressor speeds by the 4th-order stencil, not eq. 4.2
  bool duty_step_kinks = true;       ///< correct point speeds for the kink at each duty step
  bool consistent_smoothing = true;  ///< every signal of a balance gets the same smoothing
  bool current_filter_lag = true;    ///< model the lags between voltage and current sample
  bool interval_current = true;      ///< torque balance on hold intervals, interval-mean current
  bool reversal_guard = true;        ///< drop rows whose stencils touch a stop or a reversal
  bool weight_balances = true;       ///< weight each balance by 1 / its residual RMS
  /// The voltage balance regresses the measured (noisy) current on the voltage and the speed,
  /// i = V/r − (k/r)·ω, instead of V on the current: current noise then does not bias r.
  bool current_as_output = true;
  /// Model the supply's sag under load (V_S = V_0 − R_S·duty·i, R_S from the supply column):
  /// within a held duty the armature sees the extra series resistance duty²·R_S.
  bool supply_sag = true;
  /// Every correction off: the seed's plain pipeline.
  static Corrections none() {
    return Corrections{false, false, false, false, false, false, false, false, false, false};
  }
};

struct FitOptions {
  FitMethod method = FitMethod::kWeighted;
  /// Overrides the method's corrections (studies and tests); unset: the method decides.
  std::optional<Corrections> corrections;
  double current_filter_hz = 93.0;  ///< RC cut-off of the current sensor (section 5.3.2)
  /// Armature inductance (motor data sheet, or the trial's motor_inductance_h). With it the
  /// electrical time constant L/r is modelled exactly; unset, it is taken as 0 and the report
  /// says how much an unmodelled L/r would bias r.
  std::optional<double> inductance_h;
  /// Centred Gaussian smoothing of every balance, in seconds so that it means the same at any
  /// sample rate: the window is the nearest odd number of samples, σ = smoothing_sigma_s·rate.
  double smoothing_window_s = 0.21;
  double smoothing_sigma_s = 0.035;
  /// The window (odd, >= 1; 1 = none) and σ in samples instead, when set.
  std::optional<int> smoothing_window_samples;
  std::optional<double> smoothing_sigma_samples;
  /// Samples with |ω| below this many encoder counts per sample period are "not moving". Counts
  /// per sample on purpose: that is the resolution of the encoder speed at any rate.
  double min_speed_counts_per_sample = 1.0;
  /// Evaluate the smoothed balances at rows about this far apart only (row stride
  /// max(1, round(row_spacing_s·rate))). The Gaussian makes neighbouring rows nearly redundant,
  /// so this costs no accuracy (docs/identification.md). Ignored (stride 1) when the balances are
  /// not smoothed (the paper method).
  double row_spacing_s = 0.04;
  std::optional<int> row_stride;           ///< the stride in samples instead, when set
  std::optional<double> known_k_nm_per_a;  ///< fit J_S, b, c_S (and r) with k given
  bool fit_offset = false;                 ///< add a constant torque offset term
  /// The torque balance alone, for current-controlled drives whose logs hold no meaningful
  /// voltage: J_S, b, c_S (and the offset) with k given (known_k_nm_per_a required); r is not
  /// identified. The duty and supply columns are ignored.
  bool torque_only = false;
  /// Throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
  /// The corrections in force: `corrections` if set, else those of `method`.
  [[nodiscard]] Corrections effectiveCorrections() const;
  /// The smoothing window (odd taps), σ (samples) and row stride in force at `sample_rate_hz`.
  struct Sampled {
    int window = 21;
    double sigma = 3.5;
    int stride = 4;
  };
  [[nodiscard]] Sampled sampledAt(double sample_rate_hz) const;
};

/// Columns of a sweep trial, as recorded (row k: sensors at time k, then duty k written).
struct FitInput {
  std::span<const double> time_s;
  std::span<const double> duty;
  std::span<const double> supply_v;
  std::span<const double> current_a;
  std::span<const std::int64_t> encoder_counts;
  double sample_rate_hz = 100.0;
  int encoder_cpr = 2500;
  /// > 0: the position per count in SI units instead of 2π/(4·encoder_cpr) rad, e.g. a linear
  /// scale's metres per count. A linear axis is the same model in translation: position (m),
  /// speed (m/s), J_S a mass (kg), b in N·s/m, c_S and the offset in N, and k the force per unit of
  /// the current column (1 when that column holds the force in N).
  double units_per_count = 0.0;
};

struct ParameterEstimate {
  double value = 0.0;
  double se = 0.0;  ///< standard error
  [[nodiscard]] double ci95Low() const { return value - 1.959963984540054 * se; }
  [[nodiscard]] double ci95High() const { return value + 1.959963984540054 * se; }
};

struct FitReport {
  FitMethod method = FitMethod::kWeighted;
  ParameterEstimate r_ohm, k_nm_per_a, js_kgm2, b_nm_s, cs_nm;
  std::optional<ParameterEstimate> offset_nm;
  /// Torque-only: how far the sampled current of the drive lags its interval mean, λ·h
  /// (≈ the current loop's time constant), estimated with J_S, b, c_S.
  std::optional<ParameterEstimate> current_lag_s;
  bool k_was_given = false;
  bool torque_only = false;  ///< the torque balance alone (r_ohm is NaN)
  /// Parameters the fit could not identify (JSON names, e.g. "r_ohm" for torque_only).
  std::vector<std::string> not_identified;
  double mse_v2 = 0.0, rmse_v = 0.0;    ///< voltage balance residuals (V², V)
  double mse_nm2 = 0.0, rmse_nm = 0.0;  ///< torque balance residuals (N²·m², N·m)
  double r2 = 0.0;                      ///< R² of section 4.5 over the stacked system
  double condition_number = 0.0;        ///< of the column-scaled regressor matrix
  std::size_t n_total = 0;              ///< rows in the trial
  std::size_t n_used = 0;               ///< samples passing every exclusion (voltage balance)
  std::size_t n_rows = 0;               ///< rows of the stacked regression (after row_stride)
  std::size_t n_still = 0;              ///< excluded: not moving
  std::size_t n_edge = 0;               ///< excluded: stencils do not fit
  double electrical_tau_s = 0.0;        ///< L/r modelled (0 without an inductance)
  double current_filter_tau_s = 0.0;    ///< the current sensor's RC time constant modelled
  double supply_r_ohm = 0.0;            ///< supply internal resistance R_S modelled (sag)
  /// What the trial cannot support well, each with its reason (the numbers are still reported).
  std::vector<std::string> warnings;
};

/// The two balances exactly as the fit used them (issue 16: a report draws what was fitted, not
/// a re-derivation): one entry per regression row, in physical units, with the identified
/// parameters and the lag, kink and interval-current corrections of the final pass. For every
/// row, measured − estimated is the residual whose mean square is FitReport::mse_v2 (voltage)
/// or mse_nm2 (torque); samples without a row were excluded (not moving, stencil edges,
/// reversals, gaps, the row stride).
struct FitSeries {
  struct Balance {
    /// The sample each row stands at: voltage rows at sample k, torque rows (with the interval
    /// current, the default) for the hold interval [t_k, t_{k+1}).
    std::vector<std::size_t> sample;
    std::vector<double> measured;  ///< voltage: P_k, the held voltage through the lags (V);
                                   ///< torque: k·ī, the electrical torque (N·m)
    std::vector<double> estimated;  ///< voltage: r·y + k·W (V); torque: J_S·α + b·ω̄ + c_S·sgn ω
                                    ///< (− τ_0) (N·m)
  };
  Balance voltage;  ///< empty for a torque-only fit
  Balance torque;
  double weight_v = 1.0, weight_t = 1.0;  ///< the balances' weights in the stacked solve
  bool interval_torque = false;           ///< torque rows are hold intervals (see `sample`)
};

/// Motor's own inertia and friction recovered with a rig calibration (eqs. 2.9, 2.11).
struct MotorOwnParameters {
  ParameterEstimate je_kgm2;  ///< J_E = J_S − (J_B + n_b·J_bolt + n_n·J_nut)
  ParameterEstimate cm_nm;    ///< c_M = c_S − α − β·(J_S − J_E)
};

/// Thrown when a trial cannot support the parameters (too few moving samples, insufficient
/// excitation, reversed polarity). A poor fit is not an error: it is reported in FitReport.
class IdentificationRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The per-sample buffers of identifyMotor, kept for the next call. Identifying many trials with
/// one workspace allocates nothing once the longest trial has been seen; use one per thread.
class FitWorkspace {
 public:
  FitWorkspace();
  ~FitWorkspace();
  FitWorkspace(FitWorkspace&&) noexcept;
  FitWorkspace& operator=(FitWorkspace&&) noexcept;
  FitWorkspace(const FitWorkspace&) = delete;
  FitWorkspace& operator=(const FitWorkspace&) = delete;
  struct Buffers;  ///< defined in ident/motor_fit_stages.h

 private:
  friend FitReport identifyMotor(const FitInput&, const FitOptions&, FitWorkspace&, FitSeries*);
  std::unique_ptr<Buffers> buffers_;
};

/// Identifies the motor. Throws std::invalid_argument for inconsistent input sizes or options,
/// IdentificationRefused when the data cannot support the fit. Uses a workspace kept per calling
/// thread (about 270 bytes per sample of the longest trial that thread identified).
FitReport identifyMotor(const FitInput& input, const FitOptions& options = {});
/// The same, with the buffers of `workspace` (the result does not depend on its history).
FitReport identifyMotor(const FitInput& input, const FitOptions& options, FitWorkspace& workspace);
/// The same, also returning the balances as fitted in `series` (a copy of the rows: costs about
/// 100 bytes per used sample; identifyMotor without it copies nothing). The report is the same.
FitReport identifyMotor(const FitInput& input, const FitOptions& options, FitWorkspace& workspace,
                        FitSeries* series);

/// J_E and c_M from a sweep fit and the rig (eqs. 2.9, 2.11). Throws std::invalid_argument for a
/// negative load, IdentificationRefused when J_E is not supported above zero (the loads or the
/// rig do not belong to the trial).
MotorOwnParameters recoverMotorOwn(const FitReport& fit, const RigCalibration& rig, int bolts,
                                   int nuts);

}  // namespace rapid::ident
