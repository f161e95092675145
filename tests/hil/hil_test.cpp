// The USB bench end to end without hardware: the real firmware in simavr (tests/hil/), the host
// backend (daq/backend_usb.h) and the session over a pty.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "daq/backend_usb.h"
#include "daq/session.h"
#include "daq/sweep.h"
#include "daq/trial_file.h"
#include "tests/hil/hil_fixture.h"

namespace rapid::hil::testing {
namespace {

daq::UsbBackendOptions usbOptions() {
  daq::UsbBackendOptions o;
  o.bench = daq::readUsbBenchFile(sourcePath("electrical/usb-bench/arduino-mega2560.json"));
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
  const auto dir = freshDir("devices");
  HilThread sim(hilOptions(dir));
  const auto found = daq::listUsbDevices(dir, 3.0);
  ASSERT_EQ(found.size(), 1U);
  EXPECT_EQ(found[0].path, dir / "ttyACM0");
  EXPECT_TRUE(found[0].error.empty()) << found[0].error;
  ASSERT_TRUE(found[0].info.has_value());
  EXPECT_EQ(found[0].info->firmwareVersion(), "1.0.0");
  EXPECT_EQ(found[0].info->mcuName(), "ATmega2560");
  EXPECT_EQ(found[0].info->tick_clock_hz, 2'000'000U);
  EXPECT_EQ(found[0].info->pwm_top, 499U);
  EXPECT_TRUE(found[0].compatible);
  sim.finish();
}

TEST(UsbHil, ShortSweepThroughTheSession) {
  const auto dir = freshDir("session");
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

}  // namespace
}  // namespace rapid::hil::testing
