#include "ident/motor_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "ident/least_squares.h"
#include "ident/signal.h"

namespace rapid::ident {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Fewer moving rows than this cannot support five parameters with useful standard errors.
constexpr std::size_t kMinRowsPerEquation = 50;
/// Column-scaled condition number above which the excitation is judged insufficient. A section-4.5
/// sweep gives about 3; a constant-speed run about 3e4 and a slow square wave about 1e4, both with
/// meaningless J_S, b, c_S (measured with the bench model; see docs/identification.md).
constexpr double kMaxConditionNumber = 1e3;

using Vec = std::vector<double>;

void requireOption(bool ok, const char* field, double value, const char* constraint) {
  if (!ok) {
    throw std::invalid_argument(std::string("FitOptions.") + field + " = " + std::to_string(value) +
                                ": expected " + constraint);
  }
}

double signOf(double x) {
  return (x > 0.0) - (x < 0.0);
}

Vec smoothed(const Vec& in, std::span<const double> kernel) {
  Vec out(in.size());
  smoothCentered(in, kernel, out);
  return out;
}

Vec companion(const Vec& in) {
  Vec out(in.size());
  fivePointCompanion(in, out);
  return out;
}

/// A balance's rows on a common grid: rhs = Σ columns·x. Invalid rows hold NaN somewhere.
struct Balance {
  Vec rhs;
  std::vector<Vec> columns;  // one per unknown, in unknown order; empty vector = structural zero
  std::vector<char> usable;  // row passes the motion / stencil guards
};

/// Unknown layout: r, k, J_S, b, c_S, [offset]; k is absent when given.
struct Layout {
  bool k_given = false;
  bool offset = false;
  int r = 0, k = -1, js = 1, b = 2, cs = 3, off = -1, count = 4;
  static Layout make(bool k_given, bool offset) {
    Layout l;
    l.k_given = k_given;
    l.offset = offset;
    int next = 0;
    l.r = next++;
    if (!k_given) l.k = next++;
    l.js = next++;
    l.b = next++;
    l.cs = next++;
    if (offset) l.off = next++;
    l.count = next;
    return l;
  }
};

struct Rows {
  Eigen::MatrixXd a;
  Eigen::VectorXd rhs;
};

/// Copies the usable rows of a balance into a dense block, optionally scaled by `weight`.
Rows gather(const Balance& bal, int unknowns, double weight) {
  std::size_t n = 0;
  for (char u : bal.usable) n += u ? 1 : 0;
  Rows out{Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(n), unknowns),
           Eigen::VectorXd(static_cast<Eigen::Index>(n))};
  Eigen::Index row = 0;
  for (std::size_t i = 0; i < bal.usable.size(); ++i) {
    if (!bal.usable[i]) continue;
    out.rhs(row) = weight * bal.rhs[i];
    for (int j = 0; j < unknowns; ++j) {
      const Vec& col = bal.columns[static_cast<std::size_t>(j)];
      if (!col.empty()) out.a(row, j) = weight * col[i];
    }
    ++row;
  }
  return out;
}

/// Marks rows usable when the row (and, with a guard radius, every raw sample its stencils
/// touch) is moving in one direction and every regressor is finite.
std::vector<char> usableRows(const Balance& bal, const std::vector<signed char>& motion,
                             std::size_t guard_radius) {
  const std::size_t n = bal.rhs.size();
  std::vector<char> usable(n, 0);
  // Prefix count of "bad" raw samples (still, or moving opposite to the previous sample) so each
  // window test is O(1).
  std::vector<std::size_t> bad_prefix(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const bool bad = motion[i] == 0 || (i > 0 && motion[i] != motion[i - 1]);
    bad_prefix[i + 1] = bad_prefix[i] + (bad ? 1 : 0);
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (motion[i] == 0 || !std::isfinite(bal.rhs[i])) continue;
    bool finite = true;
    for (const Vec& col : bal.columns) {
      if (!col.empty() && !std::isfinite(col[i])) {
        finite = false;
        break;
      }
    }
    if (!finite) continue;
    if (guard_radius > 0) {
      // Every raw sample in [i − R, i + R] moving, in the direction of row i.
      if (i < guard_radius || i + guard_radius >= n) continue;
      const std::size_t lo = i - guard_radius;
      const std::size_t hi = i + guard_radius;
      if (motion[lo] != motion[i] || bad_prefix[hi + 1] - bad_prefix[lo + 1] != 0) continue;
    }
    usable[i] = 1;
  }
  return usable;
}

std::size_t countUsable(const std::vector<char>& usable) {
  return static_cast<std::size_t>(std::count(usable.begin(), usable.end(), 1));
}

struct Signals {
  double h_s = 0.0;
  double tau_s = 0.0;  // current-sensor RC time constant (0 when not compensated)
  Vec theta, omega5, alpha;
  Vec omega_point;                  // speed at the sample instants used in the regressors
  std::vector<signed char> motion;  // sgn ω5 where |ω5| ≥ threshold, else 0
};

}  // namespace

std::string_view toString(FitMethod m) {
  switch (m) {
    case FitMethod::kPaper:
      return "paper";
    case FitMethod::kWeighted:
      return "weighted";
  }
  return "unknown";
}

FitMethod fitMethodFromString(std::string_view s) {
  if (s == "paper") return FitMethod::kPaper;
  if (s == "weighted") return FitMethod::kWeighted;
  throw std::invalid_argument("unknown identification method '" + std::string(s) +
                              "': expected 'weighted' or 'paper'");
}

void FitOptions::validate() const {
  requireOption(smoothing_window_samples >= 1 && smoothing_window_samples % 2 == 1,
                "smoothing_window_samples", smoothing_window_samples, "an odd number >= 1");
  requireOption(std::isfinite(smoothing_sigma_samples) && smoothing_sigma_samples > 0.0,
                "smoothing_sigma_samples", smoothing_sigma_samples, "a finite number > 0");
  requireOption(std::isfinite(min_speed_counts_per_sample) && min_speed_counts_per_sample > 0.0,
                "min_speed_counts_per_sample", min_speed_counts_per_sample, "> 0");
  requireOption(std::isfinite(current_filter_hz) && current_filter_hz > 0.0, "current_filter_hz",
                current_filter_hz, "> 0");
  if (known_k_nm_per_a) {
    requireOption(std::isfinite(*known_k_nm_per_a) && *known_k_nm_per_a > 0.0, "known_k_nm_per_a",
                  *known_k_nm_per_a, "> 0");
  }
}

Corrections FitOptions::effectiveCorrections() const {
  if (corrections) return *corrections;
  if (method == FitMethod::kPaper)
    return Corrections{false, false, false, false, false, false, false, false};
  return Corrections{};
}

FitReport identifyMotor(const FitInput& in, const FitOptions& options) {
  options.validate();
  const std::size_t n = in.time_s.size();
  if (in.duty.size() != n || in.supply_v.size() != n || in.current_a.size() != n ||
      in.encoder_counts.size() != n) {
    throw std::invalid_argument("identifyMotor: the five columns differ in length");
  }
  if (!(in.sample_rate_hz > 0.0) || !std::isfinite(in.sample_rate_hz)) {
    throw std::invalid_argument("identifyMotor: sample_rate_hz must be > 0");
  }
  if (in.encoder_cpr <= 0) throw std::invalid_argument("identifyMotor: encoder_cpr must be > 0");
  const Corrections fix = options.effectiveCorrections();
  const Layout lay = Layout::make(options.known_k_nm_per_a.has_value(), options.fit_offset);

  FitReport report;
  report.method = options.method;
  report.n_total = n;
  report.k_was_given = lay.k_given;
  if (n < 2 * kMinRowsPerEquation) {
    throw IdentificationRefused("the trial has " + std::to_string(n) + " samples; at least " +
                                std::to_string(2 * kMinRowsPerEquation) + " are needed");
  }

  // --- Signals common to both balances -------------------------------------------------------
  Signals sig;
  sig.h_s = 1.0 / in.sample_rate_hz;
  sig.tau_s =
      fix.current_filter_lag ? 1.0 / (2.0 * std::numbers::pi * options.current_filter_hz) : 0.0;
  const double rad_per_count = 2.0 * std::numbers::pi / (4.0 * in.encoder_cpr);
  sig.theta.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    sig.theta[k] = static_cast<double>(in.encoder_counts[k]) * rad_per_count;
  }
  sig.omega5.resize(n);
  fivePointDerivative(sig.theta, sig.h_s, sig.omega5);  // eq. 4.2
  const std::vector<double> kernel =
      gaussianKernel(options.smoothing_window_samples, options.smoothing_sigma_samples);
  const std::size_t g_half = kernel.size() / 2;
  sig.alpha.resize(n);
  fivePointDerivative(smoothed(sig.omega5, kernel), sig.h_s, sig.alpha);  // dω/dt, section 4.2.2
  if (fix.point_speed) {
    sig.omega_point.resize(n);
    fourthOrderDerivative(sig.theta, sig.h_s, sig.omega_point);
  } else {
    sig.omega_point = sig.omega5;
  }
  const double min_speed = options.min_speed_counts_per_sample * rad_per_count / sig.h_s;
  sig.motion.resize(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double w = sig.omega5[k];
    sig.motion[k] = std::isfinite(w) && std::abs(w) >= min_speed
                        ? static_cast<signed char>(signOf(w))
                        : static_cast<signed char>(0);
  }

  // --- Voltage balance V̄ = r·i + k·ω (eq. 2.7), on the sample grid ----------------------------
  // A time step far from the nominal period (a missed or late tick the reader reported as a gap)
  // breaks every stencil across it: treat the samples on both sides as unusable.
  std::size_t still = 0;
  for (signed char m : sig.motion) still += m == 0 ? 1 : 0;
  for (std::size_t k = 1; k < n; ++k) {
    const double dt = in.time_s[k] - in.time_s[k - 1];
    if (std::abs(dt - sig.h_s) > 0.5 * sig.h_s) {
      sig.motion[k - 1] = 0;
      sig.motion[k] = 0;
    }
  }

  // Speeds at the sample instants. With point_speed, the fourth-order stencil; each duty step makes
  // the acceleration jump by δ_m = κ·ΔV̄_m (κ = k/(J_S·r), the current follows the step at once), a
  // kink the stencil misreads by e_k = (h/24)·(4δ_k − δ_{k−1} − δ_{k+1}); with κ from a pre-fit the
  // kink error is removed. `read` is the speed the current sample balances: at t_k⁻ − τ, using the
  // acceleration just before the step (α_k − δ_k/2).
  struct Speeds {
    Vec at, read;
  };
  const auto speeds = [&](double kappa) {
    Speeds sp{sig.omega_point, Vec(n)};
    Vec delta(n, 0.0);
    if (fix.point_speed && fix.duty_step_kinks && kappa != 0.0) {
      for (std::size_t m = 1; m + 1 < n; ++m) {
        const double v_now = in.duty[m] * in.supply_v[m + 1];
        const double v_before = in.duty[m - 1] * in.supply_v[m];
        delta[m] = kappa * (v_now - v_before);
      }
      for (std::size_t k = 1; k + 1 < n; ++k) {
        sp.at[k] -= sig.h_s / 24.0 * (4.0 * delta[k] - delta[k - 1] - delta[k + 1]);
      }
    }
    for (std::size_t k = 0; k < n; ++k) {
      sp.read[k] = sp.at[k] - sig.tau_s * (sig.alpha[k] - 0.5 * delta[k]);
    }
    return sp;
  };

  // --- Voltage balance V̄ = r·i + k·ω (eq. 2.7), on the sample grid ----------------------------
  const auto buildVoltage = [&](const Speeds& sp) {
    Balance volt;
    Vec v(n, kNaN), i(n), w(n);
    for (std::size_t k = 0; k < n; ++k) {
      // Row k's sensors are read before duty k is written: they answer to duty k−1.
      if (fix.align_duty) {
        v[k] = k > 0 ? in.duty[k - 1] * in.supply_v[k] : kNaN;
      } else {
        v[k] = in.duty[k] * in.supply_v[k];
      }
      i[k] = in.current_a[k];
      // The RC filter delays the current by τ: it balances the back-EMF at t − τ.
      w[k] = sp.read[k];
    }
    if (fix.consistent_smoothing && fix.point_speed) {
      // Point speeds carry no stencil smoothing: the same Gaussian on all three is consistent.
      v = smoothed(v, kernel);
      i = smoothed(i, kernel);
      w = smoothed(w, kernel);
    } else if (fix.consistent_smoothing) {
      // ω5 carries the five-point stencil's implicit smoothing; give V̄ and i the same, then the
      // same Gaussian to all three, so the balance still holds term by term.
      v = smoothed(companion(v), kernel);
      i = smoothed(companion(i), kernel);
      w = smoothed(w, kernel);
    }
    volt.rhs = std::move(v);
    volt.columns.assign(static_cast<std::size_t>(lay.count), Vec{});
    volt.columns[static_cast<std::size_t>(lay.r)] = std::move(i);
    if (lay.k_given) {
      for (std::size_t k = 0; k < n; ++k) volt.rhs[k] -= *options.known_k_nm_per_a * w[k];
    } else {
      volt.columns[static_cast<std::size_t>(lay.k)] = std::move(w);
    }
    const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 2 : 2) : 0;
    volt.usable = usableRows(volt, sig.motion, guard);
    return volt;
  };
  Speeds sp = speeds(0.0);
  Balance volt = buildVoltage(sp);

  // --- Torque balance J_S·dω/dt = k·i − b·ω − c_S·sgn ω (eq. 2.10) -----------------------------
  // Written as 0 = −k·i + J_S·dω/dt + b·ω + c_S·sgn ω (− τ_offset), the row of eq. 4.3.
  const auto buildTorque = [&](double k_over_r, const Speeds& spd) {
    Balance tq;
    Vec acc(n, kNaN), i(n, kNaN), w(n, kNaN), s(n, kNaN);
    std::vector<signed char> motion = sig.motion;
    if (fix.interval_current) {
      // Integrate eq. 2.10 over the hold interval [t_j, t_{j+1}]: J_S·(ω_{j+1} − ω_j)/h =
      // k·ī_j − b·ω̄_j − c_S·sgn, where ω̄_j = (θ_{j+1} − θ_j)/h exactly. The current is read once
      // per interval, at its end (behind the RC filter): within the interval r·i + k·ω = V̄_j, so
      // ī_j = i(t_{j+1} − τ) + (k/r)·(ω(t_{j+1} − τ) − ω̄_j).
      for (std::size_t j = 0; j + 1 < n; ++j) {
        acc[j] = (spd.at[j + 1] - spd.at[j]) / sig.h_s;
        w[j] = (sig.theta[j + 1] - sig.theta[j]) / sig.h_s;
        i[j] = in.current_a[j + 1] + k_over_r * (spd.read[j + 1] - w[j]);
        s[j] = signOf(w[j]);
        const bool same = sig.motion[j] != 0 && sig.motion[j] == sig.motion[j + 1];
        motion[j] = same ? sig.motion[j] : static_cast<signed char>(0);
      }
      motion[n - 1] = 0;
      if (fix.consistent_smoothing && fix.point_speed) {
        acc = smoothed(acc, kernel);
        i = smoothed(i, kernel);
        w = smoothed(w, kernel);
        s = smoothed(s, kernel);
      } else if (fix.consistent_smoothing) {
        // acc carries the stencil smoothing of ω5 at both ends: match it, then smooth all alike.
        acc = smoothed(acc, kernel);
        i = smoothed(companion(i), kernel);
        w = smoothed(companion(w), kernel);
        s = smoothed(companion(s), kernel);
      }
    } else {
      for (std::size_t k = 0; k < n; ++k) {
        acc[k] = sig.alpha[k];
        i[k] = in.current_a[k];
        w[k] = sig.omega5[k];
        s[k] = static_cast<double>(sig.motion[k]);
      }
      if (fix.consistent_smoothing) {
        // dω/dt = D5·G·D5·θ: its regressors get G and twice the stencil smoothing.
        i = smoothed(companion(companion(i)), kernel);
        w = smoothed(companion(w), kernel);
        s = smoothed(companion(companion(s)), kernel);
      }
    }
    tq.rhs.assign(n, 0.0);
    tq.columns.assign(static_cast<std::size_t>(lay.count), Vec{});
    if (lay.k_given) {
      tq.rhs = i;
      for (double& x : tq.rhs) x *= *options.known_k_nm_per_a;
    } else {
      for (double& x : i) x = -x;
      tq.columns[static_cast<std::size_t>(lay.k)] = i;
    }
    tq.columns[static_cast<std::size_t>(lay.js)] = std::move(acc);
    tq.columns[static_cast<std::size_t>(lay.b)] = std::move(w);
    tq.columns[static_cast<std::size_t>(lay.cs)] = std::move(s);
    if (lay.offset) tq.columns[static_cast<std::size_t>(lay.off)] = Vec(n, -1.0);
    const std::size_t guard = fix.reversal_guard ? (fix.consistent_smoothing ? g_half + 3 : 3) : 0;
    tq.usable = usableRows(tq, motion, guard);
    return tq;
  };

  const std::size_t n_volt = countUsable(volt.usable);
  if (n_volt < kMinRowsPerEquation) {
    throw IdentificationRefused(
        "too few moving samples: " + std::to_string(n_volt) + " of " + std::to_string(n) +
        " usable (need " + std::to_string(kMinRowsPerEquation) +
        "); was the motor running? (threshold " +
        std::to_string(options.min_speed_counts_per_sample) + " counts/sample)");
  }

  // Preliminary voltage-only fit: k/r for the interval current, k for the torque residual scale,
  // and the voltage residual scale.
  double k_pre = lay.k_given ? *options.known_k_nm_per_a : 0.0;
  double k_over_r = 0.0;
  double sigma_v = 1.0;
  {
    const Rows vr = gather(volt, lay.count, 1.0);
    std::vector<Eigen::Index> cols{lay.r};
    if (!lay.k_given) cols.push_back(lay.k);
    const LeastSquaresResult pre = solveLeastSquares(vr.a(Eigen::all, cols), vr.rhs);
    const double r_pre = pre.x(0);
    if (!lay.k_given) k_pre = pre.x(1);
    if (r_pre > 0.0) k_over_r = k_pre / r_pre;
    sigma_v = std::sqrt(pre.rss /
                        static_cast<double>(std::max<Eigen::Index>(1, vr.a.rows() - pre.x.size())));
  }

  Balance torque = buildTorque(k_over_r, sp);
  const std::size_t n_torque = countUsable(torque.usable);
  if (n_torque < kMinRowsPerEquation) {
    throw IdentificationRefused("too few usable samples for the torque balance: " +
                                std::to_string(n_torque) + " of " + std::to_string(n));
  }

  double weight_v = 1.0;
  double weight_t = 1.0;
  LeastSquaresResult fit;
  const auto solveStacked = [&]() {
    const Rows vr = gather(volt, lay.count, weight_v);
    const Rows tr = gather(torque, lay.count, weight_t);
    Eigen::MatrixXd a(vr.a.rows() + tr.a.rows(), lay.count);
    a << vr.a, tr.a;
    Eigen::VectorXd b(vr.rhs.size() + tr.rhs.size());
    b << vr.rhs, tr.rhs;
    fit = solveLeastSquares(a, b);
  };
  if (fix.weight_balances) {
    // Torque residual scale from a fit with the preliminary k held: the torque balance alone is
    // homogeneous in [k, J_S, b, c_S] and cannot fix the scale.
    const Rows tr = gather(torque, lay.count, 1.0);
    std::vector<Eigen::Index> cols{lay.js, lay.b, lay.cs};
    if (lay.offset) cols.push_back(lay.off);
    const Eigen::VectorXd rhs = lay.k_given ? tr.rhs : Eigen::VectorXd(-k_pre * tr.a.col(lay.k));
    const LeastSquaresResult tpre = solveLeastSquares(tr.a(Eigen::all, cols), rhs);
    const double sigma_t = std::sqrt(
        tpre.rss / static_cast<double>(std::max<Eigen::Index>(1, tr.a.rows() - tpre.x.size())));
    weight_v = sigma_v > 0.0 ? 1.0 / sigma_v : 1.0;
    weight_t = sigma_t > 0.0 ? 1.0 / sigma_t : 1.0;
  }
  solveStacked();
  // Refinements: rebuild with the stacked k/r (interval current) and κ = k/(J_S·r) (duty-step
  // kinks). The corrections are small, so two passes settle them to well below the noise.
  const bool refine = !lay.k_given && (fix.interval_current || fix.duty_step_kinks);
  for (int pass = 0; refine && pass < 2; ++pass) {
    const double r_fit = fit.x(lay.r);
    const double k_fit = fit.x(lay.k);
    const double j_fit = fit.x(lay.js);
    if (!(r_fit > 0.0) || !(j_fit > 0.0)) break;
    sp = speeds(k_fit / (j_fit * r_fit));
    volt = buildVoltage(sp);
    torque = buildTorque(k_fit / r_fit, sp);
    solveStacked();
  }

  report.condition_number = fit.condition_number;
  report.n_used = countUsable(volt.usable);
  report.n_still = still;
  report.n_edge = n - still - report.n_used;

  if (!(fit.condition_number < kMaxConditionNumber)) {
    throw IdentificationRefused(
        "insufficient excitation: the regression is ill-conditioned (condition number " +
        std::to_string(fit.condition_number) + " > " + std::to_string(kMaxConditionNumber) +
        "); run a sweep that reverses and varies speed and acceleration");
  }

  // Smoothing every row with the Gaussian correlates the residuals: for slowly varying regressors
  // the variance of the estimates grows by Σ_τ ρ(τ) = (Σg)²/Σg² = 1/Σg² (≈ 2√π·σ, 12.4 for
  // σ = 3.5) over what the i.i.d. formula says. Measured: with this factor the reported standard
  // errors match the seed-to-seed spread on simulated trials (docs/identification.md).
  if (fix.consistent_smoothing) {
    double sum_g2 = 0.0;
    for (double g : kernel) sum_g2 += g * g;
    fit.covariance /= sum_g2;
  }
  const auto estimate = [&](int idx) {
    return ParameterEstimate{fit.x(idx), std::sqrt(std::max(0.0, fit.covariance(idx, idx)))};
  };
  report.r_ohm = estimate(lay.r);
  report.k_nm_per_a =
      lay.k_given ? ParameterEstimate{*options.known_k_nm_per_a, 0.0} : estimate(lay.k);
  report.js_kgm2 = estimate(lay.js);
  report.b_nm_s = estimate(lay.b);
  report.cs_nm = estimate(lay.cs);
  if (lay.offset) report.offset_nm = estimate(lay.off);

  if (report.k_nm_per_a.value < 0.0) {
    throw IdentificationRefused(
        "identified k = " + std::to_string(report.k_nm_per_a.value) +
        " N*m/A is negative: the encoder or the current sensor polarity is reversed (positive "
        "current must turn the disc in the direction of increasing counts)");
  }
  if (report.r_ohm.value <= 0.0) {
    throw IdentificationRefused("identified r = " + std::to_string(report.r_ohm.value) +
                                " ohm is not positive: check the current sensor and duty sign");
  }

  // Metrics in physical units on the rows used (section 4.5).
  {
    const Rows vr = gather(volt, lay.count, 1.0);
    const Rows tr = gather(torque, lay.count, 1.0);
    const Eigen::VectorXd ev = vr.rhs - vr.a * fit.x;
    const Eigen::VectorXd et = tr.rhs - tr.a * fit.x;
    report.mse_v2 = ev.squaredNorm() / static_cast<double>(ev.size());
    report.rmse_v = std::sqrt(report.mse_v2);
    report.mse_nm2 = et.squaredNorm() / static_cast<double>(et.size());
    report.rmse_nm = std::sqrt(report.mse_nm2);
    const double denom = vr.rhs.squaredNorm() + tr.rhs.squaredNorm();
    report.r2 = denom > 0.0 ? 1.0 - (ev.squaredNorm() + et.squaredNorm()) / denom : 0.0;
  }
  return report;
}

MotorOwnParameters recoverMotorOwn(const FitReport& fit, const RigCalibration& rig, int bolts,
                                   int nuts) {
  if (bolts < 0 || nuts < 0) {
    throw std::invalid_argument("recoverMotorOwn: negative bolt or nut count");
  }
  const double disc = rig.discInertiaKgm2(bolts, nuts);
  MotorOwnParameters own;
  // eq. 2.9: J_S = J_B + n_b·J_bolt + n_n·J_nut + J_E; the rig terms are taken as exact.
  own.je_kgm2 = {fit.js_kgm2.value - disc, fit.js_kgm2.se};
  // eq. 2.11: c_S = α + β·(J_S − J_E) + c_M, and J_S − J_E is the disc-side inertia.
  own.cm_nm = {fit.cs_nm.value - rig.alpha_nm - rig.beta_per_s2 * disc, fit.cs_nm.se};
  return own;
}

}  // namespace rapid::ident
