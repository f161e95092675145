#pragma once
// The channel map (JSON, schema "rapid-channel-map" version 1): which comedi subdevice and
// channel carries each RAPID signal on one board, and the sensor constants that turn volts into
// amperes and supply volts. One file per supported board in electrical/channel-maps/.
//
//   {"schema": "rapid-channel-map", "schema_version": 1,
//    "driver": "ni_pcimio", "board": "pci-6221",
//    "current":   {"subdevice": 0, "channel": 0, "range": 0, "aref": "diff"},
//    "supply":    {"subdevice": 0, "channel": 1, "range": 0, "aref": "diff"},
//    "encoder":   {"subdevice": 11, "channel": 0, "mode": "ni_gpct_x4"},
//    "pwm":       {"subdevice": 12, "channel": 0, "kind": "ni_gpct_pulse", "period_ns": 31250},
//    "direction": {"subdevice": 2, "in1": 0, "in2": 1, "standby": 2},
//    "sensors":   {"current_v_per_a": 0.185, "current_zero_v": 2.5, "current_sign": 1,
//                  "supply_gain": 1.5, "encoder_cpr": 2500, "encoder_sign": 1,
//                  "current_filter_hz": 93},
//    "pacing": "auto"}
//
// Every field is required except "board" (any board of the driver), "standby", "range" (0),
// "aref" ("ground"), "current_filter_hz" (documentation only) and "pacing" ("auto"). A map that
// is wrong or incomplete is refused when read, before any device is opened.
//
// "pacing" chooses the sample clock (daq/backend_comedi.h): "command" = the board's own timer
// (a comedi command on the analog-input subdevice; refused if the board cannot scan at exactly
// the sample rate), "software" = one comedi_data_read per channel per tick on the session's
// clock_nanosleep grid, "auto" = command when the board can, else software.

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include "base/error.h"

namespace rapid::daq {

/// A malformed or unreadable channel map: "<source>:line:column: <json pointer>: expected …,
/// got …" (base/json.h).
class ChannelMapError : public base::InputError {
 public:
  using base::InputError::InputError;
  explicit ChannelMapError(const base::InputError& e) : base::InputError(e) {}
};

enum class AnalogRef { kGround, kCommon, kDiff, kOther };

struct AnalogChannel {
  unsigned subdevice = 0;
  unsigned channel = 0;
  unsigned range = 0;
  AnalogRef aref = AnalogRef::kGround;
};

enum class EncoderMode {
  kNiGpctX4,  ///< NI general-purpose counter in quadrature x4 (comedi gpct_encoder.c)
  kCounter,   ///< a counter that already counts quadrature x4 (configured by its driver)
};

struct EncoderChannel {
  unsigned subdevice = 0;
  unsigned channel = 0;
  EncoderMode mode = EncoderMode::kNiGpctX4;
};

enum class PwmKind {
  kPwmSubdevice,  ///< a COMEDI_SUBD_PWM output (e.g. USB-DUX-sigma), duty = value/maxdata
  kNiGpctPulse,   ///< an NI counter as pulse generator (comedi gpct_pulse_generator.c)
};

struct PwmChannel {
  unsigned subdevice = 0;
  unsigned channel = 0;
  PwmKind kind = PwmKind::kPwmSubdevice;
  unsigned period_ns = 31'250;  ///< 32 kHz carrier (section 5.3.2)
};

/// TB6612FNG control lines on a digital-output subdevice: IN1/IN2 set the direction (both low =
/// stop), STBY low disables the bridge.
struct DirectionLines {
  unsigned subdevice = 0;
  unsigned in1 = 0;
  unsigned in2 = 1;
  std::optional<unsigned> standby;
};

/// Sensor constants (electrical/README.md): ACS712ELCTR-05B-T 185 mV/A around Vcc/2;
/// supply through the 2:3 divider, V_ADC = (2/3)·V_S, so V_S = 1.5·V_ADC.
struct SensorConstants {
  double current_v_per_a = 0.185;
  double current_zero_v = 2.5;  ///< nominal; the backend measures the real offset before a run
  int current_sign = 1;         ///< +1 or -1 so that current > 0 drives positive rotation
  double supply_gain = 1.5;     ///< V_S = supply_gain · V_ADC
  int encoder_cpr = 2500;
  int encoder_sign = 1;             ///< +1 or -1 so that counts grow for positive duty
  double current_filter_hz = 93.0;  ///< the RC filter after the Hall sensor (documentation)
  double max_zero_offset_v = 0.25;  ///< refuse a zero reading further than this from nominal
};

enum class Pacing {
  kAuto,      ///< a comedi command if the board can run one at the exact rate, else software
  kCommand,   ///< a comedi command or refuse
  kSoftware,  ///< comedi_data_read on the session's clock
};

struct ChannelMap {
  std::string source;  ///< file it was read from
  std::string driver;  ///< comedi driver name, must match comedi_get_driver_name
  std::string board;   ///< comedi board name, empty = any board of the driver
  AnalogChannel current;
  AnalogChannel supply;
  EncoderChannel encoder;
  PwmChannel pwm;
  DirectionLines direction;
  SensorConstants sensors;
  Pacing pacing = Pacing::kAuto;
};

/// @throws ChannelMapError naming source, line:column, JSON pointer and what was expected.
ChannelMap parseChannelMap(std::string_view json_text, std::string_view source);
ChannelMap readChannelMap(const std::filesystem::path& path);

std::string_view toString(PwmKind kind);
std::string_view toString(EncoderMode mode);
std::string_view toString(Pacing pacing);

}  // namespace rapid::daq
