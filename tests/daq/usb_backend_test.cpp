// The USB backend against a scripted device on a pseudo-terminal: what it refuses before the
// motor can move. (The real firmware, and every fault during a run, is tests/hil/.)

#include "daq/backend_usb.h"

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <functional>
#include <thread>
#include <vector>

#include "electrical/firmware/wire.h"

namespace rapid::daq {
namespace {

using Bytes = std::vector<std::uint8_t>;
using ::testing::HasSubstr;

/// A device on a pty: every packet the host sends goes to `answer`, whose replies are framed
/// and sent back.
class ScriptedDevice {
 public:
  using Script = std::function<std::vector<Bytes>(const Bytes& packet)>;
  explicit ScriptedDevice(Script answer) : answer_(std::move(answer)) {
    master_ = posix_openpt(O_RDWR | O_NOCTTY);
    EXPECT_GE(master_, 0);
    grantpt(master_);
    unlockpt(master_);
    path_ = ptsname(master_);
    hold_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY);
    termios t{};
    tcgetattr(hold_, &t);
    cfmakeraw(&t);
    tcsetattr(hold_, TCSANOW, &t);
    thread_ = std::thread([this] { loop(); });
  }
  ~ScriptedDevice() {
    quit_ = true;
    thread_.join();
    ::close(hold_);
    ::close(master_);
  }
  ScriptedDevice(const ScriptedDevice&) = delete;
  ScriptedDevice& operator=(const ScriptedDevice&) = delete;
  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] std::vector<std::uint8_t> received() const {
    std::vector<std::uint8_t> types;
    for (const auto& p : received_) types.push_back(p.at(0));
    return types;
  }

 private:
  void loop() {
    usb::FrameReader reader;
    std::vector<usb::FrameReader::Frame> frames;
    while (!quit_) {
      pollfd p{master_, POLLIN, 0};
      if (::poll(&p, 1, 20) <= 0) continue;
      std::uint8_t buf[256];
      const ssize_t n = ::read(master_, buf, sizeof buf);
      if (n <= 0) continue;
      frames.clear();
      reader.feed(std::span<const std::uint8_t>(buf, static_cast<std::size_t>(n)), frames);
      for (const auto& f : frames) {
        if (f.status != usb::FrameReader::Status::kPacket) continue;
        received_.push_back(f.packet);
        for (const Bytes& reply : answer_(f.packet)) {
          const Bytes frame = usb::encodeFrame(reply);
          EXPECT_EQ(::write(master_, frame.data(), frame.size()),
                    static_cast<ssize_t>(frame.size()));
        }
      }
    }
  }

  Script answer_;
  int master_ = -1, hold_ = -1;
  std::string path_;
  std::atomic<bool> quit_{false};
  std::thread thread_;
  std::vector<Bytes> received_;
};

Bytes info(std::uint8_t seq, std::uint8_t protocol = RW_PROTOCOL_VERSION) {
  Bytes p(1 + RW_INFO_LEN, 0);
  p[0] = RW_INFO;
  std::uint8_t* q = p.data() + 1;
  q[RW_INFO_SEQ] = seq;
  q[RW_INFO_PROTOCOL] = protocol;
  q[RW_INFO_FW_MAJOR] = 1;
  q[RW_INFO_MCU] = RW_MCU_ATMEGA2560;
  rw_put_u16(q + RW_INFO_BOARD_ID, 0xFFFF);
  rw_put_u32(q + RW_INFO_F_CPU, 16'000'000);
  rw_put_u32(q + RW_INFO_TICK_CLOCK_HZ, 2'000'000);
  rw_put_u16(q + RW_INFO_MIN_PERIOD, 2000);
  rw_put_u16(q + RW_INFO_MAX_PERIOD, 65535);
  rw_put_u16(q + RW_INFO_ADC_REF_MV, 5000);
  q[RW_INFO_ADC_REF_KIND] = RW_ADC_REF_AVCC;
  q[RW_INFO_ADC_BITS] = 10;
  q[RW_INFO_OVERSAMPLE] = 16;
  rw_put_u32(q + RW_INFO_ADC_CLOCK_HZ, 125'000);
  rw_put_u16(q + RW_INFO_PWM_TOP, 499);
  q[RW_INFO_RING] = 64;
  rw_put_u16(q + RW_INFO_MAX_TRIP, 170);
  return p;
}

Bytes ack(const Bytes& command) {
  return Bytes{RW_ACK, command.at(1), command.at(0)};
}

/// A device that answers everything as the firmware would, with `zero_sum` as the current
/// sensor's reading (sum of 64 conversions) and `protocol` in its INFO.
ScriptedDevice::Script firmwareLike(std::uint16_t zero_sum, std::uint8_t protocol) {
  return [=](const Bytes& p) -> std::vector<Bytes> {
    switch (p.at(0)) {
      case RW_HELLO:
        return {info(p.at(1), protocol)};
      case RW_START: {
        Bytes a = ack(p);
        a.resize(1 + RW_ACK_START_LEN);
        rw_put_u16(&a[1 + RW_ACK_ZERO_SUM], zero_sum);
        a[1 + RW_ACK_ZERO_N] = 64;
        return {a};
      }
      case RW_CONFIG:
      case RW_RUN:
      case RW_STOP:
        return {ack(p)};
      default:
        return {};
    }
  };
}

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
