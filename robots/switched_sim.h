#pragma once
// The closed loop shared by the switched-constraint platforms (Switchblade, Switchbot, the MIP
// with backlash): the nonlinear plant in full coordinates (robots/lagrangian_switched.h)
// integrated with fixed-step RK4, modes resolved after every step, a discrete controller at
// 1/h with zero-order hold, and the sensing in ONE replaceable function (`Sensing`; ideal by
// default). Scenarios state an end condition; `evaluateEndCondition` says whether a run reached
// it: the condition must hold from some time on to the end of the run, for at least `hold_s`.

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

/// Maps the true state at a sample to the measurement. The default (empty) is ideal sensing.
using Sensing = std::function<void(double t_s, const SwitchedState& truth, Measurement& out)>;

/// One joint sensor of a chain: coordinate `index` read relative to coordinate `parent` (the
/// body the sensor's stator sits on) through `encoder` (counts_per_rev 0: exact, e.g. behind a
/// large reduction). A quantised reading's rate is its backward difference over the sample, as
/// the platforms' controllers compute it; an exact one's rate is exact.
struct JointSensor {
  int index = 0;
  int parent = 0;
  QuantizedEncoder encoder;
};

/// Section 4.4's sensing for the tracked and legged platforms: the IMU on coordinate
/// `tilt_index` (tilt estimate, then gyro, drawn in that order each sample), then each joint of
/// `joints` in order (its parent already read). Coordinates no sensor reads are copied from the
/// truth and may be overwritten by `derive` (e.g. x = −rφ from the no-slip constraint).
struct JointChainSensing {
  int tilt_index = 0;
  TiltEstimateModel tilt;
  GyroModel gyro;
  std::vector<JointSensor> joints;
  double sample_s = 0.01;  ///< the control period (backward differences)
  std::function<void(Measurement&)> derive;
};

/// The Sensing of `model`, seeded (one NoiseSource per run). @throws std::invalid_argument for
/// an index out of [0, n) or a parent not read before its child.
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

/// A scenario's end condition: `holds` on one sample, kept for the final `hold_s` seconds.
struct EndCondition {
  std::string description;
  double hold_s = 1.0;
  std::function<bool(const ClosedLoopSample&)> holds;
};

struct EndConditionReport {
  bool reached = false;
  double reached_at_s = 0.0;  ///< start of the final stretch over which it held
  std::string reason;         ///< why not, when not reached
};

EndConditionReport evaluateEndCondition(const EndCondition& condition,
                                        const ClosedLoopResult& result);

/// Polylines (m, y up) that draw the robot at q, for animations.
using SkeletonFunction =
    std::function<std::vector<std::vector<Eigen::Vector2d>>(const Eigen::VectorXd& q)>;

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
};

/// RMS of f over the samples with t >= from_s.
double rmsOver(const ClosedLoopResult& result, double from_s,
               const std::function<double(const ClosedLoopSample&)>& f);
/// Max |f| over the samples with t >= from_s.
double maxAbsOver(const ClosedLoopResult& result, double from_s,
                  const std::function<double(const ClosedLoopSample&)>& f);

}  // namespace rapid::robots
