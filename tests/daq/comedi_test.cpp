// The comedi backend against a FAKE comedi device: a ComediApi table whose functions simulate an
// NI PCI-6221 (ni_pcimio) at the level the backend sees it (subdevice types and flags, range
// conversion, calibration, raw codes, counters, DIO lines, a comedi command whose scans come
// through a fake file descriptor), with failures on request. The fake converts and tests
// commands itself; it never calls libcomedi.

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "daq/backend_comedi.h"
#include "daq/channel_map.h"
#include "daq/comedi_api.h"
#include "daq/session.h"
#include "daq/trial_file.h"
#include "tests/temp_dir.h"

namespace rapid::daq {
namespace {

using rapid::testing::TempDir;
using ::testing::HasSubstr;

struct FakeBoard {
  bool open_fails = false;
  std::string driver = "ni_pcimio";
  std::string board = "pci-6221";
  // ni_pcimio numbering: 0 AI, 1 AO, 2 DIO, 3..10 other, 11 and 12 counters.
  std::vector<int> types = {COMEDI_SUBD_AI,      COMEDI_SUBD_AO,     COMEDI_SUBD_DIO,
                            COMEDI_SUBD_UNUSED,  COMEDI_SUBD_UNUSED, COMEDI_SUBD_UNUSED,
                            COMEDI_SUBD_UNUSED,  COMEDI_SUBD_UNUSED, COMEDI_SUBD_UNUSED,
                            COMEDI_SUBD_UNUSED,  COMEDI_SUBD_UNUSED, COMEDI_SUBD_COUNTER,
                            COMEDI_SUBD_COUNTER, COMEDI_SUBD_PWM};
  comedi_range range{-10.0, 10.0, UNIT_volt};
  /// The default board has no commands and no calibration file (software pacing, hardware
  /// range conversion); realisticPci6221() adds what the real M-series board reports.
  int ai_flags = SDF_READABLE | SDF_GROUND | SDF_COMMON | SDF_DIFF;
  lsampl_t ai_maxdata = 65535;
  lsampl_t counter_maxdata = 0xFFFFFFFFU;
  lsampl_t pwm_maxdata = 1000;
  double current_v = 2.5;     ///< what the current channel sees
  double supply_adc_v = 6.0;  ///< what the supply channel sees
  lsampl_t counter = 0;
  lsampl_t counter_step = 0;     ///< added to `counter` (modulo its width) after every read of it
  int reads_until_failure = -1;  ///< data_read calls that succeed before EIO (-1 = never)
  int last_errno = 0;
  bool is_open = false;
  std::map<std::pair<unsigned, unsigned>, unsigned> dio;
  std::map<std::pair<unsigned, unsigned>, lsampl_t> written;  ///< last data_write per sub/chan
  std::vector<std::string> log;

  // Calibration (SDF_SOFT_CALIBRATED boards).
  bool cal_file_exists = true;
  std::string cal_path = "/var/lib/comedi/calibrations/ni_pcimio_pci-6221_comedi0";
  double softcal_gain = 1.0;  ///< the calibration file's gain relative to the range table
  int cal_parsed = 0, cal_cleaned = 0;

  // Commands: the board can make scan periods that are whole multiples of timebase_ns.
  unsigned timebase_ns = 50;  ///< NI M series: 20 MHz
  bool timer_scans = true;    ///< false: scans only follow each other (no scan timer)
  int command_tests = 0;
  comedi_cmd started{};
  std::vector<unsigned> started_chanlist;
  bool command_running = false;
  int read_subdevice = 0;
  // The command's data stream.
  std::deque<unsigned char> stream;
  std::size_t scans_produced = 0;
  std::optional<std::size_t> poll_timeout_at_scan;  ///< poll() says "no data" when it is due
  std::optional<std::size_t> read_error_at_scan;    ///< read() fails when it is due
  int read_errno = EIO;
  bool read_error_pending = false;
  std::size_t read_chunk = 64;  ///< at most this many bytes per read() (short reads)
  int read_calls = 0;
  bool realtime_clock = false;  ///< poll() waits until the scan is due on the board's clock
  timespec command_started{};
};

FakeBoard g_board;
char g_handle_token;
comedi_calibration_t g_calibration{};

comedi_t* handle() {
  return reinterpret_cast<comedi_t*>(&g_handle_token);
}

lsampl_t toRaw(double v) {
  const double x = (v - g_board.range.min) / (g_board.range.max - g_board.range.min);
  return static_cast<lsampl_t>(std::lround(std::clamp(x, 0.0, 1.0) * g_board.ai_maxdata));
}

/// The board's linear range conversion as a first-order polynomial, times `gain`.
comedi_polynomial_t rangePolynomial(double gain) {
  comedi_polynomial_t p{};
  p.order = 1;
  p.expansion_origin = 0.0;
  p.coefficients[0] = g_board.range.min;
  p.coefficients[1] = gain * (g_board.range.max - g_board.range.min) / g_board.ai_maxdata;
  return p;
}

bool isAi(unsigned s) {
  return s < g_board.types.size() && g_board.types[s] == COMEDI_SUBD_AI;
}

/// Appends one scan (current, supply) of raw codes to the stream, in the subdevice's width.
void produceScan() {
  if (g_board.read_error_at_scan == g_board.scans_produced) {
    g_board.read_error_pending = true;
    return;
  }
  for (const double v : {g_board.current_v, g_board.supply_adc_v}) {
    const lsampl_t raw = toRaw(v);
    unsigned char bytes[sizeof(lsampl_t)];
    std::size_t n = sizeof(sampl_t);
    if ((g_board.ai_flags & SDF_LSAMPL) != 0) {
      std::memcpy(bytes, &raw, sizeof raw);
      n = sizeof raw;
    } else {
      const auto narrow = static_cast<sampl_t>(raw);
      std::memcpy(bytes, &narrow, sizeof narrow);
    }
    g_board.stream.insert(g_board.stream.end(), bytes, bytes + n);
  }
  ++g_board.scans_produced;
}

const ComediApi& fakeApi() {
  static const ComediApi api = [] {
    ComediApi a{};
    a.open = [](const char*) -> comedi_t* {
      if (g_board.open_fails) {
        g_board.last_errno = ENOENT;
        return nullptr;
      }
      g_board.is_open = true;
      return handle();
    };
    a.close = [](comedi_t*) {
      g_board.is_open = false;
      g_board.log.push_back("close");
      return 0;
    };
    a.errno_ = [] { return g_board.last_errno; };
    a.strerror = [](int e) -> const char* { return e == ENOENT ? "No such device" : "I/O error"; };
    a.get_driver_name = [](comedi_t*) { return g_board.driver.c_str(); };
    a.get_board_name = [](comedi_t*) { return g_board.board.c_str(); };
    a.get_n_subdevices = [](comedi_t*) { return static_cast<int>(g_board.types.size()); };
    a.get_subdevice_type = [](comedi_t*, unsigned s) { return g_board.types.at(s); };
    a.get_subdevice_flags = [](comedi_t*, unsigned s) {
      return isAi(s) ? g_board.ai_flags : SDF_READABLE | SDF_WRITABLE;
    };
    a.get_n_channels = [](comedi_t*, unsigned s) {
      return g_board.types.at(s) == COMEDI_SUBD_AI ? 16 : (s == 2 ? 8 : 1);
    };
    a.get_n_ranges = [](comedi_t*, unsigned, unsigned) { return 4; };
    a.get_maxdata = [](comedi_t*, unsigned s, unsigned) {
      const int t = g_board.types.at(s);
      return t == COMEDI_SUBD_AI
                 ? g_board.ai_maxdata
                 : (t == COMEDI_SUBD_PWM ? g_board.pwm_maxdata : g_board.counter_maxdata);
    };
    a.data_read = [](comedi_t*, unsigned s, unsigned c, unsigned, unsigned, lsampl_t* d) {
      if (isAi(s) && g_board.command_running) {
        g_board.last_errno = EBUSY;  // a running command owns the analog-input subdevice
        return -1;
      }
      if (g_board.reads_until_failure == 0) {
        g_board.last_errno = EIO;
        return -1;
      }
      if (g_board.reads_until_failure > 0) --g_board.reads_until_failure;
      if (g_board.types.at(s) == COMEDI_SUBD_AI) {
        *d = toRaw(c == 0 ? g_board.current_v : g_board.supply_adc_v);
      } else {
        *d = g_board.counter;
        const std::uint64_t width = std::uint64_t{g_board.counter_maxdata} + 1;
        g_board.counter =
            static_cast<lsampl_t>((std::uint64_t{g_board.counter} + g_board.counter_step) % width);
      }
      return 1;
    };
    a.data_write = [](comedi_t*, unsigned s, unsigned c, unsigned, unsigned, lsampl_t d) {
      g_board.written[{s, c}] = d;
      g_board.log.push_back("write " + std::to_string(s) + "/" + std::to_string(c) + "=" +
                            std::to_string(d));
      return 1;
    };
    a.dio_config = [](comedi_t*, unsigned, unsigned, unsigned) { return 0; };
    a.dio_write = [](comedi_t*, unsigned s, unsigned c, unsigned bit) {
      g_board.dio[{s, c}] = bit;
      g_board.log.push_back("dio " + std::to_string(c) + "=" + std::to_string(bit));
      return 1;
    };
    a.do_insn = [](comedi_t*, comedi_insn* insn) {
      g_board.log.push_back("insn " + std::to_string(insn->data[0]));
      return 1;
    };
    a.reset = [](comedi_t*, unsigned) { return 0; };
    a.arm = [](comedi_t*, unsigned s, unsigned) {
      g_board.log.push_back("arm " + std::to_string(s));
      return 0;
    };
    a.set_counter_mode = [](comedi_t*, unsigned, unsigned, unsigned) { return 0; };
    a.set_gate_source = [](comedi_t*, unsigned, unsigned, unsigned, unsigned) { return 0; };
    a.set_clock_source = [](comedi_t*, unsigned, unsigned, unsigned, unsigned) { return 0; };

    // Calibration: a file exists or not; its polynomial carries softcal_gain.
    a.get_default_calibration_path = [](comedi_t*) { return ::strdup(g_board.cal_path.c_str()); };
    a.parse_calibration_file = [](const char* path) -> comedi_calibration_t* {
      if (!g_board.cal_file_exists || g_board.cal_path != path) return nullptr;
      ++g_board.cal_parsed;
      return &g_calibration;
    };
    a.cleanup_calibration = [](comedi_calibration_t* c) {
      if (c == &g_calibration) ++g_board.cal_cleaned;
    };
    a.get_softcal_converter = [](unsigned s, unsigned, unsigned, comedi_conversion_direction dir,
                                 const comedi_calibration_t* c, comedi_polynomial_t* p) {
      if (c != &g_calibration || !isAi(s) || dir != COMEDI_TO_PHYSICAL) return -1;
      *p = rangePolynomial(g_board.softcal_gain);
      return 0;
    };
    a.get_hardcal_converter = [](comedi_t*, unsigned s, unsigned, unsigned,
                                 comedi_conversion_direction dir, comedi_polynomial_t* p) {
      // As comedilib: no hardware conversion for a software-calibrated subdevice.
      if (!isAi(s) || dir != COMEDI_TO_PHYSICAL || (g_board.ai_flags & SDF_SOFT_CALIBRATED) != 0) {
        return -1;
      }
      *p = rangePolynomial(1.0);
      return 0;
    };
    // Independent of libcomedi: the polynomial comedi_to_physical documents,
    // sum of c_i (x - origin)^i.
    a.to_physical = [](lsampl_t d, const comedi_polynomial_t* p) {
      double value = 0.0;
      double term = 1.0;
      for (unsigned i = 0; i <= p->order; ++i) {
        value += p->coefficients[i] * term;
        term *= static_cast<double>(d) - p->expansion_origin;
      }
      return value;
    };

    // Commands, the way a timer-paced board tests them.
    a.get_cmd_generic_timed = [](comedi_t*, unsigned s, comedi_cmd* cmd, unsigned n,
                                 unsigned period_ns) {
      if (!isAi(s) || (g_board.ai_flags & SDF_CMD_READ) == 0) {
        g_board.last_errno = EIO;
        return -1;
      }
      *cmd = comedi_cmd{};
      cmd->subdev = s;
      cmd->start_src = TRIG_NOW;
      cmd->scan_begin_src = TRIG_TIMER;
      cmd->scan_begin_arg = period_ns;
      cmd->convert_src = TRIG_TIMER;
      cmd->convert_arg = 4000;
      cmd->scan_end_src = TRIG_COUNT;
      cmd->scan_end_arg = n;
      cmd->stop_src = TRIG_COUNT;
      cmd->stop_arg = 2;
      cmd->chanlist_len = n;
      return 0;
    };
    a.command_test = [](comedi_t*, comedi_cmd* cmd) {
      ++g_board.command_tests;
      if (!g_board.timer_scans && cmd->scan_begin_src != TRIG_FOLLOW) {
        cmd->scan_begin_src = TRIG_FOLLOW;
        cmd->scan_begin_arg = 0;
        return 1;
      }
      if (cmd->scan_begin_src == TRIG_TIMER) {
        const unsigned tb = g_board.timebase_ns;
        const unsigned nearest = (cmd->scan_begin_arg + tb / 2) / tb * tb;
        if (nearest != cmd->scan_begin_arg) {
          cmd->scan_begin_arg = nearest;
          return 3;
        }
      }
      return 0;
    };
    a.command = [](comedi_t*, comedi_cmd* cmd) {
      if (g_board.command_running) {
        g_board.last_errno = EBUSY;
        return -1;
      }
      g_board.started = *cmd;
      g_board.started_chanlist.assign(cmd->chanlist, cmd->chanlist + cmd->chanlist_len);
      g_board.command_running = true;
      g_board.scans_produced = 0;
      g_board.stream.clear();
      clock_gettime(CLOCK_MONOTONIC, &g_board.command_started);
      g_board.log.push_back("command " + std::to_string(cmd->subdev));
      return 0;
    };
    a.cancel = [](comedi_t*, unsigned s) {
      g_board.command_running = false;
      g_board.log.push_back("cancel " + std::to_string(s));
      return 0;
    };
    a.get_read_subdevice = [](comedi_t*) { return g_board.read_subdevice; };
    a.set_read_subdevice = [](comedi_t*, unsigned s) {
      g_board.read_subdevice = static_cast<int>(s);
      return 0;
    };
    a.fileno = [](comedi_t*) { return 42; };
    a.poll = [](pollfd* fds, nfds_t, int) {
      fds[0].revents = 0;
      if (!g_board.command_running) return 0;
      if (g_board.stream.empty() && !g_board.read_error_pending) {
        if (g_board.poll_timeout_at_scan == g_board.scans_produced) return 0;  // clock stopped
        if (g_board.realtime_clock) {  // scan k is due k periods after the command started
          const long long due_ns =
              static_cast<long long>(g_board.command_started.tv_nsec) +
              static_cast<long long>(g_board.scans_produced) * g_board.started.scan_begin_arg;
          timespec due = g_board.command_started;
          due.tv_sec += static_cast<time_t>(due_ns / 1'000'000'000LL);
          due.tv_nsec = static_cast<long>(due_ns % 1'000'000'000LL);
          clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &due, nullptr);
        }
        produceScan();
      }
      fds[0].revents = g_board.read_error_pending ? POLLIN | POLLERR : POLLIN;
      return 1;
    };
    a.read = [](int fd, void* buf, std::size_t count) -> ssize_t {
      ++g_board.read_calls;
      if (fd != 42) {
        errno = EBADF;
        return -1;
      }
      if (g_board.read_error_pending) {
        errno = g_board.read_errno;
        return -1;
      }
      if (g_board.stream.empty()) {
        errno = EAGAIN;
        return -1;
      }
      const std::size_t n = std::min({count, g_board.read_chunk, g_board.stream.size()});
      std::copy_n(g_board.stream.begin(), n, static_cast<unsigned char*>(buf));
      g_board.stream.erase(g_board.stream.begin(),
                           g_board.stream.begin() + static_cast<std::ptrdiff_t>(n));
      return static_cast<ssize_t>(n);
    };
    return a;
  }();
  return api;
}

/// What comedi reports for a real PCI-6221's analog inputs: commands, software calibration.
void realisticPci6221() {
  g_board.ai_flags |= SDF_CMD_READ | SDF_SOFT_CALIBRATED;
}

std::string mapPath() {
  return std::string(RAPID_SOURCE_DIR) + "/electrical/channel-maps/ni-pci-6221.json";
}

class ComediTest : public ::testing::Test {
 protected:
  void SetUp() override {
    g_board = FakeBoard{};
    map_ = readChannelMap(mapPath());
  }
  bool motorOff() const {
    return g_board.dio.at({2, 0}) == 0 && g_board.dio.at({2, 1}) == 0 &&
           g_board.dio.at({2, 2}) == 0;
  }
  ChannelMap map_;
};

/// Index of the first log entry equal to `entry` (log size if none).
std::size_t logIndex(const std::string& entry) {
  return static_cast<std::size_t>(std::find(g_board.log.begin(), g_board.log.end(), entry) -
                                  g_board.log.begin());
}

/// Index of the last log entry equal to `entry` (log size if none).
std::size_t lastLogIndex(const std::string& entry) {
  const auto it = std::find(g_board.log.rbegin(), g_board.log.rend(), entry);
  return it == g_board.log.rend() ? g_board.log.size()
                                  : static_cast<std::size_t>(g_board.log.rend() - it) - 1;
}

TEST_F(ComediTest, ConvertsRawCodesWithTheSensorConstants) {
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  EXPECT_TRUE(motorOff()) << "configure leaves the bridge off";
  g_board.current_v = 2.51;  // a 10 mV offset, zeroed by start()
  b.start();
  const double lsb_v = 20.0 / 65535.0;
  EXPECT_NEAR(b.measuredCurrentZeroV(), 2.51, lsb_v);
  EXPECT_EQ(g_board.dio.at({2, 2}), 1U) << "standby released for the run";
  g_board.current_v = 2.51 + 0.185 * 1.2;  // 1.2 A
  g_board.supply_adc_v = 6.0;              // 9 V through the 2:3 divider
  const Sample s = b.read();
  EXPECT_NEAR(s.current_a, 1.2, lsb_v / 0.185);
  EXPECT_NEAR(s.supply_v, 9.0, 1.5 * lsb_v);
  EXPECT_GE(s.time_s, 0.0);
  b.stop();
  EXPECT_TRUE(motorOff());
  EXPECT_FALSE(g_board.is_open);
}

TEST_F(ComediTest, UnwrapsTheCounterAcrossItsWidthAndAppliesTheSign) {
  g_board.counter = 0xFFFFFFF0U;
  map_.sensors.encoder_sign = -1;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  b.start();
  g_board.counter = 0x10;  // +32 counts through the wrap
  EXPECT_EQ(b.read().encoder_counts, -32);
  g_board.counter = 0xFFFFFFFFU;  // −17
  EXPECT_EQ(b.read().encoder_counts, -15);
}

// A counter that wraps during a real session run (issue 17): the board's counter, 32 or 24 bits
// wide, starts just below its top and counts 13 per tick, so it wraps at tick 19 of 60, under
// software pacing and under a comedi command. The trial's counts must run on through the wrap
// (every step 13, no jump of 2^width), so the speed the session checks stays 13 counts per tick
// and the run completes without a speed-limit abort.
TEST_F(ComediTest, ACounterThatWrapsMidRunGivesContinuousCountsAndSpeed) {
  for (const lsampl_t maxdata : {lsampl_t{0xFFFFFFFFU}, lsampl_t{0xFFFFFFU}}) {
    for (const bool command : {false, true}) {
      SCOPED_TRACE(std::to_string(maxdata) + (command ? " command" : " software"));
      g_board = FakeBoard{};
      if (command) realisticPci6221();
      g_board.counter_maxdata = maxdata;
      g_board.counter = maxdata - 250;
      g_board.counter_step = 13;
      const TempDir dir("comedi");
      const auto out = dir.path() / "trial.csv";
      ComediBackend b("/dev/comedi0", map_, fakeApi());
      SessionOptions o;
      o.stall_timeout_s = 5.0;  // a loaded CI machine must not turn the run into a stall
      // A wrap misread as a jump of 2^24 counts (10,541 rad) trips this at any tick under 2 s;
      // 13 counts (8 mrad) never do, even over the short ticks software pacing gives under load.
      o.limits.max_speed_rad_s = 5000.0;
      const SessionReport r = runSession(b, std::vector<double>(60, 0.2), {}, out, o);
      EXPECT_FALSE(r.aborted()) << r.abort_reason;
      EXPECT_TRUE(motorOff());
      const Trial t = readTrialFile(out);
      ASSERT_EQ(t.size(), 60U);
      // Every tick's step is 13 counts: ω = 13 · 2π/(4·cpr) per period, far below the limit
      // (the speed the session checks each tick; a wrap misread would be 2^width counts).
      const std::int64_t step = 13 * map_.sensors.encoder_sign;
      for (std::size_t i = 1; i < t.size(); ++i) {
        ASSERT_EQ(t.encoder_counts[i] - t.encoder_counts[i - 1], step) << "row " << i;
      }
      EXPECT_EQ(t.encoder_counts.back() - t.encoder_counts.front(), 59 * step);
    }
  }
}

TEST_F(ComediTest, DutyDrivesDirectionLinesAndPulseWidths) {
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  b.start();
  b.write(0.5);
  EXPECT_EQ(g_board.dio.at({2, 0}), 1U);
  EXPECT_EQ(g_board.dio.at({2, 1}), 0U);
  // 31,250 ns at 50 ns per tick = 625 ticks: high 313 (rounded), low 312.
  EXPECT_EQ((g_board.written.at({12, 2})), 313U);
  EXPECT_EQ((g_board.written.at({12, 1})), 312U);
  g_board.log.clear();
  b.write(-0.2);
  EXPECT_EQ(g_board.dio.at({2, 0}), 0U);
  EXPECT_EQ(g_board.dio.at({2, 1}), 1U);
  // Reversal: the pulse goes to its minimum before the direction lines change.
  ASSERT_GE(g_board.log.size(), 4U);
  EXPECT_EQ(g_board.log[0], "write 12/1=624");
  EXPECT_EQ(g_board.log[1], "write 12/2=1");
  EXPECT_EQ(g_board.log[2], "dio 0=0");
  EXPECT_EQ(g_board.written.at({12, 2}), 125U);
  b.write(0.0);
  EXPECT_EQ(g_board.dio.at({2, 0}), 0U);
  EXPECT_EQ(g_board.dio.at({2, 1}), 0U);
}

TEST_F(ComediTest, PwmSubdeviceDutyIsValueOverMaxdata) {
  map_.pwm.kind = PwmKind::kPwmSubdevice;
  map_.pwm.subdevice = 13;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  EXPECT_NE(std::find(g_board.log.begin(), g_board.log.end(),
                      "insn " + std::to_string(INSN_CONFIG_PWM_SET_PERIOD)),
            g_board.log.end());
  b.start();
  b.write(0.25);
  EXPECT_EQ((g_board.written.at({13, 0})), 250U);
  b.stop();
  EXPECT_EQ((g_board.written.at({13, 0})), 0U);
}

TEST_F(ComediTest, OpenFailureNamesTheDevice) {
  g_board.open_fails = true;
  ComediBackend b("/dev/comedi3", map_, fakeApi());
  EXPECT_THAT([&] { b.configure({100.0}); }, ::testing::ThrowsMessage<DeviceError>(HasSubstr(
                                                 "/dev/comedi3: cannot open: No such device")));
}

TEST_F(ComediTest, WrongSubdeviceTypeIsRefusedBeforeAnyOutputIsTouched) {
  g_board.types[11] = COMEDI_SUBD_AI;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  EXPECT_THAT([&] { b.configure({100.0}); },
              ::testing::ThrowsMessage<DeviceError>(
                  HasSubstr("encoder (subdevice 11): is analog input, expected counter")));
  EXPECT_TRUE(g_board.dio.empty());
  EXPECT_TRUE(g_board.written.empty());
  EXPECT_FALSE(g_board.is_open);
}

TEST_F(ComediTest, AnotherBoardIsRefused) {
  g_board.board = "pci-6025e";
  EXPECT_THAT(channelMapProblems(fakeApi(), handle(), map_),
              ::testing::ElementsAre("board is 'pci-6025e', the channel map is for 'pci-6221'"));
  g_board.driver = "usbduxsigma";
  EXPECT_THAT(channelMapProblems(fakeApi(), handle(), map_),
              ::testing::ElementsAre(HasSubstr("driver is 'usbduxsigma'")));
  g_board.types.resize(5);
  g_board.driver = "ni_pcimio";
  g_board.board = "pci-6221";
  const auto problems = channelMapProblems(fakeApi(), handle(), map_);
  EXPECT_THAT(problems, ::testing::Contains(
                            HasSubstr("encoder (subdevice 11): the board has only 5 subdevices")));
}

TEST_F(ComediTest, UnpoweredCurrentSensorIsRefusedAtStart) {
  g_board.current_v = 1.0;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  EXPECT_THAT([&] { b.start(); },
              ::testing::ThrowsMessage<DeviceError>(
                  HasSubstr("current sensor reads 1.000 V with the motor off, expected 2.500")));
}

TEST_F(ComediTest, ReadErrorMidRunStopsTheMotorAndSavesTheTrial) {
  const TempDir dir("comedi");
  const auto out = dir / "trial.csv";
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  // start() reads 50 zero samples + 1 counter; then 3 reads per tick: fail in tick 10.
  g_board.reads_until_failure = 51 + 3 * 10 + 1;
  std::vector<double> duties(40, 0.3);
  SessionOptions o;
  o.stall_timeout_s = 5.0;  // a loaded CI machine must not turn the read error into a stall
  const SessionReport r = runSession(b, duties, {}, out, o);
  EXPECT_EQ(r.abort_kind, AbortKind::kDevice);
  EXPECT_THAT(r.abort_reason, HasSubstr("/dev/comedi0: read analog input 0/1: I/O error"));
  EXPECT_TRUE(r.timing.paced) << "hardware is always paced";
  EXPECT_TRUE(motorOff());
  EXPECT_EQ(g_board.written.at({12, 2}), 1U) << "pulse at its minimum";
  EXPECT_FALSE(g_board.is_open);
  const Trial t = readTrialFile(out);
  EXPECT_EQ(t.size(), 10U);
  EXPECT_EQ(t.metadata.get("backend"), "comedi");
  EXPECT_EQ(t.metadata.get("board"), "pci-6221");
  EXPECT_TRUE(t.metadata.aborted().has_value());
}

TEST_F(ComediTest, ListsDevicesAndChecksThemAgainstTheMap) {
  const TempDir scratch("comedi-dev");
  const std::filesystem::path& dir = scratch.path();
  for (const char* n : {"comedi10", "comedi2", "comedi_x", "ttyS0"}) std::ofstream(dir / n) << "";
  auto devices = listComediDevices(fakeApi(), map_, dir);
  ASSERT_EQ(devices.size(), 2U);
  EXPECT_EQ(devices[0].path.filename(), "comedi2");
  EXPECT_EQ(devices[1].path.filename(), "comedi10");
  EXPECT_EQ(devices[0].driver, "ni_pcimio");
  EXPECT_TRUE(devices[0].problems.empty());
  g_board.open_fails = true;
  devices = listComediDevices(fakeApi(), std::nullopt, dir);
  EXPECT_EQ(devices[0].open_error, "No such device");
  std::filesystem::remove_all(dir);
  EXPECT_TRUE(listComediDevices(fakeApi(), std::nullopt, dir).empty());
}

// ---- hardware pacing (comedi command) ------------------------------------------------------

TEST_F(ComediTest, HardwarePacedRunStampsTheBoardClockAndIsReportedAsSuch) {
  realisticPci6221();
  g_board.realtime_clock = true;  // scans arrive every 10 ms as on the board
  const TempDir dir("comedi");
  const auto out = dir.path() / "trial.csv";
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  std::vector<double> duties(30, 0.2);
  duties.back() = 0.0;
  const SessionReport r = runSession(b, duties, {}, out, {});
  ASSERT_FALSE(r.aborted()) << r.abort_reason;
  EXPECT_TRUE(b.hardwarePaced());
  EXPECT_TRUE(b.capabilities().hardware_paced);
  EXPECT_TRUE(r.timing.paced);
  EXPECT_TRUE(r.timing.hardware_clock);
  EXPECT_EQ(r.timing.ticks, 30U);
  EXPECT_GE(r.timing.p50_s, 0.0) << "lateness is relative to the run's minimum";
  const Trial t = readTrialFile(out);
  ASSERT_EQ(t.size(), 30U);
  for (std::size_t k = 0; k < t.size(); ++k) {
    EXPECT_EQ(t.time_s[k], static_cast<double>(k) / 100.0) << "tick " << k;
  }
  EXPECT_EQ(t.metadata.get("pacing"), "command");
  EXPECT_EQ(t.metadata.get("sample_clock"), "board timer, 10000000 ns");
  EXPECT_FALSE(t.metadata.get("pacing_note").has_value());
  EXPECT_EQ(t.metadata.get("calibration"), "soft (" + g_board.cal_path + ")");
  EXPECT_NEAR(t.current_a[5], 0.0, 1e-3);
  EXPECT_NEAR(t.supply_v[5], 9.0, 1e-3);
  EXPECT_FALSE(g_board.command_running) << "stop() cancels the command";
  EXPECT_TRUE(motorOff());
}

TEST_F(ComediTest, BuildsAContinuousTimerPacedCommandForCurrentThenSupply) {
  realisticPci6221();
  map_.current.aref = AnalogRef::kDiff;
  map_.supply.range = 1;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  EXPECT_FALSE(b.capabilities().hardware_paced) << "nothing decided before configure()";
  b.configure({100.0});
  EXPECT_TRUE(b.capabilities().hardware_paced);
  EXPECT_GE(g_board.command_tests, 1);
  EXPECT_LE(g_board.command_tests, 3);
  EXPECT_FALSE(g_board.command_running) << "configure() only tests the command";
  b.start();  // zeroes the current sensor with data_read first: the command would make it EBUSY
  ASSERT_TRUE(g_board.command_running);
  const comedi_cmd& c = g_board.started;
  EXPECT_EQ(c.subdev, 0U);
  EXPECT_EQ(c.scan_begin_src, static_cast<unsigned>(TRIG_TIMER));
  EXPECT_EQ(c.scan_begin_arg, 10'000'000U);
  EXPECT_EQ(c.scan_end_src, static_cast<unsigned>(TRIG_COUNT));
  EXPECT_EQ(c.scan_end_arg, 2U);
  EXPECT_EQ(c.stop_src, static_cast<unsigned>(TRIG_NONE));
  EXPECT_EQ(c.stop_arg, 0U);
  EXPECT_NE(c.flags & CMDF_WAKE_EOS, 0U);
  EXPECT_THAT(g_board.started_chanlist,
              ::testing::ElementsAre(CR_PACK(0, 0, AREF_DIFF), CR_PACK(1, 1, AREF_GROUND)));
  EXPECT_EQ(b.read().time_s, 0.0);
  EXPECT_EQ(b.read().time_s, 0.01);
  b.stop();
  EXPECT_LT(logIndex("cancel 0"), lastLogIndex("dio 2=0"));
}

TEST_F(ComediTest, ABoardThatCannotScanAtTheRateIsRefusedUnderCommandAndFallsBackUnderAuto) {
  realisticPci6221();
  g_board.timebase_ns = 3'000'000;  // the nearest period to 10 ms is 9 ms
  map_.pacing = Pacing::kCommand;
  {
    ComediBackend b("/dev/comedi0", map_, fakeApi());
    EXPECT_THAT([&] { b.configure({100.0}); },
                ::testing::ThrowsMessage<DeviceError>(::testing::AllOf(
                    HasSubstr("asks for \"pacing\": \"command\""),
                    HasSubstr("cannot scan every 10000000 ns (100 Hz); the nearest period it "
                              "offers is 9000000 ns (111.111 Hz)"))));
    EXPECT_TRUE(g_board.dio.empty()) << "refused before any output is touched";
    EXPECT_TRUE(g_board.written.empty());
    EXPECT_FALSE(g_board.is_open);
  }
  map_.pacing = Pacing::kAuto;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  EXPECT_FALSE(b.hardwarePaced());
  EXPECT_FALSE(b.capabilities().hardware_paced);
  EXPECT_THAT(b.capabilities().description, HasSubstr("software-paced (no comedi command: "));
  TrialMetadata m;
  b.describe(m);
  EXPECT_EQ(m.get("pacing"), "software");
  EXPECT_THAT(m.get("pacing_note").value_or(""),
              HasSubstr("the nearest period it offers is 9000000 ns"));
}

TEST_F(ComediTest, ABoardWithoutCommandsFallsBackUnderAutoAndIsRefusedUnderCommand) {
  // The default fake board has no SDF_CMD_READ.
  ComediBackend a("/dev/comedi0", map_, fakeApi());
  a.configure({100.0});
  EXPECT_FALSE(a.hardwarePaced());
  TrialMetadata m;
  a.describe(m);
  EXPECT_EQ(m.get("pacing"), "software");
  EXPECT_THAT(m.get("pacing_note").value_or(""),
              HasSubstr("analog-input subdevice 0 does not support commands (no SDF_CMD_READ)"));
  EXPECT_EQ(m.get("calibration"), "hard");
  a.stop();

  g_board = FakeBoard{};
  map_.pacing = Pacing::kCommand;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  EXPECT_THAT([&] { b.configure({100.0}); },
              ::testing::ThrowsMessage<DeviceError>(HasSubstr("does not support commands")));
  EXPECT_TRUE(g_board.dio.empty());
  EXPECT_FALSE(g_board.is_open);
}

TEST_F(ComediTest, SoftwarePacingWhenTheMapAsksForIt) {
  realisticPci6221();
  map_.pacing = Pacing::kSoftware;
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  b.start();
  EXPECT_FALSE(b.hardwarePaced());
  EXPECT_EQ(g_board.command_tests, 0);
  EXPECT_FALSE(g_board.command_running);
  TrialMetadata m;
  b.describe(m);
  EXPECT_EQ(m.get("pacing"), "software");
  EXPECT_FALSE(m.get("pacing_note").has_value());
  EXPECT_NEAR(b.read().supply_v, 9.0, 1e-3);
}

/// A hardware-paced run whose scan stream fails at scan 10: aborted, 10 rows, the command
/// cancelled before the outputs go to "motor off".
void expectAbortedWithCommandCancelledFirst(const ChannelMap& map, const std::string& reason) {
  const TempDir dir("comedi");
  const auto out = dir.path() / "trial.csv";
  ComediBackend b("/dev/comedi0", map, fakeApi());
  std::vector<double> duties(40, 0.3);
  SessionOptions o;
  o.stall_timeout_s = 5.0;  // a loaded CI machine must not turn the device error into a stall
  const SessionReport r = runSession(b, duties, {}, out, o);
  EXPECT_EQ(r.abort_kind, AbortKind::kDevice);
  EXPECT_THAT(r.abort_reason, HasSubstr(reason));
  EXPECT_EQ(g_board.dio.at({2, 0}), 0U);
  EXPECT_EQ(g_board.dio.at({2, 1}), 0U);
  EXPECT_EQ(g_board.dio.at({2, 2}), 0U);
  EXPECT_EQ(g_board.written.at({12, 2}), 1U) << "pulse at its minimum";
  EXPECT_FALSE(g_board.command_running);
  const std::size_t cancel = logIndex("cancel 0");
  ASSERT_LT(cancel, g_board.log.size());
  for (const char* step : {"write 12/1=624", "write 12/2=1", "dio 0=0", "dio 1=0", "dio 2=0"}) {
    EXPECT_GT(lastLogIndex(step), cancel) << step << " after the cancel";
  }
  EXPECT_FALSE(g_board.is_open);
  const Trial t = readTrialFile(out);
  EXPECT_EQ(t.size(), 10U);
  EXPECT_EQ(t.metadata.get("pacing"), "command");
  EXPECT_TRUE(t.metadata.aborted().has_value());
}

TEST_F(ComediTest, NoScanWithinASecondAbortsWithTheMotorOff) {
  realisticPci6221();
  g_board.poll_timeout_at_scan = 10;
  expectAbortedWithCommandCancelledFirst(
      map_, "/dev/comedi0: no scan from the board's sample clock within 1 s (scan 10)");
}

TEST_F(ComediTest, AReadErrorOrABufferOverflowMidRunAbortsWithTheMotorOff) {
  realisticPci6221();
  g_board.read_error_at_scan = 10;
  g_board.read_errno = EPIPE;
  expectAbortedWithCommandCancelledFirst(map_,
                                         "/dev/comedi0: comedi buffer overflow at scan 10 (EPIPE)");

  g_board = FakeBoard{};
  realisticPci6221();
  g_board.read_error_at_scan = 10;
  g_board.read_errno = EIO;
  expectAbortedWithCommandCancelledFirst(
      map_, "/dev/comedi0: reading scan 10 of the comedi command failed: " +
                std::string(std::strerror(EIO)));
}

TEST_F(ComediTest, ABoardThatDisappearsMidRunAbortsWithTheMotorOff) {
  // A USB board unplugged (or a PCI driver unbound) mid-trial: read() fails with ENODEV.
  realisticPci6221();
  g_board.read_error_at_scan = 10;
  g_board.read_errno = ENODEV;
  expectAbortedWithCommandCancelledFirst(
      map_, "/dev/comedi0: reading scan 10 of the comedi command failed: " +
                std::string(std::strerror(ENODEV)));
}

TEST_F(ComediTest, ShortReadsAreReassembledIntoWholeScans) {
  realisticPci6221();
  g_board.read_chunk = 1;  // one byte per read()
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  b.start();
  for (int k = 0; k < 3; ++k) {
    g_board.supply_adc_v = 6.0 + 0.5 * k;
    const Sample s = b.read();
    EXPECT_EQ(s.time_s, k / 100.0);
    EXPECT_NEAR(s.supply_v, 1.5 * (6.0 + 0.5 * k), 1.5 * 20.0 / 65535.0);
  }
  EXPECT_EQ(g_board.read_calls, 3 * 4) << "2 channels x 2 bytes, one byte at a time";
}

TEST_F(ComediTest, SixteenAndThirtyTwoBitSamples) {
  for (const bool lsampl : {false, true}) {
    g_board = FakeBoard{};
    realisticPci6221();
    if (lsampl) {  // a 24-bit converter (as usbduxsigma): codes above 65535, 4 bytes each
      g_board.ai_flags |= SDF_LSAMPL;
      g_board.ai_maxdata = 0xFFFFFF;
    }
    ComediBackend b("/dev/comedi0", map_, fakeApi());
    b.configure({100.0});
    b.start();
    g_board.supply_adc_v = 6.0;
    g_board.current_v = 2.5 + 0.185;
    const Sample s = b.read();
    const double lsb = 20.0 / g_board.ai_maxdata;
    EXPECT_NEAR(s.supply_v, 9.0, 1.5 * lsb) << (lsampl ? "32-bit" : "16-bit");
    EXPECT_NEAR(s.current_a, 1.0, 2.0 * lsb / 0.185) << (lsampl ? "32-bit" : "16-bit");
    EXPECT_EQ(g_board.stream.size(), 0U) << "exactly one scan consumed";
    b.stop();
  }
}

// ---- calibrated conversion ---------------------------------------------------------------

TEST_F(ComediTest, SoftCalibrationFromTheBoardsFileIsApplied) {
  realisticPci6221();
  g_board.softcal_gain = 1.01;  // the calibration file knows the converter reads 1 % low
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  b.configure({100.0});
  EXPECT_EQ(g_board.cal_parsed, 1) << "one file for both channels";
  EXPECT_EQ(g_board.cal_cleaned, 1) << "released after the converters were taken";
  b.start();
  g_board.supply_adc_v = 6.0;
  const Sample s = b.read();
  // Independently of the backend: V = min + gain·(max − min)·raw/maxdata, V_S = 1.5·V.
  const double raw = static_cast<double>(toRaw(6.0));
  const double expected = 1.5 * (-10.0 + 1.01 * 20.0 * raw / 65535.0);
  EXPECT_NEAR(s.supply_v, expected, 1e-9);
  EXPECT_GT(s.supply_v - 9.0, 0.2) << "the gain correction shows in the values";
  TrialMetadata m;
  b.describe(m);
  EXPECT_EQ(m.get("calibration"), "soft (" + g_board.cal_path + ")");
}

TEST_F(ComediTest, AMissingCalibrationFileIsRefusedBeforeTheMotorMoves) {
  realisticPci6221();
  g_board.cal_file_exists = false;
  const TempDir dir("comedi");
  ComediBackend b("/dev/comedi0", map_, fakeApi());
  EXPECT_THAT(
      [&] { (void)runSession(b, std::vector<double>(10, 0.3), {}, dir.path() / "t.csv", {}); },
      ::testing::ThrowsMessage<DeviceError>(::testing::AllOf(
          HasSubstr("software-calibrated and there is no readable calibration file " +
                    g_board.cal_path),
          HasSubstr("comedi_soft_calibrate -f /dev/comedi0"))));
  EXPECT_TRUE(g_board.dio.empty());
  EXPECT_TRUE(g_board.written.empty());
  EXPECT_FALSE(g_board.is_open);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path())) << "no trial file";
}

TEST_F(ComediTest, DevicesListingSaysHowARunWouldBePaced) {
  const TempDir dir("comedi");
  std::ofstream(dir.path() / "comedi0") << "";
  realisticPci6221();
  auto devices = listComediDevices(fakeApi(), map_, dir.path());
  ASSERT_EQ(devices.size(), 1U);
  EXPECT_TRUE(devices[0].problems.empty());
  EXPECT_EQ(devices[0].pacing, "command (the board's timer, every 10000000 ns)");
  EXPECT_FALSE(g_board.command_running) << "tested, never started";
  g_board.ai_flags &= ~SDF_CMD_READ;
  devices = listComediDevices(fakeApi(), map_, dir.path());
  EXPECT_THAT(devices[0].pacing, HasSubstr("software (analog-input subdevice 0 does not"));
  map_.pacing = Pacing::kCommand;
  devices = listComediDevices(fakeApi(), map_, dir.path());
  EXPECT_THAT(devices[0].problems,
              ::testing::ElementsAre(HasSubstr("\"pacing\": \"command\" refused")));
}

// ---- channel map files --------------------------------------------------------------------

std::string readMapText() {
  std::ifstream in(mapPath());
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void expectMapRefused(const std::string& text, const std::string& message) {
  EXPECT_THAT([&] { (void)parseChannelMap(text, "map.json"); },
              ::testing::ThrowsMessage<ChannelMapError>(HasSubstr(message)));
}

std::string replaced(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) s.replace(pos, from.size(), to);
  return s;
}

TEST(ChannelMap, ShippedMapParses) {
  const ChannelMap m = readChannelMap(mapPath());
  EXPECT_EQ(m.driver, "ni_pcimio");
  EXPECT_EQ(m.encoder.subdevice, 11U);
  EXPECT_EQ(m.pwm.kind, PwmKind::kNiGpctPulse);
  EXPECT_EQ(m.pwm.period_ns, 31250U);
  EXPECT_DOUBLE_EQ(m.sensors.current_v_per_a, 0.185);
  EXPECT_DOUBLE_EQ(m.sensors.supply_gain, 1.5);
  EXPECT_EQ(m.sensors.encoder_cpr, 2500);
  ASSERT_TRUE(m.direction.standby.has_value());
}

TEST(ChannelMap, RefusesWrongOrIncompleteMaps) {
  const std::string good = readMapText();
  expectMapRefused(
      replaced(good, R"("encoder": {"subdevice": 11, "channel": 0, "mode": "ni_gpct_x4"},)", ""),
      "map.json:1:1: /encoder: expected an object, got nothing (missing)");
  expectMapRefused(replaced(good, R"("subdevice": 11,)", R"("subdevise": 11,)"),
                   "map.json:10:28: /encoder/subdevise: expected a key among \"subdevice\", "
                   "\"channel\", \"mode\", \"notes\", got unknown key \"subdevise\"");
  expectMapRefused(
      replaced(good, R"("subdevice": 12,)", R"("subdevice": -1,)"),
      "map.json:11:24: /pwm/subdevice: expected an integer in [0, 4294967295], got -1");
  expectMapRefused(
      replaced(good, R"("period_ns": 31250)", R"("period_ns": 5000)"),
      "map.json:11:80: /pwm/period_ns: expected an integer in [10000, 1e+06], got 5000");
  expectMapRefused(
      replaced(good, R"("channel": 1, "range": 0)", R"("channel": 0, "range": 0)"),
      "map.json:9:41: /supply/channel: expected an analog input other than /current's, got 0");
  expectMapRefused(replaced(good, R"("in2": 1)", R"("in2": 0)"),
                   "map.json:12:16: /direction: expected in1, in2 and standby on different lines");
  expectMapRefused(replaced(good, R"("current_sign": 1)", R"("current_sign": 2)"),
                   "map.json:16:21: /sensors/current_sign: expected 1 or -1, got 2");
  expectMapRefused(
      replaced(good, R"("supply_gain": 1.5)", R"("supply_gain": "1.5")"),
      "map.json:17:20: /sensors/supply_gain: expected a number in [1, 100], got \"1.5\"");
  expectMapRefused(replaced(good, R"("schema_version": 1)", R"("schema_version": 2)"),
                   "map.json:3:21: /schema_version: expected 1, got 2");
  expectMapRefused("{", "map.json:1:2: /: expected a key string or '}', got end of input");
  EXPECT_THROW((void)readChannelMap("/nonexistent/map.json"), ChannelMapError);
}

TEST(ChannelMap, PacingIsAutoUnlessTheMapSaysCommandOrSoftware) {
  const std::string good = readMapText();
  EXPECT_EQ(parseChannelMap(good, "map.json").pacing, Pacing::kAuto);
  EXPECT_EQ(
      parseChannelMap(replaced(good, R"("pacing": "auto")", R"("pacing": "command")"), "map.json")
          .pacing,
      Pacing::kCommand);
  EXPECT_EQ(
      parseChannelMap(replaced(good, R"("pacing": "auto")", R"("pacing": "software")"), "map.json")
          .pacing,
      Pacing::kSoftware);
  EXPECT_EQ(parseChannelMap(replaced(good, R"("pacing": "auto",)", ""), "map.json").pacing,
            Pacing::kAuto);
  expectMapRefused(
      replaced(good, R"("pacing": "auto")", R"("pacing": "hardware")"),
      "map.json:7:13: /pacing: expected one of \"auto\", \"command\", \"software\", got "
      "\"hardware\"");
  expectMapRefused(
      replaced(good, R"("pacing": "auto")", R"("pacing": true)"),
      "map.json:7:13: /pacing: expected one of \"auto\", \"command\", \"software\", got true");
}

/// The subdevice layouts of the drivers a channel map may name, as the comedi drivers create
/// them (ni_mio_common.c for ni_pcimio; usbdux.c and usbduxsigma.c on a USB 2.0 high-speed
/// port, where they add the PWM subdevice).
std::optional<std::vector<int>> driverLayout(const std::string& driver) {
  if (driver == "ni_pcimio") return FakeBoard{}.types;
  if (driver == "usbdux") {
    return std::vector<int>{COMEDI_SUBD_AI, COMEDI_SUBD_AO, COMEDI_SUBD_DIO, COMEDI_SUBD_COUNTER,
                            COMEDI_SUBD_PWM};
  }
  if (driver == "usbduxsigma") {
    return std::vector<int>{COMEDI_SUBD_AI, COMEDI_SUBD_AO, COMEDI_SUBD_DIO, COMEDI_SUBD_PWM};
  }
  return std::nullopt;
}

TEST(ChannelMap, EveryShippedMapFitsABoardWithItsDriversLayout) {
  int maps = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::string(RAPID_SOURCE_DIR) +
                                                           "/electrical/channel-maps")) {
    if (e.path().extension() != ".json") continue;
    ++maps;
    SCOPED_TRACE(e.path().filename().string());
    const ChannelMap m = readChannelMap(e.path());
    const auto layout = driverLayout(m.driver);
    ASSERT_TRUE(layout.has_value()) << "no fake layout for driver " << m.driver;
    g_board = FakeBoard{};
    g_board.driver = m.driver;
    if (!m.board.empty()) g_board.board = m.board;
    g_board.types = *layout;
    EXPECT_THAT(channelMapProblems(fakeApi(), handle(), m), ::testing::IsEmpty());
    // And the whole backend life cycle runs on it.
    ComediBackend b("/dev/comedi0", m, fakeApi());
    b.configure({100.0});
    b.start();
    b.write(0.2);
    (void)b.read();
    b.stop();
    EXPECT_FALSE(g_board.is_open);
  }
  EXPECT_GE(maps, 1);
}

TEST(ChannelMap, NoUsbduxSigmaSubdeviceCanCountTheEncoder) {
  // Why electrical/channel-maps/ has no usbduxsigma map: the driver creates no counter.
  g_board = FakeBoard{};
  g_board.driver = "usbduxsigma";
  g_board.board = "usbduxsigma";
  g_board.types = *driverLayout("usbduxsigma");
  ChannelMap m = readChannelMap(mapPath());
  m.driver = "usbduxsigma";
  m.board.clear();
  m.pwm = {3, 0, PwmKind::kPwmSubdevice, 31'250};
  m.direction.subdevice = 2;
  for (unsigned s = 0; s < g_board.types.size(); ++s) {
    m.encoder.subdevice = s;
    m.encoder.mode = EncoderMode::kCounter;
    EXPECT_THAT(channelMapProblems(fakeApi(), handle(), m),
                ::testing::Contains(HasSubstr("encoder (subdevice " + std::to_string(s) + ")")));
  }
}

TEST(ChannelMap, TheUsbduxPwmCannotMakeTheCarrier) {
  // usbdux.c: MIN_PWM_PERIOD = 1e9/300 ns; the TB6612FNG carrier must be 1-100 kHz.
  expectMapRefused(
      replaced(readMapText(), R"("period_ns": 31250)", R"("period_ns": 3333334)"),
      "map.json:11:80: /pwm/period_ns: expected an integer in [10000, 1e+06], got 3333334");
}

}  // namespace
}  // namespace rapid::daq
