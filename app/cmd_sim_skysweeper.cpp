// rapid sim skysweeper: one of SkySweeper's four maneuvers in closed loop on the cable
// (robots/skysweeper_sim.h); exit 0 only when the maneuver's end condition is reached.

#include <QCommandLineParser>

#include <cstdio>
#include <string>

#include "app/cli.h"
#include "app/skysweeper_output.h"
#include "base/file.h"
#include "robots/robot_eval.h"
#include "robots/skysweeper_sim.h"

namespace rapid::app {

namespace {

constexpr const char* kDescription =
    "Simulate SkySweeper on a horizontal rigid cable (sections 2.5, 3.3, 5.6): the\n"
    "5-coordinate model with the series-elastic actuator and the section 5.6.1 prototype,\n"
    "integrated with RK4 at 1 kHz in whichever of the nine clamp configurations holds; a\n"
    "finite state machine at 100 Hz that senses only the link separation and spring\n"
    "deflection (two potentiometers, 10-bit ADC), the cable in each clamp's grasp and time;\n"
    "clamps that act 50 ms after the command, switching as an inelastic collision keeping\n"
    "85 % of the momentum.\n\n"
    "  rapid sim skysweeper --maneuver NAME [--cycles N] [--out traj.csv]\n"
    "                       [--animate FILE.html] [--json] [--ideal-sensors] [--seed N]\n"
    "                       [--max-duration S] [--params P.json]\n"
    "  rapid sim skysweeper --maneuver NAME --diagram\n\n"
    "Maneuvers and their end conditions:\n"
    "  inchworm    open the V with clamp 1 pivoting and clamp 2 rolling, swap the clamps,\n"
    "              close it, swap back; ends after N strokes with both clamps on the cable,\n"
    "              having advanced (+x)\n"
    "  swing-roll  release clamp 2, swing under clamp 1, switch it to rolling and roll; ends\n"
    "              hanging from clamp 1 at rest, having advanced (-x); N > 1 swings clamp 2\n"
    "              back up between rolls\n"
    "  swing-up    from hanging on clamp 1, pump the motor until clamp 2 grasps the cable;\n"
    "              ends with both clamps holding it\n"
    "  backflip    preload the spring, release one clamp, flip end over end and regrasp;\n"
    "              ends after N flips with both clamps on the cable, having advanced (-x)\n\n"
    "The summary reports distance per cycle, time, battery energy, and the peak clamp force\n"
    "while swinging from the multipliers beside eq. 2.68 and the seed's 6.75 N; every sample\n"
    "of the CSV has both. --diagram prints the maneuver's state machine (Mermaid) and exits.\n"
    "--params: the model's symbols m_L L J_L J_J k g sigma zeta (default: the built-in\n"
    "prototype, the same as robots/params/skysweeper.json).\n"
    "Exit 4 with the reason when the end condition is not reached; the trajectory and the\n"
    "animation are still written (atomically) for inspection.";

struct Failure {
  int code;
  std::string message;
};

struct SkySimCommand {
  robots::SkySimOptions sim;
  std::string out_csv;
  std::string animate_html;
  bool json = false;
  bool diagram = false;
};

int integer(const QCommandLineParser& p, const QCommandLineOption& o, int lo, int hi) {
  bool ok = false;
  const int v = p.value(o).toInt(&ok);
  if (!ok || v < lo || v > hi) {
    throw Failure{kExitUsage, "--" + o.names().front().toStdString() + " '" +
                                  p.value(o).toStdString() + "': expected an integer in [" +
                                  std::to_string(lo) + ", " + std::to_string(hi) + "]"};
  }
  return v;
}

void writeAtomically(const std::string& path, const std::string& text) {
  try {
    base::writeFileAtomically(path, text);
  } catch (const std::exception& e) {
    throw Failure{kExitInvalidInput, e.what()};
  }
}

}  // namespace

int runSimSkySweeper(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kDescription));
  parser.addHelpOption();
  const QCommandLineOption maneuver_opt("maneuver", "inchworm, swing-roll, swing-up or backflip",
                                        "NAME");
  const QCommandLineOption cycles_opt("cycles", "strokes, rolls or flips (default 1)", "N", "1");
  const QCommandLineOption out_opt("out", "trajectory CSV (100 Hz rows)", "FILE");
  const QCommandLineOption anim_opt("animate", "write a self-contained HTML animation", "FILE");
  const QCommandLineOption json_opt("json", "print the summary as JSON");
  const QCommandLineOption ideal_opt("ideal-sensors", "feed the true angles to the machine");
  const QCommandLineOption seed_opt("seed", "sensor noise seed (default 1)", "N", "1");
  const QCommandLineOption diagram_opt("diagram", "print the state machine (Mermaid) and exit");
  const QCommandLineOption limit_opt(
      "max-duration", "simulated seconds before the maneuver counts as failed (default 120)", "S",
      "120");
  const QCommandLineOption params_opt("params", "the model's parameter file (rapid-robot-params)",
                                      "FILE");
  parser.addOptions({maneuver_opt, cycles_opt, out_opt, anim_opt, json_opt, ideal_opt, seed_opt,
                     diagram_opt, limit_opt, params_opt});
  if (const auto done = parseArguments(parser, args, "sim skysweeper")) return *done;
  try {
    if (!parser.positionalArguments().isEmpty()) {
      throw Failure{kExitUsage, "unexpected argument '" +
                                    parser.positionalArguments().front().toStdString() + "'"};
    }
    if (!parser.isSet(maneuver_opt)) throw Failure{kExitUsage, "--maneuver NAME is required"};
    SkySimCommand cmd;
    try {
      cmd.sim.maneuver = robots::parseSkyManeuver(parser.value(maneuver_opt).toStdString());
    } catch (const std::invalid_argument& e) {
      throw Failure{kExitUsage, e.what()};
    }
    cmd.sim.cycles = integer(parser, cycles_opt, 1, 1000);
    cmd.sim.seed = static_cast<std::uint32_t>(integer(parser, seed_opt, 0, 2147483647));
    cmd.sim.ideal_sensors = parser.isSet(ideal_opt);
    {
      bool ok = false;
      cmd.sim.max_duration_s = parser.value(limit_opt).toDouble(&ok);
      if (!ok || !(cmd.sim.max_duration_s > 0.0) || cmd.sim.max_duration_s > 3600.0) {
        throw Failure{kExitUsage, "--max-duration '" + parser.value(limit_opt).toStdString() +
                                      "': expected seconds in (0, 3600]"};
      }
    }
    cmd.out_csv = parser.value(out_opt).toStdString();
    cmd.animate_html = parser.value(anim_opt).toStdString();
    cmd.json = parser.isSet(json_opt);
    cmd.diagram = parser.isSet(diagram_opt);

    if (cmd.diagram) {
      const robots::SkyStateMachine m =
          robots::makeManeuverMachine(cmd.sim.maneuver, cmd.sim.cycles, cmd.sim.tuning);
      std::printf("%s", m.mermaid().c_str());
      return kExitOk;
    }
    robots::SkySweeperParameters parameters = robots::skySweeperPrototype();
    if (parser.isSet(params_opt)) {
      try {
        parameters = robots::skySweeperParametersFrom(
            robots::readRobotParameterFile(parser.value(params_opt).toStdString()));
      } catch (const std::exception& e) {
        throw Failure{kExitInvalidInput, e.what()};
      }
    }
    const robots::SkySweeperModel model(parameters);
    const robots::SkySimResult r = robots::simulateSkySweeper(model, cmd.sim);
    if (!cmd.out_csv.empty()) writeAtomically(cmd.out_csv, skyTrajectoryCsv(r));
    if (!cmd.animate_html.empty()) {
      writeAtomically(cmd.animate_html, skyAnimationHtml(r, model.parameters()));
    }
    if (cmd.json) {
      std::printf("%s\n", skySummaryJson(r, cmd.sim).dump(2).c_str());
    } else {
      std::printf("%s", skySummaryText(r, cmd.sim).c_str());
    }
    if (!r.reached) {
      std::fprintf(stderr, "rapid sim skysweeper: %s: %s\n", robots::maneuverName(cmd.sim.maneuver),
                   r.reason.c_str());
      return kExitRefused;
    }
  } catch (const Failure& f) {
    std::fprintf(stderr, "rapid sim skysweeper: %s\n", f.message.c_str());
    if (f.code == kExitUsage) {
      std::fprintf(stderr, "\n%s", qPrintable(helpText(parser, "sim skysweeper")));
    }
    return f.code;
  }
  return kExitOk;
}

}  // namespace rapid::app
