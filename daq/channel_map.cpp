#include "daq/channel_map.h"

#include <climits>

#include "base/file.h"
#include "base/json.h"

namespace rapid::daq {

namespace {

using base::JsonValue;
using base::Range;

constexpr auto kComments = base::UnderscoreKeys::kComments;  // and "notes", by the key lists

unsigned uint(const JsonValue& obj, std::string_view key, std::optional<unsigned> fallback = {}) {
  const auto v = obj.find(key);
  if (!v && fallback) return *fallback;
  return static_cast<unsigned>(
      obj.at(key, "a non-negative integer").integer(Range::closed(0, UINT_MAX)));
}

double number(const JsonValue& obj, std::string_view key, double lo, double hi,
              std::optional<double> fallback = {}) {
  const auto v = obj.find(key);
  if (!v && fallback) return *fallback;
  return obj.at(key, Range::closed(lo, hi).describe()).number(Range::closed(lo, hi));
}

int sign(const JsonValue& obj, std::string_view key) {
  const auto v = obj.find(key);
  if (!v) return 1;
  if (!v->json().is_number_integer() || (v->json() != 1 && v->json() != -1)) v->fail("1 or -1");
  return v->json().get<int>();
}

std::string string(const JsonValue& obj, std::string_view key,
                   std::optional<std::string> fallback = {}) {
  const auto v = obj.find(key);
  if (!v && fallback) return *fallback;
  return obj.at(key, "a string").string();
}

AnalogChannel analog(const JsonValue& root, std::string_view key) {
  const JsonValue o = root.at(key, "an object").object();
  o.onlyKeys({"subdevice", "channel", "range", "aref", "notes"}, kComments);
  AnalogChannel a;
  a.subdevice = uint(o, "subdevice");
  a.channel = uint(o, "channel");
  a.range = uint(o, "range", 0U);
  if (const auto aref = o.find("aref")) {
    constexpr AnalogRef kRefs[] = {AnalogRef::kGround, AnalogRef::kCommon, AnalogRef::kDiff,
                                   AnalogRef::kOther};
    a.aref = kRefs[aref->oneOf({"ground", "common", "diff", "other"})];
  }
  return a;
}

ChannelMap parse(const base::JsonDocument& doc) {
  const JsonValue root = doc.root().object();
  root.onlyKeys({"schema", "schema_version", "driver", "board", "current", "supply", "encoder",
                 "pwm", "direction", "sensors", "pacing", "notes"},
                kComments);
  root.at("schema", "\"rapid-channel-map\"").expectString("rapid-channel-map");
  if (const JsonValue v = root.at("schema_version", "1"); v.integer(Range::finite()) != 1) {
    v.fail("1");
  }

  ChannelMap m;
  m.source = doc.source();
  m.driver = string(root, "driver");
  if (m.driver.empty()) root.at("driver").fail("the comedi driver name");
  m.board = string(root, "board", "");
  m.current = analog(root, "current");
  m.supply = analog(root, "supply");
  if (m.current.subdevice == m.supply.subdevice && m.current.channel == m.supply.channel) {
    root.at("supply").at("channel").fail("an analog input other than /current's");
  }

  {
    const JsonValue o = root.at("encoder", "an object").object();
    o.onlyKeys({"subdevice", "channel", "mode", "notes"}, kComments);
    m.encoder.subdevice = uint(o, "subdevice");
    m.encoder.channel = uint(o, "channel", 0U);
    constexpr EncoderMode kModes[] = {EncoderMode::kNiGpctX4, EncoderMode::kCounter};
    m.encoder.mode = kModes[o.at("mode", "a string").oneOf({"ni_gpct_x4", "counter"})];
  }
  {
    const JsonValue o = root.at("pwm", "an object").object();
    o.onlyKeys({"subdevice", "channel", "kind", "period_ns", "notes"}, kComments);
    m.pwm.subdevice = uint(o, "subdevice");
    m.pwm.channel = uint(o, "channel", 0U);
    constexpr PwmKind kKinds[] = {PwmKind::kPwmSubdevice, PwmKind::kNiGpctPulse};
    m.pwm.kind = kKinds[o.at("kind", "a string").oneOf({"pwm_subdevice", "ni_gpct_pulse"})];
    // TB6612FNG: PWM input up to 100 kHz; below ~1 kHz the current ripple reaches the ADC.
    m.pwm.period_ns = static_cast<unsigned>(
        o.at("period_ns", "a period in ns").integer(Range::closed(10'000, 1'000'000)));
    if (m.pwm.subdevice == m.encoder.subdevice && m.pwm.channel == m.encoder.channel) {
      o.at("subdevice").fail("a counter other than /encoder's");
    }
  }
  {
    const JsonValue o = root.at("direction", "an object").object();
    o.onlyKeys({"subdevice", "in1", "in2", "standby", "notes"}, kComments);
    m.direction.subdevice = uint(o, "subdevice");
    m.direction.in1 = uint(o, "in1");
    m.direction.in2 = uint(o, "in2");
    if (o.find("standby")) m.direction.standby = uint(o, "standby");
    if (m.direction.in1 == m.direction.in2 ||
        (m.direction.standby &&
         (*m.direction.standby == m.direction.in1 || *m.direction.standby == m.direction.in2))) {
      o.fail("in1, in2 and standby on different lines");
    }
  }
  {
    const JsonValue o = root.at("sensors", "an object").object();
    o.onlyKeys({"current_v_per_a", "current_zero_v", "current_sign", "supply_gain", "encoder_cpr",
                "encoder_sign", "current_filter_hz", "max_zero_offset_v", "notes"},
               kComments);
    auto& s = m.sensors;
    s.current_v_per_a = number(o, "current_v_per_a", 1e-3, 10.0);
    s.current_zero_v = number(o, "current_zero_v", -10.0, 10.0);
    s.current_sign = sign(o, "current_sign");
    s.supply_gain = number(o, "supply_gain", 1.0, 100.0);
    s.encoder_cpr = static_cast<int>(
        o.at("encoder_cpr", "counts per revolution").integer(Range::closed(1, 1e7)));
    s.encoder_sign = sign(o, "encoder_sign");
    s.current_filter_hz = number(o, "current_filter_hz", 1.0, 1e6, 93.0);
    s.max_zero_offset_v = number(o, "max_zero_offset_v", 0.0, 5.0, 0.25);
  }
  if (const auto pacing = root.find("pacing")) {
    constexpr Pacing kPacings[] = {Pacing::kAuto, Pacing::kCommand, Pacing::kSoftware};
    m.pacing = kPacings[pacing->oneOf({"auto", "command", "software"})];
  }
  return m;
}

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
  try {
    const base::JsonDocument doc(json_text, std::string(source));
    return parse(doc);
  } catch (const base::InputError& e) {
    throw ChannelMapError(e);
  }
}

ChannelMap readChannelMap(const std::filesystem::path& path) {
  std::string text;
  try {
    text = base::readFile(path);
  } catch (const base::FileError& e) {
    throw ChannelMapError(path.string(), 0, 0, e.reason());
  }
  return parseChannelMap(text, path.string());
}

}  // namespace rapid::daq
