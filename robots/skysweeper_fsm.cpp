#include "robots/skysweeper_fsm.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "base/numeric.h"

namespace rapid::robots {

namespace {

using base::kPi;

/// Shortest of %.3g; `decimals` >= 0 prints a fixed number of decimals instead.
std::string number(double v, int decimals = -1) {
  char buf[32];
  if (decimals < 0) {
    std::snprintf(buf, sizeof buf, "%.3g", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  }
  return buf;
}

SkyGuard separationAtLeast(double r) {
  return {SkySignal::kSeparation, SkyCompare::kAtLeast, r};
}
SkyGuard separationAtMost(double r) {
  return {SkySignal::kSeparation, SkyCompare::kAtMost, r};
}
SkyGuard deflectionAtLeast(double r) {
  return {SkySignal::kDeflection, SkyCompare::kAtLeast, r};
}
SkyGuard deflectionAtMost(double r) {
  return {SkySignal::kDeflection, SkyCompare::kAtMost, r};
}
SkyGuard timeAtLeast(double s) {
  return {SkySignal::kTimeInState, SkyCompare::kAtLeast, s};
}
SkyGuard cableIn(int clamp) {
  return {clamp == 0 ? SkySignal::kGrasp1 : SkySignal::kGrasp2, SkyCompare::kAtLeast, 0.5};
}
SkyGuard noCableIn(int clamp) {
  return {clamp == 0 ? SkySignal::kGrasp1 : SkySignal::kGrasp2, SkyCompare::kAtMost, 0.5};
}
SkyGuard cyclesAtLeast(int n) {
  return {SkySignal::kCycles, SkyCompare::kAtLeast, static_cast<double>(n)};
}

constexpr ClampState kO = ClampState::kOpen, kR = ClampState::kRolling, kP = ClampState::kPivoting;

SkyStateSpec state(std::string name, ClampState c1, ClampState c2, MotorProgram motor,
                   std::vector<SkyTransition> transitions = {}) {
  SkyStateSpec s;
  s.name = std::move(name);
  s.action = {c1, c2, motor};
  s.transitions = std::move(transitions);
  return s;
}

SkyStateSpec failureState(std::string name, std::string reason) {
  SkyStateSpec s = state(std::move(name), kP, kP, MotorProgram::constant(0.0));
  s.terminal = true;
  s.failure = std::move(reason);
  return s;
}

SkyStateSpec doneState(ClampState c1, ClampState c2) {
  SkyStateSpec s = state("DONE", c1, c2, MotorProgram::constant(0.0));
  s.terminal = true;
  return s;
}

/// Indices by name, resolved once the table is complete (so the tables read top to bottom).
class Table {
 public:
  void add(SkyStateSpec s) { states_.push_back(std::move(s)); }
  /// A transition to the state called `target` (resolved in build()).
  SkyTransition to(const std::string& target, std::vector<SkyGuard> guards,
                   bool completes_cycle = false) {
    pending_.push_back(target);
    return {std::move(guards), -static_cast<int>(pending_.size()), completes_cycle};
  }
  std::vector<SkyStateSpec> build() {
    for (auto& s : states_) {
      for (auto& t : s.transitions) {
        const std::string& name = pending_[static_cast<std::size_t>(-t.target - 1)];
        t.target = -1;
        for (std::size_t i = 0; i < states_.size(); ++i) {
          if (states_[i].name == name) t.target = static_cast<int>(i);
        }
        if (t.target < 0) throw std::logic_error("state machine: no state '" + name + "'");
      }
    }
    return std::move(states_);
  }

 private:
  std::vector<SkyStateSpec> states_;
  std::vector<std::string> pending_;
};

/// Pumping from hanging until clamp 2 holds the cable: shared by swing-up and by the regrasp of
/// repeated swing & roll. `after` is where a successful grasp leads; `side` < 0 accepts the cable
/// only with the separation below π (clamp 2 ahead of clamp 1 in +x), > 0 above π, 0 either.
void addSwingUp(Table& t, const SkyManeuverTuning& k, const std::string& prefix,
                const std::string& after, int side, bool completes_cycle, int cycles_to_finish) {
  std::vector<SkyGuard> grasp{cableIn(1)};
  if (side < 0) grasp.push_back(separationAtMost(kPi));
  if (side > 0) grasp.push_back(separationAtLeast(kPi));
  t.add(state(prefix + "HANG", kP, kO, MotorProgram::constant(0.0),
              {t.to(prefix + "PUMP", {timeAtLeast(0.2)})}));
  t.add(
      state(prefix + "PUMP", kP, kO, MotorProgram::sine(k.swing_amplitude, k.swing_frequency_hz),
            {t.to(prefix + "CLOSE", grasp), t.to("FAIL_SWING", {timeAtLeast(k.swing_timeout_s)})}));
  t.add(state(prefix + "CLOSE", kP, kP, MotorProgram::constant(0.0),
              {t.to(prefix + "HOLD", {timeAtLeast(k.grasp_close_s), cableIn(1)}),
               t.to(prefix + "PUMP", {timeAtLeast(k.grasp_close_s)})}));
  std::vector<SkyTransition> hold;
  if (cycles_to_finish > 0) {
    hold.push_back(t.to("DONE", {timeAtLeast(k.hold_s), cyclesAtLeast(cycles_to_finish - 1)},
                        completes_cycle));
  }
  hold.push_back(t.to(after, {timeAtLeast(k.hold_s)}, completes_cycle));
  t.add(state(prefix + "HOLD", kP, kP, MotorProgram::constant(0.0), std::move(hold)));
}

std::vector<SkyStateSpec> inchworm(int n, const SkyManeuverTuning& k) {
  Table t;
  const auto lost = [&](std::vector<SkyTransition> rest) {
    std::vector<SkyTransition> v{t.to("FAIL_LOST", {noCableIn(0)}),
                                 t.to("FAIL_LOST", {noCableIn(1)})};
    for (auto& r : rest) v.push_back(std::move(r));
    return v;
  };
  t.add(state("READY", kP, kP, MotorProgram::constant(0.0), {t.to("OPEN", {timeAtLeast(0.2)})}));
  t.add(state("OPEN", kP, kR, MotorProgram::constant(k.inch_open_duty),
              lost({t.to("SWAP_RP", {separationAtLeast(k.inch_open_rad)}),
                    t.to("FAIL_STROKE", {timeAtLeast(k.inch_stroke_timeout_s)})})));
  t.add(state("SWAP_RP", kR, kP, MotorProgram::constant(k.inch_hold_duty),
              lost({t.to("CLOSE", {timeAtLeast(k.inch_swap_s)})})));
  t.add(state("CLOSE", kR, kP, MotorProgram::constant(k.inch_close_duty),
              lost({t.to("SWAP_PR", {separationAtMost(k.inch_closed_rad)}),
                    t.to("FAIL_STROKE", {timeAtLeast(k.inch_stroke_timeout_s)})})));
  t.add(state("SWAP_PR", kP, kR, MotorProgram::constant(k.inch_closed_hold_duty),
              lost({t.to("DONE", {timeAtLeast(k.inch_swap_s), cyclesAtLeast(n - 1)}, true),
                    t.to("OPEN", {timeAtLeast(k.inch_swap_s)}, true)})));
  t.add(doneState(kP, kP));
  t.add(failureState("FAIL_LOST", "a clamp lost the cable"));
  t.add(failureState("FAIL_STROKE", "the separation did not reach its target within " +
                                        number(k.inch_stroke_timeout_s) + " s"));
  return t.build();
}

std::vector<SkyStateSpec> swingAndRoll(int n, const SkyManeuverTuning& k) {
  Table t;
  t.add(state("READY", kP, kP, MotorProgram::coast(), {t.to("RELEASE", {timeAtLeast(0.2)})}));
  t.add(state("RELEASE", kP, kO, MotorProgram::coast(),
              {t.to("ROLL", {timeAtLeast(k.roll_release_s)})}));
  t.add(state("ROLL", kR, kO, MotorProgram::constant(0.0),
              {t.to("SETTLE", {timeAtLeast(k.roll_coast_s)})}));
  std::vector<SkyTransition> settle{
      t.to("DONE", {timeAtLeast(k.roll_settle_s), cyclesAtLeast(n - 1)}, true)};
  if (n > 1) settle.push_back(t.to("UP_HANG", {timeAtLeast(k.roll_settle_s)}, true));
  t.add(state("SETTLE", kR, kO, MotorProgram::constant(0.0), std::move(settle)));
  if (n > 1) {
    // The next roll: swing clamp 2 back onto the cable, spread the V (clamp 2 rolling outwards)
    // to the starting separation, lock both clamps, and release again.
    addSwingUp(t, k, "UP_", "SPREAD", k.roll_regrasp_side, false, 0);
    t.add(state("SPREAD", kP, kR, MotorProgram::constant(k.inch_open_duty),
                {t.to("LOCK", {separationAtLeast(k.roll_start_rad)}),
                 t.to("FAIL_STROKE", {timeAtLeast(k.inch_stroke_timeout_s)})}));
    t.add(state("LOCK", kP, kP, MotorProgram::constant(k.inch_hold_duty),
                {t.to("READY", {timeAtLeast(k.inch_swap_s)})}));
    t.add(failureState("FAIL_STROKE", "the separation did not reach its target within " +
                                          number(k.inch_stroke_timeout_s) + " s"));
  }
  t.add(doneState(kP, kO));
  t.add(failureState("FAIL_SWING", "clamp 2 did not grasp the cable within " +
                                       number(k.swing_timeout_s) + " s of pumping"));
  return t.build();
}

std::vector<SkyStateSpec> swingUp(const SkyManeuverTuning& k) {
  Table t;
  addSwingUp(t, k, "", "DONE", 0, true, 0);
  t.add(doneState(kP, kP));
  t.add(failureState("FAIL_SWING", "clamp 2 did not grasp the cable within " +
                                       number(k.swing_timeout_s) + " s of pumping"));
  return t.build();
}

std::vector<SkyStateSpec> backflip(int n, const SkyManeuverTuning& k) {
  Table t;
  const double reach = k.flip_reach_timeout_s;
  t.add(
      state("READY", kP, kP, MotorProgram::constant(0.0), {t.to("PRELOAD_A", {timeAtLeast(0.2)})}));
  // Flip A: clamp 1 pivots, link 2 swings under and grasps on the far side.
  t.add(state("PRELOAD_A", kP, kP, MotorProgram::constant(-k.flip_preload_duty),
              {t.to("RELEASE_A", {deflectionAtLeast(k.flip_preload_rad)}),
               t.to("FAIL_PRELOAD", {timeAtLeast(2.0)})}));
  t.add(state("RELEASE_A", kP, kO, MotorProgram::constant(-k.flip_swing_duty),
              {t.to("REACH_A", {separationAtLeast(k.flip_coast_rad)}),
               t.to("FAIL_REACH", {timeAtLeast(reach)})}));
  t.add(state("REACH_A", kP, kO, MotorProgram::coast(),
              {t.to("GRASP_A", {cableIn(1), separationAtLeast(kPi)}),
               t.to("FAIL_REACH", {timeAtLeast(reach)})}));
  t.add(state("GRASP_A", kP, kP, MotorProgram::constant(0.0),
              {t.to("DONE", {timeAtLeast(k.grasp_close_s), cableIn(1), cyclesAtLeast(n - 1)}, true),
               t.to("PRELOAD_B", {timeAtLeast(k.grasp_close_s), cableIn(1)}, true),
               t.to("FAIL_MISSED", {timeAtLeast(k.grasp_close_s)})}));
  // Flip B: the mirror image, clamp 2 pivots.
  t.add(state("PRELOAD_B", kP, kP, MotorProgram::constant(k.flip_preload_duty),
              {t.to("RELEASE_B", {deflectionAtMost(-k.flip_preload_rad)}),
               t.to("FAIL_PRELOAD", {timeAtLeast(2.0)})}));
  t.add(state("RELEASE_B", kO, kP, MotorProgram::constant(k.flip_swing_duty_b),
              {t.to("REACH_B", {separationAtMost(2.0 * kPi - k.flip_coast_rad)}),
               t.to("FAIL_REACH", {timeAtLeast(reach)})}));
  t.add(state("REACH_B", kO, kP, MotorProgram::coast(),
              {t.to("GRASP_B", {cableIn(0), separationAtMost(kPi)}),
               t.to("FAIL_REACH", {timeAtLeast(reach)})}));
  t.add(state("GRASP_B", kP, kP, MotorProgram::constant(0.0),
              {t.to("DONE", {timeAtLeast(k.grasp_close_s), cableIn(0), cyclesAtLeast(n - 1)}, true),
               t.to("PRELOAD_A", {timeAtLeast(k.grasp_close_s), cableIn(0)}, true),
               t.to("FAIL_MISSED", {timeAtLeast(k.grasp_close_s)})}));
  t.add(doneState(kP, kP));
  t.add(failureState("FAIL_PRELOAD", "the spring did not reach its preload within 2 s"));
  t.add(failureState("FAIL_REACH", "the free clamp did not reach the cable within " +
                                       number(reach) + " s of release"));
  t.add(failureState("FAIL_MISSED", "the closing clamp missed the cable"));
  return t.build();
}

}  // namespace

MotorCommand MotorProgram::at(double time_in_state_s) const {
  switch (kind) {
    case Kind::kCoast:
      return {0.0, true};
    case Kind::kSine:
      return {duty * std::sin(2.0 * kPi * frequency_hz * time_in_state_s), false};
    case Kind::kDuty:
      break;
  }
  return {duty, false};
}

bool SkyGuard::holds(const SkySensed& s, double time_in_state, int cycles) const {
  double v = 0.0;
  switch (signal) {
    case SkySignal::kSeparation:
      v = s.separation_rad;
      break;
    case SkySignal::kDeflection:
      v = s.deflection_rad;
      break;
    case SkySignal::kTimeInState:
      v = time_in_state;
      break;
    case SkySignal::kGrasp1:
      v = s.cable_in_grasp[0] ? 1.0 : 0.0;
      break;
    case SkySignal::kGrasp2:
      v = s.cable_in_grasp[1] ? 1.0 : 0.0;
      break;
    case SkySignal::kCycles:
      v = cycles;
      break;
  }
  // Times compare with a tolerance of a microsecond: control periods are sums of floats.
  const double eps = signal == SkySignal::kTimeInState ? 1e-6 : 0.0;
  return compare == SkyCompare::kAtLeast ? v >= threshold - eps : v <= threshold + eps;
}

std::string SkyGuard::describe() const {
  const char* op = compare == SkyCompare::kAtLeast ? " ≥ " : " ≤ ";
  switch (signal) {
    case SkySignal::kSeparation:
      return "separation" + std::string(op) + number(threshold * 180.0 / kPi, 0) + "°";
    case SkySignal::kDeflection:
      return "deflection" + std::string(op) + number(threshold * 180.0 / kPi, 0) + "°";
    case SkySignal::kTimeInState:
      return "t" + std::string(op) + number(threshold) + " s";
    case SkySignal::kGrasp1:
    case SkySignal::kGrasp2: {
      const std::string clamp = signal == SkySignal::kGrasp1 ? "1" : "2";
      return compare == SkyCompare::kAtLeast ? "cable in clamp " + clamp
                                             : "no cable in clamp " + clamp;
    }
    case SkySignal::kCycles:
      return "cycles" + std::string(op) + number(threshold, 0);
  }
  return "?";
}

SkyStateMachine::SkyStateMachine(std::string name, std::vector<SkyStateSpec> states)
    : name_(std::move(name)), states_(std::move(states)) {
  if (states_.empty()) throw std::invalid_argument("SkyStateMachine: no states");
  for (const auto& s : states_) {
    for (const auto& t : s.transitions) {
      if (t.target < 0 || t.target >= static_cast<int>(states_.size())) {
        throw std::invalid_argument("SkyStateMachine: state '" + s.name + "' has target " +
                                    std::to_string(t.target) + " out of range");
      }
    }
  }
}

SkyAction SkyStateMachine::step(const SkySensed& sensed) {
  if (!started_) {
    started_ = true;
    entered_t_s_ = sensed.t_s;
  }
  const SkyStateSpec& current = states_[index()];
  if (!current.terminal) {
    for (const SkyTransition& t : current.transitions) {
      bool all = true;
      for (const SkyGuard& g : t.all_of)
        all = all && g.holds(sensed, sensed.t_s - entered_t_s_, cycles_);
      if (!all) continue;
      if (t.completes_cycle) ++cycles_;
      state_ = t.target;
      entered_t_s_ = sensed.t_s;
      break;
    }
  }
  const SkyStateSpec& now = states_[index()];
  return now.action;
}

std::string SkyStateMachine::mermaid() const {
  auto clamp_name = [](ClampState s) { return std::string(1, clampLetter(s)); };
  auto motor = [](const MotorProgram& m) {
    switch (m.kind) {
      case MotorProgram::Kind::kCoast:
        return std::string("motor coasts");
      case MotorProgram::Kind::kSine:
        return "u = " + number(m.duty) + "·sin(2π·" + number(m.frequency_hz) + " Hz·t)";
      case MotorProgram::Kind::kDuty:
        break;
    }
    return "u = " + number(m.duty);
  };
  std::string out = "stateDiagram-v2\n";
  for (std::size_t i = 0; i < states_.size(); ++i) {
    const SkyStateSpec& s = states_[i];
    out += "  state \"" + s.name + "<br/>clamps " + clamp_name(s.action.clamp1) +
           clamp_name(s.action.clamp2) + ", " + motor(s.action.motor) + "\" as S" +
           std::to_string(i) + "\n";
  }
  out += "  [*] --> S0\n";
  for (std::size_t i = 0; i < states_.size(); ++i) {
    const SkyStateSpec& s = states_[i];
    for (const SkyTransition& t : s.transitions) {
      std::string label;
      for (const SkyGuard& g : t.all_of) label += (label.empty() ? "" : " and ") + g.describe();
      if (label.empty()) label = "always";
      if (t.completes_cycle) label += " / cycles + 1";
      out += "  S" + std::to_string(i) + " --> S" + std::to_string(t.target) + ": " + label + "\n";
    }
    if (s.terminal) out += "  S" + std::to_string(i) + " --> [*]\n";
  }
  return out;
}

SkyManeuver parseSkyManeuver(std::string_view name) {
  if (name == "inchworm") return SkyManeuver::kInchworm;
  if (name == "swing-roll") return SkyManeuver::kSwingAndRoll;
  if (name == "swing-up") return SkyManeuver::kSwingUp;
  if (name == "backflip") return SkyManeuver::kBackflip;
  throw std::invalid_argument("unknown maneuver '" + std::string(name) +
                              "': expected inchworm, swing-roll, swing-up or backflip");
}

const char* maneuverName(SkyManeuver m) {
  switch (m) {
    case SkyManeuver::kInchworm:
      return "inchworm";
    case SkyManeuver::kSwingAndRoll:
      return "swing-roll";
    case SkyManeuver::kSwingUp:
      return "swing-up";
    case SkyManeuver::kBackflip:
      return "backflip";
  }
  return "?";
}

SkyStateMachine makeManeuverMachine(SkyManeuver m, int cycles, const SkyManeuverTuning& tuning) {
  if (cycles < 1) {
    throw std::invalid_argument("maneuver cycles: expected >= 1, got " + std::to_string(cycles));
  }
  switch (m) {
    case SkyManeuver::kInchworm:
      return SkyStateMachine("inchworm", inchworm(cycles, tuning));
    case SkyManeuver::kSwingAndRoll:
      return SkyStateMachine("swing & roll", swingAndRoll(cycles, tuning));
    case SkyManeuver::kSwingUp:
      return SkyStateMachine("swing-up", swingUp(tuning));
    case SkyManeuver::kBackflip:
      return SkyStateMachine("backflip", backflip(cycles, tuning));
  }
  throw std::invalid_argument("unknown maneuver");
}

}  // namespace rapid::robots
