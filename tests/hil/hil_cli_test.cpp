// `rapid run --backend usb` and `rapid devices` end to end: the real binary against the real
// firmware in simavr (tests/hil/), on a pty behind DIR/ttyACM0.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/identify_report.h"
#include "daq/trial_file.h"
#include "tests/app/rapid_process.h"
#include "tests/daq/scripted_usb_device.h"
#include "tests/hil/hil_fixture.h"
#include "tests/temp_dir.h"

namespace rapid::hil::testing {
namespace {

using rapid::testing::ProcessResult;
using rapid::testing::runRapid;
using rapid::testing::TempDir;
using ::testing::HasSubstr;

constexpr int kExitOk = 0, kExitDevice = 5;

ProcessResult rapidRun(const std::filesystem::path& dir, const std::string& duration,
                       std::vector<std::string> extra = {}) {
  std::vector<std::string> args{"run",
                                "--backend",
                                "usb",
                                "--device",
                                (dir / "ttyACM0").string(),
                                "--motor",
                                "maxon-amax22-64",
                                "--serial",
                                "HIL-1",
                                "--bolts",
                                "4",
                                "--duration",
                                duration,
                                "--out",
                                (dir / "t.csv").string(),
                                "--channel-map",
                                testBenchFile(dir).string()};
  args.insert(args.end(), extra.begin(), extra.end());
  return runRapid(args, dir);
}

TEST(UsbCli, DevicesListsTheBenchWithItsFirmware) {
  const TempDir scratch("hil-cli-devices");
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir));
  const ProcessResult r = runRapid({"devices", "--dev-dir", dir.string()}, dir);
  sim.finish();
  EXPECT_EQ(r.exit_code, kExitOk) << r.err;
  EXPECT_THAT(r.out, HasSubstr((dir / "ttyACM0").string() +
                               ": rapid USB bench, firmware 1.0.1 (protocol 1), ATmega2560, "
                               "board id unset, tick clock 2000000 Hz, 500 duty steps: ready"));
}

TEST(UsbCli, DevicesJsonListsTheBenchWithItsFirmware) {
  const TempDir scratch("hil-cli-devices-json");
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir));
  const ProcessResult r = runRapid({"devices", "--dev-dir", dir.string(), "--json"}, dir);
  sim.finish();
  ASSERT_EQ(r.exit_code, kExitOk) << r.err;
  const auto doc = nlohmann::json::parse(r.out);
  ASSERT_EQ(doc["usb_devices"].size(), 1u) << r.out;
  const auto& d = doc["usb_devices"][0];
  EXPECT_EQ(d["path"], (dir / "ttyACM0").string());
  EXPECT_TRUE(d["error"].is_null());
  EXPECT_EQ(d["firmware"], "1.0.1");
  EXPECT_EQ(d["protocol"], 1);
  EXPECT_EQ(d["mcu"], "ATmega2560");
  EXPECT_TRUE(d["board_id"].is_null());
  EXPECT_EQ(d["tick_clock_hz"], 2000000);
  EXPECT_EQ(d["duty_steps"], 500);
  EXPECT_TRUE(d["compatible"].get<bool>());
}

TEST(UsbCli, RunJsonCarriesTheLink) {
  const TempDir scratch("hil-cli-sweep-json");
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir));
  const ProcessResult r = rapidRun(dir, "2", {"--json", "--no-identify"});
  sim.finish();
  ASSERT_EQ(r.exit_code, kExitOk) << r.err;
  const auto doc = nlohmann::json::parse(r.out);  // the link line does not break the JSON
  EXPECT_EQ(doc["backend"], "usb");
  EXPECT_EQ(doc["rows"], 201);
  EXPECT_EQ(doc["lost_ticks"], 0);
  ASSERT_TRUE(doc["usb_link"].is_object()) << r.out;
  EXPECT_GE(doc["usb_link"]["frames"].get<int>(), 201);
  EXPECT_EQ(doc["usb_link"]["lost_ticks"], 0);
  EXPECT_EQ(doc["usb_link"]["bad_frames"], 0);
}

TEST(UsbCli, ASweepThroughTheFirmwareIdentifiesTheSimulatedMotor) {
  // The harness's plant is `rapid run --motor maxon-amax22-64 --bolts 4`'s simulated bench; the
  // 10-bit ADC costs accuracy against the sim backend's 16 bits (docs/acquisition.md, "USB
  // bench": what a 10 s sweep reaches over seeds, and the 60 s figures).
  const TempDir scratch("hil-cli-sweep");
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir));
  const ProcessResult r = rapidRun(dir, "10");
  const HilReport hil = sim.finish();
  ASSERT_EQ(r.exit_code, kExitOk) << r.err;
  EXPECT_THAT(r.out, HasSubstr("wrote " + (dir / "t.csv").string() + ": 1001 rows"));
  EXPECT_THAT(r.out, HasSubstr("rapid run: link: "));
  EXPECT_THAT(r.out, HasSubstr("J_S"));
  const daq::Trial t = daq::readTrialFile(dir / "t.csv");
  EXPECT_EQ(t.metadata.get("backend").value_or(""), "usb");
  EXPECT_EQ(t.metadata.get("pacing").value_or(""), "device");
  EXPECT_TRUE(t.gaps.empty());
  const app::IdentifyResult id =
      app::identifyTrial(t, app::fitOptionsForTrial(t, ident::FitOptions{}, false), nullptr);
  const daq::BenchPlantParameters truth = fixturePlant();
  const auto rel = [](double v, double truth_v) { return std::abs(v - truth_v) / truth_v; };
  EXPECT_LT(rel(id.fit.r_ohm.value, truth.r_ohm), 0.015);
  EXPECT_LT(rel(id.fit.k_nm_per_a.value, truth.k_nm_per_a), 0.005);
  EXPECT_LT(rel(id.fit.js_kgm2.value, truth.js_kgm2), 0.015);
  EXPECT_LT(rel(id.fit.b_nm_s.value, truth.b_nm_s), 0.10);
  EXPECT_LT(rel(id.fit.cs_nm.value, truth.cs_nm), 0.10);
  // The firmware counted every edge at the sweep's top speed.
  EXPECT_EQ(hil.lost_counts, 0);
  EXPECT_GT(hil.top_speed_counts_per_s, 20'000.0);
}

struct Faulted {
  ProcessResult rapid;
  daq::Trial trial;
};

Faulted runFaulted(const std::string& name, const std::string& fault) {
  const TempDir scratch("hil-cli-" + name);
  const std::filesystem::path& dir = scratch.path();
  HilThread sim(hilOptions(dir, {parseFault(fault)}));
  Faulted f;
  f.rapid = rapidRun(dir, "3", {"--no-identify"});
  sim.finish();
  if (std::filesystem::exists(dir / "t.csv")) f.trial = daq::readTrialFile(dir / "t.csv");
  return f;
}

void expectDeviceAbort(const Faulted& f, const std::string& reason) {
  EXPECT_EQ(f.rapid.exit_code, kExitDevice) << f.rapid.err;
  EXPECT_THAT(f.rapid.err, HasSubstr("run ABORTED (device)"));
  EXPECT_THAT(f.rapid.err, HasSubstr(reason));
  EXPECT_THAT(f.rapid.err, HasSubstr("marked aborted"));
  EXPECT_THAT(f.trial.metadata.aborted().value_or(""), HasSubstr(reason));
  EXPECT_GT(f.trial.size(), 30U);  // what came before the fault is saved
}

TEST(UsbCli, UnplugStopsTheRunWithADeviceFault) {
  expectDeviceAbort(runFaulted("unplug", "unplug@1.0"), "the device has gone away");
}

TEST(UsbCli, ResetStopsTheRunWithADeviceFault) {
  expectDeviceAbort(runFaulted("reset", "reset@1.0"), "the device was reset during the run");
}

TEST(UsbCli, ResetInTheMiddleOfAFrameIsADeviceFaultNotAStall) {
  expectDeviceAbort(runFaulted("reset-mid-frame", "reset-mid-frame@1.0"),
                    "the device was reset during the run");
}

TEST(UsbCli, StalledStreamStopsTheRunWithADeviceFault) {
  expectDeviceAbort(runFaulted("stall", "stall@1.0"), "the stream stalled");
}

TEST(UsbCli, FirmwareStopsAreDeviceFaults) {
  expectDeviceAbort(runFaulted("deaf", "deaf@1.0"), "host silent");
  expectDeviceAbort(runFaulted("overcurrent", "overcurrent@1.0:4"),
                    "over-current trip in the firmware");
}

TEST(UsbCli, CorruptFramesLeaveGapsAndTheRunCompletes) {
  const Faulted f = runFaulted("corrupt", "corrupt@1.0:2");
  EXPECT_EQ(f.rapid.exit_code, kExitOk) << f.rapid.err;
  EXPECT_FALSE(f.trial.metadata.aborted().has_value());
  // Two frames get a flipped byte; a frame already on its way when the fault arms stays whole,
  // so 1 or 2 readings are lost (see UsbHilFault.CorruptFramesBecomeGapsAndTheRunCompletes).
  // The count printed is the rows missing from the trial, in one gap.
  const std::size_t lost = 301U - f.trial.size();
  EXPECT_GE(lost, 1U);
  EXPECT_LE(lost, 2U);
  EXPECT_THAT(f.rapid.out, HasSubstr(std::to_string(lost) + " readings lost on the way"));
  EXPECT_EQ(f.trial.gaps.size(), 1U);
}

TEST(UsbCli, AnotherProtocolVersionIsRefusedBeforeTheMotorMoves) {
  const TempDir scratch("hil-cli-version");
  const std::filesystem::path& dir = scratch.path();
  daq::testing::ScriptedDevice dev(daq::testing::firmwareLike(64 * 512, 2));
  std::filesystem::create_symlink(dev.path(), dir / "ttyACM0");
  const ProcessResult r = rapidRun(dir, "3");
  EXPECT_EQ(r.exit_code, kExitDevice) << r.err;
  EXPECT_THAT(r.err, HasSubstr("speaks protocol 2, this rapid speaks 1"));
  EXPECT_FALSE(std::filesystem::exists(dir / "t.csv"));
  EXPECT_FALSE(std::filesystem::exists(dir / "t.csv.partial"));
  const ProcessResult listed = runRapid({"devices", "--dev-dir", dir.string()}, dir);
  EXPECT_THAT(listed.out, HasSubstr("NOT usable, this rapid speaks protocol 1"));
}

}  // namespace
}  // namespace rapid::hil::testing
