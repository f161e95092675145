#include "daq/spindown_sim.h"

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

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
  auto bad = [](const char* field, double v, const char* constraint) {
    throw std::invalid_argument(std::string("SpindownSimOptions.") + field + " = " +
                                shortestDecimal(v) + ": expected " + constraint);
  };
  if (!(jb_kgm2 > 0.0)) bad("jb_kgm2", jb_kgm2, "> 0");
  if (!(alpha_nm >= 0.0)) bad("alpha_nm", alpha_nm, ">= 0");
  if (!(beta_per_s2 >= 0.0)) bad("beta_per_s2", beta_per_s2, ">= 0");
  if (!(jbolt_kgm2 >= 0.0)) bad("jbolt_kgm2", jbolt_kgm2, ">= 0");
  if (!(jnut_kgm2 >= 0.0)) bad("jnut_kgm2", jnut_kgm2, ">= 0");
  if (!(viscous_nm_s >= 0.0)) bad("viscous_nm_s", viscous_nm_s, ">= 0");
  if (!(friction_scale > 0.0)) bad("friction_scale", friction_scale, "> 0");
  if (bolts < 0 || bolts > 8) bad("bolts", bolts, "0..8");
  if (nuts < 0) bad("nuts", nuts, ">= 0");
  if (direction != 1 && direction != -1) bad("direction", direction, "+1 or -1");
  if (!(peak_speed_rad_s > 0.0)) bad("peak_speed_rad_s", peak_speed_rad_s, "> 0");
  if (!(impulse_duration_s > 0.0)) bad("impulse_duration_s", impulse_duration_s, "> 0");
  if (!(rest_before_s >= 0.0)) bad("rest_before_s", rest_before_s, ">= 0");
  if (!(rest_after_s >= 0.0)) bad("rest_after_s", rest_after_s, ">= 0");
  if (!(sample_rate_hz > 0.0)) bad("sample_rate_hz", sample_rate_hz, "> 0");
  if (encoder_cpr <= 0) bad("encoder_cpr", encoder_cpr, "> 0");
  if (!(encoder_phase >= 0.0 && encoder_phase < 1.0)) bad("encoder_phase", encoder_phase, "[0, 1)");
  if (!(integration_step_s > 0.0 && integration_step_s <= 0.1 / sample_rate_hz)) {
    bad("integration_step_s", integration_step_s, "> 0 and at most a tenth of the sample period");
  }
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
  md.set("sample_rate_hz", shortestDecimal(o.sample_rate_hz));
  md.set("encoder_cpr", std::to_string(o.encoder_cpr));
  md.set("disc_bolts", std::to_string(o.bolts));
  md.set("disc_nuts", std::to_string(o.nuts));
  md.set("motor", "none (spin-down)");
  md.set("source", "simulated by daq::simulateSpindown");
  md.set("sim_jb_kgm2", shortestDecimal(o.jb_kgm2));
  md.set("sim_alpha_nm", shortestDecimal(o.alpha_nm));
  md.set("sim_beta_per_s2", shortestDecimal(o.beta_per_s2));
  md.set("sim_slope_rad_s2", shortestDecimal(spindownSlopeRadS2(o)));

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
