// The USB backend against a scripted device on a pseudo-terminal: what it refuses before the
// motor can move. (The real firmware, and every fault during a run, is tests/hil/.)

#include "daq/backend_usb.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <vector>

#include "base/file.h"
#include "electrical/firmware/wire.h"
#include "tests/daq/scripted_usb_device.h"

namespace rapid::daq {
namespace {

using testing::Bytes;
using testing::firmwareLike;
using ::testing::HasSubstr;
using testing::ScriptedDevice;

constexpr std::uint16_t kZeroAt2V5 = 64 * 512;  // 512 of 1024 codes at 5 V: 2.5 V

UsbBackendOptions quickOptions() {
  UsbBackendOptions o;
  o.bench.sensors.supply_gain = 3.0;
  o.handshake_timeout_s = 0.6;
  return o;
}

TEST(UsbBackend, RefusesAnotherProtocolVersionBeforeTheMotorMoves) {
  ScriptedDevice dev(firmwareLike(kZeroAt2V5, RW_PROTOCOL_VERSION + 1));
  UsbBackend b(dev.path(), quickOptions());
  EXPECT_THAT([&] { b.configure({100.0}); },
              ::testing::ThrowsMessage<DeviceError>(
                  HasSubstr("speaks protocol 2, this rapid speaks 1: flash the firmware")));
  EXPECT_THAT(dev.received(), ::testing::Each(RW_HELLO));
}

TEST(UsbBackend, ASilentDeviceIsNoBench) {
  ScriptedDevice dev([](const Bytes&) { return std::vector<Bytes>{}; });
  UsbBackend b(dev.path(), quickOptions());
  EXPECT_THAT([&] { b.configure({100.0}); },
              ::testing::ThrowsMessage<DeviceError>(HasSubstr("no answer to HELLO within 0.6 s")));
  const auto listed = listUsbDevices("/nonexistent-dir", 0.2);
  EXPECT_TRUE(listed.empty());
}

TEST(UsbBackend, RefusesARateItsClockCannotMakeExactly) {
  ScriptedDevice dev(firmwareLike(kZeroAt2V5, RW_PROTOCOL_VERSION));
  UsbBackend b(dev.path(), quickOptions());
  EXPECT_THAT([&] { b.configure({300.0}); },
              ::testing::ThrowsMessage<DeviceError>(HasSubstr("cannot tick at exactly 300 Hz")));
  EXPECT_THAT([&] { b.configure({20.0}); },  // 100000 counts: beyond the 16-bit timer
              ::testing::ThrowsMessage<DeviceError>(HasSubstr("cannot tick at exactly 20 Hz")));
  b.configure({250.0});
  EXPECT_DOUBLE_EQ(b.capabilities().max_sample_rate_hz, 1000.0);
  EXPECT_TRUE(b.capabilities().hardware_paced);
}

TEST(UsbBackend, RefusesAnUnpoweredCurrentSensorAndStopsTheDevice) {
  ScriptedDevice dev(firmwareLike(64 * 300, RW_PROTOCOL_VERSION));  // 1.46 V
  UsbBackend b(dev.path(), quickOptions());
  b.configure({100.0});
  const std::vector<double> duties(10, 0.1);
  b.planDuties(duties);
  EXPECT_THAT([&] { b.start(); }, ::testing::ThrowsMessage<DeviceError>(HasSubstr(
                                      "current sensor reads 1.465 V with the bridge off")));
  b.stop();
  const auto types = dev.received();
  EXPECT_EQ(std::count(types.begin(), types.end(), RW_RUN), 0);     // never ran
  EXPECT_EQ(std::count(types.begin(), types.end(), RW_DUTIES), 0);  // nothing queued
  EXPECT_GE(std::count(types.begin(), types.end(), RW_STOP), 1);
}

TEST(UsbBackend, ANonexistentPortIsADeviceError) {
  UsbBackend b("/dev/ttyACM-none", quickOptions());
  EXPECT_THAT([&] { b.configure({100.0}); },
              ::testing::ThrowsMessage<DeviceError>(HasSubstr("/dev/ttyACM-none: cannot open")));
  EXPECT_NO_THROW(b.stop());
}

TEST(UsbBackend, OptionsAreChecked) {
  UsbBackendOptions o;
  o.trip_current_a = 6.0;
  EXPECT_THAT([&] { UsbBackend("x", o); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr(
                  "UsbBackendOptions.trip_current_a: expected a number in (0, 4.5], got 6")));
  o = UsbBackendOptions{};
  o.lookahead_ticks = 64;
  EXPECT_THROW(UsbBackend("x", o), std::invalid_argument);
}

TEST(UsbBenchFile, ShippedFileAndItsErrors) {
  const UsbBenchFile f = readUsbBenchFile(std::string(RAPID_SOURCE_DIR) +
                                          "/electrical/usb-bench/arduino-mega2560.json");
  EXPECT_DOUBLE_EQ(f.sensors.supply_gain, 3.0);
  EXPECT_DOUBLE_EQ(f.adc_reference_v, 5.0);
  EXPECT_EQ(f.sensors.encoder_cpr, 2500);
  EXPECT_DOUBLE_EQ(f.frame_timeout_s, 0.25);
  // A stall timeout of its own (a slow host or hub), and one too short to mean anything.
  std::string with_timeout = base::readFile(f.source);
  with_timeout.insert(with_timeout.find('{') + 1, R"("frame_timeout_s": 2, )");
  EXPECT_DOUBLE_EQ(parseUsbBenchFile(with_timeout, "b.json").frame_timeout_s, 2.0);
  EXPECT_THAT(
      [] {
        parseUsbBenchFile(R"({"schema": "rapid-usb-bench", "schema_version": 1,
                              "frame_timeout_s": 0.01, "sensors": {}})",
                          "b.json");
      },
      ::testing::ThrowsMessage<ChannelMapError>(
          HasSubstr("/frame_timeout_s: expected a number in [0.07, 10], got 0.01")));
  EXPECT_THAT(
      [] {
        parseUsbBenchFile(R"({"schema": "rapid-usb-bench", "schema_version": 1,
                              "adc_reference_v": 3.3, "sensors": {}})",
                          "b.json");
      },
      ::testing::ThrowsMessage<ChannelMapError>(
          HasSubstr("b.json:2:50: /adc_reference_v: expected a number in [4, 5.5], got 3.3")));
  EXPECT_THAT(
      [] {
        parseUsbBenchFile(R"({"schema": "rapid-usb-bench", "schema_version": 1, "sensor": {}})",
                          "b.json");
      },
      ::testing::ThrowsMessage<ChannelMapError>(
          HasSubstr("b.json:1:62: /sensor: expected a key among")));
}

}  // namespace
}  // namespace rapid::daq
