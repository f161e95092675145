// rapid-hil: the USB bench in a simulator (tests/hil/hil_bench.h). Runs the firmware ELF, offers
// its UART as a pty (optionally behind a symlink such as DIR/ttyACM0), prints "ready PATH" once
// the device can be opened, and runs until SIGTERM/SIGINT or --duration; then writes --report.
//
//   rapid-hil --elf build/electrical/firmware/rapid-bench.elf --link /tmp/bench/ttyACM0
//             [--speed 1] [--lockstep] [--seed 1] [--fault corrupt@3:2 ...] [--duration S]
//             [--report R.json]
//             [--motor M.json --rig RIG.json --bolts N --nuts M --supply-v V]

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tests/hil/hil_bench.h"
#include "tests/hil/hil_plant.h"

namespace {

std::atomic<bool> g_quit{false};

extern "C" void onSignal(int) {
  g_quit.store(true);
}

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(
      stderr,
      "rapid-hil: %s\n\n"
      "usage: rapid-hil --elf FILE [--link PATH] [--speed X] [--lockstep] [--seed N]\n"
      "                 [--fault KIND@T[:V]]... [--duration S] [--report FILE]\n"
      "                 [--adc-noise-lsb X] [--rt-priority P]\n"
      "                 [--motor FILE --rig FILE --bolts N [--nuts M] [--supply-v V]]\n"
      "fault kinds: corrupt, corrupt-rx, stall, reset, reset-mid-frame, unplug, deaf, delay,\n"
      "overcurrent; T is simulated seconds from tick 0 of the first run (reset-mid-frame: the\n"
      "reset comes once the next frame to the host is 3 bytes out). --lockstep: after each tick\n"
      "the device waits for the host's answer (as the tests run it, with --speed 0).\n",
      why.c_str());
  std::exit(2);
}

double number(const char* flag, const char* text) {
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || !std::isfinite(v) || v < 0.0) {
    usage(std::string(flag) + " '" + text + "': expected a non-negative number");
  }
  return v;
}

nlohmann::json toJson(const rapid::hil::HilReport& r) {
  constexpr double kUsPerCycle = 1e6 / 16e6;
  nlohmann::json j;
  j["simulated_s"] = r.simulated_s;
  j["wall_s"] = r.wall_s;
  j["realtime"] = r.realtime;
  j["speed"] = r.wall_s > 0 ? r.simulated_s / r.wall_s : 0.0;
  j["cycles"] = r.cycles;
  j["ticks"] = r.ticks;
  j["tick_latency_cycles"] = {{"min", r.tick_latency_min_cycles},
                              {"mean", r.tick_latency_mean_cycles},
                              {"max", r.tick_latency_max_cycles}};
  j["tick_latency_us"] = {{"min", r.tick_latency_min_cycles * kUsPerCycle},
                          {"mean", r.tick_latency_mean_cycles * kUsPerCycle},
                          {"max", r.tick_latency_max_cycles * kUsPerCycle}};
  j["tick_interval_error_max_cycles"] = r.tick_interval_error_max_cycles;
  j["encoder_edges"] = r.encoder_edges;
  j["encoder_isr_entries"] = r.encoder_isr_entries;
  j["encoder_isr_cycles_mean"] =
      r.encoder_isr_entries > 0
          ? static_cast<double>(r.encoder_isr_cycles) / static_cast<double>(r.encoder_isr_entries)
          : 0.0;
  j["encoder_isr_cycles_max"] = r.encoder_isr_max_cycles;
  j["encoder_load_mean"] = r.encoder_load_mean;
  j["encoder_load_peak"] = r.encoder_load_peak;
  j["encoder_peak_counts_per_s"] = r.encoder_peak_counts_per_s;
  j["compared_ticks"] = r.compared_ticks;
  j["lost_counts"] = r.lost_counts;
  j["top_speed_counts_per_s"] = r.top_speed_counts_per_s;
  j["tick_frames"] = r.tick_frames;
  j["boot_frames"] = r.boot_frames;
  j["stopped_frames"] = r.stopped_frames;
  j["stop_reasons"] = r.stop_reasons;
  j["adc_conversions"] = r.adc_conversions;
  j["faults_applied"] = r.faults_applied;
  j["host_waits"] = r.host_waits;
  j["host_wait_max_s"] = r.host_wait_max_s;
  j["chunk_wall_max_s"] = r.chunk_wall_max_s;
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  rapid::hil::HilOptions o;
  std::filesystem::path report_path, motor, rig;
  int bolts = -1, nuts = 0;
  double supply_v = 0.0;
  double duration_s = std::numeric_limits<double>::infinity();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto value = [&]() -> const char* {
      if (i + 1 >= argc) usage(a + " needs a value");
      return argv[++i];
    };
    if (a == "--elf") {
      o.elf = value();
    } else if (a == "--link") {
      o.link = value();
    } else if (a == "--speed") {
      o.speed = number("--speed", value());
    } else if (a == "--lockstep") {
      o.lockstep = true;
    } else if (a == "--seed") {
      o.seed = static_cast<std::uint64_t>(number("--seed", value()));
    } else if (a == "--fault") {
      try {
        o.faults.push_back(rapid::hil::parseFault(value()));
      } catch (const std::invalid_argument& e) {
        usage(e.what());
      }
    } else if (a == "--duration") {
      duration_s = number("--duration", value());
    } else if (a == "--report") {
      report_path = value();
    } else if (a == "--rt-priority") {
      o.rt_priority = static_cast<int>(number("--rt-priority", value()));
    } else if (a == "--adc-noise-lsb") {
      o.sensors.adc_noise_lsb = number("--adc-noise-lsb", value());
    } else if (a == "--motor") {
      motor = value();
    } else if (a == "--rig") {
      rig = value();
    } else if (a == "--bolts") {
      bolts = static_cast<int>(number("--bolts", value()));
    } else if (a == "--nuts") {
      nuts = static_cast<int>(number("--nuts", value()));
    } else if (a == "--supply-v") {
      supply_v = number("--supply-v", value());
    } else if (a == "--help" || a == "-h") {
      usage("the USB bench firmware in simavr with the simulated RAPID bench");
    } else {
      usage("unknown argument '" + a + "'");
    }
  }
  if (o.elf.empty()) usage("--elf FILE is required");
  if (!motor.empty()) {
    if (rig.empty() || bolts < 0) usage("--motor needs --rig and --bolts");
    try {
      o.plant = rapid::hil::plantFromFiles(motor, rig, bolts, nuts, supply_v);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "rapid-hil: %s\n", e.what());
      return 3;
    }
  }

  struct sigaction sa {};
  sa.sa_handler = &onSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  try {
    rapid::hil::HilBench bench(o);
    std::printf("ready %s\n", o.link.empty() ? bench.devicePath().c_str() : o.link.c_str());
    std::fflush(stdout);
    bench.run(g_quit, duration_s);
    const rapid::hil::HilReport r = bench.report();
    if (!report_path.empty()) {
      std::ofstream out(report_path);
      out << toJson(r).dump(2) << '\n';
      if (!out) {
        std::fprintf(stderr, "rapid-hil: cannot write %s\n", report_path.c_str());
        return 1;
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
