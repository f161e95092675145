// rapid design mip|switchblade|switchbot: the Appendix B LQR design of a mobile inverted pendulum
// from the Lagrangian model (robots/mip.h), with the motor from a motor parameter file or the
// Appendix B values; the gain schedules of the switched platforms (robots/switchblade.h,
// robots/switchbot.h) from their parameter files.

#include <QCommandLineParser>

#include <complex>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/robot_output.h"
#include "base/check.h"
#include "robots/mip.h"
#include "robots/motor_file.h"
#include "robots/robot_eval.h"
#include "robots/switchblade.h"
#include "robots/switchbot.h"

namespace rapid::app {

namespace {

constexpr const char* kDesignDescription =
    "Design the discrete LQR balance controller of a mobile inverted pendulum (section 3.1,\n"
    "Appendix B): derive the equations of motion from geometry, linearise about upright,\n"
    "discretise with zero-order hold (MATLAB lqrd semantics), solve the Riccati equation.\n\n"
    "  rapid design mip [--motor motor.json] [--robot eyefling|eyefling-literal|mymip] [--json]\n"
    "  rapid design switchblade [--mode v|c|perch] [--params-dir DIR] [--json]\n"
    "  rapid design switchbot [--maneuver stand|moonwalk] [--params-dir DIR] [--json]\n\n"
    "switchblade: v = the LQR of section 3.2.1 at alpha* = theta* = 0 (state phi, alpha, theta\n"
    "and rates); c = the 7-point schedule over theta* in [0, pi] (section 3.2.2); perch = the\n"
    "5-point schedule along the step-edge climb at alpha* = 120 deg with integral action (state\n"
    "+ xi_1, xi_2; section 3.2.3). switchbot: stand = 6 points kneel to stand (4-DOF), moonwalk =\n"
    "5 points on the half model (section 3.2.4). Gains use the seed's sign u = K (x - x*) + u*.\n\n"
    "State x = [phi, theta, phid, thetad] (wheel and chassis angles from vertical, rad and\n"
    "rad/s); u = K x is the signed PWM duty (Appendix B's sign). K_i adds the integral of phi\n"
    "(eq. 3.11). Without --motor the motor is Appendix B's (two dynamometer-identified Pololu\n"
    "37D 18.75:1, 11.1 V). eyefling-literal uses Appendix B's single J_m on gamma - theta;\n"
    "eyefling uses both motors' 2 J_m (see robots/README.md). Eigenvalues are those of the\n"
    "discrete closed loop Phi + Gamma K (|z| < 1 is stable). sigma = k V / r uses the robot's\n"
    "battery voltage (eyefling 11.1 V, mymip 7.4 V), not a motor file's own supply_v; the\n"
    "output says which.\n"
    "--json prints one object (schema rapid-design, docs/cli-json.md).";

enum class DesignSystem { kMip, kSwitchblade, kSwitchbot };

struct DesignOptions {
  DesignSystem system = DesignSystem::kMip;
  bool json = false;
  // mip
  std::string robot = "eyefling";  ///< a robots::mipPreset name
  std::string motor;               ///< empty: the preset's motor
  robots::MipDesignOptions design;
  // switchblade: v, c, perch; switchbot: stand, moonwalk
  std::string mode;
  std::string params_dir = defaultParamsDir();
};

/// nullopt after --help. @throws UsageError.
std::optional<DesignOptions> parseDesign(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kDesignDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("system", "the system to design for: mip, switchblade, switchbot",
                               "mip|switchblade|switchbot");
  const QCommandLineOption motor_opt("motor", "motor parameter file (robots/motor_file.h)", "FILE");
  const QCommandLineOption robot_opt("robot", "eyefling (default), eyefling-literal or mymip",
                                     "NAME", "eyefling");
  const QCommandLineOption h_opt("sample-time", "controller period in s (default 0.01)", "S",
                                 "0.01");
  const QCommandLineOption json_opt("json",
                                    "print JSON (keys A, B, K, Ki, eigenvalues, "
                                    "eigenvalues_i)");
  const QCommandLineOption mode_opt(QStringList{"mode", "maneuver"},
                                    "switchblade: v, c or perch; switchbot: stand or moonwalk",
                                    "NAME");
  const QCommandLineOption dir_opt("params-dir", "switchblade, switchbot: parameter files' folder",
                                   "DIR");
  parser.addOptions({motor_opt, robot_opt, h_opt, json_opt, mode_opt, dir_opt});
  if (!parseOrHelp(parser, args, "design")) return std::nullopt;
  const QStringList pos = parser.positionalArguments();
  DesignOptions o;
  const QString system = pos.size() == 1 ? pos.constFirst() : QString();
  if (system == "mip") {
    o.system = DesignSystem::kMip;
  } else if (system == "switchblade") {
    o.system = DesignSystem::kSwitchblade;
  } else if (system == "switchbot") {
    o.system = DesignSystem::kSwitchbot;
  } else {
    throw UsageError("expected the system 'mip', 'switchblade' or 'switchbot'");
  }
  o.json = parser.isSet(json_opt);
  if (parser.isSet(dir_opt)) o.params_dir = textValue(parser, dir_opt);
  if (o.system == DesignSystem::kSwitchblade) {
    static constexpr std::string_view kModes[] = {"v", "c", "perch"};
    o.mode = parser.isSet(mode_opt) ? choiceValue(parser, mode_opt, kModes) : "v";
  } else if (o.system == DesignSystem::kSwitchbot) {
    static constexpr std::string_view kManeuvers[] = {"stand", "moonwalk"};
    o.mode = parser.isSet(mode_opt) ? choiceValue(parser, mode_opt, kManeuvers) : "stand";
  }
  o.design.sample_time_s = numberValue(parser, h_opt, base::Range::leftOpen(0.0, 1.0));
  o.robot = textValue(parser, robot_opt);
  try {
    (void)robots::mipPreset(o.robot);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--robot: ") + e.what());
  }
  o.motor = textValue(parser, motor_opt);
  return o;
}

Json eigJson(const Eigen::VectorXcd& e) {
  Json out = Json::array();
  for (Eigen::Index i = 0; i < e.size(); ++i) out.push_back({e(i).real(), e(i).imag()});
  return out;
}

void printMatrix(const char* name, const Eigen::MatrixXd& m) {
  std::printf("%s =\n", name);
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    std::printf("  ");
    for (Eigen::Index j = 0; j < m.cols(); ++j) std::printf(" %14.8g", m(i, j));
    std::printf("\n");
  }
}

void printEig(const char* name, const Eigen::VectorXcd& e) {
  std::printf("%s (discrete, |z|):\n", name);
  for (Eigen::Index i = 0; i < e.size(); ++i) {
    std::printf("   %12.8f %+12.8fi   |z| = %.8f\n", e(i).real(), e(i).imag(), std::abs(e(i)));
  }
}

void printSchedule(const DesignOptions& o, const std::string& title,
                   const robots::ScheduledController& c, const char* parameter) {
  if (o.json) {
    Json j = jsonDocument("design");
    j["system"] = o.system == DesignSystem::kSwitchblade ? "switchblade" : "switchbot";
    j["mode"] = o.mode;
    j["design"] = title;
    j["convention"] = "u = K (x - x*) + u*, duty in [-1, 1]";
    j["sample_time_s"] = c.sample_time_s;
    j["schedule_parameter"] = parameter;
    Json points = Json::array();
    for (const auto& g : c.points) {
      Json p;
      p["parameter"] = g.parameter;
      p["qr_star"] = vectorJson(g.qr);  // vectors as arrays, matrices as rows (docs/cli-json.md)
      p["u_star"] = vectorJson(g.u);
      p["K"] = matrixJson(g.k);
      p["max_abs_eigenvalue"] = g.max_closed_loop_eigenvalue;
      points.push_back(p);
    }
    j["points"] = points;
    printJson(j);
    return;
  }
  std::printf("%s: %zu point(s) over %s; u = K (x - x*) + u*, h = %g s\n\n", title.c_str(),
              c.points.size(), parameter, c.sample_time_s);
  for (const auto& g : c.points) {
    std::printf("%s = %.6g, max |z| = %.6f\n", parameter, g.parameter,
                g.max_closed_loop_eigenvalue);
    printMatrix("q_r*", g.qr.transpose());
    printMatrix("u*", g.u.transpose());
    printMatrix("K", g.k);
    std::printf("\n");
  }
}

void designPlatform(const DesignOptions& o) {
  const auto params = [&](const char* name) {
    return robots::readRobotParameterFile(o.params_dir + "/" + name);
  };
  readingInput([&] {
    if (o.system == DesignSystem::kSwitchblade) {
      constexpr double kPi = 3.14159265358979323846;
      if (o.mode == "v") {
        const robots::SwitchbladeBalanceModel m(
            robots::switchbladeVParametersFrom(params("switchblade-v.json")),
            robots::BalanceMode::kV);
        printSchedule(o, "switchblade V-balancing (section 3.2.1)", robots::designVBalance(m),
                      "alpha*");
      } else if (o.mode == "c") {
        const robots::SwitchbladeBalanceModel m(
            robots::switchbladeCParametersFrom(params("switchblade-c.json")),
            robots::BalanceMode::kC);
        printSchedule(o, "switchblade C-balancing (section 3.2.2)", robots::designCBalance(m),
                      "|theta*|");
      } else {
        const robots::SwitchbladePerchModel m(
            robots::switchbladePerchParametersFrom(params("switchblade-perch.json")));
        const double alpha = 120.0 * kPi / 180.0;
        std::vector<double> phis;
        for (int i = 0; i < 5; ++i) phis.push_back(m.phiForContact(0.02 + 0.025 * i, alpha));
        printSchedule(o, "switchblade perching climb (section 3.2.3)",
                      robots::designPerch(m, alpha, phis), "phi*");
      }
      return;
    }
    const robots::SwitchbotParameters p = robots::switchbotParametersFrom(params("switchbot.json"));
    if (o.mode == "stand") {
      const robots::Switchbot4Model m(p);
      printSchedule(o, "switchbot kneel to stand (section 3.2.4)", robots::designStand(m), "s");
    } else {
      const robots::Switchbot4Model half(p, true);
      printSchedule(o, "switchbot moonwalk, half model (section 3.2.4)",
                    robots::designMoonwalk(half), "alpha*");
    }
  });
}

void designMip(const DesignOptions& o) {
  robots::MipParameters params = robots::mipPreset(o.robot);
  std::string motor_source = "Appendix B (eyeFlingEOM.m lines 145-150)";
  std::string supply_note = "the robot's battery (" + params.name + ")";
  if (!o.motor.empty()) {
    const robots::MotorParameters motor = robots::readMotorFile(o.motor);
    params = readingInput([&] { return robots::withMotor(params, motor); }, o.motor);
    motor_source = o.motor;
    char buf[160];
    std::snprintf(buf, sizeof buf, "the robot's battery, not the motor file's supply_v = %g V",
                  motor.supply_v);
    supply_note = buf;
  } else if (o.robot == "mymip") {
    motor_source = "assumed myMIP motor (robots/README.md)";
  }
  robots::MipController c;
  try {
    const robots::MipModel model(params);
    c = robots::designMipController(model, o.design);
  } catch (const std::invalid_argument& e) {
    throw InvalidInput(e.what());
  } catch (const std::runtime_error& e) {
    throw Refused(std::string("no controller: ") + e.what());
  }
  const double h = o.design.sample_time_s;
  if (o.json) {
    Json j = jsonDocument("design");
    j["system"] = "mip";
    j["robot"] = params.name;
    j["motor_source"] = motor_source;
    j["state"] = {"phi_rad", "theta_rad", "phid_rad_s", "thetad_rad_s"};
    j["convention"] = "u = K x (duty in [-1, 1]); Ki acts on [x, integral of phi]";
    j["sample_time_s"] = h;
    j["sigma_supply_v"] = params.supply_v;
    j["sigma_supply_source"] = supply_note;
    j["stall_torque_nm"] = params.motor.stall_torque_nm;
    j["backemf_damping_nm_s"] = params.motor.backemf_damping_nm_s;
    j["A"] = matrixJson(c.a);
    j["B"] = matrixJson(c.b);
    j["K"] = matrixJson(c.k);
    j["Ki"] = matrixJson(c.ki);
    j["eigenvalues"] = eigJson(c.eigenvalues);
    j["eigenvalues_i"] = eigJson(c.eigenvalues_i);
    j["riccati_relative_residual"] = c.riccati_residual;
    j["riccati_relative_residual_i"] = c.riccati_residual_i;
    printJson(j);
    return;
  }
  std::printf("robot: %s\nmotor: %s (sigma = %.6g N*m, zeta = %.6g N*m*s per motor)\n",
              params.name.c_str(), motor_source.c_str(), params.motor.stall_torque_nm,
              params.motor.backemf_damping_nm_s);
  std::printf("sigma = k V / r at V = %g V: %s\n", params.supply_v, supply_note.c_str());
  std::printf("state x = [phi, theta, phid, thetad]; u = K x; h = %g s\n\n", h);
  printMatrix("A", c.a);
  printMatrix("B", c.b);
  printMatrix("K", c.k);
  printMatrix("Ki (last entry on integral of phi)", c.ki);
  printEig("eigenvalues", c.eigenvalues);
  printEig("eigenvalues_i", c.eigenvalues_i);
  std::printf("Riccati relative residuals: %.2e, %.2e\n", c.riccati_residual, c.riccati_residual_i);
}

}  // namespace

void runDesign(const QStringList& args) {
  const auto options = parseDesign(args);
  if (!options) return;
  if (options->system == DesignSystem::kMip) {
    designMip(*options);
  } else {
    designPlatform(*options);
  }
}

}  // namespace rapid::app
