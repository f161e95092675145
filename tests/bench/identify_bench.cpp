// Read + identify throughput (samples/s), one core: one 10,000-sample trial in memory, and 1,000
// such trials read from files (20 distinct simulated trials cycled). Figures and the command are
// in docs/benchmarks.md, "Identification".

#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>
#include <vector>

#include "daq/bench_model.h"
#include "daq/sweep.h"
#include "daq/trial_file.h"
#include "ident/motor_fit.h"

namespace {

using namespace rapid;

/// A realistic simulated 100 s sweep: 10,001 samples.
daq::Trial simulated(std::uint64_t seed) {
  daq::SweepOptions sweep;
  sweep.duration_s = 100.0;
  daq::BenchPlant plant(daq::BenchPlantParameters{}, seed);
  return daq::simulateTrial(plant, daq::Sweep(sweep).duties(), sweep.sample_rate_hz);
}

ident::FitReport identify(const daq::Trial& t, ident::FitWorkspace& workspace) {
  const ident::FitInput in{t.time_s,
                           t.duty,
                           t.supply_v,
                           t.current_a,
                           t.encoder_counts,
                           t.metadata.sampleRateHz(),
                           t.metadata.encoderCpr()};
  return ident::identifyMotor(in, {}, workspace);
}

void BM_Identify(benchmark::State& state) {
  const daq::Trial t = simulated(1);
  ident::FitWorkspace workspace;  // one per thread, as `rapid batch` holds it
  for (auto _ : state) {
    ident::FitReport r = identify(t, workspace);
    benchmark::DoNotOptimize(r.k_nm_per_a.value);
  }
  state.counters["samples_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * static_cast<double>(t.size()),
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Identify)->Unit(benchmark::kMicrosecond);

// The same through the convenience overload, which allocates a fresh workspace per call (what a
// single `rapid identify` does).
void BM_IdentifyFreshWorkspace(benchmark::State& state) {
  const daq::Trial t = simulated(1);
  for (auto _ : state) {
    ident::FitWorkspace workspace;
    ident::FitReport r = identify(t, workspace);
    benchmark::DoNotOptimize(r.k_nm_per_a.value);
  }
  state.counters["samples_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * static_cast<double>(t.size()),
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_IdentifyFreshWorkspace)->Unit(benchmark::kMicrosecond);

void BM_ReadIdentifyOneTrial(benchmark::State& state) {
  const daq::Trial t = simulated(1);
  const std::string bytes = daq::formatTrial(t);
  ident::FitWorkspace workspace;
  for (auto _ : state) {
    const daq::Trial parsed = daq::parseTrial(bytes, "bench");
    ident::FitReport r = identify(parsed, workspace);
    benchmark::DoNotOptimize(r.k_nm_per_a.value);
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes.size()));
  state.counters["samples_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * static_cast<double>(t.size()),
                         benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadIdentifyOneTrial)->Unit(benchmark::kMicrosecond);

void BM_ReadIdentify1000TrialFiles(benchmark::State& state) {
  const auto dir = std::filesystem::temp_directory_path() / "rapid_identify_bench";
  std::filesystem::create_directories(dir);
  std::vector<std::filesystem::path> files;
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    files.push_back(dir / ("trial-" + std::to_string(seed) + ".csv"));
    if (!std::filesystem::exists(files.back())) daq::writeTrialFile(files.back(), simulated(seed));
  }
  std::size_t samples = 0;
  ident::FitWorkspace workspace;
  daq::TrialFileReader reader;  // a lot's files read into the same buffers
  for (auto _ : state) {
    for (int i = 0; i < 1000; ++i) {
      const daq::Trial& t = reader.read(files[static_cast<std::size_t>(i) % files.size()]);
      ident::FitReport r = identify(t, workspace);
      benchmark::DoNotOptimize(r.k_nm_per_a.value);
      samples += t.size();
    }
  }
  state.counters["trials_per_s"] = benchmark::Counter(
      1000.0 * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["samples_per_s"] =
      benchmark::Counter(static_cast<double>(samples), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_ReadIdentify1000TrialFiles)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
