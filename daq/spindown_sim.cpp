#include "daq/spindown_sim.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "base/check.h"
#include "base/format.h"

namespace rapid::daq {
namespace {

double loadInertia(const SpindownSimOptions& o) {
  return o.jb_kgm2 + o.bolts * o.jbolt_kgm2 + o.nuts * o.jnut_kgm2;
}

/// Hand torque shape in [0, 1] at time u into the impulse, and its mean over the impulse.
double shape(HandImpulse s, double u, double d) {
  if (u < 0.0 || u >= d) return 0.0;
  switch (s) {
    case HandImpulse::kRectangle:
      return 1.0;
    case HandImpulse::kHalfSine:
      return std::sin(std::numbers::pi * u / d);
    case HandImpulse::kRampDown:
      return 1.0 - u / d;
  }
  return 0.0;
}
double shapeMean(HandImpulse s) {
  switch (s) {
    case HandImpulse::kRectangle:
      return 1.0;
    case HandImpulse::kHalfSine:
      return 2.0 / std::numbers::pi;
    case HandImpulse::kRampDown:
      return 0.5;
  }
  return 1.0;
}

}  // namespace

void SpindownSimOptions::validate() const {
  using base::Range;
  auto check = [](const char* field, auto v, const Range& range) {
    base::require(std::string("SpindownSimOptions.") + field, v, range);
  };
  check("jb_kgm2", jb_kgm2, Range::positive());
  check("alpha_nm", alpha_nm, Range::nonNegative());
  check("beta_per_s2", beta_per_s2, Range::nonNegative());
  check("jbolt_kgm2", jbolt_kgm2, Range::nonNegative());
  check("jnut_kgm2", jnut_kgm2, Range::nonNegative());
  check("viscous_nm_s", viscous_nm_s, Range::nonNegative());
  check("friction_scale", friction_scale, Range::positive());
  check("bolts", bolts, Range::closed(0, 8));
  check("nuts", nuts, Range::nonNegative());
  base::requireThat(direction == 1 || direction == -1, "SpindownSimOptions.direction", direction,
                    "+1 or -1");
  check("peak_speed_rad_s", peak_speed_rad_s, Range::positive());
  check("impulse_duration_s", impulse_duration_s, Range::positive());
  check("rest_before_s", rest_before_s, Range::nonNegative());
  check("rest_after_s", rest_after_s, Range::nonNegative());
  check("sample_rate_hz", sample_rate_hz, Range::positive());
  check("encoder_cpr", encoder_cpr, Range::positive());
  check("encoder_phase", encoder_phase, Range::rightOpen(0.0, 1.0));
  // A tenth of the sample period at most, so the step never aliases against the samples.
  check("integration_step_s", integration_step_s, Range::leftOpen(0.0, 0.1 / sample_rate_hz));
}

double spindownSlopeRadS2(const SpindownSimOptions& o) {
  const double j = loadInertia(o);
  return -o.friction_scale * (o.alpha_nm + o.beta_per_s2 * j) / j;
}

Trial simulateSpindown(const SpindownSimOptions& o) {
  o.validate();
  const double j = loadInertia(o);
  const double c = o.friction_scale * (o.alpha_nm + o.beta_per_s2 * j);
  // Size τ0 so the impulse delivers about J·ω_peak beyond what friction takes meanwhile.
  const double tau0 = (j * o.peak_speed_rad_s / o.impulse_duration_s + c) / shapeMean(o.impulse);
  // The coast lasts about ω_peak/(c/J); simulate that, with margin, plus the rests.
  const double coast_s = o.peak_speed_rad_s / (c / j);
  const double total_s = o.rest_before_s + o.impulse_duration_s + 1.3 * coast_s + o.rest_after_s;

  Trial trial;
  TrialMetadata& md = trial.metadata;
  md.set("trial_kind", "spindown");
  md.set("sample_rate_hz", base::shortestDecimal(o.sample_rate_hz));
  md.set("encoder_cpr", std::to_string(o.encoder_cpr));
  md.set("disc_bolts", std::to_string(o.bolts));
  md.set("disc_nuts", std::to_string(o.nuts));
  md.set("motor", "none (spin-down)");
  md.set("source", "simulated by daq::simulateSpindown");
  md.set("sim_jb_kgm2", base::shortestDecimal(o.jb_kgm2));
  md.set("sim_alpha_nm", base::shortestDecimal(o.alpha_nm));
  md.set("sim_beta_per_s2", base::shortestDecimal(o.beta_per_s2));
  md.set("sim_slope_rad_s2", base::shortestDecimal(spindownSlopeRadS2(o)));

  const double counts_per_rad = 4.0 * o.encoder_cpr / (2.0 * std::numbers::pi);
  const double period = 1.0 / o.sample_rate_hz;
  const auto n_samples = static_cast<std::size_t>(std::ceil(total_s / period)) + 1;
  const auto substeps = static_cast<int>(std::ceil(period / o.integration_step_s));
  const double h = period / substeps;
  trial.reserve(n_samples);
  double theta = 0.0, omega = 0.0, t = 0.0;
  for (std::size_t k = 0; k < n_samples; ++k) {
    const double t_k = static_cast<double>(k) * period;
    const auto counts =
        static_cast<std::int64_t>(std::floor(theta * counts_per_rad + o.encoder_phase));
    trial.append({t_k, 0.0, 0.0, 0.0, counts});
    for (int s = 0; s < substeps; ++s, t += h) {
      const double hand = o.direction * tau0 *
                          shape(o.impulse, t + 0.5 * h - o.rest_before_s, o.impulse_duration_s);
      double accel = 0.0;
      if (omega == 0.0) {
        // Static: friction holds the disc up to c.
        if (std::abs(hand) > c) accel = (hand - std::copysign(c, hand)) / j;
      } else {
        accel = (hand - std::copysign(c, omega) - o.viscous_nm_s * omega) / j;
      }
      double next = omega + accel * h;
      double dt_moving = h;
      if (omega != 0.0 && next * omega <= 0.0 && std::abs(hand) <= c) {
        // Friction alone stops the disc within this step: stop exactly at rest.
        dt_moving = omega / -accel;
        next = 0.0;
      }
      theta += 0.5 * (omega + next) * dt_moving;  // exact for constant acceleration
      omega = next;
    }
    t = static_cast<double>(k + 1) * period;
  }
  return trial;
}

}  // namespace rapid::daq
