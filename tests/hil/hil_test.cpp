// The USB bench end to end without hardware: the real firmware in simavr (tests/hil/), the host
// backend (daq/backend_usb.h) and the session over a pty.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "daq/backend_usb.h"
#include "daq/session.h"
#include "daq/sweep.h"
#include "daq/trial_file.h"
#include "tests/hil/hil_fixture.h"
#include "tests/temp_dir.h"

namespace rapid::hil::testing {
namespace {

using rapid::testing::TempDir;

daq::UsbBackendOptions usbOptions() {
  daq::UsbBackendOptions o;
  o.bench = daq::readUsbBenchFile(sourcePath("electrical/usb-bench/arduino-mega2560.json"));
  o.bench.frame_timeout_s = kTestFrameTimeoutS;
  return o;
}

std::vector<double> sweepDuties(double duration_s) {
  daq::SweepOptions so;
  so.duration_s = duration_s;
  so.supply_nominal_v = 9.0;
  return daq::Sweep(so).duties();
}

daq::TrialMetadata sweepMetadata() {
  daq::TrialMetadata m;
  m.set("trial_kind", "sweep");
  return m;
}

TEST(UsbHil, DevicesAnswerTheHandshake) {
  const TempDir scratch("hil-devices");
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir));
  const auto found = daq::listUsbDevices(dir, 3.0);
  ASSERT_EQ(found.size(), 1U);
  EXPECT_EQ(found[0].path, dir / "ttyACM0");
  EXPECT_TRUE(found[0].error.empty()) << found[0].error;
  ASSERT_TRUE(found[0].info.has_value());
  EXPECT_EQ(found[0].info->firmwareVersion(), "1.0.1");
  EXPECT_EQ(found[0].info->mcuName(), "ATmega2560");
  EXPECT_EQ(found[0].info->tick_clock_hz, 2'000'000U);
  EXPECT_EQ(found[0].info->pwm_top, 499U);
  EXPECT_TRUE(found[0].compatible);
  sim.finish();
}

TEST(UsbHil, ShortSweepThroughTheSession) {
  const TempDir scratch("hil-session");
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir));
  daq::UsbBackend backend((dir / "ttyACM0").string(), usbOptions());
  const auto duties = sweepDuties(3.0);
  const daq::SessionReport rep =
      daq::runSession(backend, duties, sweepMetadata(), dir / "t.csv", daq::SessionOptions{});
  const HilReport hil = sim.finish();
  EXPECT_FALSE(rep.aborted()) << rep.abort_reason;
  EXPECT_EQ(rep.rows, duties.size());
  EXPECT_EQ(rep.lost_ticks, 0U);
  EXPECT_TRUE(rep.timing.hardware_clock);
  const daq::Trial t = daq::readTrialFile(dir / "t.csv");
  ASSERT_EQ(t.size(), duties.size());
  EXPECT_TRUE(t.gaps.empty());
  EXPECT_EQ(t.metadata.get("backend").value_or(""), "usb");
  // The disc turned, the firmware counted every edge the harness drove.
  EXPECT_GT(std::abs(t.encoder_counts.back()), 100);
  EXPECT_GT(hil.compared_ticks, duties.size() / 2);
  EXPECT_EQ(hil.lost_counts, 0);
  // The host kept the queue topped up: the margin never fell below half the lookahead.
  EXPECT_GE(backend.linkStats().min_level, 16);
  EXPECT_EQ(backend.linkStats().bad_frames, 0U);
}

TEST(UsbHil, AClosedLoopCallerDrivesTheDeviceTickByTick) {
  // No plan: the device runs in immediate mode and applies each duty when it arrives. A speed
  // loop (feedforward V = k·ω plus a proportional term) holds the disc at 10 rad/s, within the
  // default 3 ticks of lateness (the simulated device waits for the host after each tick, so a
  // loaded machine does not make the duties late).
  const TempDir scratch("hil-closed-loop");
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir));
  daq::UsbBackend backend((dir / "ttyACM0").string(), usbOptions());
  constexpr double kRateHz = 40.0;
  backend.configure({kRateHz});
  backend.start();
  constexpr double kTargetRadS = 10.0;
  const double rad_per_count = 2.0 * std::numbers::pi / 10000.0;
  std::int64_t previous = 0;
  double speed = 0.0;
  constexpr int kTicks = 60;
  for (int k = 0; k < kTicks; ++k) {
    const daq::Sample s = backend.read();
    if (k > 0) {
      speed = static_cast<double>(s.encoder_counts - previous) * rad_per_count * kRateHz;
    }
    previous = s.encoder_counts;
    const double duty =
        std::clamp(kTargetRadS * 0.361 / 9.0 + 0.02 * (kTargetRadS - speed), -0.8, 0.8);
    backend.write(duty);
  }
  backend.stop();
  sim.finish();
  EXPECT_NEAR(speed, kTargetRadS, 1.5);
  // Every duty went out after its tick's reading, so the device held the previous one each time.
  EXPECT_EQ(backend.linkStats().held_ticks, static_cast<std::size_t>(kTicks));
  EXPECT_EQ(backend.linkStats().lost_ticks, 0U);
}

struct FaultRun {
  daq::SessionReport report;
  daq::Trial trial;
  HilReport hil;
  daq::UsbLinkStats link;
};

/// A `duration_s` sweep through the session with `fault` applied by the simulator.
FaultRun runWithFault(const std::string& name, const std::string& fault, double duration_s = 3.0,
                      daq::UsbBackendOptions usb = usbOptions()) {
  const TempDir scratch("hil-" + name);
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir, {parseFault(fault)}));
  daq::UsbBackend backend((dir / "ttyACM0").string(), usb);
  FaultRun r;
  r.report = daq::runSession(backend, sweepDuties(duration_s), sweepMetadata(), dir / "t.csv",
                             daq::SessionOptions{});
  r.link = backend.linkStats();
  r.hil = sim.finish();
  r.trial = daq::readTrialFile(dir / "t.csv");
  return r;
}

using ::testing::HasSubstr;

TEST(UsbHilFault, CorruptFramesBecomeGapsAndTheRunCompletes) {
  const FaultRun r = runWithFault("corrupt", "corrupt@1.0:3");
  EXPECT_FALSE(r.report.aborted()) << r.report.abort_reason;
  // Three frames in a row get a flipped byte. Where the fault arms relative to a frame boundary
  // is not the same in every run (host and simulator are not bit-identical, and a frame already
  // on its way when the fault arms is left whole), so the run loses 1 to 3 ticks; seen: 3, and 2
  // once under ASan. Whatever the count, each bad frame is one lost tick and one row less, and
  // the lost ticks form one gap.
  EXPECT_GE(r.link.bad_frames, 1U);
  EXPECT_LE(r.link.bad_frames, 3U);
  EXPECT_EQ(r.report.lost_ticks, r.link.bad_frames);
  EXPECT_EQ(r.trial.size(), 301U - r.report.lost_ticks);
  ASSERT_EQ(r.trial.gaps.size(), 1U);
  EXPECT_NEAR(r.trial.gaps[0].gap_s, 0.01 * static_cast<double>(r.report.lost_ticks + 1), 1e-9);
  EXPECT_FALSE(r.trial.metadata.aborted().has_value());
}

TEST(UsbHilFault, CorruptHostBytesAreRejectedAndTheQueueHeals) {
  const FaultRun r = runWithFault("corrupt-rx", "corrupt-rx@1.0:3");
  EXPECT_FALSE(r.report.aborted()) << r.report.abort_reason;
  EXPECT_EQ(r.report.lost_ticks, 0U);
  EXPECT_GE(r.link.device_rx_errors, 1U);  // the firmware refused what arrived damaged
  EXPECT_EQ(r.trial.size(), 301U);
  EXPECT_TRUE(r.trial.gaps.empty());
}

TEST(UsbHilFault, StalledStreamStopsTheRun) {
  const FaultRun r = runWithFault("stall", "stall@1.0");
  ASSERT_TRUE(r.report.aborted());
  EXPECT_EQ(r.report.abort_kind, daq::AbortKind::kDevice);
  EXPECT_THAT(r.report.abort_reason, HasSubstr("stream stalled"));
  EXPECT_THAT(r.trial.metadata.aborted().value_or(""), HasSubstr("stream stalled"));
  EXPECT_GT(r.trial.size(), 30U);
}

TEST(UsbHilFault, DeviceResetStopsTheRun) {
  const FaultRun r = runWithFault("reset", "reset@1.0");
  ASSERT_TRUE(r.report.aborted());
  EXPECT_EQ(r.report.abort_kind, daq::AbortKind::kDevice);
  EXPECT_THAT(r.report.abort_reason, HasSubstr("reset"));
  // Power-up, then the reset's own boot frame, unless the run ended before the bench read it
  // (seen once under ASan on a loaded machine): the abort above is what must hold every time.
  EXPECT_GE(r.hil.boot_frames, 1U);
  EXPECT_LE(r.hil.boot_frames, 2U);
}

// A reset that cuts a frame to the host short (a watchdog reset is not timed to the frames):
// the host must still see the BOOT that follows, not read it as the cut frame's tail, or it
// waits for frames that never come and reports a stall (the flake of
// UsbCli.ResetStopsTheRunWithADeviceFault, docs/benchmarks.md "CI passes"). The firmware ends
// whatever was on the wire with a delimiter before its BOOT frame (PROTOCOL.md, BOOT).
TEST(UsbHilFault, ResetInTheMiddleOfAFrameIsSeenAsAReset) {
  const FaultRun r = runWithFault("reset-mid-frame", "reset-mid-frame@1.0");
  ASSERT_EQ(r.hil.faults_applied.size(), 2U);
  EXPECT_THAT(r.hil.faults_applied[1], HasSubstr("MCU reset, 3 bytes into a frame"));
  ASSERT_TRUE(r.report.aborted());
  EXPECT_EQ(r.report.abort_kind, daq::AbortKind::kDevice);
  EXPECT_THAT(r.report.abort_reason, HasSubstr("reset"));
  EXPECT_EQ(r.hil.boot_frames, 2U);  // power-up, then the reset's: both read whole
  EXPECT_GT(r.trial.size(), 30U);
}

TEST(UsbHilFault, UnpluggedDeviceStopsTheRun) {
  const FaultRun r = runWithFault("unplug", "unplug@1.0");
  ASSERT_TRUE(r.report.aborted());
  EXPECT_EQ(r.report.abort_kind, daq::AbortKind::kDevice);
  EXPECT_THAT(r.report.abort_reason, HasSubstr("gone away"));
  EXPECT_GT(r.trial.size(), 30U);
}

TEST(UsbHilFault, SilentHostMakesTheFirmwareStop) {
  const FaultRun r = runWithFault("deaf", "deaf@1.0");
  ASSERT_TRUE(r.report.aborted());
  EXPECT_THAT(r.report.abort_reason, HasSubstr("host silent: no valid packet for 250 ms"));
  ASSERT_EQ(r.hil.stop_reasons.size(), 1U);
  EXPECT_EQ(r.hil.stop_reasons[0], 3);  // RW_STOP_HOST_SILENT, sent by the device itself
}

TEST(UsbHilFault, LateDutiesMakeTheFirmwareStop) {
  // A 160 ms queue and host bytes 220 ms late: the device runs out of duties before its 250 ms
  // host-silence watchdog could fire.
  daq::UsbBackendOptions usb = usbOptions();
  usb.lookahead_ticks = 16;
  const FaultRun r = runWithFault("delay", "delay@1.0:0.22", 3.0, usb);
  ASSERT_TRUE(r.report.aborted());
  EXPECT_THAT(r.report.abort_reason, HasSubstr("duties ran out"));
  EXPECT_EQ(r.hil.faults_applied.size(), 1U);  // and not before the bytes were delayed
}

TEST(UsbHilFault, OverCurrentTripsInTheFirmware) {
  const FaultRun r = runWithFault("overcurrent", "overcurrent@1.0:4");
  ASSERT_TRUE(r.report.aborted());
  EXPECT_EQ(r.report.abort_kind, daq::AbortKind::kDevice);
  EXPECT_THAT(r.report.abort_reason, HasSubstr("over-current trip in the firmware"));
  // The host's own 3 A limit never saw it: the firmware tripped between two ticks.
  EXPECT_LT(std::abs(r.trial.current_a.back()), 3.0);
}

}  // namespace
}  // namespace rapid::hil::testing
