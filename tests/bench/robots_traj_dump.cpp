// Writes the trajectory of every switched-platform scenario and SkySweeper maneuver at full
// precision (%.17g), one CSV per run, so two builds (before and after an engine change) can be
// compared sample by sample: tests/bench/compare_trajectories.py (docs/benchmarks.md, issue 15).
// Usage: robots_traj_dump OUTDIR
#include <cstdio>
#include <string>
#include <utility>

#include <Eigen/Dense>

#include "robots/backlash.h"
#include "robots/mip.h"
#include "robots/robot_eval.h"
#include "robots/skysweeper_sim.h"
#include "robots/switchblade_sim.h"
#include "robots/switchbot_sim.h"

namespace {

using namespace rapid::robots;

std::string params(const char* name) {
  return std::string(RAPID_SOURCE_DIR) + "/robots/params/" + name;
}

/// One row per sample: t, then q and q̇ (any sample type with t_s, q, qd: the switched loop's and
/// SkySweeper's).
template <class Samples>
bool write(const std::string& path, const Samples& samples) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr) {
    std::fprintf(stderr, "robots_traj_dump: cannot write %s\n", path.c_str());
    return false;
  }
  for (const auto& s : samples) {
    std::fprintf(f, "%.17g", s.t_s);
    for (Eigen::Index i = 0; i < s.q.size(); ++i) std::fprintf(f, ",%.17g", s.q(i));
    for (Eigen::Index i = 0; i < s.qd.size(); ++i) std::fprintf(f, ",%.17g", s.qd(i));
    std::fprintf(f, "\n");
  }
  return std::fclose(f) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: robots_traj_dump OUTDIR\n");
    return 2;
  }
  const std::string out = argv[1];
  bool ok = true;
  const auto v = switchbladeVParametersFrom(readRobotParameterFile(params("switchblade-v.json")));
  const auto c = switchbladeCParametersFrom(readRobotParameterFile(params("switchblade-c.json")));
  const auto p =
      switchbladePerchParametersFrom(readRobotParameterFile(params("switchblade-perch.json")));
  for (const auto scenario : {SwitchbladeScenario::kUpright, SwitchbladeScenario::kCRotate,
                              SwitchbladeScenario::kPerchHold, SwitchbladeScenario::kPerchClimb}) {
    for (const bool ideal : {true, false}) {
      SwitchbladeSimOptions o;
      o.scenario = scenario;
      o.ideal_sensors = ideal;
      ok = write(out + "/switchblade-" + scenarioName(scenario) + (ideal ? "-ideal" : "-sensors") +
                     ".csv",
                 simulateSwitchblade(v, c, p, o).run.samples) &&
           ok;
    }
  }
  const auto bot = switchbotParametersFrom(readRobotParameterFile(params("switchbot.json")));
  for (const auto scenario : {SwitchbotScenario::kStand, SwitchbotScenario::kMoonwalk}) {
    for (const bool ideal : {true, false}) {
      SwitchbotSimOptions o;
      o.scenario = scenario;
      o.ideal_sensors = ideal;
      ok = write(out + "/switchbot-" + scenarioName(scenario) + (ideal ? "-ideal" : "-sensors") +
                     ".csv",
                 simulateSwitchbot(bot, o).run.samples) &&
           ok;
    }
  }
  {
    const MipModel model(eyeFlingParameters());
    const MipController ctl = designMipController(model);
    MipBacklashOptions o;
    o.half_gap_rad = 3.14159265358979323846 / 180.0;
    ok =
        write(out + "/mip-backlash-1deg.csv", simulateMipBacklash(model, ctl, o).run.samples) && ok;
  }
  const SkySweeperModel sky(skySweeperPrototype());
  const std::pair<SkyManeuver, const char*> maneuvers[] = {
      {SkyManeuver::kInchworm, "inchworm"},
      {SkyManeuver::kSwingAndRoll, "swing-roll"},
      {SkyManeuver::kSwingUp, "swing-up"},
      {SkyManeuver::kBackflip, "backflip"}};
  for (const auto& [maneuver, name] : maneuvers) {
    SkySimOptions o;
    o.maneuver = maneuver;
    o.cycles = maneuver == SkyManeuver::kInchworm ? 3 : 1;
    ok = write(out + "/skysweeper-" + name + ".csv", simulateSkySweeper(sky, o).samples) && ok;
  }
  return ok ? 0 : 1;
}
