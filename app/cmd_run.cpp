// rapid run: acquire one identification sweep on the simulated bench, a comedi board or the USB
// bench, stream
// the trial file, then identify it.

#include <QCommandLineParser>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "app/bench_store.h"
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
    "The trial, its identification and the rig calibration used are stored in the rapid store\n"
    "(--db PATH, else $XDG_DATA_HOME/rapid/rapid.db; an aborted run as aborted, with its\n"
    "reason) unless --no-store; the store is checked writable before the motor moves.\n"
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
  StoreSelection store;            ///< where the trial and its identification are kept
  bool allow_clipping = false;     ///< a sweep beyond --max-duty is clipped, not refused
  bool force = false;              ///< overwrite an existing --out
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
  const QCommandLineOption bolts_opt("bolts", "bolts on the disc, in opposite pairs (0-8, even)",
                                     "N");
  const QCommandLineOption nuts_opt(
      "nuts", "nuts on the bolts (even, at most 3 per bolt; 'rapid rig loads')", "M");
  const QCommandLineOption duration_opt(
      "duration",
      "sweep duration in s (default 60, at most " + QString::number(daq::kMaxSweepDurationS) + ")",
      "S");
  const QCommandLineOption out_opt("out", "trial file to write (default trial.csv)", "FILE");
  const QCommandLineOption force_opt("force", "overwrite --out if it exists");
  const QCommandLineOption clip_opt(
      "allow-clipping",
      "run a sweep whose peak (--max-voltage) exceeds --max-duty x supply, clipped at the duty "
      "limit (recorded in the trial as sweep_clipped_fraction); refused otherwise");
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
                     max_voltage_opt, supply_opt, no_identify_opt, json_opt,      rt_opt,
                     force_opt,       clip_opt});
  const StoreOptionSet store_opts;
  store_opts.addTo(parser);
  if (!parseOrHelp(parser, args, "run")) return std::nullopt;
  requireNoPositional(parser);

  RunOptions o;
  static constexpr std::string_view kBackends[] = {"sim", "comedi", "usb"};
  o.backend = choiceValue(parser, backend_opt, kBackends);
  if (parser.isSet(device_opt)) o.device = textValue(parser, device_opt);
  const std::string map = textValue(parser, map_opt);
  if (o.backend == "usb") {
    const std::string bench = map.empty() ? std::string("arduino-mega2560") : map;
    o.channel_map = requireDataFile(bench, "usb-bench", "--channel-map", "USB bench").string();
  } else if (!map.empty()) {
    o.channel_map = requireDataFile(map, "channel-maps", "--channel-map", "channel map").string();
  }
  if (o.backend == "comedi" && o.channel_map.empty()) {
    throw UsageError("--backend comedi needs --channel-map FILE|NAME (known:" +
                     knownDataNames("channel-maps") + ")");
  }
  o.motor = textValue(parser, motor_opt);
  if (o.motor.empty()) throw UsageError("--motor NAME|FILE is required");
  o.serial = nameValue(parser, serial_opt);
  if (o.serial.empty()) throw UsageError("--serial S is required");
  o.store = storeSelection(parser, store_opts);
  if (!parser.isSet(bolts_opt)) throw UsageError("--bolts N is required");
  o.bolts = static_cast<int>(integerValue(parser, bolts_opt, base::Range::closed(0, 8).integer()));
  if (parser.isSet(nuts_opt))
    o.nuts =
        static_cast<int>(integerValue(parser, nuts_opt, base::Range::closed(0, 1000).integer()));
  requireDiscLoadOptions(o.bolts, o.nuts);
  if (parser.isSet(duration_opt)) {
    o.duration_s =
        numberValue(parser, duration_opt, base::Range::leftOpen(0.0, daq::kMaxSweepDurationS));
  }
  o.force = parser.isSet(force_opt);
  o.allow_clipping = parser.isSet(clip_opt);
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
  return requireDataFile(name, "motors", "--motor", "motor");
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

/// @throws UsageError for a sweep whose peak the driver cannot deliver (it would clip at
/// --max-duty and put flat tops in the excitation), unless --allow-clipping.
daq::SweepOptions sweepOptions(const RunOptions& o, double supply_v) {
  daq::SweepOptions s;
  s.duration_s = o.duration_s;
  s.supply_nominal_v = supply_v;
  s.max_duty = o.limits.max_abs_duty;
  if (o.max_voltage_v) s.max_voltage_v = *o.max_voltage_v;
  const double deliverable_v = s.max_duty * s.supply_nominal_v;
  if (s.max_voltage_v > deliverable_v && !o.allow_clipping) {
    throw UsageError("--max-voltage " + base::shortestDecimal(s.max_voltage_v) +
                     ": expected at most " + base::shortestDecimal(deliverable_v) +
                     " V (--max-duty " + base::shortestDecimal(s.max_duty) + " x supply " +
                     base::shortestDecimal(s.supply_nominal_v) +
                     " V, --supply-v or the motor file); beyond it the sweep clips at the duty "
                     "limit. Lower it, or pass --allow-clipping to run it clipped");
  }
  return s;
}

/// The share of the sweep's ticks at the duty limit (0 unless --allow-clipping let it clip).
double clippedFraction(const daq::DutySequence& duties, double max_duty) {
  std::size_t clipped = 0;
  for (std::size_t k = 0; k < duties.size(); ++k)
    clipped += std::abs(duties[k]) >= max_duty ? 1U : 0U;
  return duties.size() == 0 ? 0.0
                            : static_cast<double>(clipped) / static_cast<double>(duties.size());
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
                               const daq::SweepOptions& sweep, const daq::DutySequence& duties) {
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
  if (o.allow_clipping) {
    m.set("sweep_clipped_fraction", base::shortestDecimal(clippedFraction(duties, sweep.max_duty)));
  }
  return m;
}

void run(const RunOptions& o) {
  const RunInputs in = readRunInputs(o);
  const daq::SweepOptions sweep = sweepOptions(o, in.supply_v);
  // Generated tick by tick (the session asks for each duty as it goes): a run's memory does not
  // grow with --duration.
  std::optional<daq::DutySequence> duties;
  try {
    duties = daq::Sweep(sweep).sequence();
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("sweep: ") + e.what());
  }
  requireWritableTrialOutput(o.out, o.force);
  // Before the motor moves: a store that cannot take the result stops the run here (exit 7).
  std::optional<BenchStore> bench = openBenchStore(o.store);
  RigUse rig_use;
  if (bench && in.rig) rig_use.record = readingInput([&] { return readRigRecord(o.rig); });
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
      runTrialSession(*backend, *duties, runMetadata(o, in, sweep, *duties), o.out, so, progress);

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
  finish.store = bench ? &*bench : nullptr;
  finish.rig_use = std::move(rig_use);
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
