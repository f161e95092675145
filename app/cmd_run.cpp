// rapid run: acquire one identification sweep on the simulated bench or a comedi board, stream
// the trial file, then identify it.

#include <QCommandLineParser>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cmd_run_common.h"
#include "app/data_dir.h"
#include "app/rig_file.h"
#include "base/format.h"
#include "daq/backend_sim.h"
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
    "  rapid run --backend comedi --device /dev/comedi0 --channel-map ni-pci-6221 ...\n\n"
    "--motor is a motor parameter file or the name of one in <data>/motors/, --channel-map a\n"
    "channel map or the name of one in <data>/channel-maps/, where <data> is $RAPID_DATA_DIR,\n"
    "else <prefix>/share/rapid beside <prefix>/bin/rapid. With the sim backend (default) the\n"
    "bench is simulated from the motor file and runs as fast as possible; --realtime paces it\n"
    "at the sample rate. Hardware is always paced: by the board's own sample clock (a\n"
    "comedi command) when the channel map's \"pacing\" allows it and the board can, else by\n"
    "clock_nanosleep on absolute deadlines; the trial's 'pacing' metadata says which.\n"
    "Software-paced runs should use --rt-priority: over 10 minutes on an idle 2-vCPU VM it gave\n"
    "0 missed ticks, normal scheduling 4 (docs/benchmarks.md, \"Acquisition timing\").\n"
    "SIGINT/SIGTERM, a safety limit, a device error or a stalled stream stop the motor (duty 0)\n"
    "first, then save the trial marked 'aborted: reason'.";

struct RunOptions {
  std::string backend = "sim";
  std::string device = "/dev/comedi0";
  std::string channel_map;
  std::string motor;
  std::string serial;
  int bolts = 0;
  int nuts = 0;
  double duration_s = 60.0;
  std::string out = "trial.csv";
  std::string rig;
  bool realtime = false;
  bool identify = true;
  std::uint64_t seed = 1;
  daq::SafetyLimits limits;
  std::optional<double> max_voltage_v;
  std::optional<double> supply_v;
  int rt_priority = 0;  ///< 0 = normal scheduling
};

struct UsageError {
  std::string message;
};

double positive(const QCommandLineParser& p, const QCommandLineOption& o, const char* what) {
  bool ok = false;
  const double v = p.value(o).toDouble(&ok);
  if (!ok || !std::isfinite(v) || v <= 0.0) {
    throw UsageError{"--" + o.names().first().toStdString() + " '" + p.value(o).toStdString() +
                     "': expected " + what};
  }
  return v;
}

int nonNegativeInt(const QCommandLineParser& p, const QCommandLineOption& o, int max) {
  bool ok = false;
  const int v = p.value(o).toInt(&ok);
  if (!ok || v < 0 || v > max) {
    throw UsageError{"--" + o.names().first().toStdString() + " '" + p.value(o).toStdString() +
                     "': expected an integer from 0 to " + std::to_string(max)};
  }
  return v;
}

std::filesystem::path resolveMotor(const std::string& name) {
  if (auto found = findDataFile(name, "motors")) return *found;
  throw UsageError{"--motor '" + name + "': no such file, and not a name in " +
                   (dataDir() / "motors").string() + " (known:" + knownDataNames("motors") + ")"};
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

}  // namespace

int runRun(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kRunDescription));
  parser.addHelpOption();
  const QCommandLineOption backend_opt("backend", "sim (default) or comedi", "NAME", "sim");
  const QCommandLineOption device_opt("device", "comedi device (default /dev/comedi0)", "DEV");
  const QCommandLineOption map_opt(
      "channel-map", "comedi channel map (a file, or a name in <data>/channel-maps/)", "FILE|NAME");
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
  const QCommandLineOption rt_opt(
      "rt-priority", "run paced ticks at SCHED_FIFO priority P (1-99; needs root)", "P");
  parser.addOptions({backend_opt, device_opt, map_opt, motor_opt, serial_opt, bolts_opt, nuts_opt,
                     duration_opt, out_opt, rig_opt, realtime_opt, seed_opt, max_current_opt,
                     max_speed_opt, max_duty_opt, max_voltage_opt, supply_opt, no_identify_opt,
                     rt_opt});
  if (const auto done = parseArguments(parser, args, "run")) return *done;

  RunOptions o;
  const bool rig_given = parser.isSet(rig_opt);
  try {
    if (!parser.positionalArguments().isEmpty()) {
      throw UsageError{"unexpected argument '" +
                       parser.positionalArguments().first().toStdString() + "'"};
    }
    o.backend = parser.value(backend_opt).toStdString();
    if (o.backend != "sim" && o.backend != "comedi") {
      throw UsageError{"--backend '" + o.backend + "': expected sim or comedi"};
    }
    if (parser.isSet(device_opt)) o.device = parser.value(device_opt).toStdString();
    const std::string map = parser.value(map_opt).toStdString();
    o.channel_map = findDataFile(map, "channel-maps").value_or(map).string();
    if (o.backend == "comedi" && o.channel_map.empty()) {
      throw UsageError{"--backend comedi needs --channel-map FILE|NAME (known:" +
                       knownDataNames("channel-maps") + ")"};
    }
    o.motor = parser.value(motor_opt).toStdString();
    if (o.motor.empty()) throw UsageError{"--motor NAME|FILE is required"};
    o.serial = parser.value(serial_opt).toStdString();
    if (o.serial.empty()) throw UsageError{"--serial S is required"};
    if (!parser.isSet(bolts_opt)) throw UsageError{"--bolts N is required"};
    o.bolts = nonNegativeInt(parser, bolts_opt, 8);
    if (parser.isSet(nuts_opt)) o.nuts = nonNegativeInt(parser, nuts_opt, 1000);
    if (parser.isSet(duration_opt)) o.duration_s = positive(parser, duration_opt, "seconds > 0");
    if (parser.isSet(out_opt)) o.out = parser.value(out_opt).toStdString();
    o.rig = parser.isSet(rig_opt) ? parser.value(rig_opt).toStdString()
                                  : (dataDir() / "rig" / "rapid-rig.json").string();
    o.realtime = parser.isSet(realtime_opt);
    o.identify = !parser.isSet(no_identify_opt);
    if (parser.isSet(seed_opt)) {
      bool ok = false;
      o.seed = parser.value(seed_opt).toULongLong(&ok);
      if (!ok) throw UsageError{"--seed: expected a non-negative integer"};
    }
    if (parser.isSet(max_current_opt)) {
      o.limits.max_current_a = positive(parser, max_current_opt, "a current > 0 (A)");
    }
    if (parser.isSet(max_speed_opt)) {
      o.limits.max_speed_rad_s = positive(parser, max_speed_opt, "a speed > 0 (rad/s)");
    }
    if (parser.isSet(max_duty_opt)) {
      o.limits.max_abs_duty = positive(parser, max_duty_opt, "a duty in (0, 1]");
      if (o.limits.max_abs_duty > 1.0) throw UsageError{"--max-duty: expected a duty in (0, 1]"};
    }
    if (parser.isSet(max_voltage_opt)) {
      o.max_voltage_v = positive(parser, max_voltage_opt, "a voltage > 0");
    }
    if (parser.isSet(supply_opt)) o.supply_v = positive(parser, supply_opt, "a voltage > 0");
    if (parser.isSet(rt_opt)) {
      bool ok = false;
      o.rt_priority = parser.value(rt_opt).toInt(&ok);
      if (!ok || o.rt_priority < 1 || o.rt_priority > 99) {
        throw UsageError{"--rt-priority '" + parser.value(rt_opt).toStdString() +
                         "': expected 1 to 99"};
      }
    }
  } catch (const UsageError& e) {
    std::fprintf(stderr, "rapid run: %s\n\nRun 'rapid run --help' for the options.\n",
                 e.message.c_str());
    return kExitUsage;
  }

  robots::MotorParameters motor;
  std::filesystem::path motor_path;
  try {
    motor_path = resolveMotor(o.motor);
    motor = robots::readMotorFile(motor_path);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "rapid run: %s\n", e.message.c_str());
    return kExitUsage;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rapid run: %s\n", e.what());
    return kExitInvalidInput;
  }
  const double supply_v = o.supply_v.value_or(motor.supply_v > 0.0 ? motor.supply_v : 9.0);

  daq::SweepOptions sweep_options;
  sweep_options.duration_s = o.duration_s;
  sweep_options.supply_nominal_v = supply_v;
  sweep_options.max_duty = o.limits.max_abs_duty;
  if (o.max_voltage_v) sweep_options.max_voltage_v = *o.max_voltage_v;
  std::vector<double> duties;
  try {
    duties = daq::Sweep(sweep_options).duties();
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "rapid run: sweep: %s\n", e.what());
    return kExitUsage;
  }

  std::unique_ptr<daq::Backend> backend;
  std::optional<ident::RigCalibration> rig_for_identify;
  try {
    // The sim's disc comes from the rig file, so identification can recover J_E and c_M with it
    // (eqs. 2.9, 2.11); on hardware only a rig the user names is trusted for that.
    if (o.backend == "sim" || rig_given) rig_for_identify = readRigFile(o.rig);
    if (o.backend == "sim") {
      const ident::RigCalibration& rig = *rig_for_identify;
      daq::SimBackendOptions so;
      so.plant = plantFor(motor, rig, o.bolts, o.nuts, supply_v);
      so.seed = o.seed;
      so.source = motor_path.string();
      so.description = "simulated " + motor.model;
      backend = std::make_unique<daq::SimBackend>(so);
    } else {
      backend = daq::makeComediBackend(o.device, daq::readChannelMap(o.channel_map));
    }
  } catch (const daq::DeviceError& e) {
    std::fprintf(stderr, "rapid run: %s\n", e.what());
    return kExitDevice;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rapid run: %s\n", e.what());
    return kExitInvalidInput;
  }

  daq::TrialMetadata metadata;
  metadata.set("trial_kind", "sweep");
  metadata.set("motor", motor.model);
  metadata.set("motor_serial", o.serial);
  metadata.set("disc_bolts", std::to_string(o.bolts));
  metadata.set("disc_nuts", std::to_string(o.nuts));
  metadata.set("supply_nominal_v", base::shortestDecimal(supply_v));
  metadata.set("motor_file", motor_path.string());
  metadata.set("sweep_duration_s", base::shortestDecimal(o.duration_s));
  metadata.set("sweep_max_voltage_v", base::shortestDecimal(sweep_options.max_voltage_v));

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
  so.on_progress = makeProgressPrinter("rapid run");
  try {
    const daq::SessionReport report = daq::runSession(*backend, duties, metadata, o.out, so);
    return finishRun("rapid run", report, o.identify,
                     rig_for_identify ? &*rig_for_identify : nullptr);
  } catch (const std::exception& e) {
    return reportSessionException("rapid run", e);
  }
}

}  // namespace rapid::app
