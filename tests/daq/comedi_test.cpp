// The comedi backend against a FAKE comedi device: a ComediApi table whose functions simulate an
// NI PCI-6221 (ni_pcimio) at the level the backend sees it (subdevice types, range tables, raw
// codes, counters, DIO lines), with failures on request.

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "daq/backend_comedi.h"
#include "daq/channel_map.h"
#include "daq/comedi_api.h"
#include "daq/session.h"
#include "daq/trial_file.h"

namespace rapid::daq {
namespace {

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
  lsampl_t ai_maxdata = 65535;
  lsampl_t counter_maxdata = 0xFFFFFFFFU;
  lsampl_t pwm_maxdata = 1000;
  double current_v = 2.5;     ///< what the current channel sees
  double supply_adc_v = 6.0;  ///< what the supply channel sees
  lsampl_t counter = 0;
  int reads_until_failure = -1;  ///< data_read calls that succeed before EIO (-1 = never)
  int last_errno = 0;
  bool is_open = false;
  std::map<std::pair<unsigned, unsigned>, unsigned> dio;
  std::map<std::pair<unsigned, unsigned>, lsampl_t> written;  ///< last data_write per sub/chan
  std::vector<std::string> log;
};

FakeBoard g_board;
char g_handle_token;

comedi_t* handle() {
  return reinterpret_cast<comedi_t*>(&g_handle_token);
}

lsampl_t toRaw(double v) {
  const double x = (v - g_board.range.min) / (g_board.range.max - g_board.range.min);
  return static_cast<lsampl_t>(std::lround(std::clamp(x, 0.0, 1.0) * g_board.ai_maxdata));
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
    a.get_range = [](comedi_t*, unsigned, unsigned, unsigned) { return &g_board.range; };
    // Independent of libcomedi: the linear conversion comedi_to_phys documents.
    a.to_phys = [](lsampl_t d, comedi_range* r, lsampl_t maxdata) {
      return r->min + (r->max - r->min) * static_cast<double>(d) / static_cast<double>(maxdata);
    };
    a.data_read = [](comedi_t*, unsigned s, unsigned c, unsigned, unsigned, lsampl_t* d) {
      if (g_board.reads_until_failure == 0) {
        g_board.last_errno = EIO;
        return -1;
      }
      if (g_board.reads_until_failure > 0) --g_board.reads_until_failure;
      if (g_board.types.at(s) == COMEDI_SUBD_AI) {
        *d = toRaw(c == 0 ? g_board.current_v : g_board.supply_adc_v);
      } else {
        *d = g_board.counter;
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
    return a;
  }();
  return api;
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
  const auto dir =
      std::filesystem::temp_directory_path() / ("rapid_comedi_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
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
  std::filesystem::remove_all(dir);
}

TEST_F(ComediTest, ListsDevicesAndChecksThemAgainstTheMap) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("rapid_comedi_dev_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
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
      "map.json: /encoder: missing");
  expectMapRefused(replaced(good, R"("subdevice": 11,)", R"("subdevise": 11,)"),
                   "map.json: /encoder/subdevise: unknown key");
  expectMapRefused(replaced(good, R"("subdevice": 12,)", R"("subdevice": -1,)"),
                   "/pwm/subdevice: expected a non-negative integer, got -1");
  expectMapRefused(replaced(good, R"("period_ns": 31250)", R"("period_ns": 5000)"),
                   "/pwm/period_ns: expected 10000..1000000 ns");
  expectMapRefused(replaced(good, R"("channel": 1, "range": 0)", R"("channel": 0, "range": 0)"),
                   "/supply/channel: same analog input as /current");
  expectMapRefused(replaced(good, R"("in2": 1)", R"("in2": 0)"), "/direction: in1, in2");
  expectMapRefused(replaced(good, R"("current_sign": 1)", R"("current_sign": 2)"),
                   "/sensors/current_sign: expected 1 or -1, got 2");
  expectMapRefused(replaced(good, R"("supply_gain": 1.5)", R"("supply_gain": "1.5")"),
                   "/sensors/supply_gain: expected a number, got \"1.5\"");
  expectMapRefused(replaced(good, R"("schema_version": 1)", R"("schema_version": 2)"),
                   "/schema_version: expected 1");
  expectMapRefused("{", "map.json: not valid JSON");
  EXPECT_THROW((void)readChannelMap("/nonexistent/map.json"), ChannelMapError);
}

}  // namespace
}  // namespace rapid::daq
