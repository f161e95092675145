#include "robots/switched_sim.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>

#include "base/numeric.h"
#include "robots/encoder_velocity.h"
#include "robots/estimation.h"
#include "robots/motor_model.h"

namespace rapid::robots {

void ClosedLoopOptions::validate() const {
  if (!(duration_s > 0.0) || !(duration_s <= 3600.0)) {
    throw std::invalid_argument("ClosedLoopOptions::duration_s: expected in (0, 3600] s, got " +
                                std::to_string(duration_s));
  }
  if (!(control_period_s > 0.0) || !(control_period_s <= 1.0)) {
    throw std::invalid_argument("ClosedLoopOptions::control_period_s: expected in (0, 1] s, got " +
                                std::to_string(control_period_s));
  }
  if (substeps < 1 || substeps > 10000) {
    throw std::invalid_argument("ClosedLoopOptions::substeps: expected in [1, 10000], got " +
                                std::to_string(substeps));
  }
}

namespace {

unsigned modeBits(const SwitchedState& s) {
  unsigned bits = 0;
  for (std::size_t i = 0; i < s.modes.size() && i < 32; ++i) {
    if (s.modes[i].engaged) bits |= 1u << i;
  }
  return bits;
}

std::string seconds(double t) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f s", t);
  return buf;
}

}  // namespace

ClosedLoopResult runClosedLoop(const SwitchedSystem& plant, SwitchedState s,
                               const ControlLaw& control, const ClosedLoopOptions& o,
                               const Sensing& sensing, const StopRule& stop) {
  o.validate();
  const double h = o.control_period_s;
  const double dt = h / o.substeps;
  const auto periods = static_cast<long>(std::llround(o.duration_s / h));
  ClosedLoopResult res;
  res.samples.reserve(static_cast<std::size_t>(periods + 1));
  Measurement meas;
  Eigen::VectorXd reference;
  const Eigen::VectorXd none(0);
  Eigen::VectorXd held = Eigen::VectorXd::Zero(plant.system().inputCount());
  for (long k = 0; k <= periods; ++k) {
    const double t = static_cast<double>(k) * h;
    if (sensing) {
      // The accelerations at the sample, under the duty held over the period that ends here;
      // zero at the first sample, where the robot has been at rest until the loop starts.
      if (k == 0) {
        sensing.read(t, s, Eigen::VectorXd::Zero(s.q.size()), meas);
      } else {
        const Eigen::VectorXd ext = o.disturbance ? o.disturbance(t, s) : none;
        sensing.read(t, s, plant.accelerations(s, s.q, s.qd, held, ext), meas);
      }
    } else {
      meas.q = s.q;
      meas.qd = s.qd;
    }
    reference.resize(0);
    Eigen::VectorXd u = control(t, meas, reference);
    for (Eigen::Index i = 0; i < u.size(); ++i) u(i) = saturateDuty(u(i));
    held = u;
    ClosedLoopSample sample;
    sample.t_s = t;
    sample.q = s.q;
    sample.qd = s.qd;
    sample.u = u;
    sample.reference = reference;
    sample.modes = modeBits(s);
    res.samples.push_back(std::move(sample));
    res.max_velocity_residual = std::max(res.max_velocity_residual, plant.velocityResidual(s));
    if (stop) {
      if (auto why = stop(t, s)) {
        res.stopped = *why + " at " + seconds(t);
        break;
      }
    }
    if (k == periods) break;
    // The duty jumps here: a contact it pulls away, a stiction pair it breaks loose, a gear pair
    // it uncouples lets go now, not one integrator step later (the last `resolve` saw the old
    // duty). The sample above keeps the modes the controller saw.
    auto count = [&res](const SwitchReport& rep) {
      res.mode_changes += rep.mode_changes;
      res.impacts += rep.impacts;
      res.energy_lost_j += rep.energy_lost_j;
    };
    count(plant.resolve(s, u, o.disturbance ? o.disturbance(t, s) : none));
    for (int i = 0; i < o.substeps; ++i) {
      const double ti = t + i * dt;
      const Eigen::VectorXd ext = o.disturbance ? o.disturbance(ti, s) : none;
      count(plant.step(s, u, ext, dt));
      if (sensing.track) sensing.track(ti + dt, s);
    }
    res.integrator_steps += o.substeps;
  }
  return res;
}

EndConditionReport evaluateEndCondition(const EndCondition& c, const ClosedLoopResult& r) {
  EndConditionReport rep;
  if (r.samples.empty()) {
    rep.reason = "no samples";
    return rep;
  }
  if (r.stopped) {
    rep.reason = "stopped early: " + *r.stopped;
    return rep;
  }
  // The final stretch over which the condition holds without a break.
  std::size_t first = r.samples.size();
  while (first > 0 && c.holds(r.samples[first - 1])) --first;
  const double end = r.samples.back().t_s;
  if (first == r.samples.size()) {
    rep.reason = "'" + c.description + "' does not hold at the end (" + seconds(end) + ")";
    return rep;
  }
  rep.reached_at_s = r.samples[first].t_s;
  if (end - rep.reached_at_s + 1e-9 < c.hold_s) {
    rep.reason = "'" + c.description + "' holds only from " + seconds(rep.reached_at_s) +
                 " to the end at " + seconds(end) + ", less than the " + seconds(c.hold_s) +
                 " required: run longer";
    return rep;
  }
  if (c.settling) {
    const Eigen::Index components = c.settling(r.samples.back()).size();
    for (Eigen::Index i = 0; i < components; ++i) {
      rep.settling_rms =
          std::max(rep.settling_rms,
                   rmsOver(r, end - c.hold_s, [&](const auto& s) { return c.settling(s)(i); }));
    }
    if (!(rep.settling_rms < c.settling_rms_below)) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "an RMS of %.3g over the last %s, not below %.3g",
                    rep.settling_rms, seconds(c.hold_s).c_str(), c.settling_rms_below);
      rep.reason = "'" + c.description + "' not settled: " + buf;
      return rep;
    }
  }
  rep.reached = true;
  return rep;
}

double rmsOver(const ClosedLoopResult& result, double from_s,
               const std::function<double(const ClosedLoopSample&)>& f) {
  double sum = 0.0;
  long n = 0;
  for (const auto& s : result.samples) {
    if (s.t_s + 1e-12 < from_s) continue;
    const double v = f(s);
    sum += v * v;
    ++n;
  }
  return n > 0 ? std::sqrt(sum / static_cast<double>(n)) : 0.0;
}

double maxAbsOver(const ClosedLoopResult& result, double from_s,
                  const std::function<double(const ClosedLoopSample&)>& f) {
  double m = 0.0;
  for (const auto& s : result.samples) {
    if (s.t_s + 1e-12 >= from_s) m = std::max(m, std::abs(f(s)));
  }
  return m;
}

Eigen::Vector2d imuSpecificForce(const ImuMount& mount, double theta, double g,
                                 const Eigen::Ref<const Eigen::VectorXd>& q,
                                 const Eigen::Ref<const Eigen::VectorXd>& qd,
                                 const Eigen::Ref<const Eigen::VectorXd>& qdd) {
  Eigen::Vector2d a = Eigen::Vector2d::Zero();
  for (const auto& [i, c] : mount.base_x) a(0) += c * qdd(i);
  for (const auto& [i, length] : mount.links) {
    // d²/dt² of L(−sin β, cos β).
    const double sb = std::sin(q(i)), cb = std::cos(q(i)), w2 = qd(i) * qd(i);
    a(0) += length * (-cb * qdd(i) + sb * w2);
    a(1) += length * (-sb * qdd(i) - cb * w2);
  }
  const double fx = a(0), fy = a(1) + g;  // specific force = a − g_vec, g_vec = (0, −g)
  const double c = std::cos(theta), s = std::sin(theta);
  return {fx * c + fy * s, -fx * s + fy * c};
}

Sensing jointChainSensing(int n, const JointChainSensing& model, std::uint32_t seed) {
  auto in_range = [n](int i) { return i >= 0 && i < n; };
  if (!in_range(model.tilt_index)) {
    throw std::invalid_argument("sensing: tilt index " + std::to_string(model.tilt_index) +
                                " outside [0, " + std::to_string(n) + ")");
  }
  if (!(model.sample_s > 0.0)) {
    throw std::invalid_argument("sensing: sample period must be > 0, got " +
                                std::to_string(model.sample_s));
  }
  if (model.fusion) {
    for (const auto& [i, c] : model.fusion->mount.base_x) {
      if (!in_range(i)) throw std::invalid_argument("sensing: IMU base coordinate out of range");
    }
    for (const auto& [i, length] : model.fusion->mount.links) {
      if (!in_range(i)) throw std::invalid_argument("sensing: IMU link coordinate out of range");
    }
  }
  std::vector<bool> read(static_cast<std::size_t>(n), false);
  read[static_cast<std::size_t>(model.tilt_index)] = true;
  for (const JointSensor& j : model.joints) {
    if (!in_range(j.index) || !in_range(j.parent) || !read[static_cast<std::size_t>(j.parent)]) {
      throw std::invalid_argument("sensing: joint " + std::to_string(j.index) + " on parent " +
                                  std::to_string(j.parent) +
                                  ": indices in [0, n), parent read before its child");
    }
    if (j.pot) j.pot->validate();
    if (j.like_edge_timing && (j.pot || j.encoder.counts_per_rev < 4.0)) {
      throw std::invalid_argument("sensing: joint " + std::to_string(j.index) +
                                  ": like-edge timing needs an encoder of >= 4 counts per rev");
    }
    read[static_cast<std::size_t>(j.index)] = true;
  }
  struct State {
    State(std::uint32_t s, const JointChainSensing& m)
        : noise(s),
          filter(m.fusion ? m.fusion->crossover_rad_s : 1.0, m.sample_s),
          gyro_lp(m.fusion ? m.fusion->gyro_lowpass_rad_s : 1.0, m.sample_s) {}
    NoiseSource noise;
    ComplementaryFilter filter;    // section 4.1, when the IMU is fused
    LowPass gyro_lp;               // section 4.1's θ̇ low-pass
    std::vector<double> previous;  // last quantised reading of each joint (backward differences)
    // Like-edge timed joints: the disc's signals and the estimator (made at the first sample).
    std::vector<std::optional<QuadratureSimulator>> signals;
    std::vector<std::optional<EncoderVelocityEstimator>> timers;
    std::vector<QuadratureEdge> edges;
    std::vector<LowPass> rate_lp;  // each joint rate through the gyro's low-pass (fused IMU)
    bool first = true;
  };
  auto state = std::make_shared<State>(seed, model);
  state->previous.assign(model.joints.size(), 0.0);
  state->signals.resize(model.joints.size());
  state->timers.resize(model.joints.size());
  if (model.fusion) {
    state->rate_lp.assign(model.joints.size(),
                          LowPass(model.fusion->gyro_lowpass_rad_s, model.sample_s));
  }
  Sensing sensing;
  sensing.track = [state, model](double t, const SwitchedState& truth) {
    for (std::size_t i = 0; i < model.joints.size(); ++i) {
      if (!state->signals[i]) continue;
      const JointSensor& j = model.joints[i];
      state->edges.clear();
      state->signals[i]->advance(t, truth.q(j.index) - truth.q(j.parent), state->edges);
      for (const QuadratureEdge& e : state->edges) state->timers[i]->edge(e);
    }
  };
  sensing.read = [state, model](double t, const SwitchedState& truth, const Eigen::VectorXd& qdd,
                                Measurement& m) {
    m.q = truth.q;
    m.qd = truth.qd;
    const int tilt = model.tilt_index;
    if (model.fusion) {
      const ImuFusion& f = *model.fusion;
      const Eigen::Vector2d acc = f.accel.read(
          imuSpecificForce(f.mount, truth.q(tilt), f.gravity_mps2, truth.q, truth.qd, qdd),
          state->noise);
      const double gyro = model.gyro.read(truth.qd(tilt), state->noise);
      // atan2 wraps at ±π; the filter needs the angle continuous (C-balancing turns the
      // chassis through π), so take the branch nearest the current estimate.
      double acc_angle = std::atan2(acc(0), acc(1));
      if (!state->first) {
        const double e = state->filter.estimate();
        acc_angle = e + std::remainder(acc_angle - e, 2.0 * std::numbers::pi);
      }
      if (state->first) {
        state->filter.reset(acc_angle);
        state->gyro_lp.reset(gyro);
      }
      m.q(tilt) = state->filter.update(acc_angle, gyro);
      m.qd(tilt) = state->gyro_lp.update(gyro);
    } else {
      m.q(tilt) = model.tilt.read(truth.q(tilt), state->noise);
      m.qd(tilt) = model.gyro.read(truth.qd(tilt), state->noise);
    }
    for (std::size_t i = 0; i < model.joints.size(); ++i) {
      const JointSensor& j = model.joints[i];
      const double relative = truth.q(j.index) - truth.q(j.parent);
      const bool exact = !j.pot && j.encoder.counts_per_rev <= 0.0;
      const double reading =
          j.pot ? j.pot_centre_rad + j.pot->read(relative - j.pot_centre_rad, state->noise)
                : j.encoder.angleRad(relative);
      double rate = truth.qd(j.index) - truth.qd(j.parent);
      if (j.like_edge_timing) {
        if (state->first) {
          QuadratureSignalModel disc;
          disc.slots_per_rev = static_cast<int>(j.encoder.counts_per_rev / 4.0);
          disc.clock_hz = j.clock_hz;
          state->signals[i].emplace(disc, 0u, t, relative);
          EncoderVelocityOptions timing;
          timing.slots_per_rev = disc.slots_per_rev;
          timing.sample_time_s = model.sample_s;
          state->timers[i].emplace(timing, state->signals[i]->levelA(),
                                   state->signals[i]->levelB());
        }
        rate = state->timers[i]->sample(t);
      } else if (!exact) {
        rate = state->first ? 0.0 : (reading - state->previous[i]) / model.sample_s;
      }
      if (model.fusion) {
        // The same lag as the gyro's: an absolute rate is the gyro's plus the joint rates below
        // it, and mixing a lagged gyro with unlagged joint rates (or the reverse) destabilises
        // the Switchbot designs (docs/estimation.md, the sensed closed loop).
        if (state->first) state->rate_lp[i].reset(rate);
        rate = state->rate_lp[i].update(rate);
      }
      state->previous[i] = reading;
      m.q(j.index) = m.q(j.parent) + reading;
      m.qd(j.index) = m.qd(j.parent) + rate;
    }
    state->first = false;
    if (model.derive) model.derive(m);
  };
  return sensing;
}

Eigen::Vector2d alongLink(const Eigen::Vector2d& from, double length, double angle) {
  return from + length * Eigen::Vector2d(-std::sin(angle), std::cos(angle));
}

double cosineRamp(double t, double t0, double duration) {
  const double s = std::clamp((t - t0) / duration, 0.0, 1.0);
  return 0.5 * (1.0 - std::cos(base::kPi * s));
}

}  // namespace rapid::robots
