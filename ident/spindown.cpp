#include "ident/spindown.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <sstream>
#include <utility>

#include "base/check.h"

namespace rapid::ident {
namespace {

std::string configName(int bolts, int nuts) {
  // Appended piecewise: GCC 12 warns falsely (-Wrestrict) on `"(" + std::to_string(...)`.
  std::string out = "(";
  out += std::to_string(bolts);
  out += " bolts, ";
  out += std::to_string(nuts);
  out += " nuts)";
  return out;
}

/// Four significant digits: refusals describe the data, they do not quote an input to correct.
std::string num(double v) {
  std::ostringstream s;
  s.precision(4);
  s << v;
  return s.str();
}

struct LineFit {
  double slope = 0.0, intercept = 0.0, slope_se = 0.0, r2 = 0.0;
};

/// Ordinary least squares y = a + s·x over [first, last], with x centred for accuracy.
LineFit fitLine(const std::vector<double>& x, const std::vector<double>& y, std::size_t first,
                std::size_t last) {
  const std::size_t n = last - first + 1;
  double mx = 0.0, my = 0.0;
  for (std::size_t i = first; i <= last; ++i) {
    mx += x[i];
    my += y[i];
  }
  mx /= static_cast<double>(n);
  my /= static_cast<double>(n);
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  for (std::size_t i = first; i <= last; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
    syy += (y[i] - my) * (y[i] - my);
  }
  LineFit f;
  f.slope = sxx > 0.0 ? sxy / sxx : 0.0;
  f.intercept = my - f.slope * mx;
  const double sse = std::max(0.0, syy - f.slope * sxy);
  f.r2 = syy > 0.0 ? 1.0 - sse / syy : 0.0;
  f.slope_se = (n > 2 && sxx > 0.0) ? std::sqrt(sse / static_cast<double>(n - 2) / sxx) : 0.0;
  return f;
}

}  // namespace

void SpindownOptions::validate() const {
  using base::Range;
  base::requireThat(lower_fraction > 0.0 && lower_fraction < upper_fraction,
                    "SpindownOptions.lower_fraction", lower_fraction,
                    "0 < lower_fraction < upper_fraction");
  base::require("SpindownOptions.upper_fraction", upper_fraction, Range::atMost(1.0));
  base::require("SpindownOptions.min_peak_speed_rad_s", min_peak_speed_rad_s, Range::positive());
  base::require("SpindownOptions.min_points", min_points, Range::atLeast(3));
  base::require("SpindownOptions.r2_warning", r2_warning, Range::closed(0.0, 1.0));
  base::requireThat(peak_smoothing_samples >= 1 && peak_smoothing_samples % 2 == 1,
                    "SpindownOptions.peak_smoothing_samples", peak_smoothing_samples,
                    "an odd number >= 1");
}

CoastDownFit fitCoastDown(const SpindownInput& in, const SpindownOptions& options) {
  options.validate();
  const std::size_t n = in.time_s.size();
  if (in.encoder_counts.size() != n) {
    throw std::invalid_argument("spin-down input: time_s has " + std::to_string(n) +
                                " rows, encoder_counts has " +
                                std::to_string(in.encoder_counts.size()));
  }
  if (in.encoder_cpr <= 0) {
    throw std::invalid_argument("spin-down input: encoder_cpr = " + std::to_string(in.encoder_cpr) +
                                ", expected > 0");
  }
  if (n < options.min_points + 1) {
    throw SpindownRefused("no detectable coast-down: only " + std::to_string(n) + " samples");
  }
  // Speed over each interval, at the interval's midpoint: for θ quadratic in t (constant
  // deceleration) the difference quotient equals ω at the midpoint exactly.
  const double rad_per_count = 2.0 * std::numbers::pi / (4.0 * in.encoder_cpr);
  const std::size_t m = n - 1;
  std::vector<double> t_mid(m), omega(m);
  for (std::size_t j = 0; j < m; ++j) {
    const double dt = in.time_s[j + 1] - in.time_s[j];
    if (!(dt > 0.0)) {
      throw std::invalid_argument("spin-down input: time does not increase at row " +
                                  std::to_string(j + 1) + " (" + num(in.time_s[j]) + " s then " +
                                  num(in.time_s[j + 1]) + " s)");
    }
    t_mid[j] = 0.5 * (in.time_s[j] + in.time_s[j + 1]);
    omega[j] =
        static_cast<double>(in.encoder_counts[j + 1] - in.encoder_counts[j]) * rad_per_count / dt;
  }

  // Peak of the smoothed speed (smoothing only locates it; the fit uses the raw speeds).
  const std::size_t half = static_cast<std::size_t>(options.peak_smoothing_samples / 2);
  std::size_t peak_j = 0;
  double peak_abs = -1.0, peak_signed = 0.0;
  for (std::size_t j = 0; j < m; ++j) {
    const std::size_t lo = j >= half ? j - half : 0;
    const std::size_t hi = std::min(m - 1, j + half);
    double sum = 0.0;
    for (std::size_t i = lo; i <= hi; ++i) sum += omega[i];
    const double avg = sum / static_cast<double>(hi - lo + 1);
    if (std::abs(avg) > peak_abs) {
      peak_abs = std::abs(avg);
      peak_signed = avg;
      peak_j = j;
    }
  }
  if (peak_abs < options.min_peak_speed_rad_s) {
    throw SpindownRefused("no detectable coast-down: the disc never turns faster than " +
                          num(options.min_peak_speed_rad_s) + " rad/s (peak " + num(peak_abs) +
                          " rad/s)");
  }
  CoastDownFit fit;
  fit.direction = peak_signed > 0.0 ? 1 : -1;
  fit.peak_speed_rad_s = peak_abs;
  std::vector<double> speed(m);  // |ω| along the spin direction; a reversal shows as negative
  for (std::size_t j = 0; j < m; ++j) speed[j] = fit.direction * omega[j];

  std::size_t start = peak_j;
  while (start < m && speed[start] > options.upper_fraction * peak_abs) ++start;
  std::size_t end = start;  // one past the last fitted sample
  while (end < m && speed[end] >= options.lower_fraction * peak_abs) ++end;
  fit.stopped = end < m;
  if (end <= start || end - start < options.min_points) {
    throw SpindownRefused("no detectable coast-down: only " +
                          std::to_string(end > start ? end - start : 0) +
                          " speed samples between " + num(100.0 * options.upper_fraction) +
                          " % and " + num(100.0 * options.lower_fraction) + " % of the peak " +
                          num(peak_abs) + " rad/s at t = " + num(t_mid[peak_j]) + " s (need " +
                          std::to_string(options.min_points) + ")");
  }
  const std::size_t last = end - 1;
  const LineFit line = fitLine(t_mid, speed, start, last);
  if (!(line.slope < 0.0)) {
    throw SpindownRefused(
        "no detectable coast-down: the speed does not decrease after the peak "
        "at t = " +
        num(t_mid[peak_j]) + " s (slope " + num(line.slope) + " rad/s^2)");
  }
  fit.first_row = start + 1;
  fit.last_row = last + 1;
  fit.n_points = end - start;
  fit.start_time_s = t_mid[start];
  fit.end_time_s = t_mid[last];
  fit.slope_rad_s2 = line.slope;
  fit.slope_se_rad_s2 = line.slope_se;
  fit.start_speed_rad_s = line.intercept + line.slope * fit.start_time_s;
  fit.end_speed_rad_s = line.intercept + line.slope * fit.end_time_s;
  fit.r2 = line.r2;
  fit.low_r2 = line.r2 < options.r2_warning;
  return fit;
}

std::vector<ConfigurationSlope> groupByConfiguration(std::span<const TrialSlope> trials,
                                                     double jbolt_kgm2, double jnut_kgm2) {
  base::require("jbolt_kgm2", jbolt_kgm2, base::Range::nonNegative());
  base::require("jnut_kgm2", jnut_kgm2, base::Range::nonNegative());
  std::map<std::pair<int, int>, ConfigurationSlope> groups;
  for (std::size_t i = 0; i < trials.size(); ++i) {
    const TrialSlope& t = trials[i];
    if (t.bolts < 0 || t.nuts < 0) {
      throw std::invalid_argument("trial " + std::to_string(i) + ": configuration " +
                                  configName(t.bolts, t.nuts) + " has a negative count");
    }
    ConfigurationSlope& g = groups[{t.bolts, t.nuts}];
    g.bolts = t.bolts;
    g.nuts = t.nuts;
    g.added_kgm2 = t.bolts * jbolt_kgm2 + t.nuts * jnut_kgm2;
    g.trials.push_back(i);
  }
  std::vector<ConfigurationSlope> out;
  for (auto& [key, g] : groups) {
    const double count = static_cast<double>(g.trials.size());
    double sum = 0.0, se2 = 0.0;
    for (std::size_t i : g.trials) {
      sum += trials[i].slope_rad_s2;
      se2 += trials[i].slope_se_rad_s2 * trials[i].slope_se_rad_s2;
    }
    g.mean_slope_rad_s2 = sum / count;
    double ss = 0.0;
    for (std::size_t i : g.trials) {
      ss += (trials[i].slope_rad_s2 - g.mean_slope_rad_s2) *
            (trials[i].slope_rad_s2 - g.mean_slope_rad_s2);
    }
    g.spread_rad_s2 = g.trials.size() > 1 ? std::sqrt(ss / (count - 1.0)) : 0.0;
    g.se_rad_s2 = std::sqrt(std::max(g.spread_rad_s2 * g.spread_rad_s2, se2 / count) / count);
    out.push_back(std::move(g));
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const auto& a, const auto& b) { return a.added_kgm2 < b.added_kgm2; });
  return out;
}

RigSolution solveRigClosedForm(double x, double y, double z, double jn_kgm2) {
  const double d = x - 2.0 * y + z;
  if (d == 0.0 || !std::isfinite(d)) {
    throw SpindownRefused("eq. 2.3: x - 2y + z = 0 (slopes " + num(x) + ", " + num(y) + ", " +
                          num(z) + " rad/s^2): J_B is undetermined");
  }
  RigSolution s;
  s.jb_kgm2.value = 2.0 * jn_kgm2 * (y - z) / d;
  s.alpha_nm.value = -2.0 * jn_kgm2 * (x - y) * (y - z) * (x - z) / (d * d);
  s.beta_per_s2.value = 2.0 * (x - y) * (y - z) / d - y;
  s.gamma_nm = s.alpha_nm.value + s.beta_per_s2.value * s.jb_kgm2.value;
  return s;
}

RigSolution solveRig(std::span<const ConfigurationSlope> configs_in) {
  std::vector<ConfigurationSlope> c(configs_in.begin(), configs_in.end());
  std::stable_sort(c.begin(), c.end(),
                   [](const auto& a, const auto& b) { return a.added_kgm2 < b.added_kgm2; });
  const std::size_t n = c.size();
  std::string listing;
  std::size_t distinct = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (i == 0 || c[i].added_kgm2 > c[i - 1].added_kgm2 * (1.0 + 1e-9) + 1e-15) ++distinct;
    listing += (i ? ", " : "") + configName(c[i].bolts, c[i].nuts);
  }
  if (distinct < 3) {
    throw SpindownRefused("need at least 3 disc configurations of different inertia, got " +
                          std::to_string(distinct) + (n ? ": " + listing : std::string()));
  }
  Eigen::VectorXd s(n), se(n), dj(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<Eigen::Index>(i);
    s(k) = c[i].mean_slope_rad_s2;
    dj(k) = c[i].added_kgm2;
    if (!(s(k) < 0.0)) {
      throw SpindownRefused("configuration " + configName(c[i].bolts, c[i].nuts) + ": mean slope " +
                            num(s(k)) + " rad/s^2 is not a deceleration");
    }
    // A zero error (one noiseless trial) would give it infinite weight: floor it.
    se(k) = std::max(c[i].se_rad_s2, 1e-6 * std::abs(s(k)));
  }

  // Which configuration contradicts the model: with α > 0, J_B > 0 the deceleration
  // −s = α/J + β falls with ΔJ and is convex in it.
  auto diagnose = [&]() -> std::string {
    for (std::size_t i = 0; i + 1 < n; ++i) {
      if (-c[i + 1].mean_slope_rad_s2 >= -c[i].mean_slope_rad_s2 &&
          c[i + 1].added_kgm2 > c[i].added_kgm2) {
        return "configuration " + configName(c[i + 1].bolts, c[i + 1].nuts) +
               " decelerates no slower (" + num(c[i + 1].mean_slope_rad_s2) +
               " rad/s^2) than the lighter " + configName(c[i].bolts, c[i].nuts) + " (" +
               num(c[i].mean_slope_rad_s2) + " rad/s^2); check its disc_bolts/disc_nuts";
      }
    }
    for (std::size_t i = 1; i + 1 < n; ++i) {
      const auto k = static_cast<Eigen::Index>(i);
      const double left = (s(k) - s(k - 1)) / (c[i].added_kgm2 - c[i - 1].added_kgm2);
      const double right = (s(k + 1) - s(k)) / (c[i + 1].added_kgm2 - c[i].added_kgm2);
      if (!(left > right)) {
        return "configuration " + configName(c[i].bolts, c[i].nuts) + " (slope " +
               num(c[i].mean_slope_rad_s2) +
               " rad/s^2) is inconsistent with its neighbours under c = alpha + beta*J (the "
               "deceleration must fall with load, and by less at each step)";
      }
    }
    return "the slopes are inconsistent with c = alpha + beta*J";
  };
  auto refuseContradictory = [&](double jb) -> void {
    throw SpindownRefused("contradictory spin-down data: J_B = " + num(jb) +
                          " kg*m^2 is not positive; " + diagnose());
  };
  auto refuseRankDeficient = [&]() -> void {
    throw SpindownRefused("the configurations " + listing +
                          " do not determine J_B, alpha and beta (rank-deficient): " + diagnose());
  };

  // Stage 1: the linear form in (J_B, γ, β), rows weighted by 1/(J_i·se_i), columns scaled.
  Eigen::MatrixXd a(n, 3);
  Eigen::VectorXd rhs(n);
  a.col(0) = s;
  a.col(1).setOnes();
  a.col(2) = dj;
  rhs = -dj.cwiseProduct(s);
  Eigen::Vector3d col_scale;
  for (int j = 0; j < 3; ++j) {
    const double norm = a.col(j).norm();
    col_scale(j) = norm > 0.0 ? norm : 1.0;
  }
  double jb = 0.0;
  Eigen::Vector3d theta = Eigen::Vector3d::Zero();
  for (int iter = 0; iter < 6; ++iter) {
    Eigen::VectorXd w(n);
    for (Eigen::Index k = 0; k < static_cast<Eigen::Index>(n); ++k) {
      const double j_total = iter == 0 ? 1.0 : jb + dj(k);
      w(k) = 1.0 / (j_total * se(k));
    }
    const Eigen::MatrixXd aw = w.asDiagonal() * a * col_scale.cwiseInverse().asDiagonal();
    Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(aw);
    if (qr.rank() < 3) refuseRankDeficient();
    theta = qr.solve(w.asDiagonal() * rhs).cwiseQuotient(col_scale);
    jb = theta(0);
    if (!(jb > 0.0)) refuseContradictory(jb);
  }

  // Stage 2: Gauss–Newton on ŝ_i = −(α/J_i + β), residuals (s_i − ŝ_i)/se_i.
  Eigen::Vector3d p(jb, theta(1) - theta(2) * jb, theta(2));  // (J_B, α, β)
  Eigen::Vector3d p_scale = p.cwiseAbs().cwiseMax(Eigen::Vector3d::Constant(1e-12));
  Eigen::MatrixXd jac(n, 3);
  Eigen::VectorXd r(n);
  auto evaluate = [&](const Eigen::Vector3d& q) {
    for (Eigen::Index k = 0; k < static_cast<Eigen::Index>(n); ++k) {
      const double j_total = q(0) + dj(k);
      const double pred = -(q(1) / j_total + q(2));
      r(k) = (s(k) - pred) / se(k);
      // ∂r/∂q = −(∂ŝ/∂q)/se, with ∂ŝ/∂J_B = α/J², ∂ŝ/∂α = −1/J, ∂ŝ/∂β = −1; scaled columns.
      jac(k, 0) = -(q(1) / (j_total * j_total)) / se(k) * p_scale(0);
      jac(k, 1) = (1.0 / j_total) / se(k) * p_scale(1);
      jac(k, 2) = 1.0 / se(k) * p_scale(2);
    }
  };
  for (int iter = 0; iter < 50; ++iter) {
    evaluate(p);
    Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(jac);
    if (qr.rank() < 3) refuseRankDeficient();
    const Eigen::Vector3d step = -qr.solve(r);
    // Halve the step until J_B stays positive and χ² does not grow.
    double factor = 1.0;
    const double chi2_before = r.squaredNorm();
    Eigen::Vector3d next = p;
    for (int h = 0; h < 30; ++h, factor *= 0.5) {
      next = p + factor * step.cwiseProduct(p_scale);
      if (next(0) <= 0.0) continue;
      evaluate(next);
      if (r.squaredNorm() <= chi2_before * (1.0 + 1e-12)) break;
    }
    const bool converged = (factor * step).cwiseAbs().maxCoeff() < 1e-12;
    p = next;
    if (converged) break;
  }
  if (!(p(0) > 0.0)) refuseContradictory(p(0));
  evaluate(p);

  RigSolution out;
  out.chi2 = r.squaredNorm();
  out.dof = static_cast<int>(n) - 3;
  const Eigen::Matrix3d normal = jac.transpose() * jac;
  Eigen::LDLT<Eigen::Matrix3d> ldlt(normal);
  if (ldlt.info() != Eigen::Success) {
    throw SpindownRefused("the configurations " + listing +
                          " do not determine J_B, alpha and beta (singular normal matrix)");
  }
  Eigen::Matrix3d cov = ldlt.solve(Eigen::Matrix3d::Identity());
  cov = p_scale.asDiagonal() * cov * p_scale.asDiagonal();
  if (out.dof > 0 && out.chi2 / out.dof > 1.0) cov *= out.chi2 / out.dof;
  out.jb_kgm2 = {p(0), std::sqrt(std::max(0.0, cov(0, 0)))};
  out.alpha_nm = {p(1), std::sqrt(std::max(0.0, cov(1, 1)))};
  out.beta_per_s2 = {p(2), std::sqrt(std::max(0.0, cov(2, 2)))};
  out.gamma_nm = p(1) + p(2) * p(0);
  for (Eigen::Index k = 0; k < static_cast<Eigen::Index>(n); ++k) {
    out.predicted_slope_rad_s2.push_back(-(p(1) / (p(0) + dj(k)) + p(2)));
  }
  if (p(1) < 0.0) {
    out.warnings.push_back("alpha = " + num(p(1)) +
                           " N*m is negative (non-physical): the load-independent friction is "
                           "not resolved by these configurations");
  }
  if (p(2) < 0.0) {
    out.warnings.push_back("beta = " + num(p(2)) +
                           " N*m/(kg*m^2) is negative: friction falls with load (non-physical)");
  }
  return out;
}

}  // namespace rapid::ident
