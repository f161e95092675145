// Issue 17: "a long run must not need memory proportional to its length". `rapid run` streams
// its sweep (daq::DutySequence: one duty generated per tick) and its rows (the trial writer
// flushes at least once a second of trial time), so its peak resident set must not grow with
// --duration. Measured on the sim backend (virtual time, no pacing: no tick-timing record) at
// 60 s and 1200 s of sweep, without identification or store (they read the whole trial back, which
// is the trial's size by nature). The duty list alone of the longer run was 0.96 MB before.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "batch_trials_fixture.h"
#include "rapid_process.h"
#include "tests/temp_dir.h"

namespace {

using rapid::testing::runRapid;
using rapid::testing::TempDir;

TEST(RunMemory, ASweepsPeakMemoryDoesNotGrowWithItsDuration) {
  TempDir dir("run-memory");
  int runs = 0;
  const auto peak_kb = [&](const std::string& duration) {
    const std::string out = "t" + duration + "-" + std::to_string(++runs) + ".csv";
    const auto r =
        runRapid({"run", "--motor", "maxon-amax22-64", "--serial", "MEM-1", "--bolts", "4",
                  "--duration", duration, "--out", out, "--no-identify", "--no-store"},
                 dir.path());
    EXPECT_EQ(r.exit_code, 0) << r.err;
    EXPECT_GT(std::filesystem::file_size(dir / out), 0u);
    return r.peak_rss_kb;
  };
  // Each duration's peak is the least of three runs: the resident set also counts the pages of
  // the binary and its libraries that a run happened to touch, which scatter by a few hundred kB
  // from run to run on the CI's VM (the growth below, one run each: -212 to +248 kB in five runs
  // of one build, and once 540 kB, beside other tests). The least of three keeps what every run
  // needs, and a duty list growing with the ticks grows every run.
  const auto least_peak_kb = [&](const std::string& duration) {
    long least = peak_kb(duration);
    for (int i = 1; i < 3; ++i) least = std::min(least, peak_kb(duration));
    return least;
  };
  const long short_kb = least_peak_kb("60");
  const long long_kb = least_peak_kb("1200");
  std::printf("rapid run peak RSS: 60 s sweep %ld kB, 1200 s sweep %ld kB\n", short_kb, long_kb);
  ASSERT_GT(short_kb, 0);
  // 20 times the ticks. The old duty list alone grew by 8 bytes per tick: 912 kB more for the
  // longer run. Allow half of that for the allocators' granularity (measured: 0 and 176 kB in two
  // Release runs, 256 kB, one step of its allocator, in the ASan+UBSan build).
  constexpr long kOldDutyListGrowthKb = 8L * 100 * (1200 - 60) / 1000;
  EXPECT_LT(long_kb - short_kb, kOldDutyListGrowthKb / 2)
      << "peak RSS grew from " << short_kb << " to " << long_kb << " kB";
}

}  // namespace
