#pragma once
// Physical model of the RAPID bench: motor + disc + supply + sensors, sampled the way the real
// 100 Hz loop samples it. Used by the simulated-bench backend and by the identification tests as
// a plant with known parameters.
//
// Continuous plant (output-shaft side), integrated far faster than the sample rate:
//   L·di/dt = d·V_S − r·i − k·ω,       V_S = V_nom − R_int·d·i   (eq. 2.4, supply sag)
//   J_S·dω/dt = k·i − b·ω − c_S·sgn ω + τ_offset                 (eq. 2.10)
// with real stick/slip at ω = 0: the disc stays stopped while |k·i + τ_offset| ≤ stiction.
// Between reversals the plant is linear with the duty held constant, so each sub-step is
// propagated exactly with a matrix exponential (no integration error); reversals are located
// inside the sub-step.
//
// Sensors, as on the bench (section 5.3.2): the Hall current sensor's wide-band noise passes the
// 93 Hz RC filter and is then sampled by the ADC (quantised); the supply is sampled through the
// divider with noise; the encoder counts 4·CPR per turn (quantised angle).
//
// Two variants for other benches. A current-controlled drive (servo amplifier, ODrive- or moteus-
// class controller): the command is a current set-point that the drive's current loop follows
// as τ_c·di/dt = i* − i (enough voltage headroom assumed), no PWM duty, no supply sag. A linear
// axis: the same equations with position (m), speed (m/s), mass (kg), viscous (N·s/m) and
// Coulomb (N) friction and a force command (k = 1 N per unit); the scale counts position with
// `scale_per_count` (m) instead of 4·CPR per turn.

#include <cstdint>
#include <functional>
#include <random>

#include <Eigen/Dense>

#include <span>

#include "daq/sample.h"
#include "daq/trial.h"

namespace rapid::daq {

struct BenchPlantParameters {
  // Motor and load, referred to the output shaft.
  double r_ohm = 3.85;           ///< armature + driver resistance
  double k_nm_per_a = 0.361;     ///< torque / back-EMF constant
  double inductance_h = 1.1e-4;  ///< armature inductance
  double js_kgm2 = 1.934e-3;     ///< total inertia J_S (motor + disc)
  double b_nm_s = 9.5e-4;        ///< viscous friction
  double cs_nm = 7.45e-3;        ///< total Coulomb friction c_S
  double stiction_nm = 9.7e-3;   ///< breakaway torque (>= cs_nm)
  double offset_nm = 0.0;        ///< constant external torque (e.g. gravity, asymmetric drag)
  // Supply.
  double supply_nominal_v = 9.0;     ///< open-circuit supply voltage
  double supply_internal_ohm = 0.2;  ///< supply + wiring resistance (sag under load)
  // Sensors.
  int encoder_cpr = 2500;           ///< counts per revolution (x4 in quadrature)
  double current_filter_hz = 93.0;  ///< RC cut-off after the Hall sensor
  double current_noise_a = 0.005;   ///< RMS noise of the filtered current at the ADC
  double current_lsb_a = 0.00165;   ///< ADC step: 0.3 mV / 185 mV/A (16 bit over ±10 V)
  double current_offset_a = 0.0;    ///< residual offset after zeroing
  double supply_noise_v = 0.01;     ///< RMS noise of the supply reading
  double supply_lsb_v = 0.00046;    ///< ADC step through the 2:3 divider
  double substep_s = 2.0e-5;        ///< exact-propagation sub-step
  // Drive and axis variants (see the file comment).
  bool current_drive = false;          ///< the command is a current set-point (A), not a duty
  double current_loop_tau_s = 1.6e-4;  ///< the drive's current-loop time constant (1 kHz band)
  double max_current_a = 20.0;         ///< the drive's current limit (set-points are clamped)
  double scale_per_count = 0.0;        ///< > 0: a linear scale of this resolution (m per count)

  /// Throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

/// The bench, advanced in held-duty steps. Typical loop (read, then write, as the bench does):
///   for each tick: s = plant.read(); s.duty = next_duty; plant.hold(next_duty, h);
class BenchPlant {
 public:
  BenchPlant(const BenchPlantParameters& parameters, std::uint64_t seed);

  /// Samples the sensors now (time, supply, current, counts; duty left 0).
  [[nodiscard]] Sample read();
  /// Applies `duty` (clamped to [-1, 1]; with a current drive, the current set-point clamped to
  /// ±max_current_a) for `duration_s`, integrating the plant.
  void hold(double duty, double duration_s);

  // Truth, for tests.
  [[nodiscard]] double timeS() const { return time_s_; }
  [[nodiscard]] double currentA() const { return state_(kCurrent); }
  [[nodiscard]] double speedRadS() const { return state_(kSpeed); }
  [[nodiscard]] double angleRad() const { return state_(kAngle); }
  [[nodiscard]] bool stuck() const { return stuck_; }
  [[nodiscard]] const BenchPlantParameters& parameters() const { return p_; }

 private:
  static constexpr int kCurrent = 0, kSpeed = 1, kAngle = 2, kFiltered = 3, kStates = 4;
  // Inputs held over a sub-step: supply·duty drive (V), friction+offset torque (N·m), Hall noise
  // (A).
  static constexpr int kDrive = 0, kTorque = 1, kNoise = 2, kInputs = 3;
  using State = Eigen::Matrix<double, kStates, 1>;
  using Input = Eigen::Matrix<double, kInputs, 1>;
  struct Propagator {
    Eigen::Matrix<double, kStates, kStates> phi;
    Eigen::Matrix<double, kStates, kInputs> gamma;
  };

  [[nodiscard]] Propagator propagator(double duty, double dt, bool stuck) const;
  /// The two sub-step propagators for `duty`, reused while the duty stays the same: a caller
  /// that holds a duty in many short pieces (the AVR harness, tests/hil/) pays for the matrix
  /// exponentials once per duty, not once per piece.
  struct SubstepPropagators {
    double duty = 0.0;
    bool valid = false;
    Propagator moving, held;
  };
  [[nodiscard]] const SubstepPropagators& substepPropagators(double duty);
  void substep(double duty, double dt, const Propagator& moving, const Propagator& held);
  [[nodiscard]] Input inputs(double duty, double friction_sign, double noise) const;
  [[nodiscard]] double driveTorqueNm() const;

  BenchPlantParameters p_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> unit_normal_{0.0, 1.0};
  State state_ = State::Zero();
  double time_s_ = 0.0;
  bool stuck_ = true;
  double motion_sign_ = 0.0;   ///< sign of ω while moving
  double hall_noise_a_ = 0.0;  ///< per-sub-step std of the wide-band Hall noise
  double last_duty_ = 0.0;
  SubstepPropagators substep_cache_;
};

/// Runs `duties` through the plant the way the 100 Hz loop does (read row k, write duty k, hold
/// it one period) and returns the trial; metadata carries the sample rate, encoder CPR and nominal
/// supply, and what the bench knows of itself (describePlant). The acquisition session does the
/// same through the sim backend, plus pacing and safety.
Trial simulateTrial(BenchPlant& plant, std::span<const double> duties, double sample_rate_hz);

/// The same in closed loop: `command(sample, k)` gives the command written after row k is read
/// (a duty, or a current set-point with a current drive). With a current drive the trial's duty
/// column is 0 (the log holds no voltage) and its metadata says `drive: current`.
Trial simulateClosedLoop(BenchPlant& plant, std::size_t samples, double sample_rate_hz,
                         const std::function<double(const Sample&, std::size_t)>& command);

/// The trial metadata the simulated bench knows of itself: current_filter_hz,
/// motor_inductance_h, and for the variants drive: current, axis: linear with scale_m_per_count.
void describePlant(const BenchPlantParameters& p, TrialMetadata& metadata);

}  // namespace rapid::daq
