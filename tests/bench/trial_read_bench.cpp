// Trial file reader throughput: MB/s and rows/s parsing a 10,000-row trial held in memory
// (target >= 300 MB/s on one core; figures in docs/benchmarks.md, "Trial file reader").

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>
#include <string>

#include "daq/trial_file.h"

namespace {

/// A realistic 100 Hz sweep recording: values with the digits a real acquisition produces
/// (measured quantities are not round numbers), so the parser sees full-length doubles.
std::string realisticTrial(int rows) {
  std::mt19937_64 rng(42);
  std::normal_distribution<double> noise(0.0, 1.0);
  rapid::daq::Trial t;
  t.metadata.set("trial_kind", "sweep");
  t.metadata.set("motor", "Maxon A-max 22 64:1");
  t.metadata.set("sample_rate_hz", "100");
  std::int64_t counts = 0;
  for (int i = 0; i < rows; ++i) {
    const double time_s = i * 0.01;
    const double duty = 0.9 * std::sin(0.5 * time_s * (1.0 + 0.05 * time_s));
    counts += static_cast<std::int64_t>(std::lround(400.0 * duty + noise(rng)));
    t.append({time_s, duty, 9.0 + 0.01 * noise(rng), 0.3 * duty + 0.005 * noise(rng), counts});
  }
  return rapid::daq::formatTrial(t);
}

void BM_ParseTrial(benchmark::State& state) {
  const int rows = static_cast<int>(state.range(0));
  const std::string bytes = realisticTrial(rows);
  for (auto _ : state) {
    rapid::daq::Trial t = rapid::daq::parseTrial(bytes, "bench");
    benchmark::DoNotOptimize(t.time_s.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes.size()));
  state.counters["rows_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()) * rows,
                                                    benchmark::Counter::kIsRate);
  state.counters["file_bytes"] = static_cast<double>(bytes.size());
}
BENCHMARK(BM_ParseTrial)->Arg(10000)->Unit(benchmark::kMicrosecond);

void BM_FormatTrial(benchmark::State& state) {
  const rapid::daq::Trial t = rapid::daq::parseTrial(realisticTrial(10000), "bench");
  std::size_t bytes = 0;
  for (auto _ : state) {
    std::string s = rapid::daq::formatTrial(t);
    bytes = s.size();
    benchmark::DoNotOptimize(s.data());
  }
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes));
}
BENCHMARK(BM_FormatTrial)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
