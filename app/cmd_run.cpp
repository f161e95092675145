// rapid run: acquire one identification sweep on the simulated bench, a comedi board or the USB
// bench, stream
// the trial file, then identify it.

#include <QCommandLineParser>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/cmd_run_common.h"
#include "app/data_dir.h"
#include "app/rig_file.h"
#include "base/format.h"
#include "daq/backend_sim.h"
#include "daq/backend_usb.h"
#include "daq/comedi.h"
#include "daq/session.h"
#include "daq/sweep.h"
#include "robots/motor_file.h"

namespace rapid::app {

namespace {

constexpr const char* kRunDescription =
    "Acquire one identification sweep (section 4.5) at 100 Hz, stream it to a trial file, then\n"
    "identify it.\n\n"
    "  rapid run --motor maxon-amax22-64 --serial A22-003 --bolts 4 --nuts 0 --out t.csv\n"
    "  rapid run --backend comedi --device /dev/comedi0 --channel-map ni-pci-6221 ...\n"
    "  rapid run --backend usb --device /dev/ttyACM0 ...   (the Arduino Mega USB bench)\n\n"
    "--motor is a motor parameter file or the name of one in <data>/motors/, --channel-map a\n"
    "channel map or the name of one in <data>/channel-maps/ (for usb: a USB bench file or the "
    "name\n"
    "of one in <data>/usb-bench/, default arduino-mega2560), where <data> is $RAPID_DATA_DIR,\n"
    "else <prefix>/share/rapid beside <prefix>/bin/rapid. With the sim backend (default) the\n"
    "bench is simulated from the motor file and runs as fast as possible; --realtime paces it\n"
    "at the sample rate. Hardware is always paced: by the board's own sample clock (a\n"
    "comedi command) when the channel map's \"pacing\" allows it and the board can, else by\n"
    "clock_nanosleep on absolute deadlines; the trial's 'pacing' metadata says which.\n"
    "Software-paced runs should use --rt-priority: over 10 minutes on an idle 2-vCPU VM it gave\n"
    "0 missed ticks, normal scheduling 4 (docs/benchmarks.md, \"Acquisition timing\").\n"
    "SIGINT/SIGTERM, a safety limit, a device error or a stalled stream stop the motor (duty 0)\n"
    "first, then save the trial marked 'aborted: reason'.\n"
    "--json prints the summary and the identification as one object (schema rapid-run,\n"
    "docs/cli-json.md).";

struct RunOptions {
  std::string backend = "sim";  ///< "sim" | "comedi" | "usb"
  std::string device;           ///< empty: /dev/comedi0 (comedi), /dev/ttyACM0 (usb)
  /// The comedi channel map (required with comedi) or the USB bench file, resolved to a path.
  std::string channel_map;
  std::string motor;  ///< file, or a name in <data>/motors
  std::string serial;
  int bolts = 0;
  int nuts = 0;
  double duration_s = 60.0;
  std::filesystem::path out = "trial.csv";
  std::filesystem::path rig;  ///< default <data>/rig/rapid-rig.json
  bool rig_given = false;     ///< on hardware only a rig the user names is used for J_E, c_M
  bool realtime = false;
  bool identify = true;
  bool json = false;
  std::uint64_t seed = 1;
  daq::SafetyLimits limits;
  std::optional<double> max_voltage_v;
  std::optional<double> supply_v;  ///< default: the motor file's, else 9 V
  int rt_priority = 0;             ///< 0 = normal scheduling
};

/// nullopt after --help. @throws UsageError.
std::optional<RunOptions> parseRun(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kRunDescription));
  parser.addHelpOption();
  const QCommandLineOption backend_opt("backend", "sim (default), comedi or usb", "NAME", "sim");
  const QCommandLineOption device_opt(
      "device", "comedi device (default /dev/comedi0) or USB serial port (default /dev/ttyACM0)",
      "DEV");
  const QCommandLineOption map_opt(
      "channel-map",
      "comedi channel map (a file, or a name in <data>/channel-maps/); for usb the USB bench file "
      "(a file, or a name in <data>/usb-bench/; default arduino-mega2560)",
      "FILE|NAME");
  const QCommandLineOption motor_opt("motor", "motor parameter file or <data>/motors name",
                                     "NAME|FILE");
  const QCommandLineOption serial_opt("serial", "serial number of the motor under test", "S");
  const QCommandLineOption bolts_opt("bolts", "bolts on the disc (0-8)", "N");
  const QCommandLineOption nuts_opt("nuts", "nuts on the bolts", "M");
  const QCommandLineOption duration_opt("duration", "sweep duration in s (default 60)", "S");
  const QCommandLineOption out_opt("out", "trial file to write (default trial.csv)", "FILE");
  const QCommandLineOption rig_opt("rig", "rig file for the sim disc (default <data>/rig)", "FILE");
  const QCommandLineOption realtime_opt("realtime", "pace the sim backend at 100 Hz");
  const QCommandLineOption seed_opt("seed", "sim noise seed (default 1)", "N");
  const QCommandLineOption max_current_opt("max-current", "abort above this |current| (A, 3)", "A");
  const QCommandLineOption max_speed_opt("max-speed", "abort above this |speed| (rad/s, 100)", "W");
  const QCommandLineOption max_duty_opt("max-duty", "refuse a sweep beyond this |duty| (1)", "D");
  const QCommandLineOption max_voltage_opt("max-voltage", "sweep peak motor voltage (V, 6)", "V");
  const QCommandLineOption supply_opt("supply-v", "nominal supply (V; default the motor's)", "V");
  const QCommandLineOption no_identify_opt("no-identify", "only acquire");
  const QCommandLineOption json_opt("json", "print the summary as JSON");
  const QCommandLineOption rt_opt(
      "rt-priority", "run paced ticks at SCHED_FIFO priority P (1-99; needs root)", "P");
  parser.addOptions({backend_opt,     device_opt, map_opt,         motor_opt,     serial_opt,
                     bolts_opt,       nuts_opt,   duration_opt,    out_opt,       rig_opt,
                     realtime_opt,    seed_opt,   max_current_opt, max_speed_opt, max_duty_opt,
                     max_voltage_opt, supply_opt, no_identify_opt, json_opt,      rt_opt});
  if (!parseOrHelp(parser, args, "run")) return std::nullopt;
  requireNoPositional(parser);

  RunOptions o;
  static constexpr std::string_view kBackends[] = {"sim", "comedi", "usb"};
  o.backend = choiceValue(parser, backend_opt, kBackends);
  if (parser.isSet(device_opt)) o.device = textValue(parser, device_opt);
  const std::string map = textValue(parser, map_opt);
  if (o.backend == "usb") {
    const std::string bench = map.empty() ? std::string("arduino-mega2560") : map;
    const auto found = findDataFile(bench, "usb-bench");
    if (!found) {
      throw UsageError("--channel-map '" + bench + "': no such USB bench file, and not a name in " +
                       (dataDir() / "usb-bench").string() +
                       " (known:" + knownDataNames("usb-bench") + ")");
    }
    o.channel_map = found->string();
  } else {
    o.channel_map = findDataFile(map, "channel-maps").value_or(map).string();
  }
  if (o.backend == "comedi" && o.channel_map.empty()) {
    throw UsageError("--backend comedi needs --channel-map FILE|NAME (known:" +
                     knownDataNames("channel-maps") + ")");
  }
  o.motor = textValue(parser, motor_opt);
  if (o.motor.empty()) throw UsageError("--motor NAME|FILE is required");
  o.serial = nameValue(parser, serial_opt);
  if (o.serial.empty()) throw UsageError("--serial S is required");
  if (!parser.isSet(bolts_opt)) throw UsageError("--bolts N is required");
  o.bolts = static_cast<int>(integerValue(parser, bolts_opt, base::Range::closed(0, 8).integer()));
  if (parser.isSet(nuts_opt))
    o.nuts =
        static_cast<int>(integerValue(parser, nuts_opt, base::Range::closed(0, 1000).integer()));
  if (parser.isSet(duration_opt))
    o.duration_s = numberValue(parser, duration_opt, base::Range::positive());
  if (parser.isSet(out_opt)) o.out = textValue(parser, out_opt);
  o.rig_given = parser.isSet(rig_opt);
  o.rig = o.rig_given ? std::filesystem::path(textValue(parser, rig_opt))
                      : dataDir() / "rig" / "rapid-rig.json";
  o.realtime = parser.isSet(realtime_opt);
  o.identify = !parser.isSet(no_identify_opt);
  o.json = parser.isSet(json_opt);
  if (parser.isSet(seed_opt)) o.seed = unsignedValue(parser, seed_opt);
  if (parser.isSet(max_current_opt)) {
    o.limits.max_current_a = numberValue(parser, max_current_opt, base::Range::positive());
  }
  if (parser.isSet(max_speed_opt)) {
    o.limits.max_speed_rad_s = numberValue(parser, max_speed_opt, base::Range::positive());
  }
  if (parser.isSet(max_duty_opt)) {
    o.limits.max_abs_duty = numberValue(parser, max_duty_opt, base::Range::leftOpen(0.0, 1.0));
  }
  if (parser.isSet(max_voltage_opt)) {
    o.max_voltage_v = numberValue(parser, max_voltage_opt, base::Range::positive());
  }
  if (parser.isSet(supply_opt))
    o.supply_v = numberValue(parser, supply_opt, base::Range::positive());
  if (parser.isSet(rt_opt))
    o.rt_priority =
        static_cast<int>(integerValue(parser, rt_opt, base::Range::closed(1, 99).integer()));
  return o;
}

/// `name` as a file, else <data>/motors/<name>.json. @throws UsageError listing the names.
std::filesystem::path resolveMotor(const std::string& name) {
  if (auto found = findDataFile(name, "motors")) return *found;
  throw UsageError("--motor '" + name + "': no such file, and not a name in " +
                   (dataDir() / "motors").string() + " (known:" + knownDataNames("motors") + ")");
}

/// What a run is set up from, read once: the motor file, the rig (sim, or named on hardware).
struct RunInputs {
  std::filesystem::path motor_path;
  robots::MotorParameters motor;
  std::optional<ident::RigCalibration> rig;
  double supply_v = 9.0;
};

RunInputs readRunInputs(const RunOptions& o) {
  RunInputs in;
  in.motor_path = resolveMotor(o.motor);
  in.motor = robots::readMotorFile(in.motor_path);
  in.supply_v = o.supply_v.value_or(in.motor.supply_v > 0.0 ? in.motor.supply_v : 9.0);
  // The sim's disc comes from the rig file, so identification can recover J_E and c_M with it
  // (eqs. 2.9, 2.11); on hardware only a rig the user names is trusted for that.
  if (o.backend == "sim" || o.rig_given) {
    in.rig = readRigFile(o.rig);
  }
  return in;
}

daq::SweepOptions sweepOptions(const RunOptions& o, double supply_v) {
  daq::SweepOptions s;
  s.duration_s = o.duration_s;
  s.supply_nominal_v = supply_v;
  s.max_duty = o.limits.max_abs_duty;
  if (o.max_voltage_v) s.max_voltage_v = *o.max_voltage_v;
  return s;
}

std::unique_ptr<daq::Backend> makeBackend(const RunOptions& o, const RunInputs& in) {
  if (o.backend == "sim") {
    daq::SimBackendOptions so;
    so.plant = simulatedBenchPlant(in.motor, *in.rig, o.bolts, o.nuts, in.supply_v);
    so.seed = o.seed;
    so.source = in.motor_path.string();
    so.description = "simulated " + in.motor.model;
    return std::make_unique<daq::SimBackend>(so);
  }
  if (o.backend == "usb") {
    daq::UsbBackendOptions uo;
    uo.bench = daq::readUsbBenchFile(o.channel_map);
    try {
      return std::make_unique<daq::UsbBackend>(o.device.empty() ? "/dev/ttyACM0" : o.device, uo);
    } catch (const std::invalid_argument& e) {
      throw InvalidInput("--channel-map " + o.channel_map + ": " + e.what());
    }
  }
  const daq::ChannelMap map = daq::readChannelMap(o.channel_map);
  try {
    return daq::makeComediBackend(o.device.empty() ? "/dev/comedi0" : o.device, map);
  } catch (const daq::DeviceError& e) {
    throw DeviceFault(e.what());
  }
}

daq::TrialMetadata runMetadata(const RunOptions& o, const RunInputs& in,
                               const daq::SweepOptions& sweep) {
  daq::TrialMetadata m;
  m.set("trial_kind", "sweep");
  m.set("motor", in.motor.model);
  m.set("motor_serial", o.serial);
  m.set("disc_bolts", std::to_string(o.bolts));
  m.set("disc_nuts", std::to_string(o.nuts));
  m.set("supply_nominal_v", base::shortestDecimal(in.supply_v));
  m.set("motor_file", in.motor_path.string());
  m.set("sweep_duration_s", base::shortestDecimal(o.duration_s));
  m.set("sweep_max_voltage_v", base::shortestDecimal(sweep.max_voltage_v));
  return m;
}

void run(const RunOptions& o) {
  const RunInputs in = readRunInputs(o);
  const daq::SweepOptions sweep = sweepOptions(o, in.supply_v);
  std::vector<double> duties;
  try {
    duties = daq::Sweep(sweep).duties();
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("sweep: ") + e.what());
  }
  requireWritableTrialOutput(o.out);
  const std::unique_ptr<daq::Backend> backend = makeBackend(o, in);

  if (o.rt_priority > 0) {
    const std::string why = enableRealtimePriority(o.rt_priority);
    if (!why.empty()) {
      std::fprintf(stderr, "rapid run: warning: no real-time priority (%s)\n", why.c_str());
    }
  }
  StopSignalGuard stop_guard;
  daq::SessionOptions so;
  so.realtime = o.realtime;
  so.limits = o.limits;
  so.stop_request = stop_guard.flag();
  ProgressLine progress("rapid run");
  const daq::SessionReport report =
      runTrialSession(*backend, duties, runMetadata(o, in, sweep), o.out, so, progress);

  RunFinish finish;
  finish.document = jsonDocument("run");
  // The USB bench's link: its own line (stderr after an abort), or `usb_link` with --json.
  if (const auto* usb = dynamic_cast<const daq::UsbBackend*>(backend.get())) {
    if (o.json) {
      finish.document["usb_link"] = usbLinkJson(usb->linkStats());
    } else {
      printUsbLink("rapid run", usb->linkStats(), report.aborted());
    }
  }
  finish.identify = o.identify;
  finish.rig = in.rig ? &*in.rig : nullptr;
  finish.json = o.json;
  finish.document["backend"] = o.backend;
  finish.document["motor"] = in.motor.model;
  finish.document["motor_file"] = in.motor_path.string();
  finish.document["motor_serial"] = o.serial;
  finish.document["disc_bolts"] = o.bolts;
  finish.document["disc_nuts"] = o.nuts;
  finishRun(report, std::move(finish));
}

}  // namespace

void runRun(const QStringList& args) {
  if (const auto options = parseRun(args)) run(*options);
}

}  // namespace rapid::app
