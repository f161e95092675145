// rapid sim mip: closed-loop simulation of a mobile inverted pendulum (robots/mip_sim.h): the
// controller designed with one motor file, the plant simulated with the same or another; the
// trajectory presented by app/mip_sim_output.h.

#include <QCommandLineParser>

#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/mip_sim_output.h"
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
    "Output files are written atomically. Prints a summary (or, with --json, one object of\n"
    "schema rapid-sim, docs/cli-json.md).";

struct SimOptions {
  std::string robot = "eyefling";  ///< a robots::mipPreset name
  std::string design_motor;        ///< empty: the preset's motor
  std::string plant_motor;         ///< empty: the design motor
  std::string out;                 ///< trajectory CSV
  std::string animate;             ///< empty: no animation
  bool json = false;
  robots::MipSimOptions sim;
};

/// nullopt after --help. @throws UsageError.
std::optional<SimOptions> parseSim(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kSimDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("system", "the system to simulate: mip", "mip");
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
  if (!parseOrHelp(parser, args, "sim")) return std::nullopt;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() != 1 || pos.constFirst() != "mip") throw UsageError("expected the system 'mip'");
  if (!parser.isSet(out_opt)) throw UsageError("--out FILE is required");
  SimOptions o;
  o.robot = textValue(parser, robot_opt);
  o.design_motor = textValue(parser, motor_opt);
  o.plant_motor = textValue(parser, plant_opt);
  o.out = textValue(parser, out_opt);
  o.animate = textValue(parser, anim_opt);
  o.json = parser.isSet(json_opt);
  try {
    (void)robots::mipPreset(o.robot);
    o.sim.scenario = robots::parseMipScenario(textValue(parser, scenario_opt));
    o.sim.integrator = robots::parseIntegrator(textValue(parser, integ_opt));
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  o.sim.duration_s = numberValue(parser, duration_opt, base::Range::closed(0.01, 600.0));
  o.sim.seed = static_cast<std::uint32_t>(
      integerValue(parser, seed_opt, base::Range::closed(0, 4294967295LL).integer()));
  o.sim.ideal_sensors = parser.isSet(ideal_opt);
  o.sim.integral_action = !parser.isSet(noint_opt);
  return o;
}

/// The preset with a motor file's motor (`path` empty: the preset's own).
robots::MipParameters withMotorFile(const robots::MipParameters& preset, const std::string& path) {
  if (path.empty()) return preset;
  return readingInput([&] { return robots::withMotor(preset, robots::readMotorFile(path)); });
}

void simulate(const SimOptions& o) {
  const robots::MipParameters preset = robots::mipPreset(o.robot);
  const robots::MipParameters design = withMotorFile(preset, o.design_motor);
  const std::string design_src = o.design_motor.empty() ? "preset" : o.design_motor;
  const std::string plant_src = o.plant_motor.empty() ? design_src : o.plant_motor;
  const robots::MipParameters plant_p =
      o.plant_motor.empty() ? design : withMotorFile(preset, o.plant_motor);
  const robots::MipSimResult r = readingInput([&] {
    const robots::MipModel design_model(design);
    const robots::MipModel plant(plant_p);
    return robots::simulateMip(plant, robots::designMipController(design_model), o.sim);
  });
  base::writeFileAtomically(o.out, mipTrajectoryCsv(r));
  if (!o.animate.empty()) base::writeFileAtomically(o.animate, mipAnimationHtml(r, plant_p));
  if (o.json) {
    Json j = jsonDocument("sim");
    j["system"] = "mip";
    j["robot"] = plant_p.name;
    j["scenario"] = robots::scenarioName(o.sim.scenario);
    j["design_motor"] = design_src;
    j["plant_motor"] = plant_src;
    j["trajectory_file"] = o.out;
    j["animation_file"] = o.animate.empty() ? Json(nullptr) : Json(o.animate);
    j["fell"] = r.fell;
    j["max_tilt_rad"] = r.max_tilt_rad;
    j["settling_time_s"] = r.settling_time_s;
    j["final_position_m"] = r.final_position_m;
    j["position_error_m"] = r.position_error_m;
    j["rms_duty"] = r.rms_duty;
    j["max_abs_duty"] = r.max_abs_duty;
    j["integrator_steps"] = r.integrator_steps;
    j["samples"] = r.samples.size();
    printJson(j);
    return;
  }
  std::printf(
      "scenario %s: %s; max tilt %.3f deg, settled (|theta| < 1 deg) after %.2f s,\n"
      "final x %.4f m (error %.4f m), rms duty %.4f, max |u| %.3f, %ld integrator steps\n",
      robots::scenarioName(o.sim.scenario), r.fell ? "FELL" : "balanced",
      r.max_tilt_rad * 180.0 / 3.14159265358979323846, r.settling_time_s, r.final_position_m,
      r.position_error_m, r.rms_duty, r.max_abs_duty, r.integrator_steps);
}

}  // namespace

void runSim(const QStringList& args) {
  if (const auto options = parseSim(args)) simulate(*options);
}

}  // namespace rapid::app
