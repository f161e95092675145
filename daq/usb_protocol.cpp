#include "daq/usb_protocol.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "electrical/firmware/wire.h"

namespace rapid::daq::usb {

namespace {

std::string hex(unsigned v) {
  static constexpr char kDigits[] = "0123456789abcdef";
  return std::string("0x") + kDigits[(v >> 4) & 0xF] + kDigits[v & 0xF];
}

void requireLength(std::span<const std::uint8_t> payload, std::size_t expected, std::uint8_t type) {
  if (payload.size() != expected) {
    throw ProtocolError(std::string(packetTypeName(type)) + " packet with " +
                        std::to_string(payload.size()) + " payload bytes, expected " +
                        std::to_string(expected));
  }
}

std::vector<std::uint8_t> packet(std::uint8_t type, std::size_t payload_len) {
  std::vector<std::uint8_t> p(1 + payload_len, 0);
  p[0] = type;
  return p;
}

}  // namespace

int protocolVersion() {
  return RW_PROTOCOL_VERSION;
}

std::uint16_t crc16(std::span<const std::uint8_t> data) {
  return rw_crc16(data.data(), data.size());
}

std::vector<std::uint8_t> encodeFrame(std::span<const std::uint8_t> packet_bytes) {
  if (packet_bytes.empty() || packet_bytes.size() + 2 > RW_MAX_PACKET) {
    throw std::invalid_argument("encodeFrame: a packet of " + std::to_string(packet_bytes.size()) +
                                " bytes; expected 1 to " + std::to_string(RW_MAX_PACKET - 2));
  }
  std::vector<std::uint8_t> with_crc(packet_bytes.begin(), packet_bytes.end());
  with_crc.resize(packet_bytes.size() + 2);
  rw_put_u16(with_crc.data() + packet_bytes.size(), crc16(packet_bytes));
  std::vector<std::uint8_t> out(RW_MAX_ENCODED + 1);
  const std::size_t n = rw_cobs_encode(with_crc.data(), with_crc.size(), out.data());
  out[n] = 0;
  out.resize(n + 1);
  return out;
}

void FrameReader::reset() {
  encoded_.clear();
  overlong_ = false;
}

void FrameReader::feed(std::span<const std::uint8_t> bytes, std::vector<Frame>& out) {
  for (const std::uint8_t b : bytes) {
    if (b != 0) {
      if (encoded_.size() < RW_MAX_ENCODED) {
        encoded_.push_back(b);
      } else {
        overlong_ = true;
      }
      continue;
    }
    if (encoded_.empty() && !overlong_) continue;  // idle delimiters
    Frame f;
    std::uint8_t decoded[RW_MAX_PACKET];
    const std::size_t n =
        overlong_ ? 0 : rw_cobs_decode(encoded_.data(), encoded_.size(), decoded, sizeof decoded);
    if (n < 3) {
      f.status = Status::kBadFrame;
    } else if (rw_crc16(decoded, n - 2) != rw_get_u16(decoded + n - 2)) {
      f.status = Status::kBadCrc;
    } else {
      f.packet.assign(decoded, decoded + n - 2);
    }
    out.push_back(std::move(f));
    reset();
  }
}

std::string Info::firmwareVersion() const {
  return std::to_string(fw_major) + "." + std::to_string(fw_minor) + "." + std::to_string(fw_patch);
}

std::string Info::mcuName() const {
  return mcu == RW_MCU_ATMEGA2560 ? "ATmega2560" : "MCU " + std::to_string(mcu);
}

DeviceMessage parseDevicePacket(std::span<const std::uint8_t> p) {
  if (p.empty()) throw ProtocolError("an empty packet");
  const std::uint8_t type = p[0];
  const auto q = p.subspan(1);
  switch (type) {
    case RW_INFO: {
      requireLength(q, RW_INFO_LEN, type);
      Info i;
      i.seq = q[RW_INFO_SEQ];
      i.protocol = q[RW_INFO_PROTOCOL];
      i.fw_major = q[RW_INFO_FW_MAJOR];
      i.fw_minor = q[RW_INFO_FW_MINOR];
      i.fw_patch = q[RW_INFO_FW_PATCH];
      i.mcu = q[RW_INFO_MCU];
      i.board_id = rw_get_u16(&q[RW_INFO_BOARD_ID]);
      i.f_cpu_hz = rw_get_u32(&q[RW_INFO_F_CPU]);
      i.tick_clock_hz = rw_get_u32(&q[RW_INFO_TICK_CLOCK_HZ]);
      i.min_period = rw_get_u16(&q[RW_INFO_MIN_PERIOD]);
      i.max_period = rw_get_u16(&q[RW_INFO_MAX_PERIOD]);
      i.adc_ref_mv = rw_get_u16(&q[RW_INFO_ADC_REF_MV]);
      i.adc_ref_kind = q[RW_INFO_ADC_REF_KIND];
      i.adc_bits = q[RW_INFO_ADC_BITS];
      i.oversample = q[RW_INFO_OVERSAMPLE];
      i.adc_clock_hz = rw_get_u32(&q[RW_INFO_ADC_CLOCK_HZ]);
      i.pwm_top = rw_get_u16(&q[RW_INFO_PWM_TOP]);
      i.ring = q[RW_INFO_RING];
      i.max_trip = rw_get_u16(&q[RW_INFO_MAX_TRIP]);
      return i;
    }
    case RW_ACK: {
      if (q.size() != RW_ACK_LEN && q.size() != RW_ACK_START_LEN) {
        requireLength(q, RW_ACK_LEN, type);
      }
      Ack a;
      a.seq = q[RW_ACK_SEQ];
      a.type = q[RW_ACK_TYPE];
      if (a.type == RW_START) {
        requireLength(q, RW_ACK_START_LEN, type);
        a.zero_sum = rw_get_u16(&q[RW_ACK_ZERO_SUM]);
        a.zero_n = q[RW_ACK_ZERO_N];
      }
      return a;
    }
    case RW_ERROR: {
      requireLength(q, RW_ERROR_LEN, type);
      return ErrorReply{q[RW_ERROR_SEQ], q[RW_ERROR_CODE], rw_get_u16(&q[RW_ERROR_DETAIL])};
    }
    case RW_TICK: {
      requireLength(q, RW_TICK_LEN, type);
      Tick t;
      t.run_id = rw_get_u16(&q[RW_TICK_RUN_ID]);
      t.tick = rw_get_u32(&q[RW_TICK_TICK]);
      t.encoder = static_cast<std::int32_t>(rw_get_u32(&q[RW_TICK_ENCODER]));
      t.current_sum = rw_get_u16(&q[RW_TICK_CURRENT]);
      t.supply_sum = rw_get_u16(&q[RW_TICK_SUPPLY]);
      t.samples = q[RW_TICK_SAMPLES];
      t.level = q[RW_TICK_LEVEL];
      t.latency = q[RW_TICK_LATENCY];
      t.rx_errors = q[RW_TICK_RX_ERRORS];
      t.enc_errors = q[RW_TICK_ENC_ERRORS];
      t.flags = q[RW_TICK_FLAGS];
      return t;
    }
    case RW_STOPPED: {
      requireLength(q, RW_STOPPED_LEN, type);
      return Stopped{rw_get_u16(&q[RW_STOPPED_RUN_ID]), rw_get_u32(&q[RW_STOPPED_TICK]),
                     q[RW_STOPPED_REASON], rw_get_u16(&q[RW_STOPPED_DETAIL])};
    }
    case RW_BOOT: {
      requireLength(q, RW_BOOT_LEN, type);
      return Boot{q[RW_BOOT_PROTOCOL], q[RW_BOOT_CAUSE]};
    }
    default:
      throw ProtocolError("unknown packet type " + hex(type) + " from the device");
  }
}

std::vector<std::uint8_t> helloPacket(std::uint8_t seq) {
  auto p = packet(RW_HELLO, RW_HELLO_LEN);
  p[1 + RW_HELLO_SEQ] = seq;
  p[1 + RW_HELLO_VERSION] = RW_PROTOCOL_VERSION;
  return p;
}

std::vector<std::uint8_t> configPacket(std::uint8_t seq, std::uint16_t period, bool immediate,
                                       std::uint8_t late_ticks, std::uint16_t watchdog_ms,
                                       std::uint16_t trip_counts) {
  auto p = packet(RW_CONFIG, RW_CONFIG_LEN);
  p[1 + RW_CONFIG_SEQ] = seq;
  rw_put_u16(&p[1 + RW_CONFIG_PERIOD], period);
  p[1 + RW_CONFIG_MODE] = immediate ? RW_MODE_IMMEDIATE : RW_MODE_LOOKAHEAD;
  rw_put_u16(&p[1 + RW_CONFIG_WATCHDOG_MS], watchdog_ms);
  rw_put_u16(&p[1 + RW_CONFIG_TRIP], trip_counts);
  p[1 + RW_CONFIG_LATE] = late_ticks;
  return p;
}

std::vector<std::uint8_t> startPacket(std::uint8_t seq, std::uint16_t run_id) {
  auto p = packet(RW_START, RW_START_LEN);
  p[1 + RW_START_SEQ] = seq;
  rw_put_u16(&p[1 + RW_START_RUN_ID], run_id);
  return p;
}

std::vector<std::uint8_t> runPacket(std::uint8_t seq, std::uint16_t run_id) {
  auto p = startPacket(seq, run_id);
  p[0] = RW_RUN;
  return p;
}

std::vector<std::uint8_t> dutiesPacket(std::uint8_t seq, std::uint16_t run_id,
                                       std::uint32_t first_tick,
                                       std::span<const std::int16_t> duties) {
  if (duties.size() > RW_MAX_DUTIES) {
    throw std::invalid_argument("dutiesPacket: " + std::to_string(duties.size()) +
                                " duties, at most " + std::to_string(RW_MAX_DUTIES));
  }
  auto p = packet(RW_DUTIES, RW_DUTIES_DATA + 2 * duties.size());
  p[1 + RW_DUTIES_SEQ] = seq;
  rw_put_u16(&p[1 + RW_DUTIES_RUN_ID], run_id);
  rw_put_u32(&p[1 + RW_DUTIES_FIRST], first_tick);
  p[1 + RW_DUTIES_N] = static_cast<std::uint8_t>(duties.size());
  for (std::size_t i = 0; i < duties.size(); ++i) {
    rw_put_u16(&p[1 + RW_DUTIES_DATA + 2 * i], static_cast<std::uint16_t>(duties[i]));
  }
  return p;
}

std::vector<std::uint8_t> stopPacket(std::uint8_t seq) {
  auto p = packet(RW_STOP, RW_STOP_LEN);
  p[1 + RW_STOP_SEQ] = seq;
  return p;
}

std::int16_t dutyToWire(double duty) {
  if (!std::isfinite(duty) || std::abs(duty) > 1.0) {
    throw std::invalid_argument("duty " + std::to_string(duty) + ": expected [-1, 1]");
  }
  return static_cast<std::int16_t>(std::lround(duty * RW_DUTY_FULL));
}

double appliedDuty(std::int16_t wire, std::uint16_t pwm_top) {
  const std::uint32_t magnitude = static_cast<std::uint32_t>(std::abs(wire));
  const std::uint32_t steps_n = pwm_top + 1U;
  const std::uint32_t steps = (magnitude * steps_n + RW_DUTY_FULL / 2) / RW_DUTY_FULL;
  const double d = static_cast<double>(steps) / static_cast<double>(steps_n);
  return wire < 0 ? -d : d;
}

std::string stopReasonText(std::uint8_t reason, std::uint16_t detail) {
  switch (reason) {
    case RW_STOP_HOST:
      return "stopped by the host";
    case RW_STOP_UNDERRUN:
      return "duties ran out (underrun: no duty for tick " + std::to_string(detail) +
             " mod 65536 when it came)";
    case RW_STOP_HOST_SILENT:
      return "host silent: no valid packet for " + std::to_string(detail) + " ms";
    case RW_STOP_OVERCURRENT:
      return "over-current trip in the firmware (" + std::to_string(detail) +
             " ADC counts from the zero)";
    case RW_STOP_TX_OVERFLOW:
      return "the device could not send its frames in time (" + std::to_string(detail) +
             " ticks queued)";
    default:
      return "stop reason " + std::to_string(reason) + " (detail " + std::to_string(detail) + ")";
  }
}

std::string errorCodeText(std::uint8_t code, std::uint16_t detail) {
  const std::string d = std::to_string(detail);
  switch (code) {
    case RW_ERR_CRC:
      return "a packet with a bad CRC (" + d + " so far)";
    case RW_ERR_LENGTH:
      return "a packet of the wrong length (" + d + ")";
    case RW_ERR_TYPE:
      return "an unknown packet type (" + hex(detail) + ")";
    case RW_ERR_STATE:
      return "a command not valid in the device's state (" + d + ")";
    case RW_ERR_VALUE:
      return "a field out of range (payload offset " + d + ")";
    case RW_ERR_VERSION:
      return "a protocol version the firmware does not speak (it speaks " + d + ")";
    case RW_ERR_RUN_ID:
      return "a packet for another run (the device's run is " + d + ")";
    case RW_ERR_DUTY_GAP:
      return "duties after a gap (the queue ends at tick " + d + " mod 65536)";
    case RW_ERR_OVERFLOW:
      return "its receive buffer overflowed (" + d + " bytes dropped so far)";
    default:
      return "error " + std::to_string(code) + " (detail " + d + ")";
  }
}

std::string resetCauseText(std::uint8_t cause) {
  std::string s;
  const auto add = [&s](const char* what) { s += (s.empty() ? "" : ", ") + std::string(what); };
  if ((cause & RW_RESET_POWER_ON) != 0) add("power-on");
  if ((cause & RW_RESET_EXTERNAL) != 0) add("external reset");
  if ((cause & RW_RESET_BROWN_OUT) != 0) add("brown-out");
  if ((cause & RW_RESET_WATCHDOG) != 0) add("watchdog");
  if ((cause & RW_RESET_JTAG) != 0) add("JTAG");
  return s.empty() ? "unknown cause" : s;
}

std::string_view packetTypeName(std::uint8_t type) {
  switch (type) {
    case RW_HELLO:
      return "HELLO";
    case RW_CONFIG:
      return "CONFIG";
    case RW_START:
      return "START";
    case RW_RUN:
      return "RUN";
    case RW_DUTIES:
      return "DUTIES";
    case RW_STOP:
      return "STOP";
    case RW_INFO:
      return "INFO";
    case RW_ACK:
      return "ACK";
    case RW_ERROR:
      return "ERROR";
    case RW_TICK:
      return "TICK";
    case RW_STOPPED:
      return "STOPPED";
    case RW_BOOT:
      return "BOOT";
    default:
      return "unknown";
  }
}

}  // namespace rapid::daq::usb
