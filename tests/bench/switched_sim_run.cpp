// The C++ side of a switched platform against its scipy peer (tests/bench/sim_vs_peer.py,
// issue 15): runs a scenario through `simulateSwitchblade` (the engine of `rapid sim
// switchblade`) with ideal sensors, times it, writes the trajectory at full precision and, with
// --setup, the parameters, gains, initial state and options as JSON for the platform's peer
// (tests/bench/peer/switchblade_peer.py), so both sides simulate the same loop.
//
//   switched_sim_run [--platform switchblade] [--scenario upright] [--duration S] [--repeat N]
//                    [--out traj.csv] [--setup setup.json]
//
// The scenario with a peer: Switchblade V-balancing uprighting (Fig. 3.1, section 3.2.1): from
// lying on the tread (α = π/2, the one-sided contact engaged) to balanced, the LQR of
// designVBalance. Prints one JSON line (simulated s, best wall and CPU time of the repeats,
// simulated s per wall and per CPU second, mode changes). Exit 2 on a bad argument, 3 on a
// simulation error.
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/file.h"
#include "robots/robot_eval.h"
#include "robots/switchblade.h"
#include "robots/switchblade_sim.h"
#include "tests/bench/sim_timing.h"

namespace {

using namespace rapid::robots;

[[noreturn]] void usage(const std::string& why) {
  std::cerr << "switched_sim_run: " << why
            << "\nusage: switched_sim_run [--platform switchblade] [--scenario upright] "
               "[--duration S] [--repeat N] [--out CSV] [--setup JSON]\n";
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

}  // namespace

int main(int argc, char** argv) {
  std::string platform = "switchblade";
  const rapid::bench::RunnerOptions args = rapid::bench::parseRunnerOptions(
      argc, argv,
      [&](std::string_view name, const std::string& value) {
        if (name != "--platform") return false;
        platform = value;
        return true;
      },
      usage);
  const std::string scenario = args.scenario.value_or("upright");
  const double duration_s = args.duration_s.value_or(0.0);
  const int repeat = args.repeat;
  const std::string &out_path = args.out_path, &setup_path = args.setup_path;
  if (platform != "switchblade") usage("--platform: expected switchblade, got '" + platform + "'");
  if (scenario != "upright") usage("--scenario: expected upright, got '" + scenario + "'");
  try {
    const std::string dir = std::string(RAPID_SOURCE_DIR) + "/robots/params/";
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
    rapid::bench::BestTimes times;
    const ScenarioResult r =
        rapid::bench::bestOf(repeat, times, [&] { return simulateSwitchblade(v, c, p, o); });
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
