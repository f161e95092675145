// rapid sim mip: closed-loop simulation of a mobile inverted pendulum (robots/mip_sim.h): the
// controller designed with one motor file, the plant simulated with the same or another.

#include <QCommandLineParser>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>
#include <system_error>

#include <nlohmann/json.hpp>

#include "app/cli.h"
#include "app/robot_output.h"
#include "base/file.h"
#include "robots/backlash.h"
#include "robots/mip_sim.h"
#include "robots/motor_file.h"
#include "robots/robot_eval.h"
#include "robots/switchblade_sim.h"
#include "robots/switchbot_sim.h"

namespace rapid::app {

namespace {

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
    "                [--sensors|--ideal-sensors] [--seed N]\n"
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
    std::string(rapid::robots::switchbladeScenarioHelp()) +
    "Switchbot scenarios (switchbot.json):\n" + rapid::robots::switchbotScenarioHelp() +
    "\nSensors (section 4.4, robots/sensors.h): Switchblade reads its 5000 CPR tread encoder,\n"
    "its rotation encoder and the IMU (tilt and gyro with white noise), by default while\n"
    "perching (--ideal-sensors: the true state), with --sensors also while balancing;\n"
    "Switchbot, with --sensors, an encoder on each pulley, knee and hip and the IMU. --seed N\n"
    "seeds the noise.\n"
    "\nEvery scenario states its end condition; exit 0 only when it is reached, 4 with the\n"
    "reason otherwise. Output files are written atomically. Prints a summary (or JSON).";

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

/// The MIP's end condition on its samples: |θ| < 1° and |x − target| < 2 cm for the last second.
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
  end.description = "|theta| < 1 deg and |x - target| < 2 cm";
  end.hold_s = 1.0;
  const double radius = r.wheel_radius_m;
  end.holds = [radius, target_m](const robots::ClosedLoopSample& s) {
    return std::abs(s.q(1)) < 3.14159265358979323846 / 180.0 &&
           std::abs(-radius * s.q(0) - target_m) < 0.02;
  };
  return robots::evaluateEndCondition(end, run);
}

void printScenario(const robots::ScenarioResult& r, bool json) {
  const nlohmann::ordered_json j = scenarioSummary(r);
  if (json) {
    std::printf("%s\n", j.dump(2).c_str());
    return;
  }
  std::printf("%s %s: end condition '%s' (held %.1f s): %s\n", r.platform.c_str(),
              r.scenario.c_str(), r.end.description.c_str(), r.end.hold_s,
              r.verdict.reached
                  ? ("reached at " + std::to_string(r.verdict.reached_at_s) + " s").c_str()
                  : ("NOT reached: " + r.verdict.reason).c_str());
  for (const auto& [k, v] : r.metrics) std::printf("  %s = %.6g\n", k.c_str(), v);
  std::printf("  %ld integrator steps, %ld mode changes, %ld impacts\n", r.run.integrator_steps,
              r.run.mode_changes, r.run.impacts);
}

}  // namespace

int runSim(const QStringList& args) {
  if (args.size() > 1 && args.at(1) == QStringLiteral("skysweeper")) {
    QStringList rest = args;
    rest.removeAt(1);
    return runSimSkySweeper(rest);
  }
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
  const QCommandLineOption sensors_opt(
      "sensors", "switchblade upright/c-rotate, switchbot: feed back the sensor models' readings");
  const QCommandLineOption json_opt("json", "print the summary as JSON");
  parser.addOptions({motor_opt, plant_opt, robot_opt, scenario_opt, out_opt, anim_opt, integ_opt,
                     duration_opt, seed_opt, ideal_opt, noint_opt, backlash_opt, params_opt, as_opt,
                     ctarget_opt, sensors_opt, json_opt});
  if (const auto done = parseArguments(parser, args, "sim")) return *done;
  try {
    const QStringList pos = parser.positionalArguments();
    if (pos.size() != 1 ||
        (pos.at(0) != "mip" && pos.at(0) != "switchblade" && pos.at(0) != "switchbot")) {
      throw Failure{kExitUsage, "expected the system 'mip', 'switchblade' or 'switchbot'"};
    }
    const std::string system = pos.at(0).toStdString();
    const double duration =
        parser.isSet(duration_opt) ? number(parser, duration_opt, 0.01, 600.0) : 0.0;
    const std::string params_dir =
        parser.isSet(params_opt) ? parser.value(params_opt).toStdString() : defaultParamsDir();
    auto write_outputs = [&](const std::string& csv, const std::function<std::string()>& html) {
      if (parser.isSet(out_opt)) writeAtomically(parser.value(out_opt).toStdString(), csv);
      if (parser.isSet(anim_opt)) writeAtomically(parser.value(anim_opt).toStdString(), html());
    };
    auto read_params = [&](const char* name) {
      try {
        return robots::readRobotParameterFile(params_dir + "/" + name);
      } catch (const std::exception& e) {
        throw Failure{kExitInvalidInput, e.what()};
      }
    };
    if (parser.isSet(sensors_opt) && (parser.isSet(ideal_opt) || system == "mip")) {
      throw Failure{kExitUsage,
                    "--sensors: only for switchblade and switchbot, and not with --ideal-sensors"};
    }
    if (system != "mip") {
      if (!parser.isSet(scenario_opt)) throw Failure{kExitUsage, "--scenario NAME is required"};
      robots::ScenarioResult r;
      try {
        if (system == "switchblade") {
          robots::SwitchbladeSimOptions o;
          try {
            o.scenario = robots::parseSwitchbladeScenario(parser.value(scenario_opt).toStdString());
          } catch (const std::invalid_argument& e) {
            throw Failure{kExitUsage, e.what()};
          }
          o.duration_s = duration;
          o.sensor_noise = !parser.isSet(ideal_opt);
          o.balance_sensors = parser.isSet(sensors_opt);
          o.seed = static_cast<std::uint32_t>(number(parser, seed_opt, 0.0, 4294967295.0));
          if (parser.isSet(as_opt)) o.a_s = number(parser, as_opt, 0.0, 1.0);
          if (parser.isSet(ctarget_opt)) {
            o.c_target_rad =
                number(parser, ctarget_opt, -180.0, 180.0) * 3.14159265358979323846 / 180.0;
          }
          const auto v = robots::switchbladeVParametersFrom(read_params("switchblade-v.json"));
          const auto c = robots::switchbladeCParametersFrom(read_params("switchblade-c.json"));
          const auto pe =
              robots::switchbladePerchParametersFrom(read_params("switchblade-perch.json"));
          o.tread_length_m = c.L_0;
          r = robots::simulateSwitchblade(v, c, pe, o);
        } else {
          robots::SwitchbotSimOptions o;
          try {
            o.scenario = robots::parseSwitchbotScenario(parser.value(scenario_opt).toStdString());
          } catch (const std::invalid_argument& e) {
            throw Failure{kExitUsage, e.what()};
          }
          o.duration_s = duration;
          o.sensors = parser.isSet(sensors_opt);
          o.seed = static_cast<std::uint32_t>(number(parser, seed_opt, 0.0, 4294967295.0));
          r = robots::simulateSwitchbot(
              robots::switchbotParametersFrom(read_params("switchbot.json")), o);
        }
      } catch (const Failure&) {
        throw;
      } catch (const std::invalid_argument& e) {
        throw Failure{kExitInvalidInput, e.what()};
      }
      write_outputs(scenarioCsv(r), [&] { return scenarioAnimationHtml(r); });
      printScenario(r, parser.isSet(json_opt));
      return r.verdict.reached ? kExitOk : kExitRefused;
    }

    robots::MipSimOptions o;
    robots::MipParameters base;
    try {
      base = robots::mipPreset(parser.value(robot_opt).toStdString());
      o.scenario = robots::parseMipScenario(
          parser.isSet(scenario_opt) ? parser.value(scenario_opt).toStdString() : "tilt");
      o.integrator = robots::parseIntegrator(parser.value(integ_opt).toStdString());
    } catch (const std::invalid_argument& e) {
      throw Failure{kExitUsage, e.what()};
    }
    // Defaults long enough for each scenario's end condition (drive: the ramp ends at 2.5 s).
    o.duration_s = duration > 0 ? duration
                                : (o.scenario == robots::MipScenario::kDrive
                                       ? 10.0
                                       : (o.scenario == robots::MipScenario::kPush ? 6.0 : 5.0));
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
      if (parser.isSet(backlash_opt)) {
        robots::MipBacklashOptions bo;
        bo.half_gap_rad = number(parser, backlash_opt, 0.0, 10.0) * 3.14159265358979323846 / 180.0;
        bo.duration_s = duration > 0 ? duration : 20.0;
        bo.window_s = bo.duration_s / 2;
        bo.integral_action = o.integral_action;
        const robots::MipBacklashResult b = robots::simulateMipBacklash(plant, c, bo);
        robots::ScenarioResult r;
        r.platform = "mip";
        r.scenario = "tilt-backlash";
        r.q_names = {"gamma", "x", "phi", "theta"};
        r.u_names = {"u"};
        r.run = b.run;
        r.end.description = "|theta| < 1 deg for the last second (no limit cycle)";
        r.end.hold_s = 1.0;
        r.end.holds = [](const robots::ClosedLoopSample& s) {
          return std::abs(s.q(3)) < 3.14159265358979323846 / 180.0;
        };
        r.verdict = robots::evaluateEndCondition(r.end, r.run);
        r.metrics = {
            {"backlash_half_gap_deg", bo.half_gap_rad * 180 / 3.14159265358979323846},
            {"theta_rms_deg", b.theta_rms_rad * 180 / 3.14159265358979323846},
            {"theta_peak_to_peak_deg", b.theta_peak_to_peak_rad * 180 / 3.14159265358979323846},
            {"phi_peak_to_peak_deg", b.phi_peak_to_peak_rad * 180 / 3.14159265358979323846},
            {"limit_cycle_hz", b.frequency_hz},
            {"impacts_per_s", b.impacts_per_s}};
        const double radius = plant.parameters().wheel_radius_m,
                     lc = plant.parameters().chassis_com_m;
        r.skeleton = [radius, lc](const Eigen::VectorXd& q) {
          const Eigen::Vector2d axle(q(1), radius);
          return std::vector<std::vector<Eigen::Vector2d>>{
              {axle, axle + radius * Eigen::Vector2d(-std::sin(q(2)), std::cos(q(2)))},
              {axle, axle + 2 * lc * Eigen::Vector2d(-std::sin(q(3)), std::cos(q(3)))}};
        };
        write_outputs(scenarioCsv(r), [&] { return scenarioAnimationHtml(r); });
        printScenario(r, parser.isSet(json_opt));
        return r.verdict.reached ? kExitOk : kExitRefused;
      }
      const robots::MipSimResult r = robots::simulateMip(plant, c, o);
      const double target = o.scenario == robots::MipScenario::kDrive ? o.drive_distance_m : 0.0;
      const robots::EndConditionReport verdict = mipVerdict(r, target);
      write_outputs(robots::mipTrajectoryCsv(r),
                    [&] { return robots::mipAnimationHtml(r, plant.parameters()); });
      nlohmann::ordered_json j;
      j["scenario"] = robots::scenarioName(o.scenario);
      j["design_motor"] = design_src;
      j["plant_motor"] = plant_src;
      j["end_condition"] = "|theta| < 1 deg and |x - target| < 2 cm";
      j["end_condition_hold_s"] = 1.0;
      j["reached"] = verdict.reached;
      if (verdict.reached) {
        j["reached_at_s"] = verdict.reached_at_s;
      } else {
        j["reason"] = verdict.reason;
      }
      j["duration_s"] = o.duration_s;
      j["fell"] = r.fell;
      j["max_tilt_deg"] = r.max_tilt_rad * 180.0 / 3.14159265358979323846;
      j["last_tilt_over_1deg_s"] = r.settling_time_s;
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
            "scenario %s (%.2f s): %s; end condition '|theta| < 1 deg and |x - target| < 2 cm' "
            "held for 1 s: %s\nmax tilt %.3f deg, final x %.4f m (error %.4f m), rms duty %.4f, "
            "max |u| %.3f, %ld integrator steps\n",
            robots::scenarioName(o.scenario), o.duration_s, r.fell ? "FELL" : "balanced",
            verdict.reached ? ("reached at " + std::to_string(verdict.reached_at_s) + " s").c_str()
                            : ("NOT reached: " + verdict.reason).c_str(),
            j["max_tilt_deg"].get<double>(), r.final_position_m, r.position_error_m, r.rms_duty,
            r.max_abs_duty, r.integrator_steps);
      }
      return verdict.reached ? kExitOk : kExitRefused;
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
}

}  // namespace rapid::app
