#include "tests/hil/hil_bench.h"

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <stdlib.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <numbers>
#include <random>
#include <stdexcept>
#include <utility>

#include <avr_adc.h>
#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_interrupts.h>

#include "base/numeric.h"
#include "daq/usb_protocol.h"
#include "electrical/firmware/wire.h"

namespace rapid::hil {

namespace {

// ATmega2560 data-space addresses and vector numbers (avr-libc's iom2560.h); the firmware's pin
// map is electrical/firmware/board.h.
constexpr avr_io_addr_t kIcr4 = 0xA6, kOcr4a = 0xA8, kPortH = 0x102, kOcr1a = 0x88;
constexpr int kIn1Bit = 4, kIn2Bit = 5, kStbyBit = 6;
constexpr int kVectorInt4 = 5, kVectorInt5 = 6, kVectorTimer1CompA = 17;
constexpr std::uint32_t kFcpu = 16'000'000;
constexpr int kTickPrescale = 8;
// Quadrature levels of count mod 4 (A leads B for increasing counts: the firmware's QUAD table).
// Count 0 is both lines high: simavr 1.6 polls a level-triggered INTn every cycle from a low
// level until the line rises, and INT4/5 are level-triggered from reset until the firmware sets
// them to any edge, so the lines must not be low while the MCU starts.
constexpr int kLevelA[4] = {1, 0, 0, 1};
constexpr int kLevelB[4] = {1, 1, 0, 0};

[[noreturn]] void failErrno(const std::string& what) {
  throw std::runtime_error("rapid-hil: " + what + ": " + std::strerror(errno));
}

// simavr logs through printf by default; keep errors, drop its chatter (UART configured, ...).
__attribute__((format(printf, 3, 0))) void quietLogger(avr_t* avr, const int level,
                                                       const char* format, va_list ap) {
  if (avr != nullptr && level > LOG_ERROR) return;
  std::vfprintf(stderr, format, ap);
}

/// Sends stdout to /dev/null for its lifetime.
class StdoutSilenced {
 public:
  StdoutSilenced() {
    std::fflush(stdout);
    saved_ = ::dup(STDOUT_FILENO);
    const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    if (saved_ >= 0 && null >= 0) ::dup2(null, STDOUT_FILENO);
    if (null >= 0) ::close(null);
  }
  ~StdoutSilenced() {
    std::fflush(stdout);
    if (saved_ >= 0) {
      ::dup2(saved_, STDOUT_FILENO);
      ::close(saved_);
    }
  }
  StdoutSilenced(const StdoutSilenced&) = delete;
  StdoutSilenced& operator=(const StdoutSilenced&) = delete;

 private:
  int saved_ = -1;
};

}  // namespace

Fault parseFault(std::string_view text) {
  const auto at = text.find('@');
  if (at == std::string_view::npos) {
    throw std::invalid_argument("fault '" + std::string(text) + "': expected kind@time[:value]");
  }
  const std::string_view kind = text.substr(0, at);
  std::string_view rest = text.substr(at + 1);
  std::string_view value_text;
  if (const auto colon = rest.find(':'); colon != std::string_view::npos) {
    value_text = rest.substr(colon + 1);
    rest = rest.substr(0, colon);
  }
  const auto number = [&](std::string_view s, const char* what) {
    double v = 0.0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v) || v < 0.0) {
      throw std::invalid_argument("fault '" + std::string(text) + "': " + what + " '" +
                                  std::string(s) + "' is not a non-negative number");
    }
    return v;
  };
  Fault f;
  f.at_s = number(rest, "time");
  static const std::pair<std::string_view, FaultKind> kKinds[] = {
      {"corrupt", FaultKind::kCorruptToHost},
      {"corrupt-rx", FaultKind::kCorruptToDevice},
      {"stall", FaultKind::kStall},
      {"reset", FaultKind::kReset},
      {"reset-mid-frame", FaultKind::kResetMidFrame},
      {"unplug", FaultKind::kUnplug},
      {"deaf", FaultKind::kDeaf},
      {"delay", FaultKind::kDelay},
      {"overcurrent", FaultKind::kOverCurrent}};
  bool known = false;
  for (const auto& [name, k] : kKinds) {
    if (name == kind) {
      f.kind = k;
      known = true;
    }
  }
  if (!known) {
    throw std::invalid_argument("fault '" + std::string(text) + "': unknown kind '" +
                                std::string(kind) +
                                "' (corrupt, corrupt-rx, stall, reset, reset-mid-frame, unplug, "
                                "deaf, delay, overcurrent)");
  }
  if (!value_text.empty()) {
    f.value = number(value_text, "value");
  } else if (f.kind == FaultKind::kDelay || f.kind == FaultKind::kOverCurrent) {
    throw std::invalid_argument("fault '" + std::string(text) + "': " + std::string(kind) +
                                " needs a value (seconds of delay, amperes)");
  }
  return f;
}

struct HilBench::Impl {
  HilOptions o;
  elf_firmware_t fw{};
  avr_t* avr = nullptr;
  daq::BenchPlant plant;
  std::mt19937_64 rng;
  std::normal_distribution<double> unit_normal{0.0, 1.0};

  int master = -1;
  int slave_hold = -1;  // keeps the slave side configured (raw) between host sessions
  std::string slave_path;
  bool unplugged = false;

  // Wire. Cycle counts are simavr's; `cycle_base` carries them across an MCU reset.
  std::uint64_t cycle_base = 0;
  std::uint64_t cycles_per_byte = 0;
  struct Timed {
    std::uint64_t due;
    std::uint8_t byte;
  };
  std::deque<Timed> to_device;
  std::uint64_t last_rx_due = 0;
  bool rx_timer_armed = false;
  bool uart_full = false;
  std::vector<std::uint8_t> to_host;
  std::size_t host_frame_pos = 0;
  bool frame_corrupted = false;  // the frame leaving now had a byte flipped
  // Lockstep (HilOptions::lockstep): the simulation runs only while the device has work the
  // host waits for, so no host packet comes late however slow the machine: until the power-up BOOT
  // left; while a command (HELLO, CONFIG, START, RUN, STOP) has no INFO, ACK or ERROR yet; in a
  // run, while the last intact TICK has its answer (the host sends one packet per TICK: a top-up,
  // or the tick's duty in a closed loop).
  bool boot_pending = true;
  int commands_pending = 0;
  bool ticking = false;
  int unanswered = 0;
  daq::usb::FrameReader host_watch;
  std::vector<daq::usb::FrameReader::Frame> host_watched;
  bool run_started = false;  // a tick 0 left: the faults' clock runs
  double run_start_s = 0.0;
  daq::usb::FrameReader watch;
  std::vector<daq::usb::FrameReader::Frame> watched;

  // Plant and encoder.
  std::uint64_t step_cycles = 0;
  double counts_per_rad = 0.0;
  std::int64_t scheduled_count = 0;  // the count of the last edge queued
  std::int64_t pin_count = 0;        // the count whose levels are on the pins now
  std::deque<std::pair<std::uint64_t, std::int64_t>> edges;
  bool edge_timer_armed = false;
  bool restoring_lines = false;
  std::uint64_t restore_lines_at = 0;
  avr_irq_t* enc_a = nullptr;
  avr_irq_t* enc_b = nullptr;
  avr_irq_t* adc_in[2] = {nullptr, nullptr};
  avr_irq_t* uart_in = nullptr;

  // Faults.
  std::vector<Fault> faults;  // sorted by time, not yet applied
  bool stalled = false, deaf = false;
  std::uint64_t delay_cycles = 0;
  double extra_current_a = 0.0;
  int corrupt_host_frames = 0;
  int corrupt_device_bytes = 0;
  // reset-mid-frame: armed when due, requested by the UART once a frame is 3 bytes out, done by
  // the run loop right after that instruction (a reset from inside simavr's IRQ callback would
  // pull the core out from under the instruction that raised it).
  bool reset_mid_frame_armed = false;
  bool reset_mid_frame_now = false;

  // Measurements.
  HilReport r;
  std::uint64_t tick_pending_at = 0, last_tick_entry = 0;
  bool tick_pending = false, have_tick_entry = false;
  double tick_latency_sum = 0.0;
  std::uint64_t enc_isr_entry = 0;
  bool in_enc_isr = false;
  std::uint64_t window_isr_cycles = 0, window_edges = 0;
  std::uint64_t turning_isr_cycles = 0, turning_cycles = 0;
  std::deque<std::int64_t> true_at_tick;  // pin counts at tick entries not yet matched to frames
  bool have_prev_pair = false;
  std::int64_t prev_true = 0, prev_fw = 0;
  double wall_start = 0.0;

  explicit Impl(HilOptions options)
      : o(std::move(options)),
        plant(quantFree(o.plant), o.seed),
        rng(o.seed ^ 0x9E3779B97F4A7C15ULL) {}

  static daq::BenchPlantParameters quantFree(daq::BenchPlantParameters p) {
    p.current_lsb_a = 0.0;  // the AVR's ADC quantises
    p.supply_lsb_v = 0.0;
    return p;
  }

  [[nodiscard]] std::uint64_t now() const { return cycle_base + avr->cycle; }
  [[nodiscard]] double simS() const { return static_cast<double>(now()) / kFcpu; }
  // Absolute harness cycles to simavr's (they differ after a reset).
  [[nodiscard]] avr_cycle_count_t toAvr(std::uint64_t c) const { return c - cycle_base; }

  void openPty() {
    // Close-on-exec: a `rapid` the test starts must not inherit the master, or closing it here
    // (unplug) would not hang the port up for that process.
    master = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (master < 0) failErrno("posix_openpt");
    if (grantpt(master) != 0) failErrno("grantpt");
    if (unlockpt(master) != 0) failErrno("unlockpt");
    const char* name = ptsname(master);
    if (name == nullptr) failErrno("ptsname");
    slave_path = name;
    if (!o.link.empty()) {
      std::error_code ec;
      std::filesystem::remove(o.link, ec);
      std::filesystem::create_symlink(slave_path, o.link, ec);
      if (ec) {
        throw std::runtime_error("rapid-hil: cannot link " + o.link.string() + " to " + slave_path +
                                 ": " + ec.message());
      }
    }
    slave_hold = ::open(slave_path.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
    if (slave_hold < 0) failErrno("open " + slave_path);
    termios t{};
    if (tcgetattr(slave_hold, &t) != 0) failErrno("tcgetattr " + slave_path);
    cfmakeraw(&t);  // no echo of the device's bytes before the host opens the port
    if (tcsetattr(slave_hold, TCSANOW, &t) != 0) failErrno("tcsetattr " + slave_path);
    const int flags = fcntl(master, F_GETFL);
    if (flags < 0 || fcntl(master, F_SETFL, flags | O_NONBLOCK) != 0) failErrno("fcntl O_NONBLOCK");
  }

  void unplug() {
    if (!o.link.empty()) {
      std::error_code ec;
      std::filesystem::remove(o.link, ec);
    }
    if (master >= 0) ::close(master);
    if (slave_hold >= 0) ::close(slave_hold);
    master = slave_hold = -1;
    unplugged = true;
    unanswered = 0;
    to_device.clear();
    to_host.clear();
  }

  void load() {
    const StdoutSilenced quiet;  // simavr's loader prints on stdout, where rapid-hil talks
    if (elf_read_firmware(o.elf.c_str(), &fw) != 0) {
      throw std::runtime_error("rapid-hil: cannot read the firmware ELF " + o.elf.string());
    }
    std::strncpy(fw.mmcu, "atmega2560", sizeof fw.mmcu - 1);
    fw.frequency = kFcpu;
    fw.vcc = fw.avcc = fw.aref = static_cast<std::uint32_t>(std::lround(o.sensors.avcc_v * 1000));
    avr = avr_make_mcu_by_name(fw.mmcu);
    if (avr == nullptr) throw std::runtime_error("rapid-hil: simavr has no atmega2560");
    avr_global_logger_set(&quietLogger);
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = kFcpu;
    avr->sleep = [](avr_t*, avr_cycle_count_t) {};  // no real-time sleep: we pace ourselves
    std::uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~static_cast<std::uint32_t>(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);

    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            &Impl::onUartOut, this);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            &Impl::onUartXoff, this);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER),
                            &Impl::onAdcTrigger, this);
    adc_in[0] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
    adc_in[1] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC1);
    enc_a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 4);
    enc_b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), 5);
    hookVector(kVectorTimer1CompA, &Impl::onTickPending, &Impl::onTickRunning);
    hookVector(kVectorInt4, nullptr, &Impl::onEncoderRunning);
    hookVector(kVectorInt5, nullptr, &Impl::onEncoderRunning);

    cycles_per_byte = kFcpu * 10 / RW_BAUD;  // 8N1
    step_cycles = static_cast<std::uint64_t>(std::llround(o.plant_step_s * kFcpu));
    counts_per_rad = 4.0 * o.plant.encoder_cpr / (2.0 * std::numbers::pi);
    armTimers();
  }

  void hookVector(int vector, avr_irq_notify_t pending, avr_irq_notify_t running) {
    avr_irq_t* irq = avr_get_interrupt_irq(avr, static_cast<std::uint8_t>(vector));
    if (irq == nullptr) {
      throw std::runtime_error("rapid-hil: simavr's atmega2560 has no vector " +
                               std::to_string(vector));
    }
    if (pending != nullptr) avr_irq_register_notify(irq + AVR_INT_IRQ_PENDING, pending, this);
    if (running != nullptr) avr_irq_register_notify(irq + AVR_INT_IRQ_RUNNING, running, this);
  }

  // After power-up and after every reset (which clears simavr's cycle timers).
  void armTimers() {
    if (restoring_lines) {
      driveLines(1, 1, true);  // high while the restarted firmware still has level triggers
    } else {
      setEncoderPins(pin_count, true);
    }
    avr_cycle_timer_register(avr, step_cycles, &Impl::onPlantStep, this);
    edge_timer_armed = false;
    rx_timer_armed = false;
    armEdgeTimer();
    armRxTimer();
  }

  // --- plant and encoder -----------------------------------------------------------------------

  [[nodiscard]] double dutyFromRegisters() const {
    const std::uint8_t h = avr->data[kPortH];
    const bool stby = (h >> kStbyBit) & 1U;
    const bool in1 = (h >> kIn1Bit) & 1U;
    const bool in2 = (h >> kIn2Bit) & 1U;
    if (!stby || in1 == in2) return 0.0;  // standby, stop or short brake: no drive
    const unsigned ocr = avr->data[kOcr4a] | (avr->data[kOcr4a + 1] << 8);
    const unsigned top = avr->data[kIcr4] | (avr->data[kIcr4 + 1] << 8);
    const double d = std::min(1.0, (ocr + 1.0) / (top + 1.0));  // fast PWM, non-inverting
    return in1 ? d : -d;
  }

  static avr_cycle_count_t onPlantStep(avr_t*, avr_cycle_count_t when, void* param) {
    auto* self = static_cast<Impl*>(param);
    self->plantStep();
    return when + self->step_cycles;
  }

  void plantStep() {
    if (restoring_lines && now() >= restore_lines_at) {
      restoring_lines = false;
      setEncoderPins(pin_count, false);  // the firmware counts on any edge by now
      --r.encoder_edges;
      --window_edges;
    }
    const double x0 = plant.angleRad() * counts_per_rad;
    plant.hold(dutyFromRegisters(), o.plant_step_s);
    const double x1 = plant.angleRad() * counts_per_rad;
    const auto target = static_cast<std::int64_t>(std::floor(x1));
    // Each count boundary crossed during the step becomes an edge at the same point of the next
    // step (linear in between): the encoder lags the plant by exactly one step.
    const std::uint64_t base = now() + step_cycles;
    std::uint64_t last = edges.empty() ? now() : edges.back().first;
    while (scheduled_count != target) {
      const bool up = target > scheduled_count;
      const std::int64_t next = scheduled_count + (up ? 1 : -1);
      const double boundary = static_cast<double>(up ? next : scheduled_count);
      const double frac = x1 != x0 ? std::clamp((boundary - x0) / (x1 - x0), 0.0, 1.0) : 0.5;
      std::uint64_t at = base + static_cast<std::uint64_t>(frac * static_cast<double>(step_cycles));
      at = std::max(at, last + 1);
      edges.emplace_back(at, next);
      last = at;
      scheduled_count = next;
    }
    armEdgeTimer();
  }

  void armEdgeTimer() {
    if (edge_timer_armed || edges.empty()) return;
    const std::uint64_t due = std::max(edges.front().first, now() + 1);
    avr_cycle_timer_register(avr, due - now(), &Impl::onEdge, this);
    edge_timer_armed = true;
  }

  static avr_cycle_count_t onEdge(avr_t*, avr_cycle_count_t, void* param) {
    auto* self = static_cast<Impl*>(param);
    while (!self->edges.empty() && self->edges.front().first <= self->now()) {
      self->setEncoderPins(self->edges.front().second, false);
      self->edges.pop_front();
    }
    if (self->edges.empty()) {
      self->edge_timer_armed = false;
      return 0;
    }
    return self->toAvr(self->edges.front().first);
  }

  // The encoder drives its lines: the levels are also simavr's "external" state of those pins,
  // which its port model consults before the pull-ups the firmware enables (else a PORTE write
  // would pull a line the encoder holds low up to 1).
  void driveLines(std::uint32_t a, std::uint32_t b, bool force) {
    avr_ioport_external_t e{};
    e.name = 'E';
    e.mask = (1U << 4) | (1U << 5);
    e.value = (a << 4) | (b << 5);
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('E'), &e);
    if (force || enc_a->value != a) avr_raise_irq(enc_a, a);
    if (force || enc_b->value != b) avr_raise_irq(enc_b, b);
  }

  void setEncoderPins(std::int64_t count, bool force) {
    const auto phase = static_cast<std::size_t>(((count % 4) + 4) % 4);
    driveLines(static_cast<std::uint32_t>(kLevelA[phase]),
               static_cast<std::uint32_t>(kLevelB[phase]), force);
    if (!force) {
      ++r.encoder_edges;
      ++window_edges;
    }
    pin_count = count;
  }

  // --- ADC ---------------------------------------------------------------------------------------

  static void onAdcTrigger(avr_irq_t*, std::uint32_t value, void* param) {
    static_cast<Impl*>(param)->adcTrigger(value);
  }

  void adcTrigger(std::uint32_t mux) {
    // simavr's avr_adc_mux_t as GCC lays out its bit-fields: kind:3, gain:8, diff:8, src:13.
    const unsigned kind = mux & 0x7U;
    const unsigned src = (mux >> 19) & 0x1FFFU;
    if (kind != ADC_MUX_SINGLE || src > 1) return;
    ++r.adc_conversions;
    const daq::Sample s = plant.read();
    const SensorModel& m = o.sensors;
    double v = src == 0 ? m.current_zero_v + m.current_v_per_a * (s.current_a + extra_current_a)
                        : s.supply_v / m.supply_gain;
    const double lsb_v = m.avcc_v / 1024.0;
    v += m.adc_noise_lsb * lsb_v * unit_normal(rng);
    // The AVR's ideal converter has its first transition at 0.5 LSB (the data sheet's ADC
    // accuracy definitions: it rounds, code = V·1024/AVCC to the nearest); simavr truncates
    // millivolts m to floor(m·1023/AVCC_mV). Shift by half a step and rescale so that simavr's
    // code is the AVR's.
    v = std::clamp(v + 0.5 * lsb_v, 0.0, m.avcc_v);
    const auto mv = static_cast<std::uint32_t>(std::lround(v * 1000.0 * 1024.0 / 1023.0));
    avr_raise_irq(adc_in[src], mv);
  }

  // --- UART --------------------------------------------------------------------------------------

  static void onUartOut(avr_irq_t*, std::uint32_t value, void* param) {
    static_cast<Impl*>(param)->uartOut(static_cast<std::uint8_t>(value));
  }

  void uartOut(std::uint8_t b) {
    watchStream(b);
    std::uint8_t sent = b;
    if (b == 0) {
      if (host_frame_pos > 0 && corrupt_host_frames > 0) --corrupt_host_frames;
      host_frame_pos = 0;
      frame_corrupted = false;
    } else {
      ++host_frame_pos;
      if (reset_mid_frame_armed && host_frame_pos == 3) reset_mid_frame_now = true;
      // One byte inside the payload of the frame: the host's CRC check must catch it.
      if (corrupt_host_frames > 0 && host_frame_pos == 6) {
        sent = static_cast<std::uint8_t>(b ^ 0x10U);
        if (sent == 0) sent = static_cast<std::uint8_t>(b ^ 0x20U);
        frame_corrupted = true;
      }
    }
    if (!unplugged) to_host.push_back(sent);
  }

  static void onUartXoff(avr_irq_t*, std::uint32_t value, void* param) {
    static_cast<Impl*>(param)->uart_full = value != 0;
  }

  void armRxTimer() {
    if (rx_timer_armed || to_device.empty()) return;
    const std::uint64_t due = std::max(to_device.front().due, now() + 1);
    avr_cycle_timer_register(avr, due - now(), &Impl::onRxByte, this);
    rx_timer_armed = true;
  }

  static avr_cycle_count_t onRxByte(avr_t*, avr_cycle_count_t, void* param) {
    auto* self = static_cast<Impl*>(param);
    if (!self->to_device.empty() && self->to_device.front().due <= self->now()) {
      if (self->uart_full) return self->toAvr(self->now() + self->cycles_per_byte);
      std::uint8_t b = self->to_device.front().byte;
      self->to_device.pop_front();
      if (self->corrupt_device_bytes > 0) {
        b ^= 0x04U;
        --self->corrupt_device_bytes;
      }
      avr_raise_irq(self->uart_in, b);
    }
    if (self->to_device.empty()) {
      self->rx_timer_armed = false;
      return 0;
    }
    return self->toAvr(std::max(self->to_device.front().due, self->now() + 1));
  }

  void hostBytes(const std::uint8_t* data, std::size_t n) {
    if (deaf) return;
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint64_t due = std::max(now() + delay_cycles, last_rx_due + cycles_per_byte);
      to_device.push_back({due, data[i]});
      last_rx_due = due;
    }
    armRxTimer();
  }

  // The device's stream as it left the UART: frames counted, levels and stops noted, and the
  // firmware's encoder counts compared with the pins' counts at the same ticks.
  void watchStream(std::uint8_t b) {
    watched.clear();
    watch.feed(std::span<const std::uint8_t>(&b, 1), watched);
    for (const auto& f : watched) {
      if (f.status != daq::usb::FrameReader::Status::kPacket) continue;
      daq::usb::DeviceMessage m;
      try {
        m = daq::usb::parseDevicePacket(f.packet);
      } catch (const daq::usb::ProtocolError&) {
        continue;
      }
      if (const auto* t = std::get_if<daq::usb::Tick>(&m)) {
        ++r.tick_frames;
        if (t->tick == 0 && !run_started) {
          run_started = true;
          run_start_s = simS();
        }
        // A frame the host cannot read gets no answer: waiting for one would never end.
        if (!unplugged && !frame_corrupted) ++unanswered;
        if (true_at_tick.empty()) continue;
        const std::int64_t truth = true_at_tick.front();
        true_at_tick.pop_front();
        if (have_prev_pair && t->tick > 0) {
          const std::int64_t true_step = truth - prev_true;
          const std::int64_t fw_step = static_cast<std::int64_t>(t->encoder) - prev_fw;
          r.lost_counts += std::llabs(true_step - fw_step);
          ++r.compared_ticks;
          const double period_s = tickPeriodS();
          r.top_speed_counts_per_s = std::max(r.top_speed_counts_per_s,
                                              std::abs(static_cast<double>(true_step)) / period_s);
        }
        prev_true = truth;
        prev_fw = t->encoder;
        have_prev_pair = true;
      } else if (const auto* a = std::get_if<daq::usb::Ack>(&m)) {
        if (commands_pending > 0) --commands_pending;
        if (a->type == RW_RUN) ticking = true;
        if (a->type == RW_STOP) ticking = false;
      } else if (std::holds_alternative<daq::usb::Info>(m) ||
                 std::holds_alternative<daq::usb::ErrorReply>(m)) {
        if (commands_pending > 0) --commands_pending;
      } else if (const auto* s = std::get_if<daq::usb::Stopped>(&m)) {
        ticking = false;
        unanswered = 0;
        ++r.stopped_frames;
        r.stop_reasons.push_back(s->reason);
        true_at_tick.clear();
        have_prev_pair = false;
      } else if (std::holds_alternative<daq::usb::Boot>(m)) {
        boot_pending = false;
        ticking = false;
        commands_pending = 0;
        unanswered = 0;
        ++r.boot_frames;
        true_at_tick.clear();
        have_prev_pair = false;
      }
    }
  }

  [[nodiscard]] double tickPeriodS() const {
    const unsigned ocr = avr->data[kOcr1a] | (avr->data[kOcr1a + 1] << 8);
    return kTickPrescale * (ocr + 1.0) / kFcpu;
  }

  // --- interrupt timing
  // ---------------------------------------------------------------------------

  // The compare match raises the vector's flag whether or not its interrupt is enabled (it is
  // not between runs); the firmware clears the flag when it enables the interrupt, so a stale
  // raise is dropped then.
  static void onTickPending(avr_irq_t*, std::uint32_t value, void* param) {
    auto* self = static_cast<Impl*>(param);
    if (value == 0) {
      self->tick_pending = false;
    } else if (!self->tick_pending) {
      self->tick_pending = true;
      self->tick_pending_at = self->now();
    }
  }

  static void onTickRunning(avr_irq_t*, std::uint32_t value, void* param) {
    auto* self = static_cast<Impl*>(param);
    if (value == 0) return;
    const std::uint64_t t = self->now();
    HilReport& rep = self->r;
    if (self->tick_pending) {
      const std::uint64_t latency = t - self->tick_pending_at;
      rep.tick_latency_min_cycles =
          rep.ticks == 0 ? latency : std::min(rep.tick_latency_min_cycles, latency);
      rep.tick_latency_max_cycles = std::max(rep.tick_latency_max_cycles, latency);
      self->tick_latency_sum += static_cast<double>(latency);
      self->tick_pending = false;
    }
    const auto period_cycles = static_cast<std::int64_t>(std::llround(self->tickPeriodS() * kFcpu));
    if (self->have_tick_entry) {
      const auto spacing = static_cast<std::int64_t>(t - self->last_tick_entry);
      if (spacing < 2 * period_cycles) {  // consecutive ticks of one run
        rep.tick_interval_error_max_cycles = std::max<std::int64_t>(
            rep.tick_interval_error_max_cycles, std::llabs(spacing - period_cycles));
        if (self->window_edges > 0) {
          const double load =
              static_cast<double>(self->window_isr_cycles) / static_cast<double>(spacing);
          if (load > rep.encoder_load_peak) {
            rep.encoder_load_peak = load;
            rep.encoder_peak_counts_per_s =
                static_cast<double>(self->window_edges) * kFcpu / static_cast<double>(spacing);
          }
          self->turning_isr_cycles += self->window_isr_cycles;
          self->turning_cycles += static_cast<std::uint64_t>(spacing);
        }
      }
    }
    self->window_isr_cycles = 0;
    self->window_edges = 0;
    self->last_tick_entry = t;
    self->have_tick_entry = true;
    ++rep.ticks;
    self->true_at_tick.push_back(self->pin_count);
  }

  static void onEncoderRunning(avr_irq_t*, std::uint32_t value, void* param) {
    auto* self = static_cast<Impl*>(param);
    if (value != 0) {
      self->enc_isr_entry = self->now();
      self->in_enc_isr = true;
      return;
    }
    if (!self->in_enc_isr) return;
    self->in_enc_isr = false;
    const std::uint64_t cycles = self->now() - self->enc_isr_entry;
    ++self->r.encoder_isr_entries;
    self->r.encoder_isr_cycles += cycles;
    self->r.encoder_isr_max_cycles = std::max(self->r.encoder_isr_max_cycles, cycles);
    self->window_isr_cycles += cycles;
  }

  // --- faults ------------------------------------------------------------------------------------

  void applyDueFaults() {
    while (run_started && !faults.empty() && faults.front().at_s <= simS() - run_start_s) {
      const Fault f = faults.front();
      faults.erase(faults.begin());
      std::string what;
      switch (f.kind) {
        case FaultKind::kCorruptToHost:
          corrupt_host_frames += static_cast<int>(f.value);
          what = "corrupt " + std::to_string(static_cast<int>(f.value)) + " frame(s) to the host";
          break;
        case FaultKind::kCorruptToDevice:
          corrupt_device_bytes += static_cast<int>(f.value);
          what = "corrupt " + std::to_string(static_cast<int>(f.value)) + " byte(s) to the device";
          break;
        case FaultKind::kStall:
          stalled = true;
          what = "stall";
          break;
        case FaultKind::kReset:
          resetMcu();
          what = "MCU reset";
          break;
        case FaultKind::kResetMidFrame:
          reset_mid_frame_armed = true;
          what = "MCU reset armed for the next frame to the host";
          break;
        case FaultKind::kUnplug:
          unplug();
          what = "unplug";
          break;
        case FaultKind::kDeaf:
          deaf = true;
          to_device.clear();
          what = "deaf";
          break;
        case FaultKind::kDelay:
          delay_cycles = static_cast<std::uint64_t>(std::llround(f.value * kFcpu));
          what = "delay the host's bytes by " + std::to_string(f.value) + " s";
          break;
        case FaultKind::kOverCurrent:
          extra_current_a = f.value;
          what = "over-current +" + std::to_string(f.value) + " A";
          break;
      }
      char at[32];
      std::snprintf(at, sizeof at, "%.3f s: ", simS() - run_start_s);
      r.faults_applied.push_back(at + what);
    }
  }

  void resetMcu() {
    boot_pending = true;
    const std::uint64_t before = now();
    avr_reset(avr);
    if (avr->reset_flags.extrf.reg != 0) avr_regbit_set(avr, avr->reset_flags.extrf);
    if (avr->cycle < before - cycle_base) cycle_base = before - avr->cycle;
    // simavr's reset dropped every cycle timer: the wire and the plant start over from now.
    for (auto& t : to_device) t.due = now();
    edges.clear();
    scheduled_count = pin_count;
    restoring_lines = true;
    restore_lines_at = now() + kFcpu / 5000;  // 200 us: the firmware's rt_init is done by then
    tick_pending = false;
    have_tick_entry = false;
    in_enc_isr = false;
    true_at_tick.clear();
    have_prev_pair = false;
    armTimers();
  }

  // --- the loop ----------------------------------------------------------------------------------

  void pumpPty() {
    if (unplugged) return;
    while (!to_host.empty()) {
      const ssize_t n = ::write(master, to_host.data(), to_host.size());
      if (n <= 0) break;  // EAGAIN: the host is not reading; keep the bytes
      to_host.erase(to_host.begin(), to_host.begin() + n);
    }
    // Lockstep: a host that opened the port early waits for the boot (a real board's
    // bootloader would make it wait too), so its HELLO lands after the BOOT frame.
    if (o.lockstep && boot_pending) return;
    std::uint8_t buf[512];
    for (;;) {
      const ssize_t n = ::read(master, buf, sizeof buf);
      if (n <= 0) break;  // EAGAIN, or EIO while no host has the port open
      countHostPackets(buf, static_cast<std::size_t>(n));
      if (!stalled) hostBytes(buf, static_cast<std::size_t>(n));
    }
  }

  // Lockstep: each packet from the host answers a tick, and a command waits for its reply (as
  // the packets left the host: a byte the harness corrupts or delays on its way still counts).
  void countHostPackets(const std::uint8_t* data, std::size_t n) {
    host_watched.clear();
    host_watch.feed(std::span<const std::uint8_t>(data, n), host_watched);
    for (const auto& f : host_watched) {
      if (f.status != daq::usb::FrameReader::Status::kPacket || f.packet.empty()) continue;
      if (unanswered > 0) --unanswered;
      if (f.packet[0] != RW_DUTIES) ++commands_pending;
    }
  }

  [[nodiscard]] bool deviceMayRun() const {
    return !o.lockstep || unplugged || boot_pending || commands_pending > 0 ||
           (ticking && unanswered == 0);
  }

  void run(const std::atomic<bool>& quit, double until_s) {
    if (o.rt_priority > 0) {
      sched_param sp{};
      sp.sched_priority = o.rt_priority;
      r.realtime = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
    }
    constexpr std::uint64_t kChunk = kFcpu / 2000;  // 0.5 ms of simulated time between I/O
    wall_start = base::monotonicS();
    double pace_wall = wall_start;
    double pace_sim = simS();
    while (!quit.load() && simS() < until_s) {
      applyDueFaults();
      if (stalled) {
        pumpPty();
        pollFor(0.01);
        pace_wall = base::monotonicS();
        pace_sim = simS();
        continue;
      }
      if (!deviceMayRun()) {
        const bool in_run = ticking;  // else idle: the host has nothing to ask yet
        const double wait_start = base::monotonicS();
        while (!deviceMayRun() && !quit.load()) {
          pollFor(0.01);
          pumpPty();
        }
        if (in_run) {
          ++r.host_waits;
          r.host_wait_max_s = std::max(r.host_wait_max_s, base::monotonicS() - wait_start);
        }
        pace_wall = base::monotonicS();  // a paced device resumes from here, not in a rush
        pace_sim = simS();
        continue;
      }
      const std::uint64_t end = now() + kChunk;
      const double chunk_start = base::monotonicS();
      while (now() < end) {
        const int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
          throw std::runtime_error(
              "rapid-hil: the firmware " +
              std::string(state == cpu_Done ? "returned from main" : "crashed") + " at " +
              std::to_string(simS()) + " s");
        }
        if (reset_mid_frame_now) {
          reset_mid_frame_now = reset_mid_frame_armed = false;
          resetMcu();
          char at[48];
          std::snprintf(at, sizeof at, "%.6f s: ", simS() - run_start_s);
          r.faults_applied.push_back(at + std::string("MCU reset, 3 bytes into a frame"));
          break;  // the timers restart from the reset: pump the pty, then a fresh chunk
        }
      }
      r.chunk_wall_max_s = std::max(r.chunk_wall_max_s, base::monotonicS() - chunk_start);
      pumpPty();
      const double ahead =
          o.speed > 0.0 ? pace_wall + (simS() - pace_sim) / o.speed - base::monotonicS() : 0.0;
      if (ahead > 0.0) {
        pollFor(ahead);
      } else {
        // Behind (or unpaced): sleep a moment anyway. The pty hands bytes on in a kernel worker
        // of this CPU, which a SCHED_FIFO thread that never sleeps would keep from running.
        const timespec nap{0, 1000};
        nanosleep(&nap, nullptr);
      }
    }
    r.simulated_s = simS();
    r.wall_s = base::monotonicS() - wall_start;
    r.cycles = now();
  }

  // Sleeps up to `s`, waking early when the host writes.
  void pollFor(double s) {
    if (unplugged || master < 0) {
      const timespec ts{0, static_cast<long>(std::min(s, 0.01) * 1e9)};
      nanosleep(&ts, nullptr);
      return;
    }
    pollfd p{master, POLLIN, 0};
    ::poll(&p, 1, std::max(0, static_cast<int>(s * 1e3)));
  }
};

HilBench::HilBench(HilOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  std::sort(impl_->o.faults.begin(), impl_->o.faults.end(),
            [](const Fault& a, const Fault& b) { return a.at_s < b.at_s; });
  impl_->faults = impl_->o.faults;
  impl_->openPty();
  impl_->load();
}

HilBench::~HilBench() {
  if (impl_->avr != nullptr) avr_terminate(impl_->avr);
  impl_->unplug();
  // elf_read_firmware mallocs the sections and the symbol table, and simavr 1.6 has no call
  // that frees them (avr_load_firmware copied what it needs).
  elf_firmware_t& fw = impl_->fw;
  for (std::uint32_t i = 0; i < fw.symbolcount; ++i) std::free(fw.symbol[i]);
  std::free(fw.symbol);
  std::free(fw.flash);
  std::free(fw.eeprom);
  std::free(fw.fuse);
  std::free(fw.lockbits);
}

const std::string& HilBench::devicePath() const {
  return impl_->slave_path;
}

void HilBench::run(const std::atomic<bool>& quit, double until_s) {
  impl_->run(quit, until_s);
}

HilReport HilBench::report() const {
  HilReport rep = impl_->r;
  rep.tick_latency_mean_cycles =
      rep.ticks > 0 ? impl_->tick_latency_sum / static_cast<double>(rep.ticks) : 0.0;
  rep.encoder_load_mean = impl_->turning_cycles > 0
                              ? static_cast<double>(impl_->turning_isr_cycles) /
                                    static_cast<double>(impl_->turning_cycles)
                              : 0.0;
  return rep;
}

}  // namespace rapid::hil
