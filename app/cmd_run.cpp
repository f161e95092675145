// rapid run: acquire one identification sweep on the simulated bench or a comedi board, stream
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
#include "app/rig_file.h"
#include "base/format.h"
#include "daq/backend_comedi.h"
#include "daq/backend_sim.h"
#include "daq/session.h"
#include "daq/sweep.h"
#include "robots/motor_file.h"

namespace rapid::app {

namespace {

constexpr const char* kRunDescription =
    "Acquire one identification sweep (section 4.5) at 100 Hz, stream it to a trial file, then\n"
    "identify it.\n\n"
    "  rapid run --motor maxon-amax22-64 --serial A22-003 --bolts 4 --nuts 0 --out t.csv\n"
    "  rapid run --backend comedi --device /dev/comedi0 --channel-map electrical/channel-maps/"
    "ni-pci-6221.json ...\n\n"
    "--motor is a motor parameter file or the name of one in fixtures/motors/. With the sim\n"
    "backend (default) the bench is simulated from it and runs as fast as possible; --realtime\n"
    "paces it at the sample rate. Hardware is always paced: by the board's own sample clock (a\n"
    "comedi command) when the channel map's \"pacing\" allows it and the board can, else by\n"
    "clock_nanosleep on absolute deadlines; the trial's 'pacing' metadata says which.\n"
    "Software-paced runs should use --rt-priority: over 10 minutes on an idle 2-vCPU VM it gave\n"
    "0 missed ticks, normal scheduling 4 (docs/benchmarks.md, \"Acquisition timing\").\n"
    "SIGINT/SIGTERM, a safety limit, a device error or a stalled stream stop the motor (duty 0)\n"
    "first, then save the trial marked 'aborted: reason'.\n"
    "--json prints the summary and the identification as one object (schema rapid-run,\n"
    "docs/cli-json.md).";

const std::filesystem::path kSourceDir = RAPID_SOURCE_DIR;

struct RunOptions {
  std::string backend = "sim";  ///< "sim" | "comedi"
  std::string device = "/dev/comedi0";
  std::string channel_map;  ///< required with comedi
  std::string motor;        ///< file, or a name in fixtures/motors
  std::string serial;
  int bolts = 0;
  int nuts = 0;
  double duration_s = 60.0;
  std::filesystem::path out = "trial.csv";
  std::filesystem::path rig = kSourceDir / "fixtures/rig/rapid-rig.json";
  bool rig_given = false;  ///< on hardware only a rig the user names is used for J_E, c_M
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
  const QCommandLineOption backend_opt("backend", "sim (default) or comedi", "NAME", "sim");
  const QCommandLineOption device_opt("device", "comedi device (default /dev/comedi0)", "DEV");
  const QCommandLineOption map_opt("channel-map", "comedi channel map (electrical/channel-maps/)",
                                   "FILE");
  const QCommandLineOption motor_opt("motor", "motor parameter file or fixtures/motors name",
                                     "NAME|FILE");
  const QCommandLineOption serial_opt("serial", "serial number of the motor under test", "S");
  const QCommandLineOption bolts_opt("bolts", "bolts on the disc (0-8)", "N");
  const QCommandLineOption nuts_opt("nuts", "nuts on the bolts", "M");
  const QCommandLineOption duration_opt("duration", "sweep duration in s (default 60)", "S");
  const QCommandLineOption out_opt("out", "trial file to write (default trial.csv)", "FILE");
  const QCommandLineOption rig_opt("rig", "rig file for the sim disc (default fixtures/rig)",
                                   "FILE");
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
  static constexpr std::string_view kBackends[] = {"sim", "comedi"};
  o.backend = choiceValue(parser, backend_opt, kBackends);
  if (parser.isSet(device_opt)) o.device = textValue(parser, device_opt);
  o.channel_map = textValue(parser, map_opt);
  if (o.backend == "comedi" && o.channel_map.empty()) {
    throw UsageError("--backend comedi needs --channel-map FILE (see electrical/channel-maps/)");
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
  if (o.rig_given) o.rig = textValue(parser, rig_opt);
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

/// `name` as a file, else fixtures/motors/<name>.json. @throws UsageError listing the names.
std::filesystem::path resolveMotor(const std::string& name) {
  if (std::filesystem::exists(name)) return name;
  const std::filesystem::path dir = kSourceDir / "fixtures" / "motors";
  const auto candidate = dir / (name + ".json");
  if (std::filesystem::exists(candidate)) return candidate;
  std::string known;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    if (e.path().extension() == ".json") {
      known += ' ';  // appended piecewise: GCC 12 -Wrestrict false positive on " " + string
      known += e.path().stem().string();
    }
  }
  throw UsageError("--motor '" + name + "': no such file, and not a name in " + dir.string() +
                   " (known:" + (known.empty() ? " none" : known) + ")");
}

/// The simulated bench from the motor file and the rig: J_S = J_E + J_disc(bolts, nuts)
/// (eq. 2.9), c_S = c_M + α + β·J_disc (eq. 2.11); stiction defaults to 1.3·c_M on the motor side.
daq::BenchPlantParameters plantFor(const robots::MotorParameters& m,
                                   const ident::RigCalibration& rig, int bolts, int nuts,
                                   double supply_v) {
  daq::BenchPlantParameters p;
  p.r_ohm = m.r_ohm.value;
  p.k_nm_per_a = m.k_nm_per_a.value;
  if (m.inductance_h) p.inductance_h = *m.inductance_h;
  const double disc_friction_nm = rig.discFrictionNm(bolts, nuts);
  p.js_kgm2 = m.je_kgm2.value + rig.discInertiaKgm2(bolts, nuts);
  p.b_nm_s = m.b_nm_s.value;
  p.cs_nm = m.cm_nm.value + disc_friction_nm;
  p.stiction_nm = m.stiction_nm.value_or(1.3 * m.cm_nm.value) + disc_friction_nm;
  if (p.stiction_nm < p.cs_nm) p.stiction_nm = p.cs_nm;
  p.supply_nominal_v = supply_v;
  return p;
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
    so.plant = plantFor(in.motor, *in.rig, o.bolts, o.nuts, in.supply_v);
    so.seed = o.seed;
    so.source = in.motor_path.string();
    so.description = "simulated " + in.motor.model;
    return std::make_unique<daq::SimBackend>(so);
  }
  const daq::ChannelMap map = daq::readChannelMap(o.channel_map);
  try {
    return std::make_unique<daq::ComediBackend>(o.device, map, daq::realComediApi());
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
  finish.identify = o.identify;
  finish.rig = in.rig ? &*in.rig : nullptr;
  finish.json = o.json;
  finish.document = jsonDocument("run");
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
