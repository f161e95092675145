#include "ident/validation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include <unsupported/Eigen/MatrixFunctions>

#include "base/numeric.h"
#include "ident/motor_fit_stages.h"
#include "ident/signal.h"

namespace rapid::ident {
namespace {

using base::kNaN;
constexpr int kSubsteps = 16;

double radPerCount(const FitInput& in) {
  return in.units_per_count > 0.0 ? in.units_per_count
                                  : 2.0 * std::numbers::pi / (4.0 * in.encoder_cpr);
}

std::vector<double> measuredSpeed(const FitInput& in) {
  const std::size_t n = in.time_s.size();
  const double rad = radPerCount(in);
  std::vector<double> theta(n), speed(n);
  for (std::size_t k = 0; k < n; ++k) theta[k] = static_cast<double>(in.encoder_counts[k]) * rad;
  fourthOrderDerivative(theta, 1.0 / in.sample_rate_hz, speed);
  return speed;
}

/// The exact sub-step propagator of x' = A·x + B·u (u held): expm([[A, B], [0, 0]]·dt).
struct Propagator {
  Eigen::MatrixXd phi, gamma;
};
Propagator propagator(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double dt) {
  const Eigen::Index n = a.rows(), m = b.cols();
  Eigen::MatrixXd aug = Eigen::MatrixXd::Zero(n + m, n + m);
  aug.topLeftCorner(n, n) = a * dt;
  aug.topRightCorner(n, m) = b * dt;
  const Eigen::MatrixXd e = aug.exp();
  return {e.topLeftCorner(n, n), e.topRightCorner(n, m)};
}

}  // namespace

MotorModel MotorModel::fromFit(const FitReport& fit, const FitOptions& options) {
  MotorModel m;
  m.r_ohm = fit.r_ohm.value;
  m.k_nm_per_a = fit.k_nm_per_a.value;
  m.js_kgm2 = fit.js_kgm2.value;
  m.b_nm_s = fit.b_nm_s.value;
  m.cs_nm = fit.cs_nm.value;
  m.offset_nm = fit.offset_nm ? fit.offset_nm->value : 0.0;
  m.inductance_h = fit.electrical_tau_s > 0.0 ? options.inductance_h.value_or(0.0) : 0.0;
  m.current_filter_tau_s = fit.current_filter_tau_s;
  m.torque_only = fit.torque_only;
  return m;
}

SimulatedResponse simulateMotor(const MotorModel& model, const FitInput& in) {
  const std::size_t n = in.time_s.size();
  if (in.duty.size() != n || in.supply_v.size() != n || in.current_a.size() != n ||
      in.encoder_counts.size() != n) {
    throw std::invalid_argument("simulateMotor: the five columns differ in length");
  }
  if (!(model.js_kgm2 > 0.0) || (!model.torque_only && !(model.r_ohm > 0.0))) {
    throw std::invalid_argument("simulateMotor: the model needs J_S > 0 and r > 0");
  }
  if (!(in.sample_rate_hz > 0.0)) throw std::invalid_argument("simulateMotor: bad sample rate");
  const double h = 1.0 / in.sample_rate_hz;
  const double k = model.k_nm_per_a, j = model.js_kgm2, r = model.r_ohm;
  const bool inductive = !model.torque_only && model.inductance_h > 0.0;
  const bool sensor = !model.torque_only && model.current_filter_tau_s > 0.0;
  // States: ω, [i], [y (sensor)]; inputs: drive (V, or the current for torque-only), friction
  // sign s, 1 (offset).
  const Eigen::Index w_idx = 0, i_idx = 1;
  const Eigen::Index y_idx = inductive ? 2 : 1;
  const Eigen::Index states = 1 + (inductive ? 1 : 0) + (sensor ? 1 : 0);
  enum : Eigen::Index { kDrive, kSign, kOne, kInputs };
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(states, states);
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(states, kInputs);
  // J·ω' = k·i − b·ω − c·s + τ_0 (eq. 2.10); L·i' = V − r·i − k·ω (eq. 2.4).
  a(w_idx, w_idx) = -model.b_nm_s / j;
  b(w_idx, kSign) = -model.cs_nm / j;
  b(w_idx, kOne) = model.offset_nm / j;
  if (model.torque_only) {
    b(w_idx, kDrive) = k / j;
  } else if (inductive) {
    a(w_idx, i_idx) = k / j;
    a(i_idx, i_idx) = -r / model.inductance_h;
    a(i_idx, w_idx) = -k / model.inductance_h;
    b(i_idx, kDrive) = 1.0 / model.inductance_h;
  } else {  // i = (V − k·ω)/r
    a(w_idx, w_idx) -= k * k / (r * j);
    b(w_idx, kDrive) = k / (r * j);
  }
  if (sensor) {
    const double tau = model.current_filter_tau_s;
    a(y_idx, y_idx) = -1.0 / tau;
    if (inductive) {
      a(y_idx, i_idx) = 1.0 / tau;
    } else {
      a(y_idx, w_idx) = -k / (r * tau);
      b(y_idx, kDrive) = 1.0 / (r * tau);
    }
  }
  Eigen::MatrixXd a_stuck = a, b_stuck = b;
  a_stuck.row(w_idx).setZero();
  b_stuck.row(w_idx).setZero();
  const double dt = h / kSubsteps;
  const Propagator moving = propagator(a, b, dt);
  const Propagator stuck = propagator(a_stuck, b_stuck, dt);

  const std::vector<double> speed = measuredSpeed(in);
  SimulatedResponse out;
  out.speed_rad_s.assign(n, kNaN);
  out.current_a.assign(n, kNaN);
  std::size_t k0 = 0;
  while (k0 < n && !std::isfinite(speed[k0])) ++k0;
  if (k0 + 1 >= n) return out;
  Eigen::VectorXd x = Eigen::VectorXd::Zero(states);
  x(w_idx) = speed[k0];
  if (inductive) x(i_idx) = in.current_a[k0];
  if (sensor) x(y_idx) = in.current_a[k0];
  // At rest when the measured speed is below one count per sample.
  bool is_stuck = std::abs(speed[k0]) < radPerCount(in) / h;
  if (is_stuck) x(w_idx) = 0.0;
  double sign = base::signOf(x(w_idx));
  const auto current = [&](const Eigen::VectorXd& state, double drive) {
    if (model.torque_only) return drive;
    return inductive ? state(i_idx) : (drive - k * state(w_idx)) / r;
  };
  const auto record = [&](std::size_t row, double drive) {
    out.speed_rad_s[row] = x(w_idx);
    if (!model.torque_only) out.current_a[row] = sensor ? x(y_idx) : current(x, drive);
  };
  Eigen::Vector3d u;
  for (std::size_t row = k0; row + 1 < n; ++row) {
    // The drive over interval [t_row, t_row+1): V̄ = duty·(supply read at its end), or the
    // current a current drive held (read at its end).
    const double drive =
        model.torque_only ? in.current_a[row + 1] : in.duty[row] * in.supply_v[row + 1];
    if (!std::isfinite(drive)) break;
    if (row == k0) record(row, drive);
    for (int sub = 0; sub < kSubsteps; ++sub) {
      if (is_stuck) {
        u << drive, 0.0, 1.0;
        x = stuck.phi * x + stuck.gamma * u;
        x(w_idx) = 0.0;
        const double torque = k * current(x, drive) + model.offset_nm;
        if (std::abs(torque) > model.cs_nm) {  // breakaway
          is_stuck = false;
          sign = base::signOf(torque);
        }
        continue;
      }
      u << drive, sign, 1.0;
      x = moving.phi * x + moving.gamma * u;
      if (base::signOf(x(w_idx)) != sign) {  // ω reached zero in this sub-step: stick or reverse
        x(w_idx) = 0.0;
        const double torque = k * current(x, drive) + model.offset_nm;
        if (std::abs(torque) <= model.cs_nm) {
          is_stuck = true;
          sign = 0.0;
        } else {
          sign = base::signOf(torque);
        }
      }
    }
    record(row + 1, drive);
  }
  return out;
}

double compareFitPercent(std::span<const double> measured, std::span<const double> simulated) {
  const std::size_t n = std::min(measured.size(), simulated.size());
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t k = 0; k < n; ++k) {
    if (std::isfinite(measured[k]) && std::isfinite(simulated[k])) {
      sum += measured[k];
      ++count;
    }
  }
  if (count < 2) return kNaN;
  const double mean = sum / static_cast<double>(count);
  double err2 = 0.0, var2 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    if (std::isfinite(measured[k]) && std::isfinite(simulated[k])) {
      err2 += (measured[k] - simulated[k]) * (measured[k] - simulated[k]);
      var2 += (measured[k] - mean) * (measured[k] - mean);
    }
  }
  if (!(var2 > 0.0)) return kNaN;
  return 100.0 * (1.0 - std::sqrt(err2) / std::sqrt(var2));
}

namespace {

/// The balances of `in` evaluated with the model's parameters: RMS of each balance's residual on
/// its usable (smoothed, strided) rows, as FitReport's rmse_v and rmse_nm.
std::pair<double, double> balanceResiduals(const FitReport& fit, const FitOptions& options,
                                           const FitInput& in) {
  const Corrections fix = options.effectiveCorrections();
  FitWorkspace::Buffers ws;
  const std::optional<double> r_for_tau =
      fit.torque_only ? std::nullopt : std::optional<double>(fit.r_ohm.value);
  const stages::Signals sig = stages::computeSignals(in, options, fix, ws, r_for_tau);
  stages::computeRegressorSignals(in, sig, fix, ws);
  const stages::BalanceComponents volt = fit.torque_only
                                             ? stages::BalanceComponents{}
                                             : stages::voltageBalance(in, sig, options, fix, ws);
  const stages::BalanceComponents tq = stages::torqueBalance(in, sig, options, fix, ws);
  const stages::Layout lay =
      stages::Layout::make(fit.k_was_given, fit.offset_nm.has_value(), fit.torque_only);
  const stages::StackedSystem system(volt, tq, lay, fit.k_nm_per_a.value);
  Eigen::VectorXd x = Eigen::VectorXd::Zero(lay.count);
  if (lay.r >= 0) x(lay.r) = fit.r_ohm.value;
  if (lay.k >= 0) x(lay.k) = fit.k_nm_per_a.value;
  x(lay.js) = fit.js_kgm2.value;
  x(lay.b) = fit.b_nm_s.value;
  x(lay.cs) = fit.cs_nm.value;
  if (lay.offset) x(lay.off) = fit.offset_nm->value;
  stages::Refinement c;
  const double k = fit.k_nm_per_a.value, r = fit.r_ohm.value, js = fit.js_kgm2.value;
  if (stages::correctsKinks(fix)) c.kappa = fit.torque_only ? k / js : k / (js * r);
  if (fix.interval_current && !fit.torque_only) {
    c.rho = k / r;
    c.inv_r = 1.0 / r;
  }
  if (fit.current_lag_s) c.current_lag = fit.current_lag_s->value / sig.h_s;
  const stages::Rows tr = system.torqueRows(c, 1.0);
  const double torque_rmse =
      std::sqrt((tr.rhs - tr.a * x).squaredNorm() / static_cast<double>(tq.rows));
  if (fit.torque_only) return {kNaN, torque_rmse};
  const stages::Rows vr = system.voltageRows(c, 1.0);
  const double voltage_rmse =
      std::sqrt((vr.rhs - vr.a * x).squaredNorm() / static_cast<double>(volt.rows));
  return {voltage_rmse, torque_rmse};
}

}  // namespace

ValidationReport validateMotor(const FitReport& fit, const FitOptions& options,
                               const FitInput& estimation, const FitInput& validation) {
  const MotorModel model = MotorModel::fromFit(fit, options);
  ValidationReport v;
  v.n_samples = validation.time_s.size();
  const auto fits = [&](const FitInput& in, double& speed_fit, double& current_fit) {
    const SimulatedResponse sim = simulateMotor(model, in);
    speed_fit = compareFitPercent(measuredSpeed(in), sim.speed_rad_s);
    current_fit = model.torque_only ? kNaN : compareFitPercent(in.current_a, sim.current_a);
  };
  fits(validation, v.speed_fit_pct, v.current_fit_pct);
  fits(estimation, v.estimation_speed_fit_pct, v.estimation_current_fit_pct);
  try {
    const auto [voltage_rmse, torque_rmse] = balanceResiduals(fit, options, validation);
    v.voltage_rmse_v = voltage_rmse;
    v.torque_rmse_nm = torque_rmse;
  } catch (const IdentificationRefused& e) {
    throw IdentificationRefused(std::string("validation trial: ") + e.what());
  }
  char buf[160];
  if (!(v.speed_fit_pct >= kPoorSpeedFitPercent)) {
    std::snprintf(buf, sizeof buf, "validation speed fit %.1f %% is below %.0f %%", v.speed_fit_pct,
                  kPoorSpeedFitPercent);
    v.poor = true;
    v.reason = buf;
  } else if (v.speed_fit_pct < v.estimation_speed_fit_pct - kPoorFitDropPercent) {
    std::snprintf(buf, sizeof buf,
                  "validation speed fit %.1f %% is more than %.0f points below the estimation "
                  "trial's %.1f %%",
                  v.speed_fit_pct, kPoorFitDropPercent, v.estimation_speed_fit_pct);
    v.poor = true;
    v.reason = buf;
  }
  return v;
}

}  // namespace rapid::ident
