// The C++ side of a switched platform against its scipy peer (tests/bench/sim_vs_peer.py,
// issue 15): runs a scenario through `simulateSwitchblade` or `simulateSwitchbot` (the engines of
// `rapid sim switchblade|switchbot`) with ideal sensors, times it, writes the trajectory at full
// precision and, with --setup, the parameters, gains, initial state and options as JSON for the
// platform's peer (tests/bench/peer/switchblade_peer.py, switchbot_peer.py), so both sides
// simulate the same loop.
//
//   switched_sim_run [--platform switchblade|switchbot] [--scenario upright|stand|moonwalk]
//                    [--duration S] [--repeat N] [--out traj.csv] [--setup setup.json]
//   switched_sim_run --platform skysweeper [--scenario inchworm|swing-roll|backflip|swing-up]
//                    [--cycles N] [--duration S] ...
//
// The scenarios with a peer: Switchblade V-balancing uprighting (Fig. 3.1, section 3.2.1): from
// lying on the tread (α = π/2, the one-sided contact engaged) to balanced, the LQR of
// designVBalance; Switchbot kneel-to-stand (section 3.2.4): from kneeling on the lower legs
// (α = π/2 engaged, θ = −π/2) to standing, the 6-point gain schedule of designStand along the
// moving reference of eq. 3.12; Switchbot moonwalk (section 3.2.4): the 7-DOF model (the left
// pulley held by Udwadia-Kalaba rows) pivoting its legs alternately, α_R* = −α_L*, under the
// decentralized 5-point schedule of designMoonwalk on the half model; SkySweeper's maneuvers on the
// cable (section 3.3, `simulateSkySweeper`, the engine of `rapid sim skysweeper --ideal-sensors`):
// the state machine of robots/skysweeper_fsm.h, exported as its table, the clamps' delay, seating,
// collisions and rolling resistance (--duration caps the run, as max_duration_s does). Prints one
// JSON line (simulated s, best wall and CPU time of the repeats, simulated s per wall and per CPU
// second, mode changes). Exit 2 on a bad argument, 3 on a simulation error.
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/file.h"
#include "robots/robot_eval.h"
#include "robots/skysweeper.h"
#include "robots/skysweeper_fsm.h"
#include "robots/skysweeper_sim.h"
#include "robots/switchblade.h"
#include "robots/switchblade_sim.h"
#include "robots/switchbot.h"
#include "robots/switchbot_sim.h"
#include "tests/bench/sim_timing.h"

namespace {

using namespace rapid::robots;

[[noreturn]] void usage(const std::string& why) {
  std::cerr << "switched_sim_run: " << why
            << "\nusage: switched_sim_run [--platform switchblade|switchbot|skysweeper] "
               "[--scenario NAME] "
               "[--cycles N] [--duration S] [--repeat N] [--out CSV] [--setup JSON]\n";
  std::exit(2);
}

std::vector<double> values(const Eigen::MatrixXd& m) {  // row-major, as numpy reads a nested list
  std::vector<double> out;
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (Eigen::Index j = 0; j < m.cols(); ++j) out.push_back(m(i, j));
  }
  return out;
}

/// What switchblade_peer.py needs of the upright scenario: the V model's parameters, the
/// contact, the gain point of designVBalance the scenario uses and the scenario's constants
/// (robots/switchblade_sim.cpp `upright`).
nlohmann::json switchbladeUprightSetup(const SwitchbladeParameters& p, double duration_s) {
  const SwitchbladeBalanceModel model(p, BalanceMode::kV);
  const ScheduledController design = designVBalance(model);
  const GainPoint& g = design.points.front();
  const SwitchedConstraint& ground = model.plant().switched().at(0);
  constexpr double kPi = 3.14159265358979323846;
  nlohmann::json j;
  j["platform"] = "switchblade";
  j["scenario"] = "upright";
  j["parameters"] = {{"m_S", p.m_S},
                     {"m_C", p.m_C},
                     {"m_T", p.m_T},
                     {"J_S", p.J_S},
                     {"J_C", p.J_C},
                     {"J_T", p.J_T},
                     {"L_C", p.L_C},
                     {"L_T", p.L_T},
                     {"r", p.r},
                     {"g", p.g},
                     {"sigma_S", p.sigma_S},
                     {"zeta_S", p.zeta_S},
                     {"sigma_T", p.sigma_T},
                     {"zeta_T", p.zeta_T}};
  j["contact"] = {{"alpha_limit_rad", ground.limit}};
  j["controller"] = {{"sample_time_s", 0.01},
                     {"k_rows", g.k.rows()},
                     {"k", values(g.k)},
                     {"u_star", values(g.u)},
                     {"qr_star", values(g.qr)}};
  j["options"] = {{"duration_s", duration_s},
                  {"initial_qr", {0.0, kPi / 2, -15.0 * kPi / 180.0}},
                  {"fall_theta_rad", 85.0 * kPi / 180.0}};
  return j;
}

/// A gain schedule as the peers read it: each point's parameter, K (row-major), u* and q_r*.
nlohmann::json scheduleJson(const ScheduledController& c) {
  nlohmann::json points = nlohmann::json::array();
  for (const GainPoint& g : c.points) {
    points.push_back({{"parameter", g.parameter},
                      {"k_rows", g.k.rows()},
                      {"k", values(g.k)},
                      {"u_star", values(g.u)},
                      {"qr_star", values(g.qr)}});
  }
  return {{"sample_time_s", c.sample_time_s}, {"points", points}};
}

/// What switchbot_peer.py needs: the parameters (per side: the models double them or take them
/// once per leg), the whole gain schedule (the peer interpolates it as ScheduledController::at
/// does) and the scenario's constants (robots/switchbot_sim.cpp). Stand: the 4-DOF model's
/// kneeling contact, designStand, the reference ramp from t0 over stand_s and the end pose.
/// Moonwalk: designMoonwalk on the half model (the parameter is α*), the sine α_R* = −α_L* from
/// t0 over the cycles, the fall angle of θ and the integrator.
nlohmann::json switchbotSetup(const SwitchbotParameters& p, const SwitchbotSimOptions& o,
                              double duration_s) {
  constexpr double kPi = 3.14159265358979323846;
  nlohmann::json j;
  j["platform"] = "switchbot";
  j["scenario"] = scenarioName(o.scenario);
  j["parameters"] = {{"m_P", p.m_P},       {"m_L", p.m_L},
                     {"m_U", p.m_U},       {"m_B", p.m_B},
                     {"J_P", p.J_P},       {"J_L", p.J_L},
                     {"J_U", p.J_U},       {"J_B", p.J_B},
                     {"L_L", p.L_L},       {"L_K", p.L_K},
                     {"L_U", p.L_U},       {"L_H", p.L_H},
                     {"L_B", p.L_B},       {"r", p.r},
                     {"g", p.g},           {"sigma_P", p.sigma_P},
                     {"zeta_P", p.zeta_P}, {"sigma_K", p.sigma_K},
                     {"zeta_K", p.zeta_K}, {"sigma_H", p.sigma_H},
                     {"zeta_H", p.zeta_H}};
  if (o.scenario == SwitchbotScenario::kStand) {
    const Switchbot4Model model(p);
    const StandDesignOptions d;
    j["contact"] = {{"alpha_limit_rad", model.plant().switched().at(0).limit}};
    j["controller"] = scheduleJson(designStand(model, d));
    j["options"] = {{"duration_s", duration_s},
                    {"ramp_start_s", 1.0},
                    {"stand_s", o.stand_s},
                    {"alpha_end_rad", d.alpha_end_rad},
                    {"fall_rad", 100.0 * kPi / 180.0}};
  } else {
    const Switchbot4Model half(p, true);
    j["controller"] = scheduleJson(designMoonwalk(half));
    j["options"] = {{"duration_s", duration_s},
                    {"start_s", 1.0},
                    {"amplitude_rad", o.moonwalk_amplitude_rad},
                    {"period_s", o.moonwalk_period_s},
                    {"cycles", o.moonwalk_cycles},
                    {"fall_theta_rad", 60.0 * kPi / 180.0}};
    // How the C++ integrates it, for the peer's --fixed-step model check: classical RK4 at the
    // moonwalk's substeps per tick (robots/switchbot_sim.h) and the 7-DOF model's Baumgarte rate
    // (its default, robots/switchbot.h; stated here because the model keeps it private).
    j["integrator"] = {{"rk4_substeps", kMoonwalkRk4Substeps}, {"stabilisation_rad_s", 10.0}};
  }
  return j;
}

std::string csv(const ScenarioResult& r) {
  std::string out = "t_s";
  for (const char* suffix : {"", "d"}) {
    for (const auto& name : r.q_names) out.append(",").append(name).append(suffix);
  }
  for (const auto& name : r.u_names) out.append(",").append(name);
  out += ",modes\n";
  char cell[64];
  for (const ClosedLoopSample& s : r.run.samples) {
    std::snprintf(cell, sizeof cell, "%.17g", s.t_s);
    out += cell;
    for (const Eigen::VectorXd* v : {&s.q, &s.qd, &s.u}) {
      for (Eigen::Index i = 0; i < v->size(); ++i) {
        std::snprintf(cell, sizeof cell, ",%.17g", (*v)(i));
        out += cell;
      }
    }
    out.append(",").append(std::to_string(s.modes)).append("\n");
  }
  return out;
}

/// SkySweeper's clamp state as the peer reads it (the enum's order: open, rolling, pivoting).
int clampCode(ClampState s) {
  return static_cast<int>(s);
}

/// The sample's mode as one number: 100 × the machine's state + 10 × clamp 1 + clamp 2 (the
/// clamps holding the cable), so the comparison checks the state sequence and the clamps at once.
double skyModes(const SkySample& s) {
  return 100.0 * s.state + 10.0 * clampCode(s.config.clamp1) + clampCode(s.config.clamp2);
}

nlohmann::json motorJson(const MotorProgram& m) {
  const char* kind = m.kind == MotorProgram::Kind::kCoast  ? "coast"
                     : m.kind == MotorProgram::Kind::kSine ? "sine"
                                                           : "duty";
  return {{"kind", kind}, {"duty", m.duty}, {"frequency_hz", m.frequency_hz}};
}

nlohmann::json guardJson(const SkyGuard& g) {
  static const char* const kSignals[] = {"separation", "deflection", "time_in_state",
                                         "grasp1",     "grasp2",     "cycles"};
  return {{"signal", kSignals[static_cast<int>(g.signal)]},
          {"compare", g.compare == SkyCompare::kAtLeast ? "at_least" : "at_most"},
          {"threshold", g.threshold}};
}

/// What skysweeper_peer.py needs: the model's parameters (section 5.6.1 and the cable's
/// assumptions), the options of the loop, the starting pose (robots/skysweeper_sim.cpp `start`)
/// and the maneuver's state machine as its table: the controller, as the other platforms' gains.
nlohmann::json skySweeperSetup(const SkySweeperParameters& p, const SkySimOptions& o) {
  const SkyStateMachine machine = makeManeuverMachine(o.maneuver, o.cycles, o.tuning);
  nlohmann::json states = nlohmann::json::array();
  for (const SkyStateSpec& st : machine.states()) {
    nlohmann::json transitions = nlohmann::json::array();
    for (const SkyTransition& t : st.transitions) {
      nlohmann::json guards = nlohmann::json::array();
      for (const SkyGuard& g : t.all_of) guards.push_back(guardJson(g));
      transitions.push_back(
          {{"all_of", guards}, {"target", t.target}, {"completes_cycle", t.completes_cycle}});
    }
    states.push_back({{"name", st.name},
                      {"clamp1", clampCode(st.action.clamp1)},
                      {"clamp2", clampCode(st.action.clamp2)},
                      {"motor", motorJson(st.action.motor)},
                      {"transitions", transitions},
                      {"terminal", st.terminal},
                      {"failure", st.failure}});
  }
  // The starting pose of Simulation::start: hanging from clamp 1 (swing-up) or a V with both
  // clamps pivoting at the maneuver's start separation s (θ = s/2, α = γ = π − θ).
  constexpr double kPi = 3.14159265358979323846;
  std::vector<double> q0(5, 0.0);
  std::vector<int> clamps{clampCode(ClampState::kPivoting), clampCode(ClampState::kOpen)};
  if (o.maneuver != SkyManeuver::kSwingUp) {
    const double sep = o.maneuver == SkyManeuver::kInchworm       ? o.tuning.inch_closed_rad
                       : o.maneuver == SkyManeuver::kSwingAndRoll ? o.tuning.roll_start_rad
                                                                  : o.tuning.flip_start_rad;
    q0[2] = 0.5 * sep;
    q0[3] = q0[4] = kPi - q0[2];
    clamps[1] = clampCode(ClampState::kPivoting);
  }
  nlohmann::json j;
  j["platform"] = "skysweeper";
  j["scenario"] = maneuverName(o.maneuver);
  j["cycles"] = o.cycles;
  j["parameters"] = {{"m_L", p.link_mass_kg},
                     {"L", p.half_length_m},
                     {"J_L", p.link_inertia_kgm2},
                     {"J_J", p.shaft_inertia_kgm2},
                     {"k", p.spring_nm_per_rad},
                     {"g", p.gravity_mps2},
                     {"sigma", p.stall_torque_nm},
                     {"zeta", p.backemf_damping_nm_s},
                     {"clamp_delay_s", p.clamp_delay_s},
                     {"momentum_kept", p.momentum_kept},
                     {"rolling_resistance", p.rolling_resistance},
                     {"rolling_speed_scale_mps", p.rolling_speed_scale_mps},
                     {"grasp_window_m", p.grasp_window_m}};
  j["machine"] = {{"name", machine.name()}, {"states", states}};
  j["options"] = {{"control_period_s", o.control_period_s},
                  {"max_duration_s", o.max_duration_s},
                  {"end_hold_s", o.end_hold_s},
                  {"drift_correction", o.drift_correction},
                  {"initial_q", q0},
                  {"initial_clamps", clamps}};
  return j;
}

std::string skyCsv(const SkySimResult& r) {
  std::string out = "t_s,x,y,theta,gamma,alpha,xd,yd,thetad,gammad,alphad,duty,coast,modes\n";
  char cell[64];
  for (const SkySample& s : r.samples) {
    std::snprintf(cell, sizeof cell, "%.17g", s.t_s);
    out += cell;
    for (const SkyVec* v : {&s.q, &s.qd}) {
      for (Eigen::Index i = 0; i < 5; ++i) {
        std::snprintf(cell, sizeof cell, ",%.17g", (*v)(i));
        out += cell;
      }
    }
    std::snprintf(cell, sizeof cell, ",%.17g,%d,%.0f\n", s.motor.duty, s.motor.coast ? 1 : 0,
                  skyModes(s));
    out += cell;
  }
  return out;
}

/// --platform skysweeper: the maneuver with ideal sensors, its setup and its trajectory.
void runSkySweeper(const rapid::bench::RunnerOptions& args, int cycles) {
  SkySimOptions o;
  o.maneuver = parseSkyManeuver(args.scenario.value_or("inchworm"));
  o.cycles = cycles;
  o.ideal_sensors = true;
  if (args.duration_s) o.max_duration_s = *args.duration_s;
  o.validate();
  const SkySweeperModel model(skySweeperPrototype());  // `rapid sim skysweeper`'s default
  if (!args.setup_path.empty()) {
    rapid::base::writeFileAtomically(args.setup_path,
                                     skySweeperSetup(model.parameters(), o).dump(2));
  }
  rapid::bench::BestTimes times;
  const SkySimResult r =
      rapid::bench::bestOf(args.repeat, times, [&] { return simulateSkySweeper(model, o); });
  if (!args.out_path.empty()) rapid::base::writeFileAtomically(args.out_path, skyCsv(r));
  nlohmann::json line = rapid::bench::rates(r.samples.back().t_s, times);
  line["mode_changes"] = r.switches;
  line["stopped"] = r.reached ? "" : r.reason;
  std::cout << line.dump() << '\n';
}

}  // namespace

int main(int argc, char** argv) {
  std::string platform = "switchblade";
  int cycles = 1;
  const rapid::bench::RunnerOptions args = rapid::bench::parseRunnerOptions(
      argc, argv,
      [&](std::string_view name, const std::string& value) {
        if (name == "--platform") {
          platform = value;
        } else if (name == "--cycles") {
          cycles = std::stoi(value);
        } else {
          return false;
        }
        return true;
      },
      usage);
  if (platform == "skysweeper") {
    try {
      runSkySweeper(args, cycles);
    } catch (const std::invalid_argument& e) {
      usage(e.what());
    } catch (const std::exception& e) {
      std::cerr << "switched_sim_run: " << e.what() << '\n';
      return 3;
    }
    return 0;
  }
  const double duration_s = args.duration_s.value_or(0.0);
  const int repeat = args.repeat;
  const std::string &out_path = args.out_path, &setup_path = args.setup_path;
  if (platform != "switchblade" && platform != "switchbot") {
    usage("--platform: expected switchblade, switchbot or skysweeper, got '" + platform + "'");
  }
  const std::string scenario =
      args.scenario.value_or(platform == "switchbot" ? "stand" : "upright");
  const bool known = platform == "switchbot" ? scenario == "stand" || scenario == "moonwalk"
                                             : scenario == "upright";
  if (!known) {
    usage("--scenario: " + platform + " has a peer for " +
          (platform == "switchbot" ? "stand and moonwalk" : "upright") + ", got '" + scenario +
          "'");
  }
  try {
    const std::string dir = std::string(RAPID_SOURCE_DIR) + "/robots/params/";
    std::function<ScenarioResult()> simulate;
    if (platform == "switchblade") {
      const auto v = switchbladeVParametersFrom(readRobotParameterFile(dir + "switchblade-v.json"));
      const auto c = switchbladeCParametersFrom(readRobotParameterFile(dir + "switchblade-c.json"));
      const auto p =
          switchbladePerchParametersFrom(readRobotParameterFile(dir + "switchblade-perch.json"));
      SwitchbladeSimOptions o;
      o.scenario = parseSwitchbladeScenario(scenario);
      o.ideal_sensors = true;
      o.duration_s = duration_s;
      o.validate();
      if (!setup_path.empty()) {
        const double d = duration_s > 0 ? duration_s : o.defaultDuration();
        rapid::base::writeFileAtomically(setup_path, switchbladeUprightSetup(v, d).dump(2));
      }
      simulate = [v, c, p, o] { return simulateSwitchblade(v, c, p, o); };
    } else {
      const auto p = switchbotParametersFrom(readRobotParameterFile(dir + "switchbot.json"));
      SwitchbotSimOptions o;
      o.scenario = parseSwitchbotScenario(scenario);
      o.ideal_sensors = true;
      o.duration_s = duration_s;
      o.validate();
      if (!setup_path.empty()) {
        const double d = duration_s > 0 ? duration_s : o.defaultDuration();
        rapid::base::writeFileAtomically(setup_path, switchbotSetup(p, o, d).dump(2));
      }
      simulate = [p, o] { return simulateSwitchbot(p, o); };
    }
    rapid::bench::BestTimes times;
    const ScenarioResult r = rapid::bench::bestOf(repeat, times, simulate);
    if (!out_path.empty()) rapid::base::writeFileAtomically(out_path, csv(r));
    const double simulated = r.run.samples.back().t_s;
    nlohmann::json line = rapid::bench::rates(simulated, times);
    line["mode_changes"] = r.run.mode_changes;
    line["stopped"] = r.run.stopped.value_or("");
    std::cout << line.dump() << '\n';
  } catch (const std::exception& e) {
    std::cerr << "switched_sim_run: " << e.what() << '\n';
    return 3;
  }
  return 0;
}
