#pragma once
// The `rapid` command table and its exit codes. Each subcommand lives in its own cmd_*.cpp,
// parses its arguments into an options struct, and returns an exit code; only main() exits.

#include <QCommandLineParser>
#include <QStringList>

#include <optional>
#include <span>
#include <string_view>

namespace rapid::app {

/// Exit codes, documented in `rapid --help`. Distinct so scripts can tell failures apart.
enum ExitCode : int {
  kExitOk = 0,
  kExitInternal = 1,      ///< unexpected failure (a bug): please report it
  kExitUsage = 2,         ///< bad command line
  kExitInvalidInput = 3,  ///< an input file is unreadable or malformed
  kExitRefused = 4,       ///< the data cannot support the requested result (e.g. identification)
  kExitDevice = 5,        ///< hardware / DAQ fault (the motor was stopped)
  kExitAborted = 6,  ///< a run was aborted (limit, signal); its trial was saved, marked aborted
  kExitStore = 7,    ///< database error
};

/// Text for the exit-code section of every --help.
const char* exitCodeHelp();

/// The parser's help with the usage line naming `rapid <command>`.
QString helpText(const QCommandLineParser& parser, std::string_view command);

/// Parses a subcommand's arguments. Returns the exit code when the command is already done:
/// kExitOk after printing --help (with the exit codes) on stdout, kExitUsage after printing the
/// parse error and the help on stderr as "rapid <command>: <error>". nullopt: go on and run.
std::optional<int> parseArguments(QCommandLineParser& parser, const QStringList& args,
                                  std::string_view command);

struct Command {
  std::string_view name;
  std::string_view summary;
  /// `args` starts with "rapid <name>" so QCommandLineParser prints the right usage line.
  int (*run)(const QStringList& args);
};

/// Every subcommand, in the order `rapid --help` lists them.
std::span<const Command> commands();

// Subcommands (one cmd_*.cpp each).
int runIdentify(const QStringList& args);
int runDb(const QStringList& args);
int runBatch(const QStringList& args);
int runExport(const QStringList& args);
int runRun(const QStringList& args);
int runReplay(const QStringList& args);
int runDevices(const QStringList& args);
int runDesign(const QStringList& args);
int runSim(const QStringList& args);
/// `rapid sim skysweeper` (cmd_sim_skysweeper.cpp); runSim hands it the arguments.
int runSimSkySweeper(const QStringList& args);
int runSpindown(const QStringList& args);
int runRig(const QStringList& args);
int runRobot(const QStringList& args);

}  // namespace rapid::app
