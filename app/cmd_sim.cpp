// rapid sim mip: closed-loop simulation of a mobile inverted pendulum (robots/mip_sim.h): the
// controller designed with one motor file, the plant simulated with the same or another.

#include <QCommandLineParser>

#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

#include <nlohmann/json.hpp>

#include "app/cli.h"
#include "base/file.h"
#include "robots/mip_sim.h"
#include "robots/motor_file.h"

namespace rapid::app {

namespace {

constexpr const char* kSimDescription =
    "Simulate the balancing mobile inverted pendulum in closed loop: the nonlinear plant\n"
    "(Lagrangian model of section 2.3) integrated with RK4 at 1 kHz or adaptive Dormand-Prince,\n"
    "the discrete LQR controller of Appendix B at 100 Hz with zero-order hold, an encoder,\n"
    "a gyro and an accelerometer with noise and bias, and the complementary filter of\n"
    "section 4.1.\n\n"
    "  rapid sim mip [--motor design.json] [--plant-motor plant.json] [--scenario "
    "tilt|push|drive]\n"
    "                --out traj.csv [--animate mip.html]\n\n"
    "--motor: the motor the controller is designed for (default: Appendix B's values);\n"
    "--plant-motor: the motor the simulated robot really has (default: the same). Giving two\n"
    "different files shows what parameter error costs. Scenarios: tilt = recover from a 10 deg\n"
    "initial tilt; push = 3 N on the chassis for 0.1 s at t = 1 s; drive = go to x = 0.5 m.\n"
    "Output files are written atomically. Prints a summary (or JSON with --json).";

struct Failure {
  int code;
  std::string message;
};

void writeAtomically(const std::filesystem::path& path, const std::string& text) {
  try {
    base::writeFileAtomically(path, text);
  } catch (const std::exception& e) {
    throw Failure{kExitInvalidInput, e.what()};
  }
}

double number(const QCommandLineParser& p, const QCommandLineOption& o, double lo, double hi) {
  bool ok = false;
  const double v = p.value(o).toDouble(&ok);
  if (!ok || !(v >= lo) || !(v <= hi)) {
    throw Failure{kExitUsage, "--" + o.names().front().toStdString() + " '" +
                                  p.value(o).toStdString() + "': expected a number in [" +
                                  std::to_string(lo) + ", " + std::to_string(hi) + "]"};
  }
  return v;
}

}  // namespace

int runSim(const QStringList& args) {
  if (args.size() > 1 && args.at(1) == QStringLiteral("skysweeper")) {
    QStringList rest = args;
    rest.removeAt(1);
    return runSimSkySweeper(rest);
  }
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kSimDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("system",
                               "the system to simulate: mip (this help) or skysweeper (see "
                               "'rapid sim skysweeper --help')",
                               "mip");
  const QCommandLineOption motor_opt("motor", "motor file the controller is designed with", "FILE");
  const QCommandLineOption plant_opt("plant-motor", "motor file of the simulated plant", "FILE");
  const QCommandLineOption robot_opt("robot", "eyefling (default), eyefling-literal or mymip",
                                     "NAME", "eyefling");
  const QCommandLineOption scenario_opt("scenario", "tilt (default), push or drive", "NAME",
                                        "tilt");
  const QCommandLineOption out_opt("out", "trajectory CSV (100 Hz rows)", "FILE");
  const QCommandLineOption anim_opt("animate", "write a self-contained HTML animation", "FILE");
  const QCommandLineOption integ_opt("integrator", "rk4 (default, 1 kHz) or dopri5", "NAME", "rk4");
  const QCommandLineOption duration_opt("duration", "simulated time in s (default 5)", "S", "5");
  const QCommandLineOption seed_opt("seed", "sensor noise seed (default 1)", "N", "1");
  const QCommandLineOption ideal_opt("ideal-sensors", "feed back the true state");
  const QCommandLineOption noint_opt("no-integral", "use K instead of K_i");
  const QCommandLineOption json_opt("json", "print the summary as JSON");
  parser.addOptions({motor_opt, plant_opt, robot_opt, scenario_opt, out_opt, anim_opt, integ_opt,
                     duration_opt, seed_opt, ideal_opt, noint_opt, json_opt});
  if (const auto done = parseArguments(parser, args, "sim")) return *done;
  try {
    const QStringList pos = parser.positionalArguments();
    if (pos.size() != 1 || pos.at(0) != "mip")
      throw Failure{kExitUsage, "expected the system 'mip'"};
    if (!parser.isSet(out_opt)) throw Failure{kExitUsage, "--out FILE is required"};
    robots::MipSimOptions o;
    robots::MipParameters base;
    try {
      base = robots::mipPreset(parser.value(robot_opt).toStdString());
      o.scenario = robots::parseMipScenario(parser.value(scenario_opt).toStdString());
      o.integrator = robots::parseIntegrator(parser.value(integ_opt).toStdString());
    } catch (const std::invalid_argument& e) {
      throw Failure{kExitUsage, e.what()};
    }
    o.duration_s = number(parser, duration_opt, 0.01, 600.0);
    o.seed = static_cast<std::uint32_t>(number(parser, seed_opt, 0.0, 4294967295.0));
    o.ideal_sensors = parser.isSet(ideal_opt);
    o.integral_action = !parser.isSet(noint_opt);

    robots::MipParameters design = base;
    std::string design_src = "preset", plant_src = "preset";
    try {
      if (parser.isSet(motor_opt)) {
        design_src = parser.value(motor_opt).toStdString();
        design = robots::withMotor(base, robots::readMotorFile(design_src));
      }
      robots::MipParameters plant_p = design;
      plant_src = design_src;
      if (parser.isSet(plant_opt)) {
        plant_src = parser.value(plant_opt).toStdString();
        plant_p = robots::withMotor(base, robots::readMotorFile(plant_src));
      }
      const robots::MipModel design_model(design);
      const robots::MipModel plant(plant_p);
      const robots::MipController c = robots::designMipController(design_model);
      const robots::MipSimResult r = robots::simulateMip(plant, c, o);
      writeAtomically(parser.value(out_opt).toStdString(), robots::mipTrajectoryCsv(r));
      if (parser.isSet(anim_opt)) {
        writeAtomically(parser.value(anim_opt).toStdString(),
                        robots::mipAnimationHtml(r, plant.parameters()));
      }
      nlohmann::ordered_json j;
      j["scenario"] = robots::scenarioName(o.scenario);
      j["design_motor"] = design_src;
      j["plant_motor"] = plant_src;
      j["fell"] = r.fell;
      j["max_tilt_deg"] = r.max_tilt_rad * 180.0 / 3.14159265358979323846;
      j["settling_time_s"] = r.settling_time_s;
      j["final_position_m"] = r.final_position_m;
      j["position_error_m"] = r.position_error_m;
      j["rms_duty"] = r.rms_duty;
      j["max_abs_duty"] = r.max_abs_duty;
      j["integrator_steps"] = r.integrator_steps;
      j["samples"] = r.samples.size();
      if (parser.isSet(json_opt)) {
        std::printf("%s\n", j.dump(2).c_str());
      } else {
        std::printf(
            "scenario %s: %s; max tilt %.3f deg, settled (|theta| < 1 deg) after %.2f s,\n"
            "final x %.4f m (error %.4f m), rms duty %.4f, max |u| %.3f, %ld integrator "
            "steps\n",
            robots::scenarioName(o.scenario), r.fell ? "FELL" : "balanced",
            j["max_tilt_deg"].get<double>(), r.settling_time_s, r.final_position_m,
            r.position_error_m, r.rms_duty, r.max_abs_duty, r.integrator_steps);
      }
    } catch (const Failure&) {
      throw;
    } catch (const std::invalid_argument& e) {
      throw Failure{kExitInvalidInput, e.what()};
    } catch (const std::runtime_error& e) {
      throw Failure{kExitInvalidInput, e.what()};
    }
  } catch (const Failure& f) {
    std::fprintf(stderr, "rapid sim: %s\n", f.message.c_str());
    if (f.code == kExitUsage) std::fprintf(stderr, "\n%s", qPrintable(helpText(parser, "sim")));
    return f.code;
  }
  return kExitOk;
}

}  // namespace rapid::app
