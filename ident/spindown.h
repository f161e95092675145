#pragma once
// Spin-down calibration of the bare rig (section 2.1). With the motor removed the disc coasts
// under Coulomb friction alone, J·dω/dt = −c·sgn ω (eq. 2.1), with c = α + β·J (eq. 2.2): each
// coast-down is a straight line in ω(t) whose slope s = d|ω|/dt = −(α/J + β) depends on the load
// J = J_B + ΔJ. Slopes of three or more loads with known ΔJ = n_b·J_Bolt + n_n·J_Nut determine
// J_B, α and β (eq. 2.3 for the seed's loads 0, J_N, 2·J_N; least squares for any ≥ 3).
//
// Pure numerics: spans in, result structs out; no I/O, no printing.

#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "ident/motor_fit.h"  // ParameterEstimate

namespace rapid::ident {

struct SpindownOptions {
  /// The fit starts once |ω| has fallen below this fraction of its peak, so that a hand still
  /// brushing the disc just after the peak does not bend the line.
  double upper_fraction = 0.90;
  /// ... and ends before |ω| falls below this fraction of the peak (the last, partly stopped
  /// sample and stiction near rest are left out).
  double lower_fraction = 0.05;
  /// A peak slower than this is not a spin (rad/s).
  double min_peak_speed_rad_s = 2.0;
  /// Fewer samples than this in the coast segment: refused.
  std::size_t min_points = 10;
  /// Below this R² the fit carries a warning (the seed saw R² > 0.98 on every trial).
  double r2_warning = 0.98;
  /// Window (samples, odd) of the moving average used only to locate the peak.
  int peak_smoothing_samples = 5;
  /// Throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

/// One spin-down trial: only time and the disc encoder matter (the motor is not installed).
struct SpindownInput {
  std::span<const double> time_s;
  std::span<const std::int64_t> encoder_counts;  ///< quadrature counts, 4·CPR per turn
  int encoder_cpr = 2500;
};

/// The coast-down of one trial and its straight-line fit |ω|(t) = a + s·t.
struct CoastDownFit {
  int direction = 0;          ///< +1 for increasing counts, −1 for decreasing
  std::size_t first_row = 0;  ///< first trial row of the segment (speed from rows first−1, first)
  std::size_t last_row = 0;   ///< last trial row of the segment (inclusive)
  std::size_t n_points = 0;   ///< speed samples fitted
  double peak_speed_rad_s = 0.0;  ///< |ω| at the (smoothed) peak
  double start_time_s = 0.0, end_time_s = 0.0;
  double start_speed_rad_s = 0.0;  ///< fitted |ω| at start_time_s
  double end_speed_rad_s = 0.0;    ///< fitted |ω| at end_time_s
  double slope_rad_s2 = 0.0;       ///< s = d|ω|/dt (negative); the same for CW and CCW
  double slope_se_rad_s2 = 0.0;    ///< ordinary least-squares standard error of s
  double r2 = 0.0;
  bool low_r2 = false;  ///< r2 < options.r2_warning
  bool stopped = true;  ///< false when the trial ends before the disc slows below lower_fraction
};

/// Thrown when a trial, or a set of configurations, cannot give a calibration. The message says
/// which (the caller prefixes the trial's file name).
class SpindownRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Finds the coast-down after the hand-spin impulse and fits it. Speed is the count difference
/// over each sample interval, assigned to the interval's midpoint (exact for a constant
/// deceleration). Throws std::invalid_argument for inconsistent input (sizes, time not
/// increasing), SpindownRefused when there is no detectable coast-down.
CoastDownFit fitCoastDown(const SpindownInput& input, const SpindownOptions& options = {});

/// One trial's slope and the disc configuration it was run in.
struct TrialSlope {
  int bolts = 0;
  int nuts = 0;
  double slope_rad_s2 = 0.0;     ///< d|ω|/dt of the coast-down (negative)
  double slope_se_rad_s2 = 0.0;  ///< its regression standard error
};

/// The trials of one configuration, averaged.
struct ConfigurationSlope {
  int bolts = 0;
  int nuts = 0;
  double added_kgm2 = 0.0;          ///< ΔJ = bolts·J_Bolt + nuts·J_Nut
  std::vector<std::size_t> trials;  ///< indices into the TrialSlope span
  double mean_slope_rad_s2 = 0.0;
  double spread_rad_s2 = 0.0;  ///< sample standard deviation over the trials (0 for one trial)
  /// Standard error of the mean: spread/√n, never below the trials' mean regression error/√n.
  double se_rad_s2 = 0.0;
};

/// Groups trials by (bolts, nuts), sorted by ΔJ. Throws std::invalid_argument for negative
/// counts or inertias.
std::vector<ConfigurationSlope> groupByConfiguration(std::span<const TrialSlope> trials,
                                                     double jbolt_kgm2, double jnut_kgm2);

struct RigSolution {
  ParameterEstimate jb_kgm2;
  ParameterEstimate alpha_nm;
  ParameterEstimate beta_per_s2;
  double gamma_nm = 0.0;  ///< γ = α + β·J_B, the bare disc's Coulomb friction
  /// Σ((s_i − ŝ_i)/se_i)², and its degrees of freedom (configurations − 3).
  double chi2 = 0.0;
  int dof = 0;
  std::vector<double> predicted_slope_rad_s2;  ///< ŝ_i = −(α/J_i + β), per configuration
  std::vector<std::string> warnings;           ///< e.g. α < 0 or β < 0 (non-physical, kept)
};

/// Eq. 2.3, the seed's closed form for slopes x, y, z of loads J_B, J_B + J_N, J_B + 2·J_N:
///   J_B = 2·J_N·(y − z)/(x − 2y + z),
///   α = −2·J_N·(x − y)(y − z)(x − z)/(x − 2y + z)²,
///   β = 2(x − y)(y − z)/(x − 2y + z) − y.
/// (Checked against the exact solution of the three equations of eq. 2.3's derivation: no typo.)
/// Uncertainties are not computed here (se = 0). Throws SpindownRefused when x − 2y + z = 0.
RigSolution solveRigClosedForm(double x, double y, double z, double jn_kgm2);

/// Weighted least squares for ≥ 3 configurations. With γ = α + β·J_B the balance of each
/// configuration, (J_B + ΔJ_i)·s_i = −(α + β·(J_B + ΔJ_i)), is linear in (J_B, γ, β):
///   s_i·J_B + γ + ΔJ_i·β = −ΔJ_i·s_i,
/// solved with weights 1/(J_i·se_i)² (iterated on J_B), then refined by Gauss–Newton on
/// s_i = −(α/J_i + β) with weights 1/se_i². Standard errors come from the inverse normal matrix,
/// scaled by χ²/dof when that exceeds 1. Throws SpindownRefused for fewer than three distinct
/// configurations or contradictory data (J_B ≤ 0), naming the configuration at fault.
RigSolution solveRig(std::span<const ConfigurationSlope> configurations);

}  // namespace rapid::ident
