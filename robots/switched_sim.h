#pragma once
// The closed loop shared by the switched-constraint platforms (Switchblade, Switchbot, the MIP
// with backlash): the nonlinear plant in full coordinates (robots/lagrangian_switched.h)
// integrated with fixed-step RK4, modes resolved after every step and again at every control
// sample under the new duty (a release the duty's jump causes happens at the sample, not one
// step later), a discrete controller at 1/h with zero-order hold, and the sensing in ONE
// replaceable function (`Sensing`; ideal by default). Scenarios state an end condition;
// `evaluateEndCondition` says whether a run reached it: the condition must hold from some time on
// to the end of the run, for at least `hold_s`.

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "robots/lagrangian_switched.h"
#include "robots/sensors.h"

namespace rapid::robots {

/// What the controller sees of the plant, in the plant's coordinates.
struct Measurement {
  Eigen::VectorXd q;
  Eigen::VectorXd qd;
};

/// What the controller sees of the plant, read at each sample. `read` maps the true state at a
/// sample to the measurement (`qdd`: the true q̈ there, the accelerometer's input, under the
/// duty held over the previous period); `track`, if set, sees the true state after every
/// integrator step (e.g. to generate an encoder's edges between samples). Empty: ideal sensing.
struct Sensing {
  std::function<void(double t_s, const SwitchedState& truth, const Eigen::VectorXd& qdd,
                     Measurement& out)>
      read;
  std::function<void(double t_s, const SwitchedState& truth)> track;
  explicit operator bool() const { return static_cast<bool>(read); }
};

/// One joint sensor of a chain: coordinate `index` read relative to coordinate `parent` (the
/// body the sensor's stator sits on) through `encoder` (counts_per_rev 0: exact, e.g. behind a
/// large reduction) or, if `pot` is set, a potentiometer through an ADC whose mid-travel sits at
/// the relative angle `pot_centre_rad` (mounted to centre the joint's range). A potentiometer's
/// rate is the backward difference of its readings over the sample; a quantised encoder's too,
/// unless `like_edge_timing`: then its edges are generated along the true motion (every
/// integrator step) and timed by robots/encoder_velocity.h's like-edge estimator (section
/// 4.2.1, counts_per_rev / 4 slots, ideal signals on a `clock_hz` capture clock), as an FPGA
/// does. An exact reading's rate is exact.
struct JointSensor {
  int index = 0;
  int parent = 0;
  QuantizedEncoder encoder;
  std::optional<PotentiometerModel> pot;
  double pot_centre_rad = 0.0;
  bool like_edge_timing = false;
  double clock_hz = 40e6;
};

/// Where the IMU sits: on a rolling base at x = Σ c·q_i (y constant), then along a chain of
/// links, each adding L(−sin β, cos β) for its angle coordinate β (the convention of every
/// switched platform, robots/switchblade.h, robots/switchbot.h); the last link is the tilt body.
struct ImuMount {
  std::vector<std::pair<int, double>> base_x;  ///< (coordinate, coefficient) of the base's x
  std::vector<std::pair<int, double>> links;   ///< (angle coordinate, length in m) to the IMU
};

/// The IMU read as the seed's prototypes do (sections 4.1, 4.4): the accelerometer's specific
/// force at the mount point in the body frame and the gyro, fused by the complementary filter
/// (crossover ω_c) for the tilt; the rate is the gyro through the 60 rad/s low-pass of
/// section 4.1.
struct ImuFusion {
  AccelerometerModel accel;
  ImuMount mount;
  double crossover_rad_s = 0.5;
  double gyro_lowpass_rad_s = 60.0;
  double gravity_mps2 = 9.81;
};

/// Specific force (acceleration minus gravity) of the mount point in the frame of the body at
/// tilt `theta` (axis 0 forward, axis 1 along the body), from the true q, q̇, q̈: what a
/// two-axis accelerometer there measures without noise. At rest it is g(sin θ, cos θ).
/// (Eigen::Ref: fixed-size segments pass without a copy, so the MIP's loop stays heap-free.)
Eigen::Vector2d imuSpecificForce(const ImuMount& mount, double theta_rad, double gravity_mps2,
                                 const Eigen::Ref<const Eigen::VectorXd>& q,
                                 const Eigen::Ref<const Eigen::VectorXd>& qd,
                                 const Eigen::Ref<const Eigen::VectorXd>& qdd);

/// Section 4.4's sensing for the tracked and legged platforms: the IMU on coordinate
/// `tilt_index`, then each joint of `joints` in order (its parent already read). The IMU is
/// either `fusion` (accelerometer axes 0, 1, then gyro drawn each sample; complementary filter
/// and gyro low-pass) or, without it, the shortcut `tilt` (tilt estimate, then gyro drawn).
/// Coordinates no sensor reads are copied from the truth and may be overwritten by `derive`
/// (e.g. x = −rφ from the no-slip constraint).
struct JointChainSensing {
  int tilt_index = 0;
  TiltEstimateModel tilt;
  GyroModel gyro;
  std::optional<ImuFusion> fusion;
  std::vector<JointSensor> joints;
  double sample_s = 0.01;  ///< the control period (backward differences)
  std::function<void(Measurement&)> derive;
};

/// The Sensing of `model`, seeded (one NoiseSource per run). @throws std::invalid_argument for
/// an index out of [0, n), a parent not read before its child or an invalid potentiometer.
Sensing jointChainSensing(int n, const JointChainSensing& model, std::uint32_t seed);

/// The discrete control law: duty u (n_u) from the measurement at sample time t; may keep state
/// (integrators) between calls. `reference` receives the reference q* for the record (may be
/// left empty).
using ControlLaw =
    std::function<Eigen::VectorXd(double t_s, const Measurement& m, Eigen::VectorXd& reference)>;

/// A reason to stop early (a fall), or nullopt.
using StopRule = std::function<std::optional<std::string>(double t_s, const SwitchedState& s)>;

struct ClosedLoopOptions {
  double duration_s = 5.0;
  double control_period_s = 0.01;  ///< h, 100 Hz (sections 3.1, 3.2)
  int substeps = 10;               ///< RK4 steps per control period (1 kHz)
  /// Extra generalised force on the plant at time t (n entries; empty for none), e.g. a push.
  std::function<Eigen::VectorXd(double t_s, const SwitchedState& s)> disturbance;

  /// @throws std::invalid_argument naming the field.
  void validate() const;
};

struct ClosedLoopSample {
  double t_s = 0.0;
  Eigen::VectorXd q;
  Eigen::VectorXd qd;
  Eigen::VectorXd u;          ///< applied over [t, t + h), saturated
  Eigen::VectorXd reference;  ///< q* at t (empty if the law gave none)
  unsigned modes = 0;         ///< bit i set: switched constraint i engaged
};

struct ClosedLoopResult {
  std::vector<ClosedLoopSample> samples;  ///< one per control period
  std::optional<std::string> stopped;     ///< why the run stopped early (e.g. "fell at 1.23 s")
  long integrator_steps = 0;
  long mode_changes = 0;
  long impacts = 0;
  double energy_lost_j = 0.0;
  double max_velocity_residual = 0.0;  ///< |A q̇| of the active constant constraints
};

/// Runs the loop from `initial`. @throws std::invalid_argument for bad options.
ClosedLoopResult runClosedLoop(const SwitchedSystem& plant, SwitchedState initial,
                               const ControlLaw& control, const ClosedLoopOptions& options,
                               const Sensing& sensing = {}, const StopRule& stop = {});

/// A scenario's end condition: `holds` on one sample, kept for the final `hold_s` seconds, and,
/// when `settling` is set, each of its components' RMS over those final `hold_s` seconds below
/// `settling_rms_below`.
///
/// Why an RMS for "at rest": through noisy sensors a balancing robot never stops, it jitters
/// at the closed loop's noise floor, and the largest of a hundred samples of that jitter is an
/// extreme value, exceeded in a fixed fraction of windows however long the run (Switchbot's
/// hold: true rates of 0.012-0.014 rad/s standard deviation crossed a per-sample 0.05 rad/s in
/// 10-17 % of 1 s windows, so 6 of 40 noise seeds "failed" a moonwalk that had settled;
/// docs/benchmarks.md). Poses stay per sample: an excursion of the pose is a failure, not noise.
/// The bound of every scenario's "at rest": each rate's RMS over the held stretch (rad/s).
inline constexpr double kAtRestRateRmsRadS = 0.05;

struct EndCondition {
  std::string description;
  double hold_s = 1.0;
  std::function<bool(const ClosedLoopSample&)> holds;
  std::function<Eigen::VectorXd(const ClosedLoopSample&)> settling;  ///< optional
  double settling_rms_below = 0.0;
};

struct EndConditionReport {
  bool reached = false;
  double reached_at_s = 0.0;  ///< start of the final stretch over which `holds` held
  /// The largest component RMS of `settling` over the final `hold_s` (0 without `settling`).
  double settling_rms = 0.0;
  std::string reason;  ///< why not, when not reached
};

EndConditionReport evaluateEndCondition(const EndCondition& condition,
                                        const ClosedLoopResult& result);

/// Polylines (m, y up) that draw the robot at q, for animations.
using SkeletonFunction =
    std::function<std::vector<std::vector<Eigen::Vector2d>>(const Eigen::VectorXd& q)>;

/// The skeleton's point `length` from `from` along a link at `angle` from the vertical
/// (positive leaning back, −x): the seed's angle convention for every platform's links.
Eigen::Vector2d alongLink(const Eigen::Vector2d& from, double length, double angle);

/// Smooth 0 → 1 over [t0, t0 + duration] (cosine ramp: zero velocity at both ends), the
/// scenarios' references.
double cosineRamp(double t, double t0, double duration);

/// A named scenario's run with its end condition, verdict and headline numbers, in the form the
/// CLI reports for every platform.
struct ScenarioResult {
  std::string platform;
  std::string scenario;
  std::vector<std::string> q_names;  ///< coordinates of the samples' q (seed order and symbols)
  std::vector<std::string> u_names;
  ClosedLoopResult run;
  EndCondition end;
  EndConditionReport verdict;
  std::vector<std::pair<std::string, double>> metrics;  ///< in report order, units in the names
  SkeletonFunction skeleton;                            ///< the robot (and terrain) at q
  bool ideal_sensors = true;  ///< the controller saw the true state (no sensor models)
  std::uint32_t seed = 0;     ///< the sensor noise's seed, as requested (unused when ideal)
};

/// RMS of f over the samples with t >= from_s.
double rmsOver(const ClosedLoopResult& result, double from_s,
               const std::function<double(const ClosedLoopSample&)>& f);
/// Max |f| over the samples with t >= from_s.
double maxAbsOver(const ClosedLoopResult& result, double from_s,
                  const std::function<double(const ClosedLoopSample&)>& f);

}  // namespace rapid::robots
