// The device-fault table of issue 17, through `rapid run`'s own tail: the scripted device
// (tests/daq/fake_backend.h) runs under app::runTrialSession, app::finishRun stores what it
// wrote in a real store, and main's one mapping (app::reportFailure) turns the failure into the
// exit code. Every case checks the whole contract: duty 0 within one tick (no duty written after
// the faulty tick, duty 0 now, the motor stopped before the file appeared), the trial file valid
// and marked aborted with the reason, the database holding the whole aborted trial (its exact
// bytes, status and reason), and the exit code (5 a device fault, 6 a run aborted by a limit or a
// stalled stream). Prints the tally the README's fault table quotes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "../daq/fake_backend.h"
#include "app/bench_store.h"
#include "app/cli.h"
#include "app/cmd_run_common.h"
#include "base/file.h"
#include "daq/trial_file.h"
#include "tests/temp_dir.h"

namespace rapid::app {
namespace {

using daq::AbortKind;
using daq::fakes::FakeBackend;
using rapid::testing::TempDir;
using ::testing::HasSubstr;

struct DeviceFaultCase {
  const char* name;
  std::function<void(FakeBackend&, daq::SessionOptions&)> inject;
  AbortKind kind;
  const char* reason;
  std::size_t fault_tick;
  int exit_code;
};

std::vector<double> ramp(std::size_t n) {
  std::vector<double> d(n);
  for (std::size_t k = 0; k < n; ++k) d[k] = 0.5 * std::sin(0.05 * static_cast<double>(k));
  d.back() = 0.0;
  return d;
}

daq::TrialMetadata runMetadata() {
  daq::TrialMetadata m;
  m.set("trial_kind", "sweep");
  m.set("motor", "Maxon A-max 22 64:1");
  m.set("motor_serial", "fault-1");
  m.set("disc_bolts", "4");
  m.set("disc_nuts", "0");
  return m;
}

/// What `rapid run` does after the backend is open: the session, then finishRun into `store`;
/// returns the exit code main would give (0 when nothing was thrown).
int runLikeTheCli(FakeBackend& fake, const daq::SessionOptions& options,
                  const std::filesystem::path& out, BenchStore& store) {
  std::FILE* err = std::tmpfile();
  int code = kExitOk;
  try {
    ProgressLine progress("fault");
    const daq::SessionReport report =
        runTrialSession(fake, ramp(200), runMetadata(), out, options, progress);
    RunFinish finish;
    finish.store = &store;
    finishRun(report, finish);
  } catch (...) {
    code = reportFailure("run", err);
  }
  std::fclose(err);
  return code;
}

TEST(DeviceFaults, EveryFaultStopsTheMotorWithinOneTickStoresTheAbortedTrialAndSaysSoInItsCode) {
  const std::vector<DeviceFaultCase> faults{
      {"read error", [](FakeBackend& f, daq::SessionOptions&) { f.fail_read_at = 60; },
       AbortKind::kDevice, "fake0: read error (EIO)", 60, kExitDevice},
      {"device gone",
       [](FakeBackend& f, daq::SessionOptions&) {
         f.gone_from = 45;  // unplugged: every read from tick 45 on fails
       },
       AbortKind::kDevice, "fake0: No such device (ENODEV)", 45, kExitDevice},
      {"write error", [](FakeBackend& f, daq::SessionOptions&) { f.fail_write_at = 33; },
       AbortKind::kDevice, "fake0: write error", 33, kExitDevice},
      {"stalled stream",
       [](FakeBackend& f, daq::SessionOptions& o) {
         f.stall_at = 70;
         o.stall_timeout_s = 0.03;
       },
       AbortKind::kStall, "data stream stalled: tick 70", 70, kExitAborted},
      {"over-current",
       [](FakeBackend& f, daq::SessionOptions&) {
         f.current_a = [](std::size_t k) { return k >= 80 ? 3.2 : 0.2; };
       },
       AbortKind::kLimit, "current limit: |3.2| A > 3 A", 80, kExitAborted},
      {"over-speed",
       [](FakeBackend& f, daq::SessionOptions&) {
         f.counts = [](std::size_t k) {
           return static_cast<std::int64_t>(k < 50 ? k : 49 + 2000 * (k - 49));
         };
       },
       AbortKind::kLimit, "speed limit", 50, kExitAborted},
      {"counter near the 64-bit edge",
       [](FakeBackend& f, daq::SessionOptions&) {
         // A counter far from zero (what an unwrapped board counter becomes) is no speed.
         f.counts = [](std::size_t k) {
           return (std::int64_t{1} << 62) + static_cast<std::int64_t>(k);
         };
         f.fail_read_at = 90;
       },
       AbortKind::kDevice, "fake0: read error (EIO)", 90, kExitDevice},
  };
  const TempDir scratch("device-fault");
  const std::filesystem::path& dir = scratch.path();
  int tried = 0, survived = 0;
  for (const DeviceFaultCase& c : faults) {
    SCOPED_TRACE(c.name);
    const auto out = dir / (std::to_string(tried) + ".csv");
    std::optional<BenchStore> store =
        openBenchStore({(dir / (std::to_string(tried) + ".db")).string(), true});
    ASSERT_TRUE(store);
    FakeBackend fake;
    fake.watch_out = out;
    daq::SessionOptions o;
    c.inject(fake, o);
    ++tried;
    const int code = runLikeTheCli(fake, o, out, *store);

    EXPECT_EQ(code, c.exit_code);
    // Duty 0 within one tick: stopped before the file was closed, nothing written after the fault.
    EXPECT_GE(fake.stops, 1);
    EXPECT_FALSE(fake.out_existed_at_first_stop) << "duty 0 must come before the file is closed";
    EXPECT_DOUBLE_EQ(fake.duty_now, 0.0);
    EXPECT_LE(fake.written.size(), c.fault_tick) << "no duty after the faulty tick";
    // The trial: valid, marked aborted with the reason, ending at the fault (a limit keeps its
    // tripping row, recorded with duty 0; a failed read has no row).
    const bool limit = c.kind == AbortKind::kLimit;
    const daq::Trial t = daq::readTrialFile(out);
    ASSERT_TRUE(t.metadata.aborted().has_value());
    EXPECT_THAT(*t.metadata.aborted(), HasSubstr(c.reason));
    EXPECT_EQ(t.size(), c.fault_tick + (limit ? 1U : 0U));
    if (limit) {
      EXPECT_DOUBLE_EQ(t.duty.back(), 0.0);
    }
    EXPECT_FALSE(std::filesystem::exists(out.string() + ".partial"));
    // The database: the whole aborted trial, and no identification of it.
    const auto trials = store->store->trials({});
    ASSERT_EQ(trials.size(), 1U);
    EXPECT_EQ(trials[0].status, "aborted");
    EXPECT_EQ(trials[0].aborted_reason, t.metadata.aborted());
    EXPECT_EQ(trials[0].samples, static_cast<std::int64_t>(t.size()));
    EXPECT_EQ(store->store->trialSourceBytes(trials[0].id), base::readFile(out));
    EXPECT_TRUE(store->store->results({}).empty());

    survived += ::testing::Test::HasFailure() ? 0 : 1;  // (a failure also fails every later case)
  }
  std::printf("fault table: device faults: tried %d, survived %d, lost %d\n", tried, survived,
              tried - survived);
  EXPECT_EQ(survived, tried);
}

}  // namespace
}  // namespace rapid::app
