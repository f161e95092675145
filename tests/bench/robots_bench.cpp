// Robots benchmarks (run by hand; see docs/benchmarks.md "## Robots"): simulated seconds per wall
// second of the closed-loop MIP at 1 kHz and of SkySweeper's maneuvers, the time of one Riccati
// solve, and one evaluation of SkySweeper's constrained dynamics.
#include <benchmark/benchmark.h>

#include <string>

#include "robots/backlash.h"
#include "robots/control.h"
#include "robots/mip.h"
#include "robots/mip_sim.h"
#include "robots/robot_eval.h"
#include "robots/skysweeper_sim.h"
#include "robots/switchblade_sim.h"
#include "robots/switchbot_sim.h"

namespace {

using rapid::robots::Integrator;

void simulate(benchmark::State& state, Integrator integrator, bool ideal) {
  const rapid::robots::MipModel model(rapid::robots::eyeFlingParameters());
  const rapid::robots::MipController c = rapid::robots::designMipController(model);
  rapid::robots::MipSimOptions o;
  o.duration_s = 10.0;
  o.integrator = integrator;
  o.ideal_sensors = ideal;
  long steps = 0;
  for (auto _ : state) {
    const auto r = rapid::robots::simulateMip(model, c, o);
    steps += r.integrator_steps;
    benchmark::DoNotOptimize(r.samples.back().x);
  }
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(
      o.duration_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["plant_steps_per_run"] =
      static_cast<double>(steps) / static_cast<double>(state.iterations());
}

void BM_MipSimRk4_1kHz(benchmark::State& s) {
  simulate(s, Integrator::kRk4, false);
}
void BM_MipSimDopri5(benchmark::State& s) {
  simulate(s, Integrator::kDopri5, false);
}
BENCHMARK(BM_MipSimRk4_1kHz)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MipSimDopri5)->Unit(benchmark::kMillisecond)->UseRealTime();

// The switched-constraint platforms at 1 kHz RK4, 100 Hz control, default scenario durations:
// simulated seconds per wall second beside the MIP's.
std::string params(const char* name) {
  return std::string(RAPID_SOURCE_DIR) + "/robots/params/" + name;
}

void switchblade(benchmark::State& state, rapid::robots::SwitchbladeScenario scenario) {
  using namespace rapid::robots;
  const auto v = switchbladeVParametersFrom(readRobotParameterFile(params("switchblade-v.json")));
  const auto c = switchbladeCParametersFrom(readRobotParameterFile(params("switchblade-c.json")));
  const auto p =
      switchbladePerchParametersFrom(readRobotParameterFile(params("switchblade-perch.json")));
  SwitchbladeSimOptions o;
  o.scenario = scenario;
  double simulated = 0.0;
  for (auto _ : state) {
    const ScenarioResult r = simulateSwitchblade(v, c, p, o);
    simulated += r.run.samples.back().t_s;
    benchmark::DoNotOptimize(r.run.samples.back().q);
  }
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
}

void switchbot(benchmark::State& state, rapid::robots::SwitchbotScenario scenario) {
  using namespace rapid::robots;
  const auto p = switchbotParametersFrom(readRobotParameterFile(params("switchbot.json")));
  SwitchbotSimOptions o;
  o.scenario = scenario;
  double simulated = 0.0;
  for (auto _ : state) {
    const ScenarioResult r = simulateSwitchbot(p, o);
    simulated += r.run.samples.back().t_s;
    benchmark::DoNotOptimize(r.run.samples.back().q);
  }
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
}

void BM_SwitchbladeUpright(benchmark::State& s) {
  switchblade(s, rapid::robots::SwitchbladeScenario::kUpright);
}
void BM_SwitchbladeCRotate(benchmark::State& s) {
  switchblade(s, rapid::robots::SwitchbladeScenario::kCRotate);
}
void BM_SwitchbladePerchHold(benchmark::State& s) {
  switchblade(s, rapid::robots::SwitchbladeScenario::kPerchHold);
}
void BM_SwitchbladePerchClimb(benchmark::State& s) {
  switchblade(s, rapid::robots::SwitchbladeScenario::kPerchClimb);
}
void BM_SwitchbotStand(benchmark::State& s) {
  switchbot(s, rapid::robots::SwitchbotScenario::kStand);
}
void BM_SwitchbotMoonwalk(benchmark::State& s) {
  switchbot(s, rapid::robots::SwitchbotScenario::kMoonwalk);
}
void BM_MipBacklash1deg(benchmark::State& state) {
  const rapid::robots::MipModel model(rapid::robots::eyeFlingParameters());
  const rapid::robots::MipController c = rapid::robots::designMipController(model);
  rapid::robots::MipBacklashOptions o;
  o.half_gap_rad = 3.14159265358979323846 / 180.0;
  for (auto _ : state) {
    const auto r = rapid::robots::simulateMipBacklash(model, c, o);
    benchmark::DoNotOptimize(r.theta_rms_rad);
  }
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(
      o.duration_s * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SwitchbladeUpright)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SwitchbladeCRotate)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SwitchbladePerchHold)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SwitchbladePerchClimb)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SwitchbotStand)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SwitchbotMoonwalk)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MipBacklash1deg)->Unit(benchmark::kMillisecond)->UseRealTime();

struct Problem {
  rapid::robots::DiscreteSystem d;
  rapid::robots::DiscreteCost c;
  rapid::robots::Linearization lin;
};

Problem mipProblem() {
  const rapid::robots::MipModel model(rapid::robots::eyeFlingParameters());
  Problem p;
  p.lin = model.linearizeUpright();
  const Eigen::MatrixXd q = rapid::robots::brysonWeights(Eigen::Vector4d(6.283, 0.125, 18.85, 3.5));
  const Eigen::MatrixXd r = Eigen::MatrixXd::Constant(1, 1, 4.0);
  p.d = rapid::robots::c2d(p.lin.a, p.lin.b, 0.01);
  p.c = rapid::robots::discretizeCost(p.lin.a, p.lin.b, q, r, Eigen::MatrixXd::Zero(4, 1), 0.01);
  return p;
}

void BM_DareMip4x4(benchmark::State& state) {
  const Problem p = mipProblem();
  for (auto _ : state) {
    auto res = rapid::robots::solveDare(p.d.phi, p.d.gamma, p.c.q, p.c.r, p.c.n);
    benchmark::DoNotOptimize(res.x);
  }
}
BENCHMARK(BM_DareMip4x4)->Unit(benchmark::kMicrosecond);

void BM_CareMip4x4(benchmark::State& state) {
  const Problem p = mipProblem();
  const Eigen::MatrixXd q = rapid::robots::brysonWeights(Eigen::Vector4d(6.283, 0.125, 18.85, 3.5));
  const Eigen::MatrixXd r = Eigen::MatrixXd::Constant(1, 1, 4.0);
  for (auto _ : state) {
    auto res = rapid::robots::solveCare(p.lin.a, p.lin.b, q, r, Eigen::MatrixXd::Zero(4, 1));
    benchmark::DoNotOptimize(res.x);
  }
}
BENCHMARK(BM_CareMip4x4)->Unit(benchmark::kMicrosecond);

void BM_DesignMipController(benchmark::State& state) {
  const rapid::robots::MipModel model(rapid::robots::eyeFlingParameters());
  for (auto _ : state) {
    auto c = rapid::robots::designMipController(model);
    benchmark::DoNotOptimize(c.k);
  }
}
BENCHMARK(BM_DesignMipController)->Unit(benchmark::kMicrosecond);

/// One maneuver in closed loop: RK4 at 1 kHz, 100 Hz state machine, potentiometer models.
void skySweeper(benchmark::State& state, rapid::robots::SkyManeuver maneuver, int cycles) {
  const rapid::robots::SkySweeperModel model(rapid::robots::skySweeperPrototype());
  rapid::robots::SkySimOptions o;
  o.maneuver = maneuver;
  o.cycles = cycles;
  double simulated = 0.0;
  for (auto _ : state) {
    const auto r = rapid::robots::simulateSkySweeper(model, o);
    if (!r.reached) state.SkipWithError(r.reason.c_str());
    simulated += r.duration_s;
    benchmark::DoNotOptimize(r.samples.back().q);
  }
  state.counters["sim_s_per_wall_s"] = benchmark::Counter(simulated, benchmark::Counter::kIsRate);
}
void BM_SkySweeperInchworm3(benchmark::State& s) {
  skySweeper(s, rapid::robots::SkyManeuver::kInchworm, 3);
}
void BM_SkySweeperSwingRoll1(benchmark::State& s) {
  skySweeper(s, rapid::robots::SkyManeuver::kSwingAndRoll, 1);
}
void BM_SkySweeperBackflip4(benchmark::State& s) {
  skySweeper(s, rapid::robots::SkyManeuver::kBackflip, 4);
}
BENCHMARK(BM_SkySweeperInchworm3)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SkySweeperSwingRoll1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_SkySweeperBackflip4)->Unit(benchmark::kMillisecond)->UseRealTime();

/// M, F, S(q), Ṡν, q̈ and λ once: the right-hand side RK4 calls four times per step.
void BM_SkySweeperDynamicsRP(benchmark::State& state) {
  const rapid::robots::SkySweeperModel model(rapid::robots::skySweeperPrototype());
  const rapid::robots::ClampConfig rp = rapid::robots::parseClampConfig("RP");
  rapid::robots::SkyVec q, qd;
  q << 0.0, 0.0, 0.9, 0.1, 3.14159265358979323846 - 0.9;
  const rapid::robots::SkyBasis s = model.nullSpaceBasis(rp, q);
  qd = s * Eigen::Vector2d(0.3, 1.2);
  for (auto _ : state) {
    auto d = model.dynamics(rp, q, qd, {0.4, false});
    benchmark::DoNotOptimize(d.qdd);
  }
}
BENCHMARK(BM_SkySweeperDynamicsRP)->Unit(benchmark::kNanosecond);

}  // namespace

BENCHMARK_MAIN();
