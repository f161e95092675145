// rapid sim mip|switchblade|switchbot: closed-loop simulation of a robot. The MIP
// (robots/mip_sim.h) with its controller designed for one motor file and the plant simulated with
// the same or another, optionally with gearbox backlash (robots/backlash.h); the switched platforms
// (robots/switchblade_sim.h, robots/switchbot_sim.h) from their parameter files. Every scenario
// has an end condition; the trajectory is presented by app/mip_sim_output.h and
// app/robot_output.h.

#include <QCommandLineParser>

#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/mip_sim_output.h"
#include "app/robot_output.h"
#include "base/check.h"
#include "base/file.h"
#include "base/format.h"
#include "robots/backlash.h"
#include "robots/mip_sim.h"
#include "robots/motor_file.h"
#include "robots/robot_eval.h"
#include "robots/switchblade_sim.h"
#include "robots/switchbot_sim.h"

namespace rapid::app {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;

const std::string kSimDescription =
    "Simulate a robot in closed loop. mip: the balancing mobile inverted pendulum, the nonlinear\n"
    "plant (Lagrangian model of section 2.3) integrated with RK4 at 1 kHz or Dormand-Prince,\n"
    "the discrete LQR controller of Appendix B at 100 Hz with zero-order hold, an encoder,\n"
    "a gyro and an accelerometer with noise and bias, and the complementary filter of\n"
    "section 4.1.\n\n"
    "  rapid sim mip [--motor design.json] [--plant-motor plant.json] [--scenario "
    "tilt|push|drive]\n"
    "                [--backlash-deg D] [--out traj.csv] [--animate mip.html] [--json]\n"
    "  rapid sim switchblade|switchbot --scenario NAME [--duration S] [--out traj.csv]\n"
    "                [--animate FILE.html] [--json] [--params-dir DIR]\n"
    "                [--ideal-sensors] [--seed N]\n"
    "  rapid sim skysweeper --maneuver inchworm|swing-roll|swing-up|backflip ...\n"
    "                (its own options: 'rapid sim skysweeper --help')\n\n"
    "--motor: the motor the controller is designed for (default: Appendix B's values);\n"
    "--plant-motor: the motor the simulated robot really has (default: the same). Giving two\n"
    "different files shows what parameter error costs. Scenarios: tilt = recover from a 10 deg\n"
    "initial tilt; push = 3 N on the chassis for 0.1 s at t = 1 s; drive = go to x = 0.5 m.\n"
    "MIP end condition: |theta| < 1 deg and |x - target| < 2 cm (tilt, push: target 0) held\n"
    "for the last second; default durations 5, 6 and 10 s. --backlash-deg D puts a gearbox\n"
    "gap of +-D deg between motor and wheel (section 2.6; ideal sensors, wheel seen through\n"
    "the motor encoder).\n\n"
    "Switchblade scenarios (parameters from --params-dir: switchblade-v.json, -c, -perch):\n" +
    robots::switchbladeScenarioHelp() + "Switchbot scenarios (switchbot.json):\n" +
    robots::switchbotScenarioHelp() +
    "\nSensors (section 4.4, robots/sensors.h): Switchblade reads its 5000 CPR tread encoder,\n"
    "its rotation encoder and the IMU in every scenario (balancing: accelerometer and gyro\n"
    "through the complementary filter, the tread encoder like-edge timed; perching: tilt and\n"
    "gyro with white noise). Switchbot reads its like-edge timed pulley encoders, knee and\n"
    "hip potentiometers and the IMU, and its controller estimates the rates with a Kalman\n"
    "filter on each schedule point's model (docs/estimation.md). --ideal-sensors feeds back\n"
    "the true state instead. --seed N seeds the noise.\n"
    "\nEvery scenario states its end condition; exit 0 only when it is reached, 4 with the\n"
    "reason otherwise. Poses must hold at every sample of the final stretch; \"at rest\" is\n"
    "judged by each rate's RMS over it (through the sensors the loop jitters at its noise\n"
    "floor, whose largest sample is no measure of settling). Output files are written\n"
    "atomically. Prints a summary (or, with --json, one object of schema rapid-sim,\n"
    "docs/cli-json.md).";

enum class SimSystem { kMip, kSwitchblade, kSwitchbot };

struct SimOptions {
  SimSystem system = SimSystem::kMip;
  std::string scenario;              ///< as given; checked against the system's scenarios
  std::optional<double> duration_s;  ///< default: the scenario's
  std::string out;                   ///< trajectory CSV; empty: none
  std::string animate;               ///< HTML animation; empty: none
  bool json = false;
  std::uint32_t seed = 1;
  bool ideal_sensors = false;
  // mip
  std::string robot = "eyefling";  ///< a robots::mipPreset name
  std::string design_motor;        ///< empty: the preset's motor
  std::string plant_motor;         ///< empty: the design motor
  robots::MipSimOptions mip;
  std::optional<double> backlash_deg;
  // switchblade, switchbot
  std::string params_dir = defaultParamsDir();
  std::optional<double> friction_comp;
  std::optional<double> c_target_deg;
};

/// nullopt after --help. @throws UsageError.
std::optional<SimOptions> parseSim(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromStdString(kSimDescription));
  parser.addHelpOption();
  parser.addPositionalArgument(
      "system",
      "the system to simulate: mip, switchblade or switchbot (skysweeper: see 'rapid sim "
      "skysweeper --help')",
      "mip|switchblade|switchbot|skysweeper");
  const QCommandLineOption motor_opt("motor", "mip: motor file the controller is designed with",
                                     "FILE");
  const QCommandLineOption plant_opt("plant-motor", "mip: motor file of the simulated plant",
                                     "FILE");
  const QCommandLineOption robot_opt("robot", "mip: eyefling (default), eyefling-literal or mymip",
                                     "NAME", "eyefling");
  const QCommandLineOption scenario_opt("scenario", "scenario (see above); mip default tilt",
                                        "NAME");
  const QCommandLineOption out_opt("out", "trajectory CSV (100 Hz rows)", "FILE");
  const QCommandLineOption anim_opt("animate", "write a self-contained HTML animation", "FILE");
  const QCommandLineOption integ_opt("integrator", "mip: rk4 (default, 1 kHz) or dopri5", "NAME",
                                     "rk4");
  const QCommandLineOption duration_opt("duration", "simulated time in s (default: the scenario's)",
                                        "S");
  const QCommandLineOption seed_opt("seed", "sensor noise seed (default 1)", "N", "1");
  const QCommandLineOption ideal_opt("ideal-sensors", "feed back the true state");
  const QCommandLineOption noint_opt("no-integral", "mip: use K instead of K_i");
  const QCommandLineOption backlash_opt("backlash-deg",
                                        "mip: gearbox backlash +-D deg at the wheel", "D");
  const QCommandLineOption params_opt("params-dir",
                                      "switchblade, switchbot: parameter files' folder", "DIR");
  const QCommandLineOption as_opt("friction-comp",
                                  "switchblade perch-*: a_S of eq. 3.10 (default 0.06)", "A");
  const QCommandLineOption ctarget_opt(
      "c-target-deg", "switchblade c-rotate: target chassis angle (default 180)", "DEG");
  const QCommandLineOption json_opt("json", "print the summary as JSON");
  parser.addOptions({motor_opt, plant_opt, robot_opt, scenario_opt, out_opt, anim_opt, integ_opt,
                     duration_opt, seed_opt, ideal_opt, noint_opt, backlash_opt, params_opt, as_opt,
                     ctarget_opt, json_opt});
  if (!parseOrHelp(parser, args, "sim")) return std::nullopt;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() != 1) {
    throw UsageError("expected the system 'mip', 'switchblade' or 'switchbot'");
  }
  SimOptions o;
  const QString system = pos.constFirst();
  if (system == "mip") {
    o.system = SimSystem::kMip;
  } else if (system == "switchblade") {
    o.system = SimSystem::kSwitchblade;
  } else if (system == "switchbot") {
    o.system = SimSystem::kSwitchbot;
  } else {
    throw UsageError("expected the system 'mip', 'switchblade' or 'switchbot', got '" +
                     system.toStdString() + "'");
  }
  o.scenario = textValue(parser, scenario_opt);
  if (parser.isSet(duration_opt)) {
    o.duration_s = numberValue(parser, duration_opt, base::Range::closed(0.01, 600.0));
  }
  o.out = textValue(parser, out_opt);
  o.animate = textValue(parser, anim_opt);
  o.json = parser.isSet(json_opt);
  o.seed = static_cast<std::uint32_t>(
      integerValue(parser, seed_opt, base::Range::closed(0, 4294967295.0).integer()));
  o.ideal_sensors = parser.isSet(ideal_opt);
  o.robot = textValue(parser, robot_opt);
  o.design_motor = textValue(parser, motor_opt);
  o.plant_motor = textValue(parser, plant_opt);
  if (parser.isSet(params_opt)) o.params_dir = textValue(parser, params_opt);
  if (parser.isSet(backlash_opt)) {
    o.backlash_deg = numberValue(parser, backlash_opt, base::Range::closed(0.0, 10.0));
  }
  if (parser.isSet(as_opt))
    o.friction_comp = numberValue(parser, as_opt, base::Range::closed(0, 1));
  if (parser.isSet(ctarget_opt)) {
    o.c_target_deg = numberValue(parser, ctarget_opt, base::Range::closed(-180.0, 180.0));
  }
  try {
    if (o.system == SimSystem::kMip) {
      (void)robots::mipPreset(o.robot);
      o.mip.scenario = robots::parseMipScenario(o.scenario.empty() ? "tilt" : o.scenario);
      o.mip.integrator = robots::parseIntegrator(textValue(parser, integ_opt));
      o.mip.seed = o.seed;
      o.mip.ideal_sensors = o.ideal_sensors;
      o.mip.integral_action = !parser.isSet(noint_opt);
      // Defaults long enough for each scenario's end condition (drive: the ramp ends at 2.5 s).
      o.mip.duration_s =
          o.duration_s.value_or(o.mip.scenario == robots::MipScenario::kDrive
                                    ? 10.0
                                    : (o.mip.scenario == robots::MipScenario::kPush ? 6.0 : 5.0));
    } else if (o.scenario.empty()) {
      throw UsageError("--scenario NAME is required");
    } else if (o.system == SimSystem::kSwitchblade) {
      (void)robots::parseSwitchbladeScenario(o.scenario);
    } else {
      (void)robots::parseSwitchbotScenario(o.scenario);
    }
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return o;
}

void writeOutputs(const SimOptions& o, const std::string& csv,
                  const std::function<std::string()>& html) {
  if (!o.out.empty()) base::writeFileAtomically(o.out, csv);
  if (!o.animate.empty()) base::writeFileAtomically(o.animate, html());
}

void putOutputFiles(Json& doc, const SimOptions& o) {
  doc["trajectory_file"] = o.out.empty() ? Json(nullptr) : Json(o.out);
  doc["animation_file"] = o.animate.empty() ? Json(nullptr) : Json(o.animate);
}

/// The verdict as the exit code says it: nothing when reached, else Refused with the reason.
void requireReached(const std::string& what, const robots::EndConditionReport& verdict,
                    const std::string& end_condition) {
  if (!verdict.reached) {
    throw Refused(what + ": end condition '" + end_condition + "' not reached: " + verdict.reason);
  }
}

/// "reached at 2.5 s" or "NOT reached: " and the reason, as the text summaries say it.
std::string verdictText(const robots::EndConditionReport& verdict) {
  return verdict.reached ? "reached at " + base::shortestDecimal(verdict.reached_at_s) + " s"
                         : "NOT reached: " + verdict.reason;
}

/// Prints a switched-platform (or MIP backlash) scenario and refuses one not reached.
void reportScenario(const SimOptions& o, const robots::ScenarioResult& r) {
  writeOutputs(o, scenarioCsv(r), [&] { return scenarioAnimationHtml(r); });
  if (o.json) {
    Json doc = jsonDocument("sim");
    const Json summary = scenarioSummary(r);
    doc["system"] = summary["system"];  // the order of docs/cli-json.md: files after the scenario
    doc["scenario"] = summary["scenario"];
    putOutputFiles(doc, o);
    doc.update(summary);
    printJson(doc);
  } else {
    std::printf("%s %s: end condition '%s' (held %.1f s): %s\n", r.platform.c_str(),
                r.scenario.c_str(), r.end.description.c_str(), r.end.hold_s,
                verdictText(r.verdict).c_str());
    if (r.end.settling && r.verdict.reached) {
      std::printf("  settling: largest rate RMS over the final %.1f s = %.3g (below %.3g)\n",
                  r.end.hold_s, r.verdict.settling_rms, r.end.settling_rms_below);
    }
    for (const auto& [k, v] : r.metrics) std::printf("  %s = %.6g\n", k.c_str(), v);
    std::printf("  %ld integrator steps, %ld mode changes, %ld impacts\n", r.run.integrator_steps,
                r.run.mode_changes, r.run.impacts);
  }
  requireReached(r.platform + " " + r.scenario, r.verdict, r.end.description);
}

void simulatePlatform(const SimOptions& o) {
  const auto params = [&](const char* name) {
    return robots::readRobotParameterFile(o.params_dir + "/" + name);
  };
  const robots::ScenarioResult r = readingInput([&] {
    if (o.system == SimSystem::kSwitchblade) {
      robots::SwitchbladeSimOptions so;
      so.scenario = robots::parseSwitchbladeScenario(o.scenario);
      if (o.duration_s) so.duration_s = *o.duration_s;
      so.ideal_sensors = o.ideal_sensors;
      so.seed = o.seed;
      if (o.friction_comp) so.a_s = *o.friction_comp;
      if (o.c_target_deg) so.c_target_rad = *o.c_target_deg / kDegPerRad;
      const auto v = robots::switchbladeVParametersFrom(params("switchblade-v.json"));
      const auto c = robots::switchbladeCParametersFrom(params("switchblade-c.json"));
      const auto pe = robots::switchbladePerchParametersFrom(params("switchblade-perch.json"));
      so.tread_length_m = c.L_0;
      return robots::simulateSwitchblade(v, c, pe, so);
    }
    robots::SwitchbotSimOptions so;
    so.scenario = robots::parseSwitchbotScenario(o.scenario);
    if (o.duration_s) so.duration_s = *o.duration_s;
    so.ideal_sensors = o.ideal_sensors;
    so.seed = o.seed;
    return robots::simulateSwitchbot(robots::switchbotParametersFrom(params("switchbot.json")), so);
  });
  reportScenario(o, r);
}

/// The MIP's end condition on its samples: |θ| < 1° and |x − target| < 2 cm for the last second.
constexpr const char* kMipEndCondition = "|theta| < 1 deg and |x - target| < 2 cm";

robots::EndConditionReport mipVerdict(const robots::MipSimResult& r, double target_m) {
  robots::ClosedLoopResult run;
  for (const auto& s : r.samples) {
    robots::ClosedLoopSample c;
    c.t_s = s.t_s;
    c.q = Eigen::Vector2d(s.x(0), s.x(1));
    run.samples.push_back(c);
  }
  if (r.fell) run.stopped = "fell (|theta| > fall angle)";
  robots::EndCondition end;
  end.description = kMipEndCondition;
  end.hold_s = 1.0;
  const double radius = r.wheel_radius_m;
  end.holds = [radius, target_m](const robots::ClosedLoopSample& s) {
    return std::abs(s.q(1)) < 1.0 / kDegPerRad && std::abs(-radius * s.q(0) - target_m) < 0.02;
  };
  return robots::evaluateEndCondition(end, run);
}

/// The tilt recovery with a gearbox gap (section 2.6) as a scenario: the limit cycle's figures.
robots::ScenarioResult mipBacklashScenario(const SimOptions& o, const robots::MipModel& plant,
                                           const robots::MipController& c) {
  robots::MipBacklashOptions bo;
  bo.half_gap_rad = *o.backlash_deg / kDegPerRad;
  bo.duration_s = o.duration_s.value_or(20.0);
  bo.window_s = bo.duration_s / 2;
  bo.integral_action = o.mip.integral_action;
  const robots::MipBacklashResult b = robots::simulateMipBacklash(plant, c, bo);
  robots::ScenarioResult r;
  r.platform = "mip";
  r.scenario = "tilt-backlash";
  r.ideal_sensors = true;  // the backlash study feeds back the truth (wheel via the motor encoder)
  r.seed = o.seed;
  r.q_names = {"gamma", "x", "phi", "theta"};
  r.u_names = {"u"};
  r.run = b.run;
  r.end.description = "|theta| < 1 deg for the last second (no limit cycle)";
  r.end.hold_s = 1.0;
  r.end.holds = [](const robots::ClosedLoopSample& s) {
    return std::abs(s.q(3)) < 1.0 / kDegPerRad;
  };
  r.verdict = robots::evaluateEndCondition(r.end, r.run);
  r.metrics = {{"backlash_half_gap_deg", bo.half_gap_rad * kDegPerRad},
               {"theta_rms_deg", b.theta_rms_rad * kDegPerRad},
               {"theta_peak_to_peak_deg", b.theta_peak_to_peak_rad * kDegPerRad},
               {"phi_peak_to_peak_deg", b.phi_peak_to_peak_rad * kDegPerRad},
               {"limit_cycle_hz", b.frequency_hz},
               {"impacts_per_s", b.impacts_per_s}};
  const double radius = plant.parameters().wheel_radius_m, lc = plant.parameters().chassis_com_m;
  r.skeleton = [radius, lc](const Eigen::VectorXd& q) {
    const Eigen::Vector2d axle(q(1), radius);
    return std::vector<std::vector<Eigen::Vector2d>>{
        {axle, axle + radius * Eigen::Vector2d(-std::sin(q(2)), std::cos(q(2)))},
        {axle, axle + 2 * lc * Eigen::Vector2d(-std::sin(q(3)), std::cos(q(3)))}};
  };
  return r;
}

/// The preset with a motor file's motor (`path` empty: the preset's own).
robots::MipParameters withMotorFile(const robots::MipParameters& preset, const std::string& path) {
  if (path.empty()) return preset;
  return readingInput([&] { return robots::withMotor(preset, robots::readMotorFile(path)); });
}

void simulateMip(const SimOptions& o) {
  const robots::MipParameters preset = robots::mipPreset(o.robot);
  const robots::MipParameters design = withMotorFile(preset, o.design_motor);
  const std::string design_src = o.design_motor.empty() ? "preset" : o.design_motor;
  const std::string plant_src = o.plant_motor.empty() ? design_src : o.plant_motor;
  const robots::MipParameters plant_p =
      o.plant_motor.empty() ? design : withMotorFile(preset, o.plant_motor);
  const robots::MipModel plant = readingInput([&] { return robots::MipModel(plant_p); });
  const robots::MipController c =
      readingInput([&] { return robots::designMipController(robots::MipModel(design)); });
  if (o.backlash_deg) return reportScenario(o, mipBacklashScenario(o, plant, c));

  const robots::MipSimResult r = readingInput([&] { return robots::simulateMip(plant, c, o.mip); });
  const double target = o.mip.scenario == robots::MipScenario::kDrive ? o.mip.drive_distance_m : 0;
  const robots::EndConditionReport verdict = mipVerdict(r, target);
  writeOutputs(o, mipTrajectoryCsv(r), [&] { return mipAnimationHtml(r, plant.parameters()); });
  const char* scenario = robots::scenarioName(o.mip.scenario);
  if (o.json) {
    Json j = jsonDocument("sim");
    j["system"] = "mip";
    j["robot"] = plant_p.name;
    j["scenario"] = scenario;
    j["design_motor"] = design_src;
    j["plant_motor"] = plant_src;
    putOutputFiles(j, o);
    j["end_condition"] = kMipEndCondition;
    j["end_condition_hold_s"] = 1.0;
    j["reached"] = verdict.reached;
    j["reached_at_s"] = verdict.reached ? Json(verdict.reached_at_s) : Json(nullptr);
    j["reason"] = verdict.reached ? Json(nullptr) : Json(verdict.reason);
    j["duration_s"] = o.mip.duration_s;
    j["fell"] = r.fell;
    j["max_tilt_rad"] = r.max_tilt_rad;
    j["last_tilt_over_1deg_s"] = r.settling_time_s;
    j["final_position_m"] = r.final_position_m;
    j["position_error_m"] = r.position_error_m;
    j["rms_duty"] = r.rms_duty;
    j["max_abs_duty"] = r.max_abs_duty;
    j["integrator_steps"] = r.integrator_steps;
    j["ideal_sensors"] = o.mip.ideal_sensors;
    j["seed"] = o.mip.seed;
    j["samples"] = r.samples.size();
    printJson(j);
  } else {
    std::printf(
        "scenario %s (%.2f s): %s; end condition '%s' held for 1 s: %s\n"
        "max tilt %.3f deg, final x %.4f m (error %.4f m), rms duty %.4f, max |u| %.3f, %ld "
        "integrator steps\n",
        scenario, o.mip.duration_s, r.fell ? "FELL" : "balanced", kMipEndCondition,
        verdictText(verdict).c_str(), r.max_tilt_rad * kDegPerRad, r.final_position_m,
        r.position_error_m, r.rms_duty, r.max_abs_duty, r.integrator_steps);
  }
  requireReached(std::string("mip ") + scenario, verdict, kMipEndCondition);
}

}  // namespace

void runSim(const QStringList& args) {
  if (args.size() > 1 && args.at(1) == QStringLiteral("skysweeper")) {
    QStringList rest = args;
    rest.removeAt(1);
    return runSimSkySweeper(rest);
  }
  const auto options = parseSim(args);
  if (!options) return;
  if (options->system == SimSystem::kMip) {
    simulateMip(*options);
  } else {
    simulatePlatform(*options);
  }
}

}  // namespace rapid::app
