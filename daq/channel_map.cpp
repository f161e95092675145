#include "daq/channel_map.h"

#include <cmath>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

namespace rapid::daq {

namespace {

using nlohmann::json;

class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    throw ChannelMapError(source_ + ": " + path + ": " + what);
  }

  static std::string got(const json& v) {
    std::string s = v.dump();
    if (s.size() > 40) s = s.substr(0, 40) + "...";
    return s;
  }

  /// Refuses keys outside `known` (a typo must not silently fall back to a default); keys that
  /// start with '_' and "notes" are comments.
  void onlyKeys(const json& obj, const std::string& path,
                std::initializer_list<const char*> known) const {
    for (const auto& [key, value] : obj.items()) {
      (void)value;
      if (key == "notes" || key.starts_with('_')) continue;
      bool ok = false;
      for (const char* k : known) ok = ok || key == k;
      if (!ok) {
        std::string list;
        for (const char* k : known) list += std::string(list.empty() ? "" : ", ") + k;
        fail(path + "/" + key, "unknown key; expected one of " + list);
      }
    }
  }

  const json& object(const json& parent, const std::string& path, const char* key) const {
    if (!parent.contains(key)) fail(path + "/" + key, "missing (expected an object)");
    const json& v = parent.at(key);
    if (!v.is_object()) fail(path + "/" + key, "expected an object, got " + got(v));
    return v;
  }

  unsigned uint(const json& obj, const std::string& path, const char* key,
                std::optional<unsigned> fallback = std::nullopt) const {
    if (!obj.contains(key)) {
      if (fallback) return *fallback;
      fail(path + "/" + key, "missing (expected a non-negative integer)");
    }
    const json& v = obj.at(key);
    if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<std::int64_t>() >= 0)) {
      fail(path + "/" + key, "expected a non-negative integer, got " + got(v));
    }
    const auto n = v.get<std::uint64_t>();
    if (n > std::numeric_limits<unsigned>::max()) {
      fail(path + "/" + key, "expected a non-negative integer, got " + got(v));
    }
    return static_cast<unsigned>(n);
  }

  double number(const json& obj, const std::string& path, const char* key, double lo, double hi,
                std::optional<double> fallback = std::nullopt) const {
    if (!obj.contains(key)) {
      if (fallback) return *fallback;
      fail(path + "/" + key, "missing (expected a number)");
    }
    const json& v = obj.at(key);
    if (!v.is_number()) fail(path + "/" + key, "expected a number, got " + got(v));
    const double d = v.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi) {
      std::ostringstream s;
      s << "expected a number in [" << lo << ", " << hi << "], got " << got(v);
      fail(path + "/" + key, s.str());
    }
    return d;
  }

  int sign(const json& obj, const std::string& path, const char* key) const {
    if (!obj.contains(key)) return 1;
    const json& v = obj.at(key);
    if (!v.is_number_integer() || (v.get<int>() != 1 && v.get<int>() != -1)) {
      fail(path + "/" + key, "expected 1 or -1, got " + got(v));
    }
    return v.get<int>();
  }

  std::string string(const json& obj, const std::string& path, const char* key,
                     std::optional<std::string> fallback = std::nullopt) const {
    if (!obj.contains(key)) {
      if (fallback) return *fallback;
      fail(path + "/" + key, "missing (expected a string)");
    }
    const json& v = obj.at(key);
    if (!v.is_string()) fail(path + "/" + key, "expected a string, got " + got(v));
    return v.get<std::string>();
  }

  SensorConstants sensors(const json& root) const {
    const json& o = object(root, "", "sensors");
    onlyKeys(o, "/sensors",
             {"current_v_per_a", "current_zero_v", "current_sign", "supply_gain", "encoder_cpr",
              "encoder_sign", "current_filter_hz", "max_zero_offset_v"});
    SensorConstants s;
    s.current_v_per_a = number(o, "/sensors", "current_v_per_a", 1e-3, 10.0);
    s.current_zero_v = number(o, "/sensors", "current_zero_v", -10.0, 10.0);
    s.current_sign = sign(o, "/sensors", "current_sign");
    s.supply_gain = number(o, "/sensors", "supply_gain", 1.0, 100.0);
    s.encoder_cpr = static_cast<int>(number(o, "/sensors", "encoder_cpr", 1.0, 1e7));
    if (static_cast<double>(s.encoder_cpr) != o.at("encoder_cpr").get<double>()) {
      fail("/sensors/encoder_cpr", "expected an integer");
    }
    s.encoder_sign = sign(o, "/sensors", "encoder_sign");
    s.current_filter_hz = number(o, "/sensors", "current_filter_hz", 1.0, 1e6, 93.0);
    s.max_zero_offset_v = number(o, "/sensors", "max_zero_offset_v", 0.0, 5.0, 0.25);
    return s;
  }

  AnalogChannel analog(const json& root, const char* key) const {
    const std::string path = std::string("/") + key;
    const json& o = object(root, "", key);
    onlyKeys(o, path, {"subdevice", "channel", "range", "aref"});
    AnalogChannel a;
    a.subdevice = uint(o, path, "subdevice");
    a.channel = uint(o, path, "channel");
    a.range = uint(o, path, "range", 0U);
    const std::string aref = string(o, path, "aref", "ground");
    if (aref == "ground") {
      a.aref = AnalogRef::kGround;
    } else if (aref == "common") {
      a.aref = AnalogRef::kCommon;
    } else if (aref == "diff") {
      a.aref = AnalogRef::kDiff;
    } else if (aref == "other") {
      a.aref = AnalogRef::kOther;
    } else {
      fail(path + "/aref", "expected ground, common, diff or other, got \"" + aref + "\"");
    }
    return a;
  }

 private:
  std::string source_;
};

}  // namespace

std::string_view toString(PwmKind kind) {
  return kind == PwmKind::kPwmSubdevice ? "pwm_subdevice" : "ni_gpct_pulse";
}

std::string_view toString(EncoderMode mode) {
  return mode == EncoderMode::kNiGpctX4 ? "ni_gpct_x4" : "counter";
}

std::string_view toString(Pacing pacing) {
  switch (pacing) {
    case Pacing::kAuto:
      return "auto";
    case Pacing::kCommand:
      return "command";
    case Pacing::kSoftware:
      return "software";
  }
  return "auto";
}

ChannelMap parseChannelMap(std::string_view json_text, std::string_view source) {
  const Reader r{std::string(source)};
  json root;
  try {
    root = json::parse(json_text);
  } catch (const json::parse_error& e) {
    throw ChannelMapError(std::string(source) + ": not valid JSON: " + e.what());
  }
  if (!root.is_object()) r.fail("", "expected a JSON object");
  r.onlyKeys(root, "",
             {"schema", "schema_version", "driver", "board", "current", "supply", "encoder", "pwm",
              "direction", "sensors", "pacing"});
  if (r.string(root, "", "schema") != "rapid-channel-map") {
    r.fail("/schema", "expected \"rapid-channel-map\"");
  }
  if (r.uint(root, "", "schema_version") != 1) r.fail("/schema_version", "expected 1");

  ChannelMap m;
  m.source = std::string(source);
  m.driver = r.string(root, "", "driver");
  if (m.driver.empty()) r.fail("/driver", "expected the comedi driver name, got \"\"");
  m.board = r.string(root, "", "board", "");
  m.current = r.analog(root, "current");
  m.supply = r.analog(root, "supply");
  if (m.current.subdevice == m.supply.subdevice && m.current.channel == m.supply.channel) {
    r.fail("/supply/channel", "same analog input as /current");
  }

  {
    const json& o = r.object(root, "", "encoder");
    r.onlyKeys(o, "/encoder", {"subdevice", "channel", "mode"});
    m.encoder.subdevice = r.uint(o, "/encoder", "subdevice");
    m.encoder.channel = r.uint(o, "/encoder", "channel", 0U);
    const std::string mode = r.string(o, "/encoder", "mode");
    if (mode == "ni_gpct_x4") {
      m.encoder.mode = EncoderMode::kNiGpctX4;
    } else if (mode == "counter") {
      m.encoder.mode = EncoderMode::kCounter;
    } else {
      r.fail("/encoder/mode", "expected ni_gpct_x4 or counter, got \"" + mode + "\"");
    }
  }
  {
    const json& o = r.object(root, "", "pwm");
    r.onlyKeys(o, "/pwm", {"subdevice", "channel", "kind", "period_ns"});
    m.pwm.subdevice = r.uint(o, "/pwm", "subdevice");
    m.pwm.channel = r.uint(o, "/pwm", "channel", 0U);
    const std::string kind = r.string(o, "/pwm", "kind");
    if (kind == "pwm_subdevice") {
      m.pwm.kind = PwmKind::kPwmSubdevice;
    } else if (kind == "ni_gpct_pulse") {
      m.pwm.kind = PwmKind::kNiGpctPulse;
    } else {
      r.fail("/pwm/kind", "expected pwm_subdevice or ni_gpct_pulse, got \"" + kind + "\"");
    }
    m.pwm.period_ns = r.uint(o, "/pwm", "period_ns");
    // TB6612FNG: PWM input up to 100 kHz; below ~1 kHz the current ripple reaches the ADC.
    if (m.pwm.period_ns < 10'000 || m.pwm.period_ns > 1'000'000) {
      r.fail("/pwm/period_ns", "expected 10000..1000000 ns (1-100 kHz, TB6612FNG), got " +
                                   std::to_string(m.pwm.period_ns));
    }
    if (m.pwm.subdevice == m.encoder.subdevice && m.pwm.channel == m.encoder.channel) {
      r.fail("/pwm/subdevice", "same counter as /encoder");
    }
  }
  {
    const json& o = r.object(root, "", "direction");
    r.onlyKeys(o, "/direction", {"subdevice", "in1", "in2", "standby"});
    m.direction.subdevice = r.uint(o, "/direction", "subdevice");
    m.direction.in1 = r.uint(o, "/direction", "in1");
    m.direction.in2 = r.uint(o, "/direction", "in2");
    if (o.contains("standby")) m.direction.standby = r.uint(o, "/direction", "standby");
    if (m.direction.in1 == m.direction.in2 ||
        (m.direction.standby &&
         (*m.direction.standby == m.direction.in1 || *m.direction.standby == m.direction.in2))) {
      r.fail("/direction", "in1, in2 and standby must be different lines");
    }
  }
  m.sensors = r.sensors(root);
  {
    const std::string pacing = r.string(root, "", "pacing", "auto");
    if (pacing == "auto") {
      m.pacing = Pacing::kAuto;
    } else if (pacing == "command") {
      m.pacing = Pacing::kCommand;
    } else if (pacing == "software") {
      m.pacing = Pacing::kSoftware;
    } else {
      r.fail("/pacing", "expected auto, command or software, got \"" + pacing + "\"");
    }
  }
  return m;
}

namespace {

std::string readWhole(const std::filesystem::path& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ChannelMapError(path.string() + ": cannot open " + what);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

ChannelMap readChannelMap(const std::filesystem::path& path) {
  return parseChannelMap(readWhole(path, "channel map"), path.string());
}

UsbBenchFile parseUsbBenchFile(std::string_view json_text, std::string_view source) {
  const Reader r{std::string(source)};
  json root;
  try {
    root = json::parse(json_text);
  } catch (const json::parse_error& e) {
    throw ChannelMapError(std::string(source) + ": not valid JSON: " + e.what());
  }
  if (!root.is_object()) r.fail("", "expected a JSON object");
  r.onlyKeys(root, "", {"schema", "schema_version", "adc_reference_v", "sensors"});
  if (r.string(root, "", "schema") != "rapid-usb-bench") {
    r.fail("/schema", "expected \"rapid-usb-bench\"");
  }
  if (r.uint(root, "", "schema_version") != 1) r.fail("/schema_version", "expected 1");
  UsbBenchFile f;
  f.source = std::string(source);
  // USB powered: the 5 V rail is 4.75-5.25 V by the USB specification, give or take the cable.
  f.adc_reference_v = r.number(root, "", "adc_reference_v", 4.0, 5.5, 5.0);
  f.sensors = r.sensors(root);
  return f;
}

UsbBenchFile readUsbBenchFile(const std::filesystem::path& path) {
  return parseUsbBenchFile(readWhole(path, "USB bench file"), path.string());
}

}  // namespace rapid::daq
