#include "robots/skysweeper_sim.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "base/check.h"
#include "base/numeric.h"
#include "robots/projected_dynamics.h"

namespace rapid::robots {

namespace {

using base::kPi;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A V with both clamps on the cable at separation s: θ = s/2, α = π − θ (section 2.5's
/// constraint cos θ + cos α = 0 on the branch where the clamps are apart).
SkyVec vPose(double separation_rad) {
  SkyVec q = SkyVec::Zero();
  q(2) = 0.5 * separation_rad;
  q(4) = kPi - q(2);
  q(3) = q(4);  // spring relaxed
  return q;
}

bool rowsContain(const ConstraintLayout& outer, const ConstraintLayout& inner) {
  for (int i = 0; i < inner.count; ++i) {
    bool found = false;
    for (int j = 0; j < outer.count; ++j) {
      const auto& a = inner.rows[static_cast<std::size_t>(i)];
      const auto& b = outer.rows[static_cast<std::size_t>(j)];
      found = found || (a.clamp == b.clamp && a.horizontal == b.horizontal);
    }
    if (!found) return false;
  }
  return true;
}

class Simulation {
 public:
  Simulation(const SkySweeperModel& model, const SkySimOptions& o)
      : model_(model),
        o_(o),
        p_(model.parameters()),
        machine_(makeManeuverMachine(o.maneuver, o.cycles, o.tuning)),
        noise_(o.seed) {}

  SkySimResult run();

 private:
  [[nodiscard]] ClampConfig config() const {
    return {holding_[0] ? mech_[0] : ClampState::kOpen, holding_[1] ? mech_[1] : ClampState::kOpen};
  }
  void start();
  void applyClampChanges(double t);
  void seat();
  SkySensed sense(double t);
  void record(double t, const SkyAction& action, const MotorCommand& motor);
  [[nodiscard]] std::string physicalFailure() const;
  void integrate(const MotorCommand& motor);
  void finish();

  const SkySweeperModel& model_;
  const SkySimOptions& o_;
  const SkySweeperParameters& p_;
  SkyStateMachine machine_;
  NoiseSource noise_;
  SkySimResult res_;
  SkyVec q_ = SkyVec::Zero();
  SkyVec qd_ = SkyVec::Zero();
  std::array<ClampState, 2> mech_{ClampState::kOpen, ClampState::kOpen};
  std::array<bool, 2> holding_{false, false};
  std::array<double, 2> anchor_{0.0, 0.0};
  std::array<ClampState, 2> commanded_{ClampState::kOpen, ClampState::kOpen};
  std::array<bool, 2> pending_{false, false};
  std::array<ClampState, 2> pending_state_{ClampState::kOpen, ClampState::kOpen};
  std::array<double, 2> pending_t_{0.0, 0.0};
  double electrical_j_ = 0.0;
  double start_com_x_ = 0.0;
};

double centreOfMassX(const SkySweeperModel& model, const SkyVec& q) {
  const double l = model.parameters().half_length_m;
  return q(0) + 0.5 * l * (3.0 * std::sin(q(2)) + std::sin(q(4)));
}

void Simulation::start() {
  using CS = ClampState;
  if (o_.maneuver == SkyManeuver::kSwingUp) {
    q_ = SkyVec::Zero();  // hanging straight down from clamp 1
    mech_ = {CS::kPivoting, CS::kOpen};
    holding_ = {true, false};
  } else {
    const double s = o_.maneuver == SkyManeuver::kInchworm       ? o_.tuning.inch_closed_rad
                     : o_.maneuver == SkyManeuver::kSwingAndRoll ? o_.tuning.roll_start_rad
                                                                 : o_.tuning.flip_start_rad;
    q_ = vPose(s);
    mech_ = {CS::kPivoting, CS::kPivoting};
    holding_ = {true, true};
  }
  commanded_ = mech_;
  anchor_ = {model_.clampPosition(0, q_).x(), model_.clampPosition(1, q_).x()};
  start_com_x_ = centreOfMassX(model_, q_);
  res_.direction = o_.maneuver == SkyManeuver::kInchworm  ? 1
                   : o_.maneuver == SkyManeuver::kSwingUp ? 0
                                                          : -1;
}

void Simulation::seat() {
  const ClampConfig c = config();
  const SkyVec before = q_;
  for (int iter = 0; iter < 20; ++iter) {
    const auto r = model_.constraintResidual(c, q_, anchor_);
    if (r.size() == 0 || r.cwiseAbs().maxCoeff() < 1e-13) break;
    const SkyRows a = model_.constraintMatrix(c, q_);
    const Eigen::LLT<SkyMat> m(model_.massMatrix(q_));
    const Eigen::Matrix<double, 5, Eigen::Dynamic, 0, 5, 4> minv_at = m.solve(a.transpose());
    const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 4, 4> amat = a * minv_at;
    q_ -= minv_at * amat.ldlt().solve(r);  // mass-weighted least-squares step onto A q = target
  }
  res_.max_seat_offset_m =
      std::max(res_.max_seat_offset_m,
               (model_.clampPosition(0, q_) - model_.clampPosition(0, before)).norm());
  res_.max_seat_offset_m =
      std::max(res_.max_seat_offset_m,
               (model_.clampPosition(1, q_) - model_.clampPosition(1, before)).norm());
}

void Simulation::applyClampChanges(double t) {
  const ClampConfig before = config();
  bool any = false;
  for (int i = 0; i < 2; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (!pending_[k] || pending_t_[k] > t + 1e-9) continue;
    pending_[k] = false;
    any = true;
    const ClampState to = pending_state_[k];
    const Eigen::Vector2d c = model_.clampPosition(i, q_);
    if (to == ClampState::kOpen) {
      holding_[k] = false;
    } else if (!holding_[k]) {
      // Closing: the cable is caught only if it is within the jaws now.
      holding_[k] = std::abs(c.y()) <= p_.grasp_window_m;
    }
    if (to == ClampState::kPivoting && (mech_[k] != ClampState::kPivoting || !holding_[k])) {
      anchor_[k] = c.x();
    }
    mech_[k] = to;
  }
  if (!any) return;
  const ClampConfig after = config();
  if (after == before) return;
  ++res_.switches;
  if (constraintLayout(after).count == 0) return;  // nothing holds: physicalFailure() reports it
  seat();
  const SkyMat m = model_.massMatrix(q_);
  const SkyBasis s = model_.nullSpaceBasis(after, q_);
  // A new constraint is a collision (85 % of the momentum kept); a released one is not.
  const bool added = !rowsContain(constraintLayout(before), constraintLayout(after));
  qd_ = inelasticSwitchVelocity(m, s, qd_, added ? p_.momentum_kept : 1.0);
}

SkySensed Simulation::sense(double t) {
  SkySensed s;
  s.t_s = t;
  if (o_.ideal_sensors) {
    s.separation_rad = SkySweeperModel::separationAngle(q_);
    s.deflection_rad = SkySweeperModel::springDeflection(q_);
  } else {
    // Section 5.6.2: one potentiometer reads γ − θ, the other α − γ; the separation is π minus
    // their sum.
    const double pot1 = o_.potentiometer.read(q_(3) - q_(2), noise_);
    const double pot2 = o_.potentiometer.read(q_(4) - q_(3), noise_);
    s.separation_rad = kPi - (pot1 + pot2);
    s.deflection_rad = pot2;
  }
  for (int i = 0; i < 2; ++i) {
    const auto k = static_cast<std::size_t>(i);
    // The photointerrupter sees the cable in an open jaw within the window, or held.
    const bool in_jaw = mech_[k] == ClampState::kOpen &&
                        std::abs(model_.clampPosition(i, q_).y()) <= p_.grasp_window_m;
    s.cable_in_grasp[k] = holding_[k] || in_jaw;
  }
  return s;
}

void Simulation::record(double t, const SkyAction& action, const MotorCommand& motor) {
  const ClampConfig c = config();
  SkySample smp;
  smp.t_s = t;
  smp.q = q_;
  smp.qd = qd_;
  smp.config = c;
  smp.commanded = {action.clamp1, action.clamp2};
  smp.state = machine_.state();
  smp.motor = motor;
  smp.lambda_n.fill(kNaN);
  smp.printed_reaction_n = kNaN;
  smp.link_force_n = kNaN;
  const ConstraintLayout layout = constraintLayout(c);
  if (layout.count > 0) {
    const SkySweeperDynamics d = model_.dynamics(c, q_, qd_, motor);
    smp.motor_torque_nm = d.motor_torque_nm;
    std::array<Eigen::Vector2d, 2> force{Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
    for (int i = 0; i < layout.count; ++i) {
      const ConstraintRow& row = layout.rows[static_cast<std::size_t>(i)];
      smp.lambda_n[static_cast<std::size_t>(i)] = d.lambda(i);
      force[static_cast<std::size_t>(row.clamp)](row.horizontal ? 0 : 1) += d.lambda(i);
    }
    for (std::size_t k = 0; k < 2; ++k) {
      smp.clamp_force_n[k] = force[k].norm();
      res_.peak_clamp_force_n = std::max(res_.peak_clamp_force_n, smp.clamp_force_n[k]);
      if (c.clamp(static_cast<int>(k)) == ClampState::kPivoting && std::abs(force[k].y()) > 0.1) {
        res_.peak_friction_ratio =
            std::max(res_.peak_friction_ratio, std::abs(force[k].x() / force[k].y()));
      }
    }
    const bool one = c.clamp1 != ClampState::kOpen && c.clamp2 == ClampState::kOpen;
    const bool two = c.clamp2 != ClampState::kOpen && c.clamp1 == ClampState::kOpen;
    if (one || two) {
      // Unit vector along the holding link, from the elbow to the clamp.
      const Eigen::Vector2d along = one ? Eigen::Vector2d(-std::sin(q_(2)), std::cos(q_(2)))
                                        : Eigen::Vector2d(std::sin(q_(4)), -std::cos(q_(4)));
      smp.link_force_n = force[one ? 0 : 1].dot(along);
      smp.printed_reaction_n = model_.printedClampReaction(c, q_, qd_);
      res_.peak_swing_clamp_force_n =
          std::max(res_.peak_swing_clamp_force_n, smp.clamp_force_n[one ? 0 : 1]);
      res_.peak_swing_printed_reaction_n =
          std::max(res_.peak_swing_printed_reaction_n, smp.printed_reaction_n);
      res_.max_reaction_difference_n = std::max(
          res_.max_reaction_difference_n, std::abs(smp.printed_reaction_n - smp.link_force_n));
    }
  }
  smp.energy_j = model_.kineticEnergy(q_, qd_) + model_.potentialEnergy(q_);
  smp.electrical_energy_j = electrical_j_;
  res_.samples.push_back(smp);
}

std::string Simulation::physicalFailure() const {
  if (!q_.allFinite() || !qd_.allFinite()) return "the state diverged";
  if (!holding_[0] && !holding_[1]) return "both clamps let go: the robot fell off the cable";
  for (int i = 0; i < 2; ++i) {
    if (holding_[static_cast<std::size_t>(i)]) continue;
    if (model_.clampPosition(i, q_).y() > p_.grasp_window_m) {
      return "clamp " + std::to_string(i + 1) + " struck the cable from below";
    }
  }
  if (model_.elbowPosition(q_).y() > 0.0) return "the elbow rose through the cable";
  // The links lie in one plane: they collide where the separation reaches 0 or 360°.
  const double sep = SkySweeperModel::separationAngle(q_);
  if (!(sep > 0.0 && sep < 2.0 * kPi)) return "the links folded onto each other";
  return {};
}

void Simulation::integrate(const MotorCommand& motor) {
  const ClampConfig c = config();
  const int n = std::max(1, static_cast<int>(std::lround(o_.control_period_s / o_.rk4_step_s)));
  const double dt = o_.control_period_s / n;
  auto f = [&](const SkyVec& q, const SkyVec& qd) { return model_.accelerations(c, q, qd, motor); };
  auto power = [&](const SkyVec& qd) { return model_.electricalPower(motor, qd); };
  auto work_rate = [&](const SkyVec& qd) {
    return model_.motorTorque(motor, qd) * (qd(3) - qd(2));
  };
  for (int i = 0; i < n; ++i) {
    const double p0 = power(qd_), w0 = work_rate(qd_);
    const SkyVec a1 = f(q_, qd_);
    const SkyVec q2 = q_ + 0.5 * dt * qd_, v2 = qd_ + 0.5 * dt * a1;
    const SkyVec a2 = f(q2, v2);
    const SkyVec q3 = q_ + 0.5 * dt * v2, v3 = qd_ + 0.5 * dt * a2;
    const SkyVec a3 = f(q3, v3);
    const SkyVec q4 = q_ + dt * v3, v4 = qd_ + dt * a3;
    const SkyVec a4 = f(q4, v4);
    q_ += dt / 6.0 * (qd_ + 2.0 * v2 + 2.0 * v3 + v4);
    qd_ += dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    electrical_j_ += 0.5 * dt * (std::max(0.0, p0) + std::max(0.0, power(qd_)));
    res_.motor_work_j += 0.5 * dt * (w0 + work_rate(qd_));
  }
  if (constraintLayout(c).count == 0) return;
  res_.max_position_residual_m =
      std::max(res_.max_position_residual_m,
               model_.constraintResidual(c, q_, anchor_).cwiseAbs().maxCoeff());
  res_.max_velocity_residual_mps = std::max(
      res_.max_velocity_residual_mps, (model_.constraintMatrix(c, q_) * qd_).cwiseAbs().maxCoeff());
  if (o_.drift_correction) {
    seat();
    qd_ = inelasticSwitchVelocity(model_.massMatrix(q_), model_.nullSpaceBasis(c, q_), qd_, 1.0);
  }
}

void Simulation::finish() {
  const ClampConfig c = config();
  const double com = centreOfMassX(model_, q_);
  res_.travel_m = res_.direction == 0 ? com - start_com_x_ : res_.direction * (com - start_com_x_);
  res_.cycles_completed = machine_.cyclesCompleted();
  res_.travel_per_cycle_m = res_.cycles_completed > 0 ? res_.travel_m / res_.cycles_completed : 0.0;
  res_.electrical_energy_j = electrical_j_;
  const bool both = c.clamp1 != ClampState::kOpen && c.clamp2 != ClampState::kOpen;
  switch (o_.maneuver) {
    case SkyManeuver::kInchworm:
    case SkyManeuver::kBackflip:
      if (res_.cycles_completed < o_.cycles) {
        res_.reason = "only " + std::to_string(res_.cycles_completed) + " of " +
                      std::to_string(o_.cycles) + " cycles completed";
      } else if (!both) {
        res_.reason = "the robot did not end with both clamps on the cable";
      } else if (!(res_.travel_m > 0.0)) {
        res_.reason = "the robot did not advance along the cable";
      }
      break;
    case SkyManeuver::kSwingAndRoll: {
      const double ke = model_.kineticEnergy(q_, qd_);
      const double v = std::abs(model_.clampVelocity(0, q_, qd_).x());
      if (!(c.clamp1 != ClampState::kOpen && c.clamp2 == ClampState::kOpen)) {
        res_.reason = "the robot did not end hanging from clamp 1 alone";
      } else if (ke > o_.rest_kinetic_energy_j || v > o_.rest_clamp_speed_mps) {
        res_.reason = "the robot was not at rest (kinetic energy " + std::to_string(ke) +
                      " J, clamp speed " + std::to_string(v) + " m/s)";
      } else if (!(res_.travel_m > 0.0)) {
        res_.reason = "the robot did not advance along the cable";
      }
      break;
    }
    case SkyManeuver::kSwingUp:
      if (!both) res_.reason = "clamp 2 does not hold the cable";
      break;
  }
  res_.reached = res_.reason.empty();
}

SkySimResult Simulation::run() {
  res_.machine = machine_.name();
  for (const auto& s : machine_.states()) res_.state_names.push_back(s.name);
  start();
  const double h = o_.control_period_s;
  const auto max_steps = static_cast<long>(std::ceil(o_.max_duration_s / h));
  long finished_at = -1;
  const auto hold_steps = static_cast<long>(std::llround(o_.end_hold_s / h));
  for (long k = 0;; ++k) {
    const double t = static_cast<double>(k) * h;
    applyClampChanges(t);
    const SkySensed sensed = sense(t);
    const SkyAction action = machine_.step(sensed);
    const std::array<ClampState, 2> want{action.clamp1, action.clamp2};
    for (std::size_t i = 0; i < 2; ++i) {
      if (want[i] != commanded_[i]) {
        commanded_[i] = want[i];
        pending_[i] = true;
        pending_state_[i] = want[i];
        pending_t_[i] = t + p_.clamp_delay_s;
      }
    }
    const MotorCommand motor = action.motor.at(machine_.timeInState(t));
    record(t, action, motor);
    res_.samples.back().sensed = sensed;
    res_.duration_s = t;
    if (machine_.failed()) {
      res_.reason = machine_.failure() + " (state " + machine_.stateName() +
                    ", t = " + std::to_string(t) + " s)";
      break;
    }
    if (const std::string why = physicalFailure(); !why.empty()) {
      res_.reason =
          why + " at t = " + std::to_string(t) + " s (state " + machine_.stateName() + ")";
      break;
    }
    if (machine_.finished() && finished_at < 0) finished_at = k;
    if (finished_at >= 0 && k - finished_at >= hold_steps) {
      finish();
      return res_;
    }
    if (k >= max_steps) {
      res_.reason = "no end condition within " + std::to_string(o_.max_duration_s) + " s (state " +
                    machine_.stateName() + ")";
      break;
    }
    integrate(motor);
  }
  res_.cycles_completed = machine_.cyclesCompleted();
  res_.electrical_energy_j = electrical_j_;
  res_.reached = false;
  return res_;
}

}  // namespace

void SkySimOptions::validate() const {
  using base::Range;
  using base::require;
  require("SkySimOptions.cycles", cycles, Range::closed(1, 1000).integer());
  require("SkySimOptions.control_period_s", control_period_s, Range::positive());
  require("SkySimOptions.rk4_step_s", rk4_step_s, Range::leftOpen(0.0, control_period_s));
  require("SkySimOptions.max_duration_s", max_duration_s, Range::leftOpen(0.0, 3600.0));
  require("SkySimOptions.end_hold_s", end_hold_s, Range::nonNegative());
  require("SkySimOptions.rest_kinetic_energy_j", rest_kinetic_energy_j, Range::positive());
  require("SkySimOptions.rest_clamp_speed_mps", rest_clamp_speed_mps, Range::positive());
  potentiometer.validate();
}

SkySimResult simulateSkySweeper(const SkySweeperModel& model, const SkySimOptions& options) {
  options.validate();
  Simulation sim(model, options);
  return sim.run();
}

}  // namespace rapid::robots
