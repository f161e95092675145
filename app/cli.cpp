#include "app/cli.h"

#include <QCoreApplication>

#include <array>
#include <cstdio>
#include <string>

namespace rapid::app {

const char* exitCodeHelp() {
  return "Exit codes:\n"
         "  0  success\n"
         "  1  internal error (a bug; please report it)\n"
         "  2  usage error (bad command line)\n"
         "  3  invalid input (unreadable or malformed file)\n"
         "  4  refused: the data cannot support the result (e.g. too little excitation)\n"
         "  5  device fault (the motor was stopped)\n"
         "  6  run aborted (limit or signal); the trial was saved and marked aborted\n"
         "  7  database error\n";
}

QString helpText(const QCommandLineParser& parser, std::string_view command) {
  // Qt writes the executable's path on the usage line; name the subcommand instead.
  QString help = parser.helpText();
  const QStringList app_args = QCoreApplication::arguments();
  if (!app_args.isEmpty()) {
    help.replace(QStringLiteral("Usage: ") + app_args.constFirst(),
                 QStringLiteral("Usage: rapid ") +
                     QString::fromUtf8(command.data(), static_cast<int>(command.size())));
  }
  return help;
}

std::optional<int> parseArguments(QCommandLineParser& parser, const QStringList& args,
                                  std::string_view command) {
  // --help first: it must work even next to an argument that does not parse.
  if (args.contains("--help") || args.contains("-h")) {
    std::printf("%s\n%s", qPrintable(helpText(parser, command)), exitCodeHelp());
    return kExitOk;
  }
  if (!parser.parse(args)) {
    std::fprintf(stderr, "rapid %s: %s\n\n%s", std::string(command).c_str(),
                 qPrintable(parser.errorText()), qPrintable(helpText(parser, command)));
    return kExitUsage;
  }
  return std::nullopt;
}

std::span<const Command> commands() {
  static const std::array<Command, 12> kCommands{{
      {"run", "acquire a sweep (sim or comedi), stream the trial, identify it", &runRun},
      {"replay", "play a recorded trial through the acquisition pipeline", &runReplay},
      {"devices", "list comedi devices and check them against a channel map", &runDevices},
      {"identify", "identify motor parameters from a recorded sweep trial", &runIdentify},
      {"batch", "identify and store a lot of motors' trials in parallel; print the lot summary",
       &runBatch},
      {"db", "query the store: motors, trials, results, lots; export a stored trial", &runDb},
      {"export", "export motor parameters as JSON or a C header for firmware", &runExport},
      {"design", "design the LQR controllers of a robot (mip, switchblade, switchbot)", &runDesign},
      {"sim", "simulate a robot (mip, switchblade, switchbot, skysweeper) in closed loop", &runSim},
      {"robot", "evaluate a robot model at one state (M, F, constrained q'')", &runRobot},
      {"spindown", "calibrate the bare rig (J_B, alpha, beta) from spin-down trials", &runSpindown},
      {"rig", "disc loads: bolt/nut inertia, the 35 loads, a load for a motor", &runRig},
  }};
  return kCommands;
}

}  // namespace rapid::app
