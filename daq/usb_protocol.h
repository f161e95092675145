#pragma once
// The USB bench protocol on the host side (electrical/firmware/PROTOCOL.md): pure functions and a
// stream splitter, no I/O. The byte layout is electrical/firmware/wire.h, which the firmware
// compiles too, so host and device share one definition of every field.
//
//   bytes from the port ─ FrameReader ─ packet (type, payload) ─ parseDevicePacket ─ DeviceMessage
//   HostCommand builders (hello, config, ...) ─ encodeFrame ─ bytes to the port

#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace rapid::daq::usb {

/// A packet the host cannot read: wrong length for its type, an unknown type. The message
/// names the type and what was expected.
class ProtocolError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The protocol version this host speaks (wire.h's RW_PROTOCOL_VERSION).
int protocolVersion();

/// CRC-16/CCITT-FALSE over `data` (the wire's packet check).
std::uint16_t crc16(std::span<const std::uint8_t> data);

/// `packet` (type + payload) with its CRC appended, COBS-encoded, then the 0x00 delimiter.
/// @throws std::invalid_argument if the packet is empty or longer than the wire allows.
std::vector<std::uint8_t> encodeFrame(std::span<const std::uint8_t> packet);

/// Splits a byte stream at 0x00 delimiters; each frame between two is COBS-decoded and its CRC
/// checked. Bytes may arrive in any pieces. A frame longer than the wire allows is dropped up to
/// the next delimiter and reported as bad.
class FrameReader {
 public:
  enum class Status { kPacket, kBadCrc, kBadFrame };
  struct Frame {
    Status status = Status::kPacket;
    std::vector<std::uint8_t> packet;  ///< type + payload, CRC removed (kPacket only)
  };
  /// Consumes `bytes`, appending every frame that ended in them to `out`.
  void feed(std::span<const std::uint8_t> bytes, std::vector<Frame>& out);
  /// Drops a partial frame (after the port was reopened).
  void reset();

 private:
  std::vector<std::uint8_t> encoded_;
  bool overlong_ = false;
};

// Device → host messages (PROTOCOL.md, "Device to host").
struct Info {
  std::uint8_t seq = 0;
  int protocol = 0;
  int fw_major = 0, fw_minor = 0, fw_patch = 0;
  int mcu = 0;                 ///< 1 = ATmega2560
  std::uint16_t board_id = 0;  ///< from the board's EEPROM; 0xFFFF = never set
  std::uint32_t f_cpu_hz = 0;
  std::uint32_t tick_clock_hz = 0;  ///< the tick period is counted in these
  std::uint16_t min_period = 0, max_period = 0;
  std::uint16_t adc_ref_mv = 0;
  int adc_ref_kind = 0;  ///< 1 = AVCC
  int adc_bits = 0;
  int oversample = 0;  ///< conversions per channel in one TICK's sums
  std::uint32_t adc_clock_hz = 0;
  std::uint16_t pwm_top = 0;  ///< duty steps = pwm_top + 1
  int ring = 0;               ///< duties the device can queue
  std::uint16_t max_trip = 0;
  [[nodiscard]] std::string firmwareVersion() const;  ///< e.g. "1.0.1"
  [[nodiscard]] std::string mcuName() const;
};
struct Ack {
  std::uint8_t seq = 0;
  std::uint8_t type = 0;
  std::uint16_t zero_sum = 0;  ///< START only
  std::uint8_t zero_n = 0;     ///< START only
};
struct ErrorReply {
  std::uint8_t seq = 0;
  std::uint8_t code = 0;
  std::uint16_t detail = 0;
};
struct Tick {
  std::uint16_t run_id = 0;
  std::uint32_t tick = 0;
  std::int32_t encoder = 0;
  std::uint16_t current_sum = 0, supply_sum = 0;
  std::uint8_t samples = 0;
  std::uint8_t level = 0;
  std::uint8_t latency = 0;  ///< 0.5 us units
  std::uint8_t rx_errors = 0, enc_errors = 0;
  std::uint8_t flags = 0;
};
struct Stopped {
  std::uint16_t run_id = 0;
  std::uint32_t tick = 0;
  std::uint8_t reason = 0;
  std::uint16_t detail = 0;
};
struct Boot {
  int protocol = 0;
  std::uint8_t cause = 0;
};
using DeviceMessage = std::variant<Info, Ack, ErrorReply, Tick, Stopped, Boot>;

/// @throws ProtocolError for an unknown type or a payload of the wrong length.
DeviceMessage parseDevicePacket(std::span<const std::uint8_t> packet);

// Host → device packets (type + payload, ready for encodeFrame).
std::vector<std::uint8_t> helloPacket(std::uint8_t seq);
/// `late_ticks`: immediate mode, how many ticks a duty may come after its own (1 = before the
/// next tick).
std::vector<std::uint8_t> configPacket(std::uint8_t seq, std::uint16_t period, bool immediate,
                                       std::uint8_t late_ticks, std::uint16_t watchdog_ms,
                                       std::uint16_t trip_counts);
std::vector<std::uint8_t> startPacket(std::uint8_t seq, std::uint16_t run_id);
std::vector<std::uint8_t> runPacket(std::uint8_t seq, std::uint16_t run_id);
/// duty[i] for tick first_tick + i; at most 16. @throws std::invalid_argument beyond that.
std::vector<std::uint8_t> dutiesPacket(std::uint8_t seq, std::uint16_t run_id,
                                       std::uint32_t first_tick,
                                       std::span<const std::int16_t> duties);
std::vector<std::uint8_t> stopPacket(std::uint8_t seq);

/// duty in [-1, 1] → the wire's int16 (round(duty · 32767)). @throws std::invalid_argument.
std::int16_t dutyToWire(double duty);
/// The duty the firmware applies for a wire duty: round(|d|·(pwm_top+1)/32767) steps of
/// 1/(pwm_top+1), with its sign (the same integer arithmetic as the firmware).
double appliedDuty(std::int16_t wire, std::uint16_t pwm_top);

std::string stopReasonText(std::uint8_t reason, std::uint16_t detail);
std::string errorCodeText(std::uint8_t code, std::uint16_t detail);
std::string resetCauseText(std::uint8_t cause);
std::string_view packetTypeName(std::uint8_t type);

}  // namespace rapid::daq::usb
