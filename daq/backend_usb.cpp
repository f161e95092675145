#include "daq/backend_usb.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <regex>
#include <utility>

#include "base/check.h"
#include "base/format.h"
#include "base/numeric.h"
#include "daq/serial_port.h"
#include "electrical/firmware/wire.h"

namespace rapid::daq {

namespace {

constexpr double kAdcCodes = 1024.0;  // the AVR's ADC: code = V_in · 1024 / V_ref

/// Reads frames from `port` into `reader`/`frames` until one parses, or `timeout_s` passes.
/// Frames that fail their CRC are counted in `bad`.
std::optional<usb::DeviceMessage> nextMessage(SerialPort& port, usb::FrameReader& reader,
                                              std::vector<usb::FrameReader::Frame>& frames,
                                              std::size_t& next, std::size_t& bad,
                                              double timeout_s) {
  const double give_up = base::monotonicS() + timeout_s;
  for (;;) {
    while (next < frames.size()) {
      const auto& f = frames[next++];
      if (f.status != usb::FrameReader::Status::kPacket) {
        ++bad;
        continue;
      }
      try {
        return usb::parseDevicePacket(f.packet);
      } catch (const usb::ProtocolError& e) {
        throw DeviceError(port.path() + ": " + e.what() +
                          " (is this the firmware of this rapid version?)");
      }
    }
    frames.clear();
    next = 0;
    const double left = give_up - base::monotonicS();
    if (left <= 0.0) return std::nullopt;
    std::uint8_t buf[512];
    const std::size_t n = port.read(buf, left);
    reader.feed(std::span<const std::uint8_t>(buf, n), frames);
  }
}

/// HELLO until INFO: the first HELLO after a BOOT frame or 0.3 s of quiet (a freshly opened
/// Arduino sits in its bootloader for 1-2 s and must not be fed frames meanwhile), then again
/// every 0.25 s. nullopt if nothing answered within `timeout_s`.
std::optional<usb::Info> askHello(SerialPort& port, usb::FrameReader& reader,
                                  std::vector<usb::FrameReader::Frame>& frames, std::size_t& next,
                                  std::uint8_t& seq, double timeout_s) {
  std::size_t bad = 0;
  const double give_up = base::monotonicS() + timeout_s;
  double next_hello = base::monotonicS() + 0.3;
  for (;;) {
    const double now = base::monotonicS();
    if (now >= give_up) return std::nullopt;
    if (now >= next_hello) {
      seq = static_cast<std::uint8_t>(seq == 255 ? 1 : seq + 1);
      port.write(usb::encodeFrame(usb::helloPacket(seq)));
      next_hello = now + 0.25;
    }
    const auto m = nextMessage(port, reader, frames, next, bad,
                               std::min(next_hello, give_up) - base::monotonicS());
    if (!m) continue;
    if (const auto* info = std::get_if<usb::Info>(&*m)) return *info;
    if (std::holds_alternative<usb::Boot>(*m)) next_hello = base::monotonicS();
  }
}

std::uint8_t nextSeq(std::uint8_t& seq) {
  seq = static_cast<std::uint8_t>(seq == 255 ? 1 : seq + 1);  // 0 means "unknown" in ERROR
  return seq;
}

}  // namespace

void UsbBackendOptions::validate() const {
  using base::Range;
  base::require("UsbBackendOptions.lookahead_ticks", lookahead_ticks, Range::closed(1, 63));
  base::require("UsbBackendOptions.watchdog_s", watchdog_s, Range::closed(0.02, 5.0));
  // The ACS712-05B reads up to 5 A; 4.5 A is the firmware's own ceiling.
  base::require("UsbBackendOptions.trip_current_a", trip_current_a, Range::leftOpen(0.0, 4.5));
  base::require("UsbBackendOptions.handshake_timeout_s", handshake_timeout_s, Range::positive());
  base::require("UsbBackendOptions.max_lost_in_a_row", max_lost_in_a_row, Range::atLeast(1));
  base::require("UsbBackendOptions.immediate_late_ticks", immediate_late_ticks,
                Range::closed(1, 255));
}

UsbBackend::UsbBackend(std::string device, UsbBackendOptions options)
    : device_(std::move(device)), o_(std::move(options)) {
  o_.validate();
}

UsbBackend::~UsbBackend() {
  try {
    stop();
  } catch (...) {
    // Destructors must not throw; the firmware's watchdog stops the motor anyway.
  }
}

DeviceCapabilities UsbBackend::capabilities() const {
  DeviceCapabilities c;
  c.backend = "usb";
  c.device = device_;
  c.description = info_ ? "rapid USB bench firmware " + info_->firmwareVersion() + " on " +
                              info_->mcuName() + ", paced by the device's timer"
                        : "rapid USB bench (not opened)";
  c.needs_wall_clock = true;
  c.hardware_paced = true;  // the device's timer, always
  // Its queue (planned runs) or its late-duty limit (closed loop) stops the motor when the host
  // falls behind; the session need not judge the host's lateness.
  c.device_guards_lateness = true;
  c.feeds_ahead = true;  // a planned run's queue is topped up ahead of the ticks
  c.max_sample_rate_hz = info_ && info_->min_period > 0
                             ? static_cast<double>(info_->tick_clock_hz) / info_->min_period
                             : 1000.0;
  c.encoder_cpr = o_.bench.sensors.encoder_cpr;
  if (info_) c.duty_steps = info_->pwm_top + 1;
  return c;
}

void UsbBackend::send(const std::vector<std::uint8_t>& packet) {
  port_->write(usb::encodeFrame(packet));
}

std::optional<usb::DeviceMessage> UsbBackend::receive(double timeout_s) {
  auto m = nextMessage(*port_, reader_, frames_, next_frame_, pending_bad_, timeout_s);
  if (m) ++stats_.frames;
  return m;
}

usb::Ack UsbBackend::command(std::vector<std::uint8_t> packet, const char* what, double timeout_s) {
  const std::uint8_t seq = packet.at(1);
  const std::uint8_t type = packet.at(0);
  send(packet);
  const double give_up = base::monotonicS() + timeout_s;
  for (;;) {
    const auto m = receive(give_up - base::monotonicS());
    if (!m) {
      throw DeviceError(device_ + ": no answer to " + what + " within " +
                        base::shortestDecimal(timeout_s) + " s");
    }
    if (const auto* a = std::get_if<usb::Ack>(&*m); a && a->seq == seq && a->type == type) {
      return *a;
    }
    if (const auto* e = std::get_if<usb::ErrorReply>(&*m); e && e->seq == seq) {
      throw DeviceError(device_ + ": the device refused " + what + ": " +
                        usb::errorCodeText(e->code, e->detail));
    }
    if (const auto* b = std::get_if<usb::Boot>(&*m)) {
      throw DeviceError(device_ + ": the device was reset (" + usb::resetCauseText(b->cause) +
                        ") while it was being set up");
    }
  }
}

void UsbBackend::handshake() {
  info_ = askHello(*port_, reader_, frames_, next_frame_, seq_, o_.handshake_timeout_s);
  if (!info_) {
    throw DeviceError(device_ + ": no answer to HELLO within " +
                      base::shortestDecimal(o_.handshake_timeout_s) +
                      " s: is the rapid USB bench firmware flashed (electrical/firmware: make "
                      "flash) and nothing else using the port?");
  }
  if (info_->protocol != RW_PROTOCOL_VERSION) {
    throw DeviceError(device_ + ": the firmware (" + info_->firmwareVersion() +
                      ") speaks protocol " + std::to_string(info_->protocol) +
                      ", this rapid speaks " + std::to_string(RW_PROTOCOL_VERSION) +
                      ": flash the firmware that comes with it (electrical/firmware: make flash)");
  }
  if (info_->adc_bits != 10 || info_->oversample < 1 || info_->tick_clock_hz == 0) {
    throw DeviceError(device_ + ": the firmware reports an ADC of " +
                      std::to_string(info_->adc_bits) + " bits, " +
                      std::to_string(info_->oversample) + " samples per tick and a tick clock of " +
                      std::to_string(info_->tick_clock_hz) +
                      " Hz: not a USB bench this rapid "
                      "can read");
  }
  if (o_.lookahead_ticks >= static_cast<std::size_t>(info_->ring)) {
    throw DeviceError(device_ + ": the device queues " + std::to_string(info_->ring) +
                      " duties, fewer than the lookahead of " + std::to_string(o_.lookahead_ticks) +
                      " ticks");
  }
}

void UsbBackend::configure(const AcquisitionConfig& config) {
  stop();
  port_ = std::make_unique<SerialPort>(device_, o_.baud);
  port_->discardInput();
  reader_.reset();
  frames_.clear();
  next_frame_ = 0;
  planned_ = false;
  plan_.clear();
  plan_duties_.clear();
  try {
    handshake();
    const double counts = static_cast<double>(info_->tick_clock_hz) / config.sample_rate_hz;
    const double rounded = std::round(counts);
    if (!std::isfinite(counts) || std::abs(counts - rounded) > 1e-9 * counts ||
        rounded < info_->min_period || rounded > info_->max_period) {
      throw DeviceError(device_ + ": the device's tick clock (" +
                        std::to_string(info_->tick_clock_hz) + " Hz, periods of " +
                        std::to_string(info_->min_period) + " to " +
                        std::to_string(info_->max_period) + " counts) cannot tick at exactly " +
                        base::shortestDecimal(config.sample_rate_hz) + " Hz");
    }
    period_ = static_cast<std::uint16_t>(rounded);
    sample_rate_hz_ = config.sample_rate_hz;
  } catch (...) {
    port_.reset();
    throw;
  }
}

void UsbBackend::planDuties(std::span<const double> duties) {
  plan_duties_.assign(duties.begin(), duties.end());
  plan_.clear();
  plan_.reserve(duties.size());
  for (const double d : duties) {
    try {
      plan_.push_back(usb::dutyToWire(d));
    } catch (const std::invalid_argument& e) {
      throw DeviceError(device_ + ": planned " + e.what());
    }
  }
  planned_ = true;
}

void UsbBackend::start() {
  if (!port_ || !info_) throw DeviceError(device_ + ": start() before configure()");
  const double lsb_v = o_.bench.adc_reference_v / kAdcCodes;
  const auto trip =
      static_cast<long>(std::ceil(o_.trip_current_a * o_.bench.sensors.current_v_per_a / lsb_v));
  if (trip > info_->max_trip) {
    throw DeviceError(device_ + ": a trip at " + base::shortestDecimal(o_.trip_current_a) +
                      " A is " + std::to_string(trip) + " ADC counts, beyond the firmware's " +
                      std::to_string(info_->max_trip));
  }
  const auto watchdog_ms = static_cast<std::uint16_t>(std::lround(o_.watchdog_s * 1e3));
  command(usb::configPacket(nextSeq(seq_), period_, !planned_,
                            static_cast<std::uint8_t>(o_.immediate_late_ticks), watchdog_ms,
                            static_cast<std::uint16_t>(trip)),
          "CONFIG");
  run_id_ =
      static_cast<std::uint16_t>(run_id_ + 1 + (static_cast<unsigned>(base::monotonicS()) & 0xFF));
  const usb::Ack zero = command(usb::startPacket(nextSeq(seq_), run_id_), "START", 1.0);
  if (zero.zero_n == 0) throw DeviceError(device_ + ": START answered without a zero reading");
  current_zero_v_ = static_cast<double>(zero.zero_sum) / zero.zero_n * lsb_v;
  const SensorConstants& s = o_.bench.sensors;
  if (std::abs(current_zero_v_ - s.current_zero_v) > s.max_zero_offset_v) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "current sensor reads %.3f V with the bridge off, expected %.3f ± %.3f V",
                  current_zero_v_, s.current_zero_v, s.max_zero_offset_v);
    try {
      command(usb::stopPacket(nextSeq(seq_)), "STOP");
    } catch (const DeviceError&) {
      // The bridge never came on; the refusal below is what matters.
    }
    throw DeviceError(device_ + ": " + buf + ": is the ACS712 powered and wired to A0?");
  }
  stats_ = UsbLinkStats{};
  next_tick_ = 0;
  stashed_.reset();
  lost_in_a_row_ = 0;
  pending_bad_ = 0;
  last_raw_counts_ = 0;
  counts_ = 0;
  last_rx_errors_ = last_enc_errors_ = 0;
  if (planned_) topUp(0);
  command(usb::runPacket(nextSeq(seq_), run_id_), "RUN");
  running_ = true;
}

void UsbBackend::topUp(std::uint32_t device_end) {
  const std::size_t target = std::min<std::size_t>(next_tick_ + o_.lookahead_ticks, plan_.size());
  std::size_t first = device_end;
  bool sent = false;
  while (first < target) {
    const std::size_t n = std::min<std::size_t>(RW_MAX_DUTIES, target - first);
    send(usb::dutiesPacket(nextSeq(seq_), run_id_, static_cast<std::uint32_t>(first),
                           std::span<const std::int16_t>(plan_.data() + first, n)));
    first += n;
    sent = true;
  }
  // Nothing left to queue: an empty DUTIES keeps the firmware's host-silence watchdog fed.
  if (!sent) send(usb::dutiesPacket(nextSeq(seq_), run_id_, device_end, {}));
}

void UsbBackend::deviceStopped(const usb::Stopped& s) const {
  throw DeviceError(device_ + ": the device stopped the motor at tick " + std::to_string(s.tick) +
                    ": " + usb::stopReasonText(s.reason, s.detail));
}

Sample UsbBackend::read() {
  if (!running_) throw DeviceError(device_ + ": read() before start()");
  for (;;) {
    if (stashed_ && stashed_->tick > next_tick_) {
      // Frames for the ticks before this one never arrived intact: one gap row per tick.
      const std::uint32_t lost = next_tick_++;
      ++stats_.lost_ticks;
      if (++lost_in_a_row_ > o_.max_lost_in_a_row) {
        throw DeviceError(device_ + ": " + std::to_string(lost_in_a_row_) +
                          " frames in a row lost (bad CRC or framing): the link is failing");
      }
      throw SampleLost(device_ + ": the frame of tick " + std::to_string(lost) +
                       " was lost (bad CRC)");
    }
    std::optional<usb::Tick> tick;
    if (stashed_) {
      tick = stashed_;
      stashed_.reset();
    } else {
      const auto m = receive(o_.bench.frame_timeout_s);
      if (!m) {
        throw DeviceError(device_ + ": no frame from the device for " +
                          base::shortestDecimal(o_.bench.frame_timeout_s) + " s after tick " +
                          (next_tick_ == 0 ? std::string("RUN") : std::to_string(next_tick_ - 1)) +
                          ": the stream stalled");
      }
      if (const auto* s = std::get_if<usb::Stopped>(&*m)) deviceStopped(*s);
      if (const auto* b = std::get_if<usb::Boot>(&*m)) {
        throw DeviceError(device_ + ": the device was reset during the run (" +
                          usb::resetCauseText(b->cause) + "), after tick " +
                          std::to_string(next_tick_) + " of its sequence");
      }
      if (const auto* t = std::get_if<usb::Tick>(&*m)) tick = *t;
      if (!tick) continue;  // ERROR reports (e.g. a DUTIES gap it asks us to fill) and others
    }
    if (tick->run_id != run_id_) {
      throw DeviceError(device_ + ": a frame of run " + std::to_string(tick->run_id) +
                        ", not of this run (" + std::to_string(run_id_) + ")");
    }
    if (tick->tick < next_tick_) {
      throw DeviceError(
          device_ + ": tick " + std::to_string(tick->tick) + " after tick " +
          std::to_string(next_tick_ - 1) +
          (tick->tick == 0 ? ": the device restarted its sequence (a reset)" : ": out of order"));
    }
    if (tick->tick > next_tick_) {
      stashed_ = tick;
      continue;
    }
    lost_in_a_row_ = 0;
    ++next_tick_;
    stats_.bad_frames = pending_bad_;
    stats_.device_rx_errors += static_cast<std::uint8_t>(tick->rx_errors - last_rx_errors_);
    stats_.encoder_errors += static_cast<std::uint8_t>(tick->enc_errors - last_enc_errors_);
    last_rx_errors_ = tick->rx_errors;
    last_enc_errors_ = tick->enc_errors;
    stats_.max_tick_latency_us = std::max(stats_.max_tick_latency_us, tick->latency / 2);
    if ((tick->flags & RW_TICKF_HELD) != 0) ++stats_.held_ticks;
    if (planned_) {
      const std::size_t device_end = tick->tick + 1U + tick->level;
      if (device_end < plan_.size()) {  // the queue's tail end of the plan is not a margin
        stats_.min_level =
            stats_.min_level < 0 ? tick->level : std::min<int>(stats_.min_level, tick->level);
      }
      topUp(static_cast<std::uint32_t>(device_end));
    }
    return toSample(*tick);
  }
}

Sample UsbBackend::toSample(const usb::Tick& t) {
  if (t.samples == 0)
    throw DeviceError(device_ + ": tick " + std::to_string(t.tick) + " has no ADC samples");
  const std::uint32_t full = static_cast<std::uint32_t>(t.samples) * 1023U;
  if (t.current_sum == 0 || t.current_sum >= full || t.supply_sum >= full) {
    throw DeviceError(device_ + ": analog input saturated at tick " + std::to_string(t.tick) +
                      " (current sum " + std::to_string(t.current_sum) + ", supply sum " +
                      std::to_string(t.supply_sum) + " of " + std::to_string(t.samples) +
                      " conversions)");
  }
  const SensorConstants& s = o_.bench.sensors;
  const double lsb_v = o_.bench.adc_reference_v / kAdcCodes;
  Sample out;
  // The device's clock: tick k is k periods after tick 0 (integer counts, one rounding).
  out.time_s = static_cast<double>(static_cast<std::uint64_t>(t.tick) * period_) /
               static_cast<double>(info_->tick_clock_hz);
  const double current_v = static_cast<double>(t.current_sum) / t.samples * lsb_v;
  out.current_a = s.current_sign * (current_v - current_zero_v_) / s.current_v_per_a;
  out.supply_v = s.supply_gain * static_cast<double>(t.supply_sum) / t.samples * lsb_v;
  // The firmware's 32-bit count, unwrapped (a tick moves far fewer than 2^31 counts).
  const auto step = static_cast<std::int32_t>(static_cast<std::uint32_t>(t.encoder) -
                                              static_cast<std::uint32_t>(last_raw_counts_));
  last_raw_counts_ = t.encoder;
  counts_ += s.encoder_sign * static_cast<std::int64_t>(step);
  out.encoder_counts = counts_;
  return out;
}

void UsbBackend::write(double duty) {
  if (!running_) throw DeviceError(device_ + ": write() before start()");
  if (next_tick_ == 0) throw DeviceError(device_ + ": write() before the first read()");
  const std::uint32_t k = next_tick_ - 1;
  if (planned_) {
    if (k >= plan_duties_.size() || plan_duties_[k] != duty) {
      throw DeviceError(device_ + ": write(" + base::shortestDecimal(duty) + ") at tick " +
                        std::to_string(k) + " is not the planned duty " +
                        (k < plan_duties_.size() ? base::shortestDecimal(plan_duties_[k])
                                                 : std::string("(past the plan's end)")) +
                        ": the device applies the plan on its own");
    }
    return;  // already applied by the device at tick k
  }
  const std::int16_t wire[1] = {usb::dutyToWire(std::clamp(duty, -1.0, 1.0))};
  send(usb::dutiesPacket(nextSeq(seq_), run_id_, k, wire));
}

void UsbBackend::stop() {
  if (!port_) return;
  std::string error;
  const bool was_running = running_;
  running_ = false;
  for (int attempt = 0; attempt < 3; ++attempt) {
    try {
      command(usb::stopPacket(nextSeq(seq_)), "STOP", 0.2);
      error.clear();
      break;
    } catch (const DeviceError& e) {
      error = e.what();
      if (error.find("gone away") != std::string::npos) break;  // nobody to retry with
    }
  }
  port_.reset();
  if (!error.empty() && was_running) {
    throw DeviceError(device_ + ": could not stop the device: " + error +
                      " (its firmware turns the bridge off after " +
                      base::shortestDecimal(o_.watchdog_s) + " s without a packet)");
  }
}

void UsbBackend::describe(TrialMetadata& metadata) const {
  metadata.set("backend", "usb");
  metadata.set("device", device_);
  if (info_) {
    metadata.set("firmware", "rapid-bench " + info_->firmwareVersion() + ", protocol " +
                                 std::to_string(info_->protocol));
    char board[64];
    std::snprintf(board, sizeof board, "%s, board id %s", info_->mcuName().c_str(),
                  info_->board_id == 0xFFFF ? "unset" : std::to_string(info_->board_id).c_str());
    metadata.set("board", board);
    metadata.set("sample_clock", "device timer, " + std::to_string(period_) + " counts of " +
                                     std::to_string(info_->tick_clock_hz) + " Hz");
    metadata.set("analog_window_s", base::shortestDecimal(analogWindowS()));
    metadata.set("duty_steps", std::to_string(info_->pwm_top + 1));
  }
  metadata.set("pacing", "device");
  metadata.set("duty_feed", planned_ ? "lookahead " + std::to_string(o_.lookahead_ticks) + " ticks"
                                     : "immediate (applied on arrival)");
  metadata.set("usb_bench", o_.bench.source.empty() ? "defaults" : o_.bench.source);
  metadata.set("adc_reference_v", base::shortestDecimal(o_.bench.adc_reference_v));
  char zero[32];
  std::snprintf(zero, sizeof zero, "%.6f", current_zero_v_);
  metadata.set("current_zero_v", zero);
  // The identification corrects the current for a first-order lag (fitOptionsForTrial reads
  // this key): the RC filter's τ plus the averaging window's delay, half its length.
  const double rc_hz = o_.bench.sensors.current_filter_hz;
  metadata.set("current_rc_filter_hz", base::shortestDecimal(rc_hz));
  const double tau_s = 1.0 / (2.0 * std::numbers::pi * rc_hz) + 0.5 * analogWindowS();
  char hz[32];
  std::snprintf(hz, sizeof hz, "%.4g", 1.0 / (2.0 * std::numbers::pi * tau_s));
  metadata.set("current_filter_hz", hz);
}

double UsbBackend::analogWindowS() const {
  if (!info_ || info_->adc_clock_hz == 0) return 0.0;
  // The mean of the last `oversample` conversions of each channel, alternating, before the
  // tick. A conversion takes 13 ADC clocks after it starts on the next ADC clock edge (half a
  // clock on average): 13.5 clocks, 108 us at 125 kHz (simavr: 107.7 us measured).
  return 2.0 * info_->oversample * 13.5 / static_cast<double>(info_->adc_clock_hz);
}

std::vector<UsbDeviceInfo> listUsbDevices(const std::filesystem::path& dev_dir, double timeout_s,
                                          int baud) {
  std::vector<UsbDeviceInfo> out;
  const std::regex name("tty(ACM|USB)[0-9]+");
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dev_dir, ec)) {
    if (std::regex_match(e.path().filename().string(), name)) {
      UsbDeviceInfo d;
      d.path = e.path();
      out.push_back(std::move(d));
    }
  }
  std::sort(out.begin(), out.end(),
            [](const UsbDeviceInfo& a, const UsbDeviceInfo& b) { return a.path < b.path; });
  for (auto& d : out) {
    try {
      SerialPort port(d.path.string(), baud);
      port.discardInput();
      usb::FrameReader reader;
      std::vector<usb::FrameReader::Frame> frames;
      std::size_t next = 0;
      std::uint8_t seq = 0;
      d.info = askHello(port, reader, frames, next, seq, timeout_s);
      if (!d.info) {
        d.error = "no answer to HELLO within " + base::shortestDecimal(timeout_s) +
                  " s (not a rapid USB bench, or its firmware is not flashed)";
      } else {
        d.compatible = d.info->protocol == RW_PROTOCOL_VERSION;
      }
    } catch (const DeviceError& e) {
      d.error = e.what();
    }
  }
  return out;
}

}  // namespace rapid::daq
