// rapid sim skysweeper: one of SkySweeper's four maneuvers in closed loop on the cable
// (robots/skysweeper_sim.h); exit 0 only when the maneuver's end condition is reached.

#include <QCommandLineParser>

#include <cstdio>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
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

struct SkySimCommand {
  robots::SkySimOptions sim;
  std::string params_path;  ///< empty: the built-in prototype
  std::string out_csv;
  std::string animate_html;
  bool json = false;
  bool diagram = false;
};

/// nullopt after --help. @throws UsageError.
std::optional<SkySimCommand> parseSimSkySweeper(const QStringList& args) {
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
  if (!parseOrHelp(parser, args, "sim skysweeper")) return std::nullopt;
  requireNoPositional(parser);
  if (!parser.isSet(maneuver_opt)) throw UsageError("--maneuver NAME is required");
  SkySimCommand cmd;
  try {
    cmd.sim.maneuver = robots::parseSkyManeuver(textValue(parser, maneuver_opt));
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--maneuver: ") + e.what());
  }
  cmd.sim.cycles =
      static_cast<int>(integerValue(parser, cycles_opt, base::Range::closed(1, 1000).integer()));
  cmd.sim.seed = static_cast<std::uint32_t>(
      integerValue(parser, seed_opt, base::Range::closed(0, 4294967295.0).integer()));
  cmd.sim.ideal_sensors = parser.isSet(ideal_opt);
  cmd.sim.max_duration_s = numberValue(parser, limit_opt, base::Range::leftOpen(0.0, 3600.0));
  cmd.params_path = textValue(parser, params_opt);
  cmd.out_csv = textValue(parser, out_opt);
  cmd.animate_html = textValue(parser, anim_opt);
  cmd.json = parser.isSet(json_opt);
  cmd.diagram = parser.isSet(diagram_opt);
  return cmd;
}

void simulate(const SkySimCommand& cmd) {
  if (cmd.diagram) {
    const robots::SkyStateMachine m =
        robots::makeManeuverMachine(cmd.sim.maneuver, cmd.sim.cycles, cmd.sim.tuning);
    std::printf("%s", m.mermaid().c_str());
    return;
  }
  const robots::SkySweeperParameters parameters =
      cmd.params_path.empty() ? robots::skySweeperPrototype() : readingInput([&] {
        return robots::skySweeperParametersFrom(robots::readRobotParameterFile(cmd.params_path));
      });
  const robots::SkySweeperModel model(parameters);
  const robots::SkySimResult r = robots::simulateSkySweeper(model, cmd.sim);
  // Written even when the end condition is missed: the run is there to inspect.
  if (!cmd.out_csv.empty()) base::writeFileAtomically(cmd.out_csv, skyTrajectoryCsv(r));
  if (!cmd.animate_html.empty()) {
    base::writeFileAtomically(cmd.animate_html, skyAnimationHtml(r, model.parameters()));
  }
  if (cmd.json) {
    Json doc = jsonDocument("sim");
    doc["system"] = "skysweeper";
    doc["trajectory_file"] = cmd.out_csv.empty() ? Json(nullptr) : Json(cmd.out_csv);
    doc["animation_file"] = cmd.animate_html.empty() ? Json(nullptr) : Json(cmd.animate_html);
    doc.update(skySummaryJson(r, cmd.sim));
    printJson(doc);
  } else {
    std::printf("%s", skySummaryText(r, cmd.sim).c_str());
  }
  if (!r.reached) {
    throw Refused(std::string(robots::maneuverName(cmd.sim.maneuver)) + ": " + r.reason);
  }
}

}  // namespace

void runSimSkySweeper(const QStringList& args) {
  if (const auto cmd = parseSimSkySweeper(args)) simulate(*cmd);
}

}  // namespace rapid::app
