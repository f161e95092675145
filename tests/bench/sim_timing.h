#pragma once
// What the simulation runners share (mip_sim_run, switched_sim_run; tests/bench/sim_vs_peer.py
// drives them and reads their JSON): the common options, the best wall and CPU time of repeated
// runs and the simulated seconds per wall and per CPU second.
#include <algorithm>
#include <chrono>
#include <ctime>
#include <exception>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

namespace rapid::bench {

/// --scenario NAME, --duration S, --repeat N, --out CSV, --setup JSON (every option takes a value).
struct RunnerOptions {
  std::optional<std::string> scenario;
  std::optional<double> duration_s;
  int repeat = 1;
  std::string out_path, setup_path;
};

/// Parses the common options; `other(name, value)` takes the runner's own and returns false for an
/// unknown one. `usage(why)` must not return (it exits 2).
template <class Other, class Usage>
RunnerOptions parseRunnerOptions(int argc, char** argv, const Other& other, const Usage& usage) {
  RunnerOptions o;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (i + 1 >= argc) usage(std::string(a) + " needs a value");
    const std::string value = argv[++i];
    try {
      if (a == "--scenario") {
        o.scenario = value;
      } else if (a == "--duration") {
        o.duration_s = std::stod(value);
      } else if (a == "--repeat") {
        o.repeat = std::stoi(value);
      } else if (a == "--out") {
        o.out_path = value;
      } else if (a == "--setup") {
        o.setup_path = value;
      } else if (!other(a, value)) {
        usage("unknown argument '" + std::string(a) + "'");
      }
    } catch (const std::exception& e) {
      usage(std::string(a) + ": " + e.what());
    }
  }
  if (o.repeat < 1) usage("--repeat: expected >= 1");
  return o;
}

struct BestTimes {
  double wall_s = std::numeric_limits<double>::infinity();
  double cpu_s = std::numeric_limits<double>::infinity();
};

/// Runs `simulate()` `repeat` times (at least once) and returns the last result; `times` gets the
/// best wall and the best CPU time, each on its own (on a shared machine the CPU time is the
/// steadier figure).
template <class Simulate>
auto bestOf(int repeat, BestTimes& times, const Simulate& simulate) {
  times = {};
  decltype(simulate()) result;
  for (int k = 0; k < std::max(repeat, 1); ++k) {
    const std::clock_t c0 = std::clock();
    const auto t0 = std::chrono::steady_clock::now();
    result = simulate();
    const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - t0;
    times.wall_s = std::min(times.wall_s, wall.count());
    times.cpu_s = std::min(times.cpu_s, static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC);
  }
  return result;
}

/// The rates line of a runner: simulated s, best wall and CPU s and the rates per each.
inline nlohmann::json rates(double simulated_s, const BestTimes& t) {
  return {{"simulated_s", simulated_s},
          {"wall_s", t.wall_s},
          {"sim_s_per_wall_s", simulated_s / t.wall_s},
          {"cpu_s", t.cpu_s},
          {"sim_s_per_cpu_s", simulated_s / t.cpu_s}};
}

}  // namespace rapid::bench
