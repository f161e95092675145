#include "daq/bench_model.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include <unsupported/Eigen/MatrixFunctions>

#include "base/check.h"
#include "base/format.h"
#include "base/numeric.h"

namespace rapid::daq {
namespace {

double quantize(double value, double lsb) {
  return lsb > 0.0 ? std::round(value / lsb) * lsb : value;
}

}  // namespace

void BenchPlantParameters::validate() const {
  using base::Range;
  auto check = [](const char* field, double v, const Range& range) {
    base::require(std::string("BenchPlantParameters.") + field, v, range);
  };
  check("r_ohm", r_ohm, Range::positive());
  check("k_nm_per_a", k_nm_per_a, Range::positive());
  check("inductance_h", inductance_h, Range::positive());
  check("js_kgm2", js_kgm2, Range::positive());
  check("b_nm_s", b_nm_s, Range::nonNegative());
  check("cs_nm", cs_nm, Range::nonNegative());
  check("stiction_nm", stiction_nm, Range::atLeast(cs_nm));
  check("supply_nominal_v", supply_nominal_v, Range::positive());
  check("supply_internal_ohm", supply_internal_ohm, Range::nonNegative());
  base::require("BenchPlantParameters.encoder_cpr", encoder_cpr, Range::positive());
  check("current_filter_hz", current_filter_hz, Range::positive());
  check("current_noise_a", current_noise_a, Range::nonNegative());
  check("current_lsb_a", current_lsb_a, Range::nonNegative());
  check("supply_noise_v", supply_noise_v, Range::nonNegative());
  check("supply_lsb_v", supply_lsb_v, Range::nonNegative());
  check("substep_s", substep_s, Range::leftOpen(0.0, 1e-3));
}

BenchPlant::BenchPlant(const BenchPlantParameters& parameters, std::uint64_t seed)
    : p_(parameters), rng_(seed) {
  p_.validate();
  const double tau_filter_s = 1.0 / (2.0 * std::numbers::pi * p_.current_filter_hz);
  // White noise held over a sub-step dt with std σ_n gives, after a first-order filter with time
  // constant τ ≫ dt, a stationary variance σ_n²·dt/(2τ); invert that for the requested RMS.
  hall_noise_a_ = p_.current_noise_a * std::sqrt(2.0 * tau_filter_s / p_.substep_s);
}

double BenchPlant::driveTorqueNm() const {
  return p_.k_nm_per_a * state_(kCurrent) + p_.offset_nm;
}

BenchPlant::Input BenchPlant::inputs(double duty, double friction_sign, double noise) const {
  Input u;
  u << duty * p_.supply_nominal_v, -p_.cs_nm * friction_sign + p_.offset_nm, noise;
  return u;
}

BenchPlant::Propagator BenchPlant::propagator(double duty, double dt, bool stuck) const {
  // Exact zero-order-hold propagation of the linear plant: expm([[A, B], [0, 0]]·dt).
  constexpr int n = kStates + kInputs;
  Eigen::Matrix<double, n, n> m = Eigen::Matrix<double, n, n>::Zero();
  const double tau_filter_s = 1.0 / (2.0 * std::numbers::pi * p_.current_filter_hz);
  const double l = p_.inductance_h;
  // Supply sag folds into an effective series resistance d²·R_int while the duty is held.
  m(kCurrent, kCurrent) = -(p_.r_ohm + duty * duty * p_.supply_internal_ohm) / l;
  m(kCurrent, kDrive + kStates) = 1.0 / l;
  if (!stuck) {
    m(kCurrent, kSpeed) = -p_.k_nm_per_a / l;
    m(kSpeed, kCurrent) = p_.k_nm_per_a / p_.js_kgm2;
    m(kSpeed, kSpeed) = -p_.b_nm_s / p_.js_kgm2;
    m(kSpeed, kTorque + kStates) = 1.0 / p_.js_kgm2;
    m(kAngle, kSpeed) = 1.0;
  }
  m(kFiltered, kCurrent) = 1.0 / tau_filter_s;
  m(kFiltered, kFiltered) = -1.0 / tau_filter_s;
  m(kFiltered, kNoise + kStates) = 1.0 / tau_filter_s;
  const Eigen::Matrix<double, n, n> e = (m * dt).exp();
  return {e.topLeftCorner<kStates, kStates>(), e.topRightCorner<kStates, kInputs>()};
}

void BenchPlant::substep(double duty, double dt, const Propagator& moving, const Propagator& held) {
  const double noise = hall_noise_a_ * unit_normal_(rng_);
  if (stuck_) {
    state_ = held.phi * state_ + held.gamma * inputs(duty, 0.0, noise);
    state_(kSpeed) = 0.0;
    const double drive = driveTorqueNm();
    if (std::abs(drive) > p_.stiction_nm) {  // breakaway
      stuck_ = false;
      motion_sign_ = base::signOf(drive);
    }
    return;
  }
  const State before = state_;
  state_ = moving.phi * state_ + moving.gamma * inputs(duty, motion_sign_, noise);
  if (base::signOf(state_(kSpeed)) == motion_sign_) return;
  // ω reached zero inside the sub-step: redo the part up to the reversal exactly, then decide
  // between sticking and reversing (Karnopp-style stick/slip).
  const double fraction = std::clamp(before(kSpeed) / (before(kSpeed) - state_(kSpeed)), 0.0, 1.0);
  state_ = before;
  const double t_reverse = fraction * dt;
  if (t_reverse > 0.0) {
    const Propagator part = propagator(duty, t_reverse, false);
    state_ = part.phi * state_ + part.gamma * inputs(duty, motion_sign_, noise);
  }
  state_(kSpeed) = 0.0;
  const double drive = driveTorqueNm();
  const double rest = dt - t_reverse;
  if (std::abs(drive) <= p_.stiction_nm) {
    stuck_ = true;
    motion_sign_ = 0.0;
    if (rest > 0.0) {
      const Propagator part = propagator(duty, rest, true);
      state_ = part.phi * state_ + part.gamma * inputs(duty, 0.0, noise);
      state_(kSpeed) = 0.0;
    }
  } else {
    motion_sign_ = base::signOf(drive);
    if (rest > 0.0) {
      const Propagator part = propagator(duty, rest, false);
      state_ = part.phi * state_ + part.gamma * inputs(duty, motion_sign_, noise);
    }
  }
}

void BenchPlant::hold(double duty, double duration_s) {
  if (!(duration_s >= 0.0) || !std::isfinite(duration_s)) {
    throw std::invalid_argument("BenchPlant::hold: duration_s = " + std::to_string(duration_s) +
                                ": expected a finite value >= 0");
  }
  if (!std::isfinite(duty)) throw std::invalid_argument("BenchPlant::hold: duty is not finite");
  duty = std::clamp(duty, -1.0, 1.0);
  last_duty_ = duty;
  const auto steps = static_cast<long>(std::floor(duration_s / p_.substep_s));
  const double remainder = duration_s - static_cast<double>(steps) * p_.substep_s;
  if (steps > 0) {
    const Propagator moving = propagator(duty, p_.substep_s, false);
    const Propagator held = propagator(duty, p_.substep_s, true);
    for (long s = 0; s < steps; ++s) substep(duty, p_.substep_s, moving, held);
  }
  if (remainder > 1e-12) {
    substep(duty, remainder, propagator(duty, remainder, false), propagator(duty, remainder, true));
  }
  time_s_ += duration_s;
}

Sample BenchPlant::read() {
  Sample s;
  s.time_s = time_s_;
  const double supply_v =
      p_.supply_nominal_v - p_.supply_internal_ohm * last_duty_ * state_(kCurrent);
  // Quantised readings rounded to a decimal grid far below one ADC step, so trial files hold
  // short decimals (0.00495, not 0.0049499999999999995) as a logger would write them.
  s.supply_v =
      std::round(quantize(supply_v + p_.supply_noise_v * unit_normal_(rng_), p_.supply_lsb_v) *
                 1e6) /
      1e6;
  s.current_a =
      std::round(quantize(state_(kFiltered) + p_.current_offset_a, p_.current_lsb_a) * 1e7) / 1e7;
  const double counts_per_rad = 4.0 * p_.encoder_cpr / (2.0 * std::numbers::pi);
  s.encoder_counts = static_cast<std::int64_t>(std::floor(state_(kAngle) * counts_per_rad));
  return s;
}

Trial simulateTrial(BenchPlant& plant, std::span<const double> duties, double sample_rate_hz) {
  if (!(sample_rate_hz > 0.0))
    throw std::invalid_argument("simulateTrial: sample rate must be > 0");
  Trial trial;
  trial.metadata.set("trial_kind", "sweep");
  trial.metadata.set("sample_rate_hz", base::shortestDecimal(sample_rate_hz));
  trial.metadata.set("encoder_cpr", std::to_string(plant.parameters().encoder_cpr));
  trial.metadata.set("supply_nominal_v",
                     base::shortestDecimal(plant.parameters().supply_nominal_v));
  trial.reserve(duties.size());
  const double h = 1.0 / sample_rate_hz;
  const double t0 = plant.timeS();
  for (std::size_t k = 0; k < duties.size(); ++k) {
    Sample s = plant.read();
    s.time_s = t0 + static_cast<double>(k) * h;  // the loop's nominal tick time
    s.duty = std::clamp(duties[k], -1.0, 1.0);
    trial.append(s);
    plant.hold(s.duty, h);
  }
  return trial;
}

}  // namespace rapid::daq
