#include "daq/backend_comedi.h"

#include <poll.h>
#include <time.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <regex>
#include <utility>

#include "base/numeric.h"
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

static_assert(COMEDI_MAX_NUM_POLYNOMIAL_COEFFICIENTS == 4,
              "ComediBackend::Analog holds comedi_polynomial_t's four coefficients");

std::string sub(unsigned subdevice) {
  return "subdevice " + std::to_string(subdevice);
}

const char* commandTestMessage(int rc) {
  switch (rc) {
    case 1:
      return "invalid trigger source";
    case 2:
      return "trigger source conflict";
    case 3:
      return "invalid argument";
    case 4:
      return "argument conflict";
    case 5:
      return "invalid channel list";
    default:
      return "unknown result";
  }
}

std::string hz(unsigned period_ns) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g Hz", 1e9 / static_cast<double>(period_ns));
  return buf;
}

/// A continuous, timer-paced comedi command that scans current then supply once per sample
/// period, tested with comedi_command_test but not started; `refusal` says why there is none.
struct CommandPlan {
  std::string refusal;
  comedi_cmd cmd{};
  unsigned period_ns = 0;
  std::size_t sample_bytes = 2;
};

/// `chanlist` (two entries) must outlive the plan's command.
CommandPlan planCommand(const ComediApi& api, comedi_t* dev, const ChannelMap& map,
                        double sample_rate_hz, unsigned* chanlist) {
  CommandPlan p;
  const unsigned s = map.current.subdevice;
  if (map.supply.subdevice != s) {
    p.refusal = "current (" + sub(s) + ") and supply (" + sub(map.supply.subdevice) +
                ") are on different subdevices, and one command scans one subdevice";
    return p;
  }
  const int flags = api.get_subdevice_flags(dev, s);
  if (flags < 0) {
    p.refusal =
        "cannot read the flags of analog-input " + sub(s) + ": " + api.strerror(api.errno_());
    return p;
  }
  if ((flags & SDF_CMD_READ) == 0) {
    p.refusal = "analog-input " + sub(s) + " does not support commands (no SDF_CMD_READ)";
    return p;
  }
  p.sample_bytes = (flags & SDF_LSAMPL) != 0 ? sizeof(lsampl_t) : sizeof(sampl_t);
  const double period = 1e9 / sample_rate_hz;
  const double rounded = std::round(period);
  if (!std::isfinite(period) || rounded < 1.0 || rounded > static_cast<double>(UINT_MAX) ||
      std::abs(period - rounded) > 1e-6) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "a sample period of 1/%g s is not a whole number of ns",
                  sample_rate_hz);
    p.refusal = buf;
    return p;
  }
  p.period_ns = static_cast<unsigned>(rounded);
  if (api.get_cmd_generic_timed(dev, s, &p.cmd, 2, p.period_ns) < 0) {
    p.refusal = "comedi_get_cmd_generic_timed found no timed command for " + sub(s) + ": " +
                api.strerror(api.errno_());
    return p;
  }
  chanlist[0] = CR_PACK(map.current.channel, map.current.range, toAref(map.current.aref));
  chanlist[1] = CR_PACK(map.supply.channel, map.supply.range, toAref(map.supply.aref));
  p.cmd.subdev = s;
  p.cmd.chanlist = chanlist;
  p.cmd.chanlist_len = 2;
  p.cmd.scan_end_src = TRIG_COUNT;
  p.cmd.scan_end_arg = 2;
  p.cmd.stop_src = TRIG_NONE;  // continuous until comedi_cancel
  p.cmd.stop_arg = 0;
  p.cmd.flags |= CMDF_WAKE_EOS;  // data readable at the end of every scan, not per buffer chunk
  // comedi_command_test adjusts what it cannot do and says so; a sane command passes by the
  // second or third test (comedilib demo/cmd.c).
  int rc = 0;
  for (int pass = 0; pass < 3; ++pass) {
    rc = api.command_test(dev, &p.cmd);
    if (rc <= 0) break;
  }
  if (rc < 0) {
    p.refusal = "comedi_command_test failed on " + sub(s) + ": " + api.strerror(api.errno_());
    return p;
  }
  if (rc > 0) {
    p.refusal = std::string("the board does not accept a continuous timed command on ") + sub(s) +
                " (comedi_command_test: " + commandTestMessage(rc) + ")";
    return p;
  }
  if (p.cmd.scan_begin_src != TRIG_TIMER) {
    p.refusal = "the board does not start its scans from a timer on " + sub(s);
    return p;
  }
  if (p.cmd.scan_begin_arg != p.period_ns) {
    p.refusal = "the board cannot scan every " + std::to_string(p.period_ns) + " ns (" +
                hz(p.period_ns) + "); the nearest period it offers is " +
                std::to_string(p.cmd.scan_begin_arg) + " ns (" + hz(p.cmd.scan_begin_arg) + ")";
    return p;
  }
  if (p.cmd.stop_src != TRIG_NONE || p.cmd.chanlist_len != 2 || p.cmd.scan_end_arg != 2) {
    p.refusal = "the board cannot run a continuous two-channel command on " + sub(s);
    return p;
  }
  return p;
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
    : device_(std::move(device)),
      map_(std::move(map)),
      api_(&api),
      cmd_(std::make_unique<comedi_cmd>()) {}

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
  if (use_command_) {
    c.description += ", hardware-paced (comedi command, " + std::to_string(period_ns_) + " ns)";
  } else if (!driver_.empty()) {
    c.description += ", software-paced" + (pacing_note_.empty() ? "" : " (" + pacing_note_ + ")");
  }
  c.needs_wall_clock = true;
  c.hardware_paced = use_command_;  // decided by configure()
  c.max_sample_rate_hz = 1000.0;    // the loop does instructions per tick either way
  c.encoder_cpr = map_.sensors.encoder_cpr;
  return c;
}

void ComediBackend::configure(const AcquisitionConfig& config) {
  closeDevice();
  use_command_ = false;
  command_running_ = false;
  pacing_note_.clear();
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
  // Refusals that need the open device, still before any output is touched.
  try {
    loadConverters();
    if (map_.pacing != Pacing::kSoftware) {
      const CommandPlan plan =
          planCommand(*api_, dev_, map_, config.sample_rate_hz, chanlist_.data());
      if (plan.refusal.empty()) {
        *cmd_ = plan.cmd;
        cmd_->chanlist = chanlist_.data();
        period_ns_ = plan.period_ns;
        sample_bytes_ = plan.sample_bytes;
        use_command_ = true;
      } else if (map_.pacing == Pacing::kCommand) {
        throw DeviceError(device_ + " (" + driver_ + " " + board_ + "): the channel map " +
                          map_.source + " asks for \"pacing\": \"command\", but " + plan.refusal);
      } else {
        pacing_note_ = "no comedi command: " + plan.refusal;
      }
    }
  } catch (...) {
    closeDevice();
    throw;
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

void ComediBackend::loadConverters() {
  // comedilib's calibration file, parsed once for both channels and released on every path.
  struct Calibration {
    explicit Calibration(const ComediApi* a) : api(a) {}
    Calibration(const Calibration&) = delete;
    Calibration& operator=(const Calibration&) = delete;
    const ComediApi* api;
    comedi_calibration_t* parsed = nullptr;
    std::string path;
    ~Calibration() {
      if (parsed != nullptr) api->cleanup_calibration(parsed);
    }
  } cal(api_);
  const std::array<std::pair<const AnalogChannel*, Analog*>, 2> analog{
      {{&map_.current, &current_}, {&map_.supply, &supply_}}};
  for (auto [ch, a] : analog) {
    const std::string what = "analog input " + std::to_string(ch->subdevice) + "/" +
                             std::to_string(ch->channel) + " range " + std::to_string(ch->range);
    a->maxdata = api_->get_maxdata(dev_, ch->subdevice, ch->channel);
    if (a->maxdata == 0) fail("maxdata 0 on subdevice " + std::to_string(ch->subdevice));
    const int flags = api_->get_subdevice_flags(dev_, ch->subdevice);
    if (flags < 0) fail("read the flags of " + sub(ch->subdevice));
    comedi_polynomial_t poly{};
    if ((flags & SDF_SOFT_CALIBRATED) != 0) {
      if (cal.parsed == nullptr) {
        char* path = api_->get_default_calibration_path(dev_);
        if (path == nullptr) {
          throw DeviceError(device_ + ": analog-input " + sub(ch->subdevice) +
                            " is software-calibrated, but comedilib names no calibration file "
                            "for it: run `comedi_soft_calibrate -f " +
                            device_ + "` (as root), then retry");
        }
        cal.path = path;
        std::free(path);  // comedilib allocates it with malloc
        cal.parsed = api_->parse_calibration_file(cal.path.c_str());
        if (cal.parsed == nullptr) {
          throw DeviceError(device_ + ": analog-input " + sub(ch->subdevice) +
                            " is software-calibrated and there is no readable calibration file " +
                            cal.path + ": run `comedi_soft_calibrate -f " + device_ +
                            "` (as root) once for this board, then retry");
        }
      }
      if (api_->get_softcal_converter(ch->subdevice, ch->channel, ch->range, COMEDI_TO_PHYSICAL,
                                      cal.parsed, &poly) < 0) {
        throw DeviceError(device_ + ": the calibration file " + cal.path + " has no entry for " +
                          what + ": rerun `comedi_soft_calibrate -f " + device_ + "` (as root)");
      }
    } else if (api_->get_hardcal_converter(dev_, ch->subdevice, ch->channel, ch->range,
                                           COMEDI_TO_PHYSICAL, &poly) < 0) {
      fail("no raw-to-volts conversion for " + what);
    }
    if (poly.order >= COMEDI_MAX_NUM_POLYNOMIAL_COEFFICIENTS) {
      throw DeviceError(device_ + ": conversion polynomial of order " + std::to_string(poly.order) +
                        " for " + what);
    }
    std::copy(std::begin(poly.coefficients), std::end(poly.coefficients), a->coefficients.begin());
    a->expansion_origin = poly.expansion_origin;
    a->order = poly.order;
  }
  calibration_ = cal.parsed != nullptr ? "soft (" + cal.path + ")" : "hard";
}

double ComediBackend::toVolts(const AnalogChannel& ch, const Analog& a, std::uint32_t raw) const {
  if (raw == 0 || raw >= a.maxdata) {
    throw DeviceError(device_ + ": analog input " + std::to_string(ch.subdevice) + "/" +
                      std::to_string(ch.channel) + " saturated (raw " + std::to_string(raw) + ")");
  }
  comedi_polynomial_t poly{};
  std::copy(a.coefficients.begin(), a.coefficients.end(), std::begin(poly.coefficients));
  poly.expansion_origin = a.expansion_origin;
  poly.order = a.order;
  return api_->to_physical(raw, &poly);
}

double ComediBackend::readVolts(const AnalogChannel& ch, const Analog& a) {
  lsampl_t raw = 0;
  check(api_->data_read(dev_, ch.subdevice, ch.channel, ch.range, toAref(ch.aref), &raw),
        "read analog input " + std::to_string(ch.subdevice) + "/" + std::to_string(ch.channel));
  return toVolts(ch, a, raw);
}

void ComediBackend::startCommand() {
  const unsigned s = map_.current.subdevice;
  // The command's data come through read() on the device file: make the AI subdevice the
  // device's read subdevice (it usually is already; older kernels cannot change it).
  if (api_->get_read_subdevice(dev_) != static_cast<int>(s)) {
    check(api_->set_read_subdevice(dev_, s), "make " + sub(s) + " the read subdevice");
  }
  if (api_->fileno(dev_) < 0) fail("no file descriptor for the command's data");
  check(api_->command(dev_, cmd_.get()), "start the comedi command on " + sub(s));
  command_running_ = true;
  scan_index_ = 0;
}

void ComediBackend::readScan(std::uint32_t& current_raw, std::uint32_t& supply_raw) {
  const int fd = api_->fileno(dev_);
  std::array<unsigned char, 2 * sizeof(lsampl_t)> buf{};
  const std::size_t want = 2 * sample_bytes_;
  std::size_t got = 0;
  const double give_up = base::monotonicS() + 1.0;
  const std::string scan = "scan " + std::to_string(scan_index_);
  while (got < want) {  // a scan may come in pieces: keep reading until it is whole
    const double left_s = give_up - base::monotonicS();
    pollfd p{fd, POLLIN, 0};
    const int rc = left_s <= 0.0 ? 0 : api_->poll(&p, 1, static_cast<int>(std::ceil(left_s * 1e3)));
    if (rc < 0) {
      if (errno == EINTR) continue;  // a signal: the session polls its stop flag after read()
      throw DeviceError(device_ + ": poll() on the command's data failed: " + std::strerror(errno));
    }
    if (rc == 0) {
      throw DeviceError(device_ + ": no scan from the board's sample clock within 1 s (" + scan +
                        ")");
    }
    const ssize_t n = api_->read(fd, buf.data() + got, want - got);
    if (n > 0) {
      got += static_cast<std::size_t>(n);
      continue;
    }
    if (n == 0) {
      throw DeviceError(device_ + ": the comedi command ended (end of data at " + scan +
                        "): the board stopped acquiring");
    }
    const int err = errno;
    if (err == EINTR || err == EAGAIN) continue;
    if (err == EPIPE) {
      throw DeviceError(device_ + ": comedi buffer overflow at " + scan +
                        " (EPIPE): the board's scans were not read in time");
    }
    throw DeviceError(device_ + ": reading " + scan +
                      " of the comedi command failed: " + std::strerror(err));
  }
  const auto sample = [&](std::size_t i) -> std::uint32_t {
    if (sample_bytes_ == sizeof(lsampl_t)) {
      lsampl_t v = 0;
      std::memcpy(&v, buf.data() + i * sizeof v, sizeof v);
      return v;
    }
    sampl_t v = 0;
    std::memcpy(&v, buf.data() + i * sizeof v, sizeof v);
    return v;
  };
  current_raw = sample(0);  // chanlist order: current, supply
  supply_raw = sample(1);
}

std::int64_t ComediBackend::readEncoder() {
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
  return counts_;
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
  // Last: once the command runs, the analog-input subdevice is busy (no more data_read on it).
  if (use_command_) startCommand();
  t0_s_ = base::monotonicS();
  started_ = true;
}

Sample ComediBackend::read() {
  if (!started_) throw DeviceError(device_ + ": read() before start()");
  Sample s;
  double current_v = 0.0;
  double supply_adc_v = 0.0;
  if (command_running_) {
    std::uint32_t current_raw = 0;
    std::uint32_t supply_raw = 0;
    readScan(current_raw, supply_raw);
    // The board's clock: scan k began k periods after the command started (integer ns, then
    // one correctly rounded division, so time_s is exactly k/rate for a whole-ns period).
    s.time_s = static_cast<double>(scan_index_ * period_ns_) / 1e9;
    ++scan_index_;
    current_v = toVolts(map_.current, current_, current_raw);
    supply_adc_v = toVolts(map_.supply, supply_, supply_raw);
  } else {
    s.time_s = base::monotonicS() - t0_s_;
    current_v = readVolts(map_.current, current_);
    supply_adc_v = readVolts(map_.supply, supply_);
  }
  s.current_a =
      map_.sensors.current_sign * (current_v - current_zero_v_) / map_.sensors.current_v_per_a;
  s.supply_v = map_.sensors.supply_gain * supply_adc_v;
  // Hardware pacing: the counter is read now, after the scan was delivered (see the header).
  s.encoder_counts = readEncoder();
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
  if (command_running_) {
    // The board's clock first: nothing may keep the analog-input subdevice busy after the run.
    attempt("command", [&] {
      check(api_->cancel(dev_, map_.current.subdevice), "cancel the comedi command");
    });
    command_running_ = false;
  }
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
  metadata.set("pacing", use_command_ ? "command" : "software");
  if (use_command_) {
    metadata.set("sample_clock", "board timer, " + std::to_string(period_ns_) + " ns");
  }
  if (!pacing_note_.empty()) metadata.set("pacing_note", pacing_note_);
  metadata.set("calibration", calibration_);
}

std::vector<ComediDeviceInfo> listComediDevices(const ComediApi& api,
                                                const std::optional<ChannelMap>& map,
                                                const std::filesystem::path& dev_dir,
                                                double sample_rate_hz) {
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
    if (map && d.problems.empty()) {
      if (map->pacing == Pacing::kSoftware) {
        d.pacing = "software (the channel map asks for it)";
      } else {
        std::array<unsigned, 2> chanlist{};
        const CommandPlan plan = planCommand(api, dev, *map, sample_rate_hz, chanlist.data());
        if (plan.refusal.empty()) {
          d.pacing = "command (the board's timer, every " + std::to_string(plan.period_ns) + " ns)";
        } else if (map->pacing == Pacing::kCommand) {
          d.problems.push_back("\"pacing\": \"command\" refused: " + plan.refusal);
        } else {
          d.pacing = "software (" + plan.refusal + ")";
        }
      }
    }
    api.close(dev);
  }
  return out;
}

}  // namespace rapid::daq
