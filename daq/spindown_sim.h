#pragma once
// Simulated spin-down trials (section 2.1) for tests and fixtures: the bare rig (motor removed)
// at rest, spun by hand, coasting to rest under Coulomb friction, at rest again, recorded as the
// 100 Hz loop would record it (quadrature encoder quantised to 4·CPR counts per turn).
//
// Plant: J·dω/dt = τ_hand(t) − c·sgn ω − b·ω with J = J_B + n_b·J_Bolt + n_n·J_Nut and
// c = α + β·J (eqs. 2.1, 2.2, 2.9). At rest the disc stays at rest while |τ_hand| ≤ c.

#include <cstdint>

#include "daq/trial.h"

namespace rapid::daq {

enum class HandImpulse {
  kRectangle,  ///< constant torque for the impulse duration
  kHalfSine,   ///< τ0·sin(π·t/d)
  kRampDown,   ///< τ0·(1 − t/d): a hand that lets go gradually
};

struct SpindownSimOptions {
  // The rig (truth).
  double jb_kgm2 = 3.37e-5;
  double alpha_nm = 1.72e-3;
  double beta_per_s2 = 2.68;
  double jbolt_kgm2 = 8.4671e-5;
  double jnut_kgm2 = 2.4914e-5;
  double viscous_nm_s = 0.0;  ///< b; the seed found it negligible, tests may add some
  /// This trial's friction is friction_scale·(α + β·J): real bearings vary from trial to trial
  /// (temperature, direction, where the balls sit), which is what the per-configuration spread
  /// of slopes measures.
  double friction_scale = 1.0;
  // The configuration.
  int bolts = 0;
  int nuts = 0;
  // The trial.
  int direction = 1;               ///< +1 spins towards increasing counts, −1 the other way
  double peak_speed_rad_s = 30.0;  ///< the impulse is sized to reach about this speed
  HandImpulse impulse = HandImpulse::kHalfSine;
  double impulse_duration_s = 0.15;
  double rest_before_s = 0.5;
  double rest_after_s = 0.5;  ///< after the disc has stopped
  double sample_rate_hz = 100.0;
  int encoder_cpr = 2500;
  double encoder_phase = 0.3;  ///< fractional count offset of the start angle, in [0, 1)
  double integration_step_s = 1e-4;
  /// Throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

/// A trial with `trial_kind: spindown`, `disc_bolts`, `disc_nuts`, `sample_rate_hz`,
/// `encoder_cpr` and the simulated truth in `sim_*` keys; duty, supply and current are zero
/// (no motor). Throws std::invalid_argument for invalid options.
Trial simulateSpindown(const SpindownSimOptions& options);

/// The coast-down slope d|ω|/dt = −(c/J) of the plant without viscous friction (rad/s²).
double spindownSlopeRadS2(const SpindownSimOptions& options);

}  // namespace rapid::daq
