// The USB bench's figures (docs/acquisition.md, "USB bench"): the real firmware in simavr with the
// bench plant in the loop, driven by the real backend and session. A program, not a test.
//
//   usb_bench_study sweep [duration_s=60] [seed=1]   identification accuracy and every timing
//                                                     figure over a sweep
//   usb_bench_study noise [seconds=5] [adc_lsb=0.5]   effective resolution of the analog inputs
//                                                     (duty 0, plant noise off, ADC noise RMS)
//   usb_bench_study top-speed [duty=1] [k=0.361]      a constant duty; a smaller k spins faster
//   usb_bench_study accuracy [duration_s=10] [seeds=10]  identification over seeds 1..N
//
// Runs in real time (the device must look real to the host); SCHED_FIFO when permitted. The
// accuracy study runs in lockstep with the host (as the tests do), as fast as it goes: the
// numbers do not depend on timing, and a loaded machine cannot make the device run out.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <string>
#include <vector>

#include "app/identify_report.h"
#include "daq/backend_usb.h"
#include "daq/session.h"
#include "daq/sweep.h"
#include "daq/trial_file.h"
#include "tests/hil/hil_fixture.h"
#include "tests/temp_dir.h"

namespace {

using namespace rapid;
using hil::testing::hilOptions;
using hil::testing::HilThread;
using hil::testing::sourcePath;
using rapid::testing::TempDir;

constexpr double kUsPerCycle = 1e6 / 16e6;

struct Run {
  daq::SessionReport session;
  daq::Trial trial;
  hil::HilReport hil;
  daq::UsbLinkStats link;
};

Run run(const std::string& name, hil::HilOptions options, const std::vector<double>& duties,
        bool realtime = true) {
  const TempDir scratch("hil-" + name);
  const std::filesystem::path& dir = scratch.path();
  options.link = dir / "ttyACM0";
  if (realtime) {
    // A device in real time, as the hardware is (the tests run in lockstep instead): the
    // host's latency margin is what the queue really had to spare.
    options.lockstep = false;
    options.speed = 1.0;
    options.rt_priority = 10;
  }
  HilThread sim(options);
  daq::UsbBackendOptions usb;
  usb.bench = daq::readUsbBenchFile(sourcePath("electrical/usb-bench/arduino-mega2560.json"));
  if (!realtime) usb.bench.frame_timeout_s = hil::testing::kTestFrameTimeoutS;
  daq::UsbBackend backend(options.link.string(), usb);
  daq::TrialMetadata m;
  m.set("trial_kind", "sweep");
  Run r;
  r.session = daq::runSession(backend, duties, m, dir / "t.csv", daq::SessionOptions{});
  r.link = backend.linkStats();
  r.hil = sim.finish();
  r.trial = daq::readTrialFile(dir / "t.csv");
  if (r.session.aborted()) std::printf("ABORTED: %s\n", r.session.abort_reason.c_str());
  return r;
}

void printTiming(const Run& r) {
  const hil::HilReport& h = r.hil;
  std::printf("device (simavr cycle counter, 16 MHz; %s):\n",
              h.realtime ? "simulation at SCHED_FIFO" : "simulation at normal priority");
  std::printf(
      "  ticks %llu; tick interrupt entry after the compare match: min %.2f, mean %.2f, "
      "max %.2f us; spacing error max %lld cycles (%.2f us)\n",
      static_cast<unsigned long long>(h.ticks), h.tick_latency_min_cycles * kUsPerCycle,
      h.tick_latency_mean_cycles * kUsPerCycle, h.tick_latency_max_cycles * kUsPerCycle,
      static_cast<long long>(h.tick_interval_error_max_cycles),
      static_cast<double>(h.tick_interval_error_max_cycles) * kUsPerCycle);
  const double isr_mean = h.encoder_isr_entries > 0 ? static_cast<double>(h.encoder_isr_cycles) /
                                                          static_cast<double>(h.encoder_isr_entries)
                                                    : 0.0;
  std::printf(
      "  encoder: %llu edges, %llu interrupts, %.1f cycles each (max %llu, from vector to "
      "RETI); CPU load %.2f %% mean while turning, %.2f %% in the busiest tick "
      "(%.0f counts/s)\n",
      static_cast<unsigned long long>(h.encoder_edges),
      static_cast<unsigned long long>(h.encoder_isr_entries), isr_mean,
      static_cast<unsigned long long>(h.encoder_isr_max_cycles), 100.0 * h.encoder_load_mean,
      100.0 * h.encoder_load_peak, h.encoder_peak_counts_per_s);
  std::printf(
      "  counts lost: %lld over %llu ticks compared with the pins (top speed %.0f "
      "counts/s); skipped states the firmware counted: %zu\n",
      static_cast<long long>(h.lost_counts), static_cast<unsigned long long>(h.compared_ticks),
      h.top_speed_counts_per_s, r.link.encoder_errors);
  std::printf("  ADC conversions %llu (%.0f per simulated second)\n",
              static_cast<unsigned long long>(h.adc_conversions),
              static_cast<double>(h.adc_conversions) / std::max(h.simulated_s, 1e-9));
  std::printf(
      "host:\n  lookahead 48 ticks; fewest queued beyond a tick: %d (%.0f ms of "
      "margin); max device tick latency %d us\n",
      r.link.min_level, 10.0 * r.link.min_level, r.link.max_tick_latency_us);
  std::printf(
      "  frames %zu, lost %zu, host packets the device rejected %zu; session: %zu rows, "
      "lateness p50 %.2f ms p99 %.2f ms max %.2f ms against the device clock\n",
      r.link.frames, r.link.lost_ticks, r.link.device_rx_errors, r.session.rows,
      1e3 * r.session.timing.p50_s, 1e3 * r.session.timing.p99_s, 1e3 * r.session.timing.max_s);
  std::printf("simulation: %.2f simulated s in %.2f s wall\n", h.simulated_s, h.wall_s);
}

void line(const char* name, double truth, const ident::ParameterEstimate& e, const char* unit) {
  std::printf("  %-4s truth %-11.6g identified %-11.6g +- %-9.3g error %+7.3f %%  %s\n", name,
              truth, e.value, e.se, 100.0 * (e.value - truth) / truth, unit);
}

int sweep(double duration_s, std::uint64_t seed) {
  hil::HilOptions o = hilOptions({});  // run() puts the link in a directory of its own
  o.seed = seed;
  daq::SweepOptions so;
  so.duration_s = duration_s;
  so.supply_nominal_v = o.plant.supply_nominal_v;
  auto duties = daq::Sweep(so).duties();
  if (std::getenv("STUDY_QUANTIZE"))
    for (auto& d : duties) d = std::round(d * 500.0) / 500.0;
  if (std::getenv("STUDY_NO_PLANT_NOISE")) {
    o.plant.current_noise_a = 0;
    o.plant.supply_noise_v = 0;
  }
  if (std::getenv("STUDY_ADC_NOISE"))
    o.sensors.adc_noise_lsb = std::atof(std::getenv("STUDY_ADC_NOISE"));
  const Run r = run("study-sweep", o, duties);
  std::printf("USB bench in simavr: %.0f s sweep, seed %llu, maxon-amax22-64 with 4 bolts\n",
              duration_s, static_cast<unsigned long long>(seed));
  if (!r.session.aborted()) {
    ident::FitOptions fit;
    const bool filter_given = std::getenv("STUDY_FILTER_HZ") != nullptr;
    if (filter_given) fit.current_filter_hz = std::atof(std::getenv("STUDY_FILTER_HZ"));
    const app::IdentifyResult id =
        app::identifyTrial(r.trial, app::fitOptionsForTrial(r.trial, fit, filter_given), nullptr);
    std::printf("identification (10-bit ADC, 8 conversions per channel per tick):\n");
    line("r", o.plant.r_ohm, id.fit.r_ohm, "ohm");
    line("k", o.plant.k_nm_per_a, id.fit.k_nm_per_a, "N*m/A");
    line("J_S", o.plant.js_kgm2, id.fit.js_kgm2, "kg*m^2");
    line("b", o.plant.b_nm_s, id.fit.b_nm_s, "N*m*s");
    line("c_S", o.plant.cs_nm, id.fit.cs_nm, "N*m");
  }
  printTiming(r);
  return r.session.aborted() ? 6 : 0;
}

double mean(const std::vector<double>& v) {
  return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}
double rms(const std::vector<double>& v, double about) {
  double s = 0.0;
  for (const double x : v) s += (x - about) * (x - about);
  return std::sqrt(s / static_cast<double>(v.size()));
}

int noise(double seconds, double adc_noise_lsb) {
  hil::HilOptions o = hilOptions({});  // run() puts the link in a directory of its own
  o.sensors.adc_noise_lsb = adc_noise_lsb;
  o.plant.current_noise_a = 0.0;  // the converter's resolution alone
  o.plant.supply_noise_v = 0.0;
  const auto ticks = static_cast<std::size_t>(seconds * 100.0) + 1;
  const Run r = run("study-noise", o, std::vector<double>(ticks, 0.0));
  const double supply = o.plant.supply_nominal_v;
  std::printf(
      "analog inputs at duty 0 for %.0f s (plant noise off; ADC noise %.2f LSB RMS per "
      "conversion), %zu ticks:\n",
      seconds, o.sensors.adc_noise_lsb, r.trial.size());
  const double lsb_a = 5.0 / 1024.0 / 0.185;
  const double lsb_v = 5.0 / 1024.0 * 3.0;
  std::printf("  current: mean %+.5f A, RMS error %.5f A (one 10-bit step: %.5f A)\n",
              mean(r.trial.current_a), rms(r.trial.current_a, 0.0), lsb_a);
  std::printf("  supply:  mean error %+.5f V, RMS error %.5f V (one 10-bit step: %.5f V)\n",
              mean(r.trial.supply_v) - supply, rms(r.trial.supply_v, supply), lsb_v);
  return r.session.aborted() ? 6 : 0;
}

int accuracy(double duration_s, int seeds) {
  daq::SweepOptions so;
  so.duration_s = duration_s;
  std::printf(
      "USB bench in simavr, lockstep: %.0f s sweeps, maxon-amax22-64 with 4 bolts; error %% of "
      "r, k, J_S, b, c_S\n",
      duration_s);
  std::vector<double> worst(5, 0.0);
  for (int seed = 1; seed <= seeds; ++seed) {
    hil::HilOptions o = hilOptions({});  // run() puts the link in a directory of its own
    o.seed = static_cast<std::uint64_t>(seed);
    so.supply_nominal_v = o.plant.supply_nominal_v;
    const Run r = run("study-accuracy", o, daq::Sweep(so).duties(), false);
    if (r.session.aborted()) return 6;
    const app::IdentifyResult id = app::identifyTrial(
        r.trial, app::fitOptionsForTrial(r.trial, ident::FitOptions{}, false), nullptr);
    const double truth[5] = {o.plant.r_ohm, o.plant.k_nm_per_a, o.plant.js_kgm2, o.plant.b_nm_s,
                             o.plant.cs_nm};
    const double got[5] = {id.fit.r_ohm.value, id.fit.k_nm_per_a.value, id.fit.js_kgm2.value,
                           id.fit.b_nm_s.value, id.fit.cs_nm.value};
    std::printf("  seed %2d:", seed);
    for (std::size_t i = 0; i < 5; ++i) {
      const double e = 100.0 * (got[i] - truth[i]) / truth[i];
      worst[i] = std::max(worst[i], std::abs(e));
      std::printf(" %+7.3f", e);
    }
    std::printf("\n");
  }
  std::printf("  worst:  ");
  for (const double w : worst) std::printf(" %7.3f", w);
  std::printf("\n");
  return 0;
}

int topSpeed(double duty, double k) {
  hil::HilOptions o = hilOptions({});  // run() puts the link in a directory of its own
  o.plant.k_nm_per_a = k;
  const Run r = run("study-top", o, std::vector<double>(301, duty));
  std::printf("constant duty %.2f for 3 s, k = %.4g N*m/A:\n", duty, k);
  printTiming(r);
  return r.session.aborted() ? 6 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "sweep";
  const auto arg = [&](int i, double fallback) { return argc > i ? std::atof(argv[i]) : fallback; };
  try {
    if (mode == "sweep") return sweep(arg(2, 60.0), static_cast<std::uint64_t>(arg(3, 1.0)));
    if (mode == "noise") return noise(arg(2, 5.0), arg(3, 0.5));
    if (mode == "top-speed") return topSpeed(arg(2, 1.0), arg(3, 0.361));
    if (mode == "accuracy") return accuracy(arg(2, 10.0), static_cast<int>(arg(3, 10.0)));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "usb_bench_study: %s\n", e.what());
    return 1;
  }
  std::fprintf(stderr,
               "usage: usb_bench_study sweep [s] [seed] | noise [s] [lsb] | top-speed [duty] [k] | "
               "accuracy [s] [seeds]\n");
  return 2;
}
