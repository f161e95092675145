#pragma once
// A scripted USB bench on a pseudo-terminal: every packet the host sends goes to a script whose
// replies are framed and sent back. For what the backend must refuse before a run (another
// protocol version, an unpowered sensor, ...); the real firmware is tests/hil/.

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "daq/usb_protocol.h"
#include "electrical/firmware/wire.h"

namespace rapid::daq::testing {

using Bytes = std::vector<std::uint8_t>;

/// A device on a pty: every packet the host sends goes to `answer`, whose replies are framed
/// and sent back.
class ScriptedDevice {
 public:
  using Script = std::function<std::vector<Bytes>(const Bytes& packet)>;
  explicit ScriptedDevice(Script answer) : answer_(std::move(answer)) {
    master_ = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);  // not into a child `rapid`
    EXPECT_GE(master_, 0);
    grantpt(master_);
    unlockpt(master_);
    path_ = ptsname(master_);
    hold_ = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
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
    const std::lock_guard lock(mutex_);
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
        {
          const std::lock_guard lock(mutex_);
          received_.push_back(f.packet);
        }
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
  mutable std::mutex mutex_;
  std::vector<Bytes> received_;
};

inline Bytes info(std::uint8_t seq, std::uint8_t protocol = RW_PROTOCOL_VERSION) {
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

inline Bytes ack(const Bytes& command) {
  return Bytes{RW_ACK, command.at(1), command.at(0)};
}

/// A device that answers everything as the firmware would, with `zero_sum` as the current
/// sensor's reading (sum of 64 conversions) and `protocol` in its INFO.
inline ScriptedDevice::Script firmwareLike(std::uint16_t zero_sum, std::uint8_t protocol) {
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

}  // namespace rapid::daq::testing
