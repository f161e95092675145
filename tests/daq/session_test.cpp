#include "daq/session.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <optional>
#include <thread>
#include <vector>

#include "daq/backend_replay.h"
#include "daq/backend_sim.h"
#include "daq/sweep.h"
#include "daq/trial_file.h"
#include "fake_backend.h"
#include "tests/temp_dir.h"

namespace rapid::daq {
namespace {

using fakes::FakeBackend;
using rapid::testing::TempDir;
using ::testing::HasSubstr;

class SessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    out_ = dir_ / "trial.csv";
    fake_.watch_out = out_;
  }

  static std::vector<double> ramp(std::size_t n) {
    std::vector<double> d(n);
    for (std::size_t k = 0; k < n; ++k) d[k] = 0.5 * std::sin(0.05 * static_cast<double>(k));
    d.back() = 0.0;
    return d;
  }
  static TrialMetadata userMetadata() {
    TrialMetadata m;
    m.set("trial_kind", "sweep");
    m.set("motor", "Maxon A-max 22 64:1");
    m.set("disc_bolts", "4");
    return m;
  }
  /// The abort contract: motor stopped before the file appeared, duty 0 now, a valid trial
  /// marked aborted with `reason_part`, no temporary left behind.
  Trial expectAbortedCleanly(const SessionReport& r, AbortKind kind,
                             const std::string& reason_part) {
    return expectAbortedCleanly(fake_, r, kind, reason_part);
  }
  Trial expectAbortedCleanly(const FakeBackend& fake, const SessionReport& r, AbortKind kind,
                             const std::string& reason_part) {
    EXPECT_EQ(r.abort_kind, kind) << r.abort_reason;
    EXPECT_THAT(r.abort_reason, HasSubstr(reason_part));
    EXPECT_GE(fake.stops, 1);
    EXPECT_FALSE(fake.out_existed_at_first_stop) << "duty 0 must come before the file is closed";
    EXPECT_DOUBLE_EQ(fake.duty_now, 0.0);
    EXPECT_FALSE(std::filesystem::exists(dir_ / "trial.csv.partial"));
    EXPECT_FALSE(std::filesystem::exists(dir_ / "trial.csv.tmp"));
    const Trial t = readTrialFile(out_);
    EXPECT_EQ(t.metadata.aborted(), r.abort_reason);
    EXPECT_EQ(t.size(), r.rows);
    EXPECT_EQ(t.metadata.motor(), "Maxon A-max 22 64:1");
    return t;
  }

  const TempDir scratch_{"session"};
  const std::filesystem::path& dir_ = scratch_.path();
  std::filesystem::path out_;
  FakeBackend fake_;
};

TEST_F(SessionTest, CompletedRunWritesEveryTickAndStopsTheMotor) {
  const auto duties = ramp(250);
  SessionOptions o;
  std::size_t progress_calls = 0;
  o.on_progress = [&](const SessionProgress& p) {
    ++progress_calls;
    EXPECT_EQ(p.total_ticks, 250U);
  };
  const SessionReport r = runSession(fake_, duties, userMetadata(), out_, o);
  EXPECT_FALSE(r.aborted());
  EXPECT_EQ(r.rows, 250U);
  EXPECT_EQ(fake_.written, duties);
  EXPECT_EQ(fake_.stops, 1);
  EXPECT_GT(progress_calls, 5U);
  EXPECT_FALSE(r.timing.paced) << "virtual-time backends run as fast as possible by default";
  const Trial t = readTrialFile(out_);
  ASSERT_EQ(t.size(), 250U);
  EXPECT_EQ(t.duty, duties);
  EXPECT_FALSE(t.metadata.aborted().has_value());
  EXPECT_EQ(t.metadata.get("backend"), "fake");
  EXPECT_EQ(t.metadata.get("sample_rate_hz"), "100");
  EXPECT_EQ(t.metadata.get("encoder_cpr"), "2500");
  EXPECT_EQ(t.metadata.discBolts(), 4);
  EXPECT_FALSE(std::filesystem::exists(dir_ / "trial.csv.partial"));
}

TEST_F(SessionTest, TheWholeSequenceIsPlannedBeforeTheMotorStarts) {
  const auto duties = ramp(50);
  const SessionReport r = runSession(fake_, duties, userMetadata(), out_, SessionOptions{});
  EXPECT_FALSE(r.aborted());
  EXPECT_EQ(fake_.planned, duties);
  EXPECT_TRUE(fake_.planned_configured_not_started);
  EXPECT_EQ(fake_.written, duties);  // and still written tick by tick
}

TEST_F(SessionTest, ASequenceIsGeneratedTickByTickAndNeverHeldWhole) {
  // A backend not fed ahead gets one duty per tick; the sequence is asked for each tick twice
  // (the check before the motor moves, then the tick), and never materialised.
  fake_.feeds_ahead = false;
  fake_.duty_steps = 1000;
  std::size_t calls = 0;
  const auto duty = [](std::size_t k) { return 0.3 * std::sin(0.01 * static_cast<double>(k)); };
  const DutySequence sequence(5000, [&](std::size_t k) {
    ++calls;
    return duty(k);
  });
  const SessionReport r = runSession(fake_, sequence, userMetadata(), out_, SessionOptions{});
  EXPECT_FALSE(r.aborted()) << r.abort_reason;
  EXPECT_TRUE(fake_.planned.empty());
  ASSERT_EQ(fake_.written.size(), 5000U);
  for (std::size_t k = 0; k < 5000; ++k) {
    ASSERT_EQ(fake_.written[k], std::round(duty(k) * 1000.0) / 1000.0) << k;
  }
  EXPECT_EQ(calls, 2U * 5000U);
  EXPECT_EQ(readTrialFile(out_).duty, fake_.written);
}

TEST(Sweep, TheStreamedSequenceIsTheSweepsDuties) {
  SweepOptions o;
  o.duration_s = 20.0;
  const Sweep sweep(o);
  const std::vector<double> held = sweep.duties();
  const DutySequence streamed = sweep.sequence();
  ASSERT_EQ(streamed.size(), held.size());
  for (std::size_t k = 0; k < held.size(); ++k) ASSERT_EQ(streamed[k], held[k]) << k;
}

TEST_F(SessionTest, DutiesAreRoundedToTheDevicesResolutionAndRecordedAsApplied) {
  const auto duties = ramp(50);
  fake_.duty_steps = 500;
  const SessionReport r = runSession(fake_, duties, userMetadata(), out_, SessionOptions{});
  EXPECT_FALSE(r.aborted());
  ASSERT_EQ(fake_.written.size(), duties.size());
  const Trial t = readTrialFile(out_);
  for (std::size_t k = 0; k < duties.size(); ++k) {
    EXPECT_EQ(fake_.written[k], std::round(duties[k] * 500.0) / 500.0);
    EXPECT_LE(std::abs(fake_.written[k] - duties[k]), 0.5 / 500.0 + 1e-15);
    EXPECT_EQ(t.duty[k], fake_.written[k]);
  }
  EXPECT_EQ(fake_.planned, fake_.written);
}

TEST_F(SessionTest, ALostReadingIsAGapAndItsDutyIsStillWritten) {
  const auto duties = ramp(50);
  fake_.lose_at = {10, 11, 30};
  const SessionReport r = runSession(fake_, duties, userMetadata(), out_, SessionOptions{});
  EXPECT_FALSE(r.aborted()) << r.abort_reason;
  EXPECT_EQ(r.lost_ticks, 3U);
  EXPECT_EQ(r.rows, 47U);
  EXPECT_EQ(fake_.written, duties);  // the device applies tick 10's duty whether we heard it
  const Trial t = readTrialFile(out_);
  ASSERT_EQ(t.size(), 47U);
  ASSERT_EQ(t.gaps.size(), 2U);
  EXPECT_NEAR(t.gaps[0].gap_s, 0.03, 1e-12);  // rows 9 then 12
  EXPECT_NEAR(t.gaps[1].gap_s, 0.02, 1e-12);
  for (std::size_t i = 0; i < t.size(); ++i) {
    const auto k = static_cast<std::size_t>(std::lround(t.time_s[i] / 0.01));
    EXPECT_EQ(t.duty[i], duties[k]) << "row " << i << " must carry the duty of its own tick";
  }
}

TEST_F(SessionTest, CurrentLimitStopsFirstAndRecordsTheTrippingRowWithDutyZero) {
  fake_.current_a = [](std::size_t k) { return k >= 50 ? -3.5 : 0.2; };
  const SessionReport r = runSession(fake_, ramp(200), userMetadata(), out_, {});
  const Trial t = expectAbortedCleanly(r, AbortKind::kLimit, "current limit: |-3.5| A > 3 A");
  ASSERT_EQ(t.size(), 51U);
  EXPECT_DOUBLE_EQ(t.current_a.back(), -3.5);
  EXPECT_DOUBLE_EQ(t.duty.back(), 0.0);
  EXPECT_EQ(fake_.written.size(), 50U) << "the duty after the tripping read was never written";
}

TEST_F(SessionTest, SpeedLimitFromEncoderCounts) {
  // 10,000 counts per turn at 100 Hz: 2000 counts per tick = 0.2 turn/0.01 s ≈ 125.7 rad/s.
  fake_.counts = [](std::size_t k) {
    return static_cast<std::int64_t>(k < 20 ? 0 : 2000 * (k - 19));
  };
  const SessionReport r = runSession(fake_, ramp(100), userMetadata(), out_, {});
  expectAbortedCleanly(r, AbortKind::kLimit, "speed limit: |125.66");
  EXPECT_EQ(r.rows, 21U);
}

TEST_F(SessionTest, DeviceErrorOnReadMidRun) {
  fake_.fail_read_at = 120;
  const SessionReport r = runSession(fake_, ramp(300), userMetadata(), out_, {});
  expectAbortedCleanly(r, AbortKind::kDevice, "device error: fake0: read error (EIO)");
  EXPECT_EQ(r.rows, 120U);
}

// The table of every device fault of issue 17 (each with its exit code and what the store holds)
// is tests/app/device_fault_test.cpp: it runs FakeBackend through `rapid run`'s own tail.

TEST_F(SessionTest, DeviceErrorOnWrite) {
  fake_.fail_write_at = 7;
  const SessionReport r = runSession(fake_, ramp(30), userMetadata(), out_, {});
  expectAbortedCleanly(r, AbortKind::kDevice, "fake0: write error");
  EXPECT_EQ(r.rows, 7U);
}

TEST_F(SessionTest, DeviceErrorAtStartWritesNothingAndStops) {
  fake_.fail_start = true;
  EXPECT_THAT([&] { (void)runSession(fake_, ramp(30), userMetadata(), out_, {}); },
              ::testing::ThrowsMessage<DeviceError>(HasSubstr("fake0: counter would not arm")));
  EXPECT_GE(fake_.stops, 1);
  EXPECT_TRUE(fake_.written.empty());
  EXPECT_TRUE(std::filesystem::is_empty(dir_));
}

TEST_F(SessionTest, UnwritableOutputStopsAndWritesNothing) {
  EXPECT_THROW((void)runSession(fake_, ramp(30), {}, dir_ / "no" / "dir" / "t.csv", {}),
               std::runtime_error);
  EXPECT_GE(fake_.stops, 1);
  EXPECT_TRUE(fake_.written.empty());
}

TEST_F(SessionTest, StalledDataStream) {
  fake_.stall_at = 40;
  SessionOptions o;
  o.stall_timeout_s = 0.03;  // the fake stalls 80 ms
  const SessionReport r = runSession(fake_, ramp(100), userMetadata(), out_, o);
  expectAbortedCleanly(r, AbortKind::kStall, "data stream stalled: tick 40");
  EXPECT_EQ(r.rows, 40U);
}

TEST_F(SessionTest, StopRequestFromASignalHandlerFlag) {
  std::atomic<int> stop{0};
  SessionOptions o;
  o.stop_request = &stop;
  o.progress_interval_s = 0.01;  // called every tick
  o.on_progress = [&](const SessionProgress& p) {
    if (p.tick == 30) stop.store(SIGINT);  // what the app's handler does
  };
  const SessionReport r = runSession(fake_, ramp(100), userMetadata(), out_, o);
  expectAbortedCleanly(r, AbortKind::kSignal, "stopped by SIGINT at tick 30");
  EXPECT_EQ(r.rows, 30U);
}

TEST_F(SessionTest, ThePartialFileIsFlushedEverySecondOfTrialTime) {
  // What a crash at tick 250 would leave on disk: every row up to the last whole second.
  std::size_t rows_on_disk = 0;
  SessionOptions o;
  o.progress_interval_s = 0.01;
  o.on_progress = [&](const SessionProgress& p) {
    if (p.tick == 250) rows_on_disk = recoverPartialTrial(dir_ / "trial.csv.partial").size();
  };
  (void)runSession(fake_, ramp(300), userMetadata(), out_, o);
  EXPECT_EQ(rows_on_disk, 200U) << "flushed at 100 and 200 ticks (1 s at 100 Hz)";
}

TEST_F(SessionTest, AFailedStopIsReportedAndTheTrialStillSaved) {
  fake_.fail_stop = true;
  const SessionReport r = runSession(fake_, ramp(20), userMetadata(), out_, {});
  EXPECT_EQ(r.abort_kind, AbortKind::kDevice);
  EXPECT_THAT(r.abort_reason, HasSubstr("device error while stopping: fake0: STBY write failed"));
  EXPECT_EQ(readTrialFile(out_).size(), 20U);
  FakeBackend second;
  second.fail_stop = true;
  second.fail_read_at = 5;
  const SessionReport r2 = runSession(second, ramp(20), userMetadata(), out_, {});
  EXPECT_THAT(r2.abort_reason, HasSubstr("read error (EIO); stopping also failed: fake0: STBY"));
}

TEST_F(SessionTest, RefusesBeforeTheMotorMoves) {
  auto duties = ramp(50);
  duties[10] = 0.9;
  SessionOptions o;
  o.limits.max_abs_duty = 0.8;
  EXPECT_THAT([&] { (void)runSession(fake_, duties, {}, out_, o); },
              ::testing::ThrowsMessage<SessionRefused>(HasSubstr("tick 10 asks for duty 0.9")));
  o = {};
  o.flush_interval_s = 2.0;
  EXPECT_THAT([&] { (void)runSession(fake_, ramp(5), {}, out_, o); },
              ::testing::ThrowsMessage<SessionRefused>(HasSubstr(
                  "SessionOptions.flush_interval_s: expected a number in (0, 1], got 2")));
  EXPECT_FALSE(fake_.configured);
  EXPECT_TRUE(fake_.written.empty());
  EXPECT_TRUE(std::filesystem::is_empty(dir_));
}

TEST_F(SessionTest, ConfigureFailureWritesNothing) {
  fake_.fail_configure = true;
  EXPECT_THROW((void)runSession(fake_, ramp(10), {}, out_, {}), DeviceError);
  EXPECT_TRUE(fake_.written.empty());
  EXPECT_TRUE(std::filesystem::is_empty(dir_));
}

TEST_F(SessionTest, RealtimePacingRecordsLateness) {
  SessionOptions o;
  o.realtime = true;
  const SessionReport r = runSession(fake_, ramp(20), {}, out_, o);  // 0.2 s
  EXPECT_FALSE(r.aborted());
  EXPECT_TRUE(r.timing.paced);
  EXPECT_EQ(r.timing.ticks, 20U);
  EXPECT_GE(r.timing.max_s, r.timing.p99_s);
  EXPECT_GE(r.timing.p99_s, r.timing.p50_s);
}

TEST_F(SessionTest, AHardwareClockedBackendIsNotSleptOn) {
  fake_.board_clock = true;  // read() hands out scans as fast as the loop asks
  const auto t0 = std::chrono::steady_clock::now();
  const SessionReport r = runSession(fake_, ramp(200), {}, out_, {});  // 2 s of board time
  const std::chrono::duration<double> took = std::chrono::steady_clock::now() - t0;
  EXPECT_FALSE(r.aborted()) << r.abort_reason;
  EXPECT_LT(took.count(), 1.0) << "the loop slept to software deadlines";
  EXPECT_TRUE(r.timing.paced);
  EXPECT_TRUE(r.timing.hardware_clock);
  EXPECT_EQ(r.timing.ticks, 200U);
  EXPECT_GE(r.timing.p50_s, 0.0);
  EXPECT_EQ(readTrialFile(out_).size(), 200U);
}

TEST_F(SessionTest, AHardwareClockedStreamThatFallsBehindIsAStall) {
  fake_.board_clock = true;
  fake_.stall_at = 5;  // read() of tick 5 takes 80 ms
  SessionOptions o;
  o.stall_timeout_s = 0.05;
  expectAbortedCleanly(runSession(fake_, ramp(20), userMetadata(), out_, o), AbortKind::kStall,
                       "data stream stalled: tick 5 arrived");
}

TEST_F(SessionTest, AHardwareClockThatDriftsBehindIsAStallUnlessTheDeviceGuardsIt) {
  // Scans stamped 10 ms apart that arrive 14 ms apart: no single read is slow, but the host
  // falls 4 ms further behind every tick, 0.1 s after 25 ticks.
  fake_.board_clock = true;
  fake_.board_clock_sleeps = true;
  fake_.board_period = std::chrono::milliseconds(14);
  SessionOptions o;
  o.stall_timeout_s = 0.1;
  expectAbortedCleanly(runSession(fake_, ramp(40), userMetadata(), out_, o), AbortKind::kStall,
                       "s later than the board's clock allows");
  // A device that stops the motor itself when the host is late (the USB bench's queue): the
  // same drift is measured and reported, and the run completes.
  FakeBackend guarded;
  guarded.board_clock = true;
  guarded.board_clock_sleeps = true;
  guarded.board_period = std::chrono::milliseconds(14);
  guarded.guards_lateness = true;
  guarded.stall_at = 20;  // and one read that takes 150 ms: the device's own timeout judges it
  guarded.stall_for = std::chrono::milliseconds(150);
  const SessionReport r = runSession(guarded, ramp(40), userMetadata(), out_, o);
  EXPECT_FALSE(r.aborted()) << r.abort_reason;
  EXPECT_EQ(r.rows, 40U);
  EXPECT_GE(r.timing.max_s, 0.1);
}

TEST_F(SessionTest, HardwareClockLatenessIsMeasuredAgainstTheFastestDelivery) {
  fake_.board_clock = true;
  fake_.board_clock_sleeps = true;  // scan k is there at k·10 ms
  fake_.delay_at = 30;              // ... except scan 30, 25 ms late (and 31, 32 queued behind)
  const SessionReport r = runSession(fake_, ramp(60), {}, out_, {});
  EXPECT_FALSE(r.aborted()) << r.abort_reason;
  EXPECT_TRUE(r.timing.hardware_clock);
  EXPECT_EQ(r.timing.ticks, 60U);
  EXPECT_GE(r.timing.max_s, 0.024);
  EXPECT_GE(r.timing.missed_ticks, 1U) << "25 ms is more than a period";
  EXPECT_GE(r.timing.late_ticks, 2U);
  EXPECT_GE(r.timing.p50_s, 0.0);
}

// ---- sim and replay backends through the same session --------------------------------------

std::vector<double> shortSweep() {
  SweepOptions s;
  s.duration_s = 8.0;
  return Sweep(s).duties();
}

TEST_F(SessionTest, SimRunThenReplayGivesTheIdenticalTrial) {
  SimBackendOptions so;
  so.seed = 7;
  so.source = "fixtures/motors/maxon-amax22-64.json";
  SimBackend sim(so);
  const auto duties = shortSweep();
  const SessionReport r = runSession(sim, duties, userMetadata(), out_, {});
  ASSERT_FALSE(r.aborted()) << r.abort_reason;
  const Trial recorded = readTrialFile(out_);
  ASSERT_EQ(recorded.size(), duties.size());
  EXPECT_EQ(recorded.metadata.get("sim_seed"), "7");
  // The plant moved: the sweep is identification-grade excitation.
  EXPECT_GT(std::abs(recorded.encoder_counts[recorded.size() / 2]), 100);
  EXPECT_NEAR(recorded.time_s.back(), 8.0, 1e-9);

  ReplayBackend replay(recorded, out_.string());
  const auto out2 = dir_ / "replayed.csv";
  const SessionReport r2 = runSession(replay, recorded.duty, {}, out2, {});
  ASSERT_FALSE(r2.aborted()) << r2.abort_reason;
  const Trial again = readTrialFile(out2);
  ASSERT_EQ(again.size(), recorded.size());
  for (std::size_t i = 0; i < again.size(); ++i) {
    ASSERT_EQ(std::bit_cast<std::uint64_t>(again.time_s[i]),
              std::bit_cast<std::uint64_t>(recorded.time_s[i]));
    ASSERT_EQ(std::bit_cast<std::uint64_t>(again.current_a[i]),
              std::bit_cast<std::uint64_t>(recorded.current_a[i]));
    ASSERT_EQ(std::bit_cast<std::uint64_t>(again.supply_v[i]),
              std::bit_cast<std::uint64_t>(recorded.supply_v[i]));
    ASSERT_EQ(again.encoder_counts[i], recorded.encoder_counts[i]);
    ASSERT_EQ(again.duty[i], recorded.duty[i]);
  }
  EXPECT_EQ(again.metadata.motor(), "Maxon A-max 22 64:1") << "recording's metadata carried";
  EXPECT_EQ(again.metadata.get("backend"), "replay");
}

TEST_F(SessionTest, SameSeedSameTrial) {
  SimBackendOptions so;
  so.seed = 3;
  SimBackend a(so), b(so);
  const auto duties = shortSweep();
  (void)runSession(a, duties, {}, out_, {});
  (void)runSession(b, duties, {}, dir_ / "b.csv", {});
  EXPECT_EQ(formatTrial(readTrialFile(out_)), formatTrial(readTrialFile(dir_ / "b.csv")));
}

TEST_F(SessionTest, ReplayRefusesADifferentDutyNamingTheRow) {
  Trial t;
  t.metadata.set("sample_rate_hz", "100");
  for (int i = 0; i < 50; ++i) t.append({i * 0.01, 0.01 * i, 9.0, 0.0, i});
  ReplayBackend replay(t, "rec.csv");
  std::vector<double> duties = t.duty;
  duties[17] = 0.5;
  const SessionReport r = runSession(replay, duties, {}, out_, {});
  EXPECT_EQ(r.abort_kind, AbortKind::kDevice);
  EXPECT_THAT(r.abort_reason,
              HasSubstr("rec.csv: row 17 (time_s 0.17): duty written 0.5, recorded 0.17"));
  EXPECT_EQ(readTrialFile(out_).size(), 17U);
}

TEST_F(SessionTest, ReplayRefusesALongerSequenceOrAnotherRate) {
  Trial t;
  for (int i = 0; i < 5; ++i) t.append({i * 0.01, 0.0, 9.0, 0.0, 0});
  ReplayBackend replay(t, "rec.csv");
  EXPECT_THROW((void)runSession(replay, std::vector<double>(6, 0.0), {}, out_, {}), SessionRefused);
  SessionOptions o;
  o.sample_rate_hz = 50;
  EXPECT_THAT(
      [&] { (void)runSession(replay, std::vector<double>(5, 0.0), {}, out_, o); },
      ::testing::ThrowsMessage<DeviceError>(HasSubstr("recorded at 100 Hz, asked for 50 Hz")));
}

}  // namespace
}  // namespace rapid::daq
