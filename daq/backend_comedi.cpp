#include "daq/backend_comedi.h"

#include <time.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <regex>
#include <utility>

#include "daq/comedi_api.h"

namespace rapid::daq {

namespace {

unsigned toAref(AnalogRef a) {
  switch (a) {
    case AnalogRef::kGround:
      return AREF_GROUND;
    case AnalogRef::kCommon:
      return AREF_COMMON;
    case AnalogRef::kDiff:
      return AREF_DIFF;
    case AnalogRef::kOther:
      return AREF_OTHER;
  }
  return AREF_GROUND;
}

std::string subdeviceTypeName(int type) {
  switch (type) {
    case COMEDI_SUBD_UNUSED:
      return "unused";
    case COMEDI_SUBD_AI:
      return "analog input";
    case COMEDI_SUBD_AO:
      return "analog output";
    case COMEDI_SUBD_DI:
      return "digital input";
    case COMEDI_SUBD_DO:
      return "digital output";
    case COMEDI_SUBD_DIO:
      return "digital I/O";
    case COMEDI_SUBD_COUNTER:
      return "counter";
    case COMEDI_SUBD_TIMER:
      return "timer";
    case COMEDI_SUBD_PWM:
      return "PWM";
    default:
      return "type " + std::to_string(type);
  }
}

double monotonicS() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

/// Checks one (subdevice, channel) against the allowed types; appends problems.
void checkChannel(const ComediApi& api, comedi_t* dev, const std::string& role, unsigned subdevice,
                  unsigned channel, std::initializer_list<int> types, int n_subdevices,
                  std::vector<std::string>& problems) {
  const std::string where = role + " (subdevice " + std::to_string(subdevice) + ")";
  if (static_cast<int>(subdevice) >= n_subdevices) {
    problems.push_back(where + ": the board has only " + std::to_string(n_subdevices) +
                       " subdevices");
    return;
  }
  const int type = api.get_subdevice_type(dev, subdevice);
  if (std::find(types.begin(), types.end(), type) == types.end()) {
    std::string expected;
    for (int t : types) expected += (expected.empty() ? "" : " or ") + subdeviceTypeName(t);
    problems.push_back(where + ": is " + subdeviceTypeName(type) + ", expected " + expected);
    return;
  }
  const int n = api.get_n_channels(dev, subdevice);
  if (n < 0 || channel >= static_cast<unsigned>(n)) {
    problems.push_back(where + ": channel " + std::to_string(channel) + " out of range (" +
                       std::to_string(std::max(n, 0)) + " channels)");
  }
}

}  // namespace

std::vector<std::string> channelMapProblems(const ComediApi& api, comedi_t* dev,
                                            const ChannelMap& map) {
  std::vector<std::string> problems;
  const char* driver = api.get_driver_name(dev);
  const char* board = api.get_board_name(dev);
  const std::string driver_s = driver != nullptr ? driver : "";
  const std::string board_s = board != nullptr ? board : "";
  if (driver_s != map.driver) {
    problems.push_back("driver is '" + driver_s + "', the channel map is for '" + map.driver + "'");
    return problems;  // subdevice numbers mean nothing on another driver
  }
  if (!map.board.empty() && board_s != map.board) {
    problems.push_back("board is '" + board_s + "', the channel map is for '" + map.board + "'");
    return problems;
  }
  const int n_sub = api.get_n_subdevices(dev);
  const std::size_t before = problems.size();
  checkChannel(api, dev, "current", map.current.subdevice, map.current.channel, {COMEDI_SUBD_AI},
               n_sub, problems);
  checkChannel(api, dev, "supply", map.supply.subdevice, map.supply.channel, {COMEDI_SUBD_AI},
               n_sub, problems);
  checkChannel(api, dev, "encoder", map.encoder.subdevice, map.encoder.channel,
               {COMEDI_SUBD_COUNTER}, n_sub, problems);
  if (map.pwm.kind == PwmKind::kPwmSubdevice) {
    checkChannel(api, dev, "pwm", map.pwm.subdevice, map.pwm.channel, {COMEDI_SUBD_PWM}, n_sub,
                 problems);
  } else {
    checkChannel(api, dev, "pwm", map.pwm.subdevice, map.pwm.channel, {COMEDI_SUBD_COUNTER}, n_sub,
                 problems);
  }
  const std::initializer_list<int> dout{COMEDI_SUBD_DIO, COMEDI_SUBD_DO};
  checkChannel(api, dev, "direction in1", map.direction.subdevice, map.direction.in1, dout, n_sub,
               problems);
  checkChannel(api, dev, "direction in2", map.direction.subdevice, map.direction.in2, dout, n_sub,
               problems);
  if (map.direction.standby) {
    checkChannel(api, dev, "direction standby", map.direction.subdevice, *map.direction.standby,
                 dout, n_sub, problems);
  }
  if (problems.size() == before) {
    const std::array<std::pair<const char*, AnalogChannel>, 2> analog{
        {{"current", map.current}, {"supply", map.supply}}};
    for (const auto& [role, ch] : analog) {
      const int n_ranges = api.get_n_ranges(dev, ch.subdevice, ch.channel);
      if (n_ranges < 0 || ch.range >= static_cast<unsigned>(n_ranges)) {
        problems.push_back(std::string(role) + ": range " + std::to_string(ch.range) +
                           " out of range (" + std::to_string(std::max(n_ranges, 0)) + " ranges)");
      }
    }
  }
  return problems;
}

ComediBackend::ComediBackend(std::string device, ChannelMap map, const ComediApi& api)
    : device_(std::move(device)), map_(std::move(map)), api_(&api) {}

ComediBackend::~ComediBackend() {
  if (dev_ != nullptr) {
    try {
      stop();
    } catch (...) {
      // Destructors must not throw; stop() already tried every output.
    }
  }
}

void ComediBackend::fail(const std::string& what) const {
  const int err = api_->errno_();
  throw DeviceError(device_ + ": " + what + ": " + api_->strerror(err));
}

void ComediBackend::check(int rc, const std::string& what) const {
  if (rc < 0) fail(what);
}

DeviceCapabilities ComediBackend::capabilities() const {
  DeviceCapabilities c;
  c.backend = "comedi";
  c.device = device_;
  c.description = driver_.empty() ? "comedi device (not opened)" : driver_ + " " + board_;
  c.needs_wall_clock = true;
  c.hardware_paced = false;
  c.max_sample_rate_hz = 1000.0;  // one instruction per channel per tick, software-paced
  c.encoder_cpr = map_.sensors.encoder_cpr;
  return c;
}

void ComediBackend::configure(const AcquisitionConfig& config) {
  (void)config;
  closeDevice();
  dev_ = api_->open(device_.c_str());
  if (dev_ == nullptr) fail("cannot open");
  const char* driver = api_->get_driver_name(dev_);
  const char* board = api_->get_board_name(dev_);
  driver_ = driver != nullptr ? driver : "";
  board_ = board != nullptr ? board : "";
  const auto problems = channelMapProblems(*api_, dev_, map_);
  if (!problems.empty()) {
    std::string msg = device_ + " (" + driver_ + " " + board_ + ") does not fit the channel map " +
                      map_.source + ":";
    for (const auto& p : problems) msg += "\n  " + p;
    closeDevice();
    throw DeviceError(msg);
  }
  const std::array<std::pair<const AnalogChannel*, Analog*>, 2> analog{
      {{&map_.current, &current_}, {&map_.supply, &supply_}}};
  for (auto [ch, a] : analog) {
    comedi_range* r = api_->get_range(dev_, ch->subdevice, ch->channel, ch->range);
    if (r == nullptr) fail("no range table for subdevice " + std::to_string(ch->subdevice));
    a->range = r;
    a->maxdata = api_->get_maxdata(dev_, ch->subdevice, ch->channel);
    if (a->maxdata == 0) fail("maxdata 0 on subdevice " + std::to_string(ch->subdevice));
  }
  counter_maxdata_ = api_->get_maxdata(dev_, map_.encoder.subdevice, map_.encoder.channel);
  pwm_maxdata_ = api_->get_maxdata(dev_, map_.pwm.subdevice, map_.pwm.channel);
  if (counter_maxdata_ == 0) fail("encoder counter reports maxdata 0");

  // Everything off before anything else: standby low, IN1 = IN2 = low.
  const auto& d = map_.direction;
  check(api_->dio_config(dev_, d.subdevice, d.in1, COMEDI_OUTPUT), "configure IN1 as output");
  check(api_->dio_config(dev_, d.subdevice, d.in2, COMEDI_OUTPUT), "configure IN2 as output");
  if (d.standby) {
    check(api_->dio_config(dev_, d.subdevice, *d.standby, COMEDI_OUTPUT),
          "configure STBY as output");
    check(api_->dio_write(dev_, d.subdevice, *d.standby, 0), "write STBY low");
  }
  setBridge(0, 0);

  // PWM carrier (32 kHz, section 5.3.2) at duty 0.
  if (map_.pwm.kind == PwmKind::kPwmSubdevice) {
    lsampl_t data[2] = {INSN_CONFIG_PWM_SET_PERIOD, map_.pwm.period_ns};
    comedi_insn insn{};
    insn.insn = INSN_CONFIG;
    insn.n = 2;
    insn.data = data;
    insn.subdev = map_.pwm.subdevice;
    insn.chanspec = CR_PACK(map_.pwm.channel, 0, 0);
    check(api_->do_insn(dev_, &insn), "set PWM period");
    writePwm(0.0);
    lsampl_t arm[2] = {INSN_CONFIG_ARM, 0};
    insn.data = arm;
    check(api_->do_insn(dev_, &insn), "arm PWM");
  } else {
    // NI counter as pulse generator (comedi demo gpct_pulse_generator.c): count down from the
    // load registers A (low time) and B (high time) on the 20 MHz timebase.
    const unsigned s = map_.pwm.subdevice;
    check(api_->reset(dev_, s), "reset PWM counter");
    check(api_->set_gate_source(dev_, s, 0, 0, NI_GPCT_DISABLED_GATE_SELECT | CR_EDGE),
          "disable PWM counter gate");
    const unsigned mode = NI_GPCT_COUNTING_MODE_NORMAL_BITS | NI_GPCT_OUTPUT_TC_TOGGLE_BITS |
                          NI_GPCT_LOADING_ON_TC_BIT | NI_GPCT_RELOAD_SOURCE_SWITCHING_BITS |
                          NI_GPCT_COUNTING_DIRECTION_DOWN_BITS | NI_GPCT_LOAD_B_SELECT_BIT |
                          NI_GPCT_STOP_ON_GATE_BITS | NI_GPCT_NO_HARDWARE_DISARM_BITS;
    check(api_->set_counter_mode(dev_, s, 0, mode), "set PWM counter mode");
    check(api_->set_clock_source(dev_, s, 0, NI_GPCT_TIMEBASE_1_CLOCK_SRC_BITS, 50),
          "set PWM counter clock");
    writePwm(0.0);
    check(api_->arm(dev_, s, NI_GPCT_ARM_IMMEDIATE), "arm PWM counter");
  }

  if (map_.encoder.mode == EncoderMode::kNiGpctX4) {
    // comedi demo gpct_encoder.c: quadrature x4, direction from the A/B phase.
    const unsigned s = map_.encoder.subdevice;
    check(api_->reset(dev_, s), "reset encoder counter");
    check(api_->set_gate_source(dev_, s, 0, 0, NI_GPCT_DISABLED_GATE_SELECT),
          "disable encoder gate");
    check(api_->set_counter_mode(dev_, s, 0,
                                 NI_GPCT_COUNTING_MODE_QUADRATURE_X4_BITS |
                                     NI_GPCT_COUNTING_DIRECTION_HW_UP_DOWN_BITS),
          "set encoder counter to quadrature x4");
  }
}

void ComediBackend::setBridge(int in1, int in2) {
  const auto& d = map_.direction;
  check(api_->dio_write(dev_, d.subdevice, d.in1, static_cast<unsigned>(in1)), "write IN1");
  check(api_->dio_write(dev_, d.subdevice, d.in2, static_cast<unsigned>(in2)), "write IN2");
  direction_ = in1 != 0 ? 1 : (in2 != 0 ? -1 : 0);
}

void ComediBackend::writePwm(double magnitude) {
  if (map_.pwm.kind == PwmKind::kPwmSubdevice) {
    const auto value = static_cast<lsampl_t>(std::lround(magnitude * pwm_maxdata_));
    check(api_->data_write(dev_, map_.pwm.subdevice, map_.pwm.channel, 0, 0, value),
          "write PWM duty");
    return;
  }
  // Counter pulse: at least one tick low and high (the counter cannot hold a 0 % or 100 % duty;
  // duty 0 is made exact by the direction lines, which are both low then).
  const unsigned period_ticks = (map_.pwm.period_ns + 25) / 50;
  const auto up = static_cast<unsigned>(std::clamp<long>(std::lround(magnitude * period_ticks), 1,
                                                         static_cast<long>(period_ticks) - 1));
  const unsigned down = period_ticks - up;
  const unsigned s = map_.pwm.subdevice;
  check(api_->data_write(dev_, s, 1, 0, 0, down), "write PWM low time");
  check(api_->data_write(dev_, s, 2, 0, 0, up), "write PWM high time");
}

double ComediBackend::readVolts(const AnalogChannel& ch, const Analog& a) {
  lsampl_t raw = 0;
  check(api_->data_read(dev_, ch.subdevice, ch.channel, ch.range, toAref(ch.aref), &raw),
        "read analog input " + std::to_string(ch.subdevice) + "/" + std::to_string(ch.channel));
  if (raw == 0 || raw == a.maxdata) {
    throw DeviceError(device_ + ": analog input " + std::to_string(ch.subdevice) + "/" +
                      std::to_string(ch.channel) + " saturated (raw " + std::to_string(raw) + ")");
  }
  return api_->to_phys(raw, static_cast<comedi_range*>(a.range), a.maxdata);
}

void ComediBackend::start() {
  if (dev_ == nullptr) throw DeviceError(device_ + ": start() before configure()");
  setBridge(0, 0);
  writePwm(0.0);
  if (map_.direction.standby) {
    check(api_->dio_write(dev_, map_.direction.subdevice, *map_.direction.standby, 1),
          "write STBY high");
  }
  // Zero the Hall sensor with the motor off (ACS712 zero drifts with supply and temperature):
  // mean of 50 readings 1 ms apart, which also averages the 93 Hz-filtered noise.
  constexpr int kZeroSamples = 50;
  double sum_v = 0.0;
  for (int i = 0; i < kZeroSamples; ++i) {
    sum_v += readVolts(map_.current, current_);
    const timespec ms{0, 1'000'000};
    nanosleep(&ms, nullptr);
  }
  current_zero_v_ = sum_v / kZeroSamples;
  if (std::abs(current_zero_v_ - map_.sensors.current_zero_v) > map_.sensors.max_zero_offset_v) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "current sensor reads %.3f V with the motor off, expected %.3f ± %.3f V",
                  current_zero_v_, map_.sensors.current_zero_v, map_.sensors.max_zero_offset_v);
    throw DeviceError(device_ + ": " + buf +
                      ": is the ACS712 powered and wired to the channel the map names?");
  }
  if (map_.encoder.mode == EncoderMode::kNiGpctX4) {
    check(api_->data_write(dev_, map_.encoder.subdevice, 0, 0, 0, 0), "zero encoder counter");
    check(api_->arm(dev_, map_.encoder.subdevice, NI_GPCT_ARM_IMMEDIATE), "arm encoder counter");
  }
  lsampl_t raw = 0;
  check(api_->data_read(dev_, map_.encoder.subdevice, map_.encoder.channel, 0, 0, &raw),
        "read encoder counter");
  last_raw_counts_ = raw;
  counts_ = 0;
  t0_s_ = monotonicS();
  started_ = true;
}

Sample ComediBackend::read() {
  if (!started_) throw DeviceError(device_ + ": read() before start()");
  Sample s;
  s.time_s = monotonicS() - t0_s_;
  const double current_v = readVolts(map_.current, current_);
  const double supply_adc_v = readVolts(map_.supply, supply_);
  s.current_a =
      map_.sensors.current_sign * (current_v - current_zero_v_) / map_.sensors.current_v_per_a;
  s.supply_v = map_.sensors.supply_gain * supply_adc_v;
  lsampl_t raw = 0;
  check(api_->data_read(dev_, map_.encoder.subdevice, map_.encoder.channel, 0, 0, &raw),
        "read encoder counter");
  // Unwrap the counter modulo its width (maxdata + 1): the step between two ticks is far smaller
  // than half the range (1 MHz max count rate, section 5.3.2).
  const std::uint64_t modulus = static_cast<std::uint64_t>(counter_maxdata_) + 1;
  std::uint64_t step = (static_cast<std::uint64_t>(raw) + modulus - last_raw_counts_) % modulus;
  auto delta = static_cast<std::int64_t>(step);
  if (step >= modulus / 2) delta -= static_cast<std::int64_t>(modulus);
  last_raw_counts_ = raw;
  counts_ += map_.sensors.encoder_sign * delta;
  s.encoder_counts = counts_;
  return s;
}

void ComediBackend::write(double duty) {
  if (!started_) throw DeviceError(device_ + ": write() before start()");
  const int dir = duty > 0.0 ? 1 : (duty < 0.0 ? -1 : 0);
  const double magnitude = std::min(std::abs(duty), 1.0);
  if (dir == 0) {
    setBridge(0, 0);
    writePwm(0.0);
    return;
  }
  if (dir != direction_) {
    // Lower the duty before reversing so the bridge never drives the old way at the new duty.
    writePwm(0.0);
    setBridge(dir > 0 ? 1 : 0, dir > 0 ? 0 : 1);
  }
  writePwm(magnitude);
}

void ComediBackend::stop() {
  if (dev_ == nullptr) return;
  std::string errors;
  auto attempt = [&](const char* what, auto&& f) {
    try {
      f();
    } catch (const DeviceError& e) {
      errors += std::string(errors.empty() ? "" : "; ") + what + ": " + e.what();
    }
  };
  attempt("PWM", [&] { writePwm(0.0); });
  attempt("IN1/IN2", [&] { setBridge(0, 0); });
  if (map_.direction.standby) {
    attempt("STBY", [&] {
      check(api_->dio_write(dev_, map_.direction.subdevice, *map_.direction.standby, 0),
            "write STBY low");
    });
  }
  closeDevice();
  started_ = false;
  if (!errors.empty()) throw DeviceError(device_ + ": could not stop the motor: " + errors);
}

void ComediBackend::closeDevice() noexcept {
  if (dev_ != nullptr) {
    api_->close(dev_);
    dev_ = nullptr;
  }
}

void ComediBackend::describe(TrialMetadata& metadata) const {
  metadata.set("backend", "comedi");
  metadata.set("device", device_);
  metadata.set("driver", driver_);
  metadata.set("board", board_);
  metadata.set("channel_map", map_.source);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6f", current_zero_v_);
  metadata.set("current_zero_v", buf);
}

std::vector<ComediDeviceInfo> listComediDevices(const ComediApi& api,
                                                const std::optional<ChannelMap>& map,
                                                const std::filesystem::path& dev_dir) {
  std::vector<ComediDeviceInfo> out;
  const std::regex name("comedi[0-9]+");
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dev_dir, ec)) {
    if (std::regex_match(e.path().filename().string(), name)) {
      ComediDeviceInfo info;
      info.path = e.path();
      out.push_back(std::move(info));
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    const auto num = [](const std::filesystem::path& p) {
      return std::stoi(p.filename().string().substr(6));
    };
    return num(a.path) < num(b.path);
  });
  for (auto& d : out) {
    comedi_t* dev = api.open(d.path.c_str());
    if (dev == nullptr) {
      d.open_error = api.strerror(api.errno_());
      continue;
    }
    const char* driver = api.get_driver_name(dev);
    const char* board = api.get_board_name(dev);
    d.driver = driver != nullptr ? driver : "";
    d.board = board != nullptr ? board : "";
    d.subdevices = api.get_n_subdevices(dev);
    if (map) d.problems = channelMapProblems(api, dev, *map);
    api.close(dev);
  }
  return out;
}

}  // namespace rapid::daq
