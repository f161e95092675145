// Acquisition session timing on the sim backend (docs/benchmarks.md, "Acquisition timing"):
//  - BM_SessionUnpaced: ticks/s of the whole loop (session + bench model + streamed trial file)
//    when virtual time runs as fast as possible: the cost of one tick.
//  - BM_SessionPaced100Hz: a 10 s run paced at 100 Hz by clock_nanosleep(TIMER_ABSTIME); reports
//    wake-up lateness p50/p99/max and missed ticks as counters. (The 10-minute figure in the doc
//    comes from `rapid run --realtime --duration 600`, which prints the same statistics.)

#include <benchmark/benchmark.h>

#include <unistd.h>
#include <filesystem>
#include <string>

#include "daq/backend_sim.h"
#include "daq/session.h"
#include "daq/sweep.h"

namespace {

std::filesystem::path outPath(const char* tag) {
  return std::filesystem::temp_directory_path() /
         ("rapid_session_bench_" + std::to_string(::getpid()) + tag + ".csv");
}

void BM_SessionUnpaced(benchmark::State& state) {
  rapid::daq::SweepOptions so;
  so.duration_s = 60.0;
  const auto duties = rapid::daq::Sweep(so).duties();
  const auto out = outPath("u");
  for (auto _ : state) {
    rapid::daq::SimBackend sim({});
    const auto r = rapid::daq::runSession(sim, duties, {}, out, {});
    benchmark::DoNotOptimize(r.rows);
  }
  state.counters["ticks_per_s"] = benchmark::Counter(
      static_cast<double>(state.iterations() * duties.size()), benchmark::Counter::kIsRate);
  std::filesystem::remove(out);
}
BENCHMARK(BM_SessionUnpaced)->Unit(benchmark::kMillisecond);

void BM_SessionPaced100Hz(benchmark::State& state) {
  rapid::daq::SweepOptions so;
  so.duration_s = 10.0;
  const auto duties = rapid::daq::Sweep(so).duties();
  const auto out = outPath("p");
  rapid::daq::SessionReport r;
  for (auto _ : state) {
    rapid::daq::SimBackend sim({});
    rapid::daq::SessionOptions o;
    o.realtime = true;
    r = rapid::daq::runSession(sim, duties, {}, out, o);
  }
  state.counters["lateness_p50_ms"] = 1e3 * r.timing.p50_s;
  state.counters["lateness_p99_ms"] = 1e3 * r.timing.p99_s;
  state.counters["lateness_max_ms"] = 1e3 * r.timing.max_s;
  state.counters["missed_ticks"] = static_cast<double>(r.timing.missed_ticks);
  state.counters["ticks"] = static_cast<double>(r.timing.ticks);
  std::filesystem::remove(out);
}
BENCHMARK(BM_SessionPaced100Hz)->Iterations(1)->Unit(benchmark::kSecond);

}  // namespace

BENCHMARK_MAIN();
