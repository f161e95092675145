// rapid design mip: the Appendix B LQR design of a mobile inverted pendulum from the Lagrangian
// model (robots/mip.h), with the motor from a motor parameter file or the Appendix B values.

#include <QCommandLineParser>

#include <complex>
#include <cstdio>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
#include "robots/mip.h"
#include "robots/motor_file.h"

namespace rapid::app {

namespace {

constexpr const char* kDesignDescription =
    "Design the discrete LQR balance controller of a mobile inverted pendulum (section 3.1,\n"
    "Appendix B): derive the equations of motion from geometry, linearise about upright,\n"
    "discretise with zero-order hold (MATLAB lqrd semantics), solve the Riccati equation.\n\n"
    "  rapid design mip [--motor motor.json] [--robot eyefling|eyefling-literal|mymip] [--json]\n\n"
    "State x = [phi, theta, phid, thetad] (wheel and chassis angles from vertical, rad and\n"
    "rad/s); u = K x is the signed PWM duty (Appendix B's sign). K_i adds the integral of phi\n"
    "(eq. 3.11). Without --motor the motor is Appendix B's (two dynamometer-identified Pololu\n"
    "37D 18.75:1, 11.1 V). eyefling-literal uses Appendix B's single J_m on gamma - theta;\n"
    "eyefling uses both motors' 2 J_m (see robots/README.md). Eigenvalues are those of the\n"
    "discrete closed loop Phi + Gamma K (|z| < 1 is stable).\n"
    "--json prints one object (schema rapid-design, docs/cli-json.md).";

Json matrixJson(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    Json row = Json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(row);
  }
  return rows;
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

struct DesignOptions {
  std::string robot = "eyefling";  ///< a robots::mipPreset name
  std::string motor;               ///< empty: the preset's motor
  bool json = false;
  robots::MipDesignOptions design;
};

/// nullopt after --help. @throws UsageError.
std::optional<DesignOptions> parseDesign(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kDesignDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("system", "the system to design for: mip", "mip");
  const QCommandLineOption motor_opt("motor", "motor parameter file (robots/motor_file.h)", "FILE");
  const QCommandLineOption robot_opt("robot", "eyefling (default), eyefling-literal or mymip",
                                     "NAME", "eyefling");
  const QCommandLineOption h_opt("sample-time", "controller period in s (default 0.01)", "S",
                                 "0.01");
  const QCommandLineOption json_opt("json",
                                    "print JSON (keys A, B, K, Ki, eigenvalues, "
                                    "eigenvalues_i)");
  parser.addOptions({motor_opt, robot_opt, h_opt, json_opt});
  if (!parseOrHelp(parser, args, "design")) return std::nullopt;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() != 1 || pos.constFirst() != "mip") throw UsageError("expected the system 'mip'");
  DesignOptions o;
  o.design.sample_time_s = numberValue(parser, h_opt, base::Range::leftOpen(0.0, 1.0));
  o.robot = textValue(parser, robot_opt);
  try {
    (void)robots::mipPreset(o.robot);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--robot: ") + e.what());
  }
  o.motor = textValue(parser, motor_opt);
  o.json = parser.isSet(json_opt);
  return o;
}

void design(const DesignOptions& o) {
  robots::MipParameters params = robots::mipPreset(o.robot);
  std::string motor_source = "Appendix B (eyeFlingEOM.m lines 145-150)";
  if (!o.motor.empty()) {
    params =
        readingInput([&] { return robots::withMotor(params, robots::readMotorFile(o.motor)); });
    motor_source = o.motor;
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
  if (const auto options = parseDesign(args)) design(*options);
}

}  // namespace rapid::app
