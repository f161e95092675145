// Batch benchmark support.
//
//   batch_bench generate DIR N [SEED]   writes N simulated sweep trials of 6,000-12,000 samples
//                                       (five motors, Table 5.2 parameters, on the fixture rig)
//   batch_bench [benchmark flags]       Google Benchmark: store import throughput
//
// The end-to-end figure (read, identify, store) is `rapid batch` itself, timed by
// tests/bench/batch_bench.sh; see docs/benchmarks.md, section "Batch".

#include <benchmark/benchmark.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "app/rig_file.h"
#include "daq/trial_file.h"
#include "store/sqlite_store.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace {

struct MotorTruth {
  const char* serial;
  double r_ohm, k_nm_per_a, je_kgm2, b_nm_s, cm_nm;
};
// Table 5.2 (Maxon A-max 22 64:1, five motors).
constexpr MotorTruth kMotors[] = {
    {"AMAX-1", 4.054, 0.363, 1.7e-3, 8.7e-4, 3.7e-3},
    {"AMAX-2", 3.718, 0.362, 1.7e-3, 9.9e-4, 4.9e-3},
    {"AMAX-3", 3.745, 0.357, 1.7e-3, 1.1e-3, 6.2e-3},
    {"AMAX-4", 3.749, 0.359, 1.7e-3, 8.4e-4, 5.1e-3},
    {"AMAX-5", 3.991, 0.365, 1.7e-3, 9.5e-4, 5.5e-3},
};

int generate(const std::string& dir, int n, std::uint64_t seed) {
  const auto rig = rapid::app::readRigFile(RAPID_SOURCE_DIR "/fixtures/rig/rapid-rig.json");
  std::filesystem::create_directories(dir);
  std::atomic<int> next{0};
  auto work = [&] {
    for (int i = next++; i < n; i = next++) {
      const MotorTruth& m = kMotors[i % 5];
      std::mt19937_64 rng(seed + static_cast<std::uint64_t>(i));
      // 60-120 s at 100 Hz: 6,001-12,001 samples.
      const double duration_s = std::uniform_real_distribution<double>(60.0, 120.0)(rng);
      rapid::testing::SimTrialSpec spec;
      spec.serial = m.serial;
      spec.seed = seed * 1000003u + static_cast<std::uint64_t>(i);
      spec.duration_s = duration_s;
      spec.plant =
          rapid::testing::plantOnRig(m.r_ohm, m.k_nm_per_a, m.je_kgm2, m.b_nm_s, m.cm_nm, rig, 4);
      char name[64];
      std::snprintf(name, sizeof name, "/trial-%05d.csv", i);
      rapid::daq::writeTrialFile(dir + name, rapid::testing::simulatedTrial(spec));
    }
  };
  std::vector<std::thread> threads;
  for (unsigned t = 0; t < std::max(1u, std::thread::hardware_concurrency()); ++t) {
    threads.emplace_back(work);
  }
  for (auto& t : threads) t.join();
  return 0;
}

// Store import alone (no identification): the writer's share of a batch.
void BM_StoreImport(benchmark::State& state) {
  rapid::testing::TempDir dir("bench-store");
  rapid::store::SqliteStore store(dir / "bench.db");
  rapid::testing::SimTrialSpec spec;
  spec.duration_s = 60.0;
  const rapid::daq::Trial base = rapid::testing::simulatedTrial(spec);
  std::string bytes = rapid::daq::formatTrial(base);
  std::int64_t i = 0;
  for (auto _ : state) {
    // A distinct trailing metadata-free change per iteration so no import is a duplicate.
    std::string b = bytes + std::to_string(i++);
    rapid::daq::Trial t = base;
    rapid::store::TrialImport in;
    in.source_name = "bench.csv";
    in.source_bytes = std::move(b);
    in.metadata = &t.metadata;
    in.samples = t.size();
    in.lot = "bench";
    benchmark::DoNotOptimize(store.importTrial(in));
  }
  state.SetItemsProcessed(state.iterations());
  state.SetBytesProcessed(state.iterations() * static_cast<std::int64_t>(bytes.size()));
}
BENCHMARK(BM_StoreImport)->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::string(argv[1]) == "generate") {
    if (argc < 4) {
      std::fprintf(stderr, "usage: batch_bench generate DIR N [SEED]\n");
      return 2;
    }
    return generate(argv[2], std::atoi(argv[3]),
                    argc > 4 ? std::strtoull(argv[4], nullptr, 10) : 1);
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
