#include "robots/switched_sim.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>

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
  for (long k = 0; k <= periods; ++k) {
    const double t = static_cast<double>(k) * h;
    if (sensing) {
      sensing(t, s, meas);
    } else {
      meas.q = s.q;
      meas.qd = s.qd;
    }
    reference.resize(0);
    Eigen::VectorXd u = control(t, meas, reference);
    for (Eigen::Index i = 0; i < u.size(); ++i) u(i) = saturateDuty(u(i));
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
    for (int i = 0; i < o.substeps; ++i) {
      const double ti = t + i * dt;
      const Eigen::VectorXd ext = o.disturbance ? o.disturbance(ti, s) : none;
      const SwitchReport rep = plant.step(s, u, ext, dt);
      res.mode_changes += rep.mode_changes;
      res.impacts += rep.impacts;
      res.energy_lost_j += rep.energy_lost_j;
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
  std::vector<bool> read(static_cast<std::size_t>(n), false);
  read[static_cast<std::size_t>(model.tilt_index)] = true;
  for (const JointSensor& j : model.joints) {
    if (!in_range(j.index) || !in_range(j.parent) || !read[static_cast<std::size_t>(j.parent)]) {
      throw std::invalid_argument("sensing: joint " + std::to_string(j.index) + " on parent " +
                                  std::to_string(j.parent) +
                                  ": indices in [0, n), parent read before its child");
    }
    read[static_cast<std::size_t>(j.index)] = true;
  }
  struct State {
    explicit State(std::uint32_t s) : noise(s) {}
    NoiseSource noise;
    std::vector<double> previous;  // last quantised reading of each joint (backward differences)
    bool first = true;
  };
  auto state = std::make_shared<State>(seed);
  state->previous.assign(model.joints.size(), 0.0);
  return [state, model](double, const SwitchedState& truth, Measurement& m) {
    m.q = truth.q;
    m.qd = truth.qd;
    const int tilt = model.tilt_index;
    m.q(tilt) = model.tilt.read(truth.q(tilt), state->noise);
    m.qd(tilt) = model.gyro.read(truth.qd(tilt), state->noise);
    for (std::size_t i = 0; i < model.joints.size(); ++i) {
      const JointSensor& j = model.joints[i];
      const double reading = j.encoder.angleRad(truth.q(j.index) - truth.q(j.parent));
      double rate = truth.qd(j.index) - truth.qd(j.parent);
      if (j.encoder.counts_per_rev > 0.0) {
        rate = state->first ? 0.0 : (reading - state->previous[i]) / model.sample_s;
      }
      state->previous[i] = reading;
      m.q(j.index) = m.q(j.parent) + reading;
      m.qd(j.index) = m.qd(j.parent) + rate;
    }
    state->first = false;
    if (model.derive) model.derive(m);
  };
}

}  // namespace rapid::robots
