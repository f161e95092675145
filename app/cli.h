#pragma once
// The `rapid` command table, its exit codes, the failures a command reports, and what every
// command's parser shares.
//
// A command is two steps, as in Qt's dnslookup example: parse the arguments into an options
// struct (validated; a bad command line is a UsageError naming the option, the value and what was
// expected), then run on that struct. A command never chooses an exit code and never exits: it
// returns on success and throws one of the CommandError kinds below otherwise; main() alone,
// through reportFailure(), maps each kind (and the few library errors that mean the same
// everywhere) to its exit code and prints "rapid <command>: <message>". Anything else that
// escapes is a bug: exit 1 "internal error".
//
// A new command: a cmd_<name>.cpp defining `void run<Name>(const QStringList&)` (declared below)
// and a line in commands() (cli.cpp); its README row and --help text say what it does.

#include <QCommandLineOption>
#include <QCommandLineParser>
#include <QStringList>

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "base/check.h"

namespace rapid::app {

/// Exit codes, documented in `rapid --help`. Distinct so scripts can tell failures apart.
enum ExitCode : int {
  kExitOk = 0,
  kExitInternal = 1,      ///< unexpected failure (a bug): please report it
  kExitUsage = 2,         ///< bad command line
  kExitInvalidInput = 3,  ///< an input file is unreadable or malformed (or an output unwritable)
  kExitRefused = 4,       ///< the data cannot support the requested result (e.g. identification)
  kExitDevice = 5,        ///< hardware / DAQ fault (the motor was stopped)
  kExitAborted = 6,  ///< a run was aborted (limit, signal); its trial was saved, marked aborted
  kExitStore = 7,    ///< database error
};

/// A failure of a known kind. what() is the whole message after "rapid <command>: ", with its
/// context (file, option, value); main() picks the exit code from the dynamic type.
class CommandError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// Bad command line (exit 2); main() adds "Run 'rapid <command> --help' for the options."
class UsageError final : public CommandError {
 public:
  using CommandError::CommandError;
};
/// An input file is missing, unreadable or malformed, or an output cannot be written (exit 3).
class InvalidInput final : public CommandError {
 public:
  using CommandError::CommandError;
};
/// The data cannot support the result asked for (exit 4).
class Refused final : public CommandError {
 public:
  using CommandError::CommandError;
};
/// The hardware failed; the motor was stopped (exit 5).
class DeviceFault final : public CommandError {
 public:
  using CommandError::CommandError;
};
/// A run was stopped (limit, signal, stall); its trial was saved marked aborted (exit 6).
class RunAborted final : public CommandError {
 public:
  using CommandError::CommandError;
};
/// The database failed or refused (exit 7).
class StoreFailure final : public CommandError {
 public:
  using CommandError::CommandError;
};

/// Runs `read`, which reads or parses something the user named (a motor, rig or parameter
/// file, a trial's metadata); a std::runtime_error or std::invalid_argument from it becomes
/// InvalidInput, prefixed with "`context`: " when a context is given. CommandErrors pass through.
template <class F>
auto readingInput(F&& read, std::string_view context = {}) -> decltype(read()) {
  const auto fail = [&](const char* what) {
    return InvalidInput(context.empty() ? std::string(what) : std::string(context) + ": " + what);
  };
  try {
    return read();
  } catch (const CommandError&) {
    throw;
  } catch (const std::runtime_error& e) {
    throw fail(e.what());
  } catch (const std::invalid_argument& e) {
    throw fail(e.what());
  }
}

/// The one mapping from failures to exit codes, for main() only: call it inside a catch block.
/// Prints "rapid <command>: <message>" on `err` (a UsageError adds the pointer to --help, library
/// errors a word for their kind) and returns the code of the exception being handled. Known
/// library errors: base::InputError (TrialFormatError, ChannelMapError), base::FileError and
/// base::InvalidValue are 3, IdentificationRefused/SpindownRefused/ExportRefused 4,
/// daq::DeviceError 5, store::StoreError (DatabaseError) 7. Anything else is a bug, kExitInternal.
int reportFailure(std::string_view command, std::FILE* err = stderr);

/// Text for the exit-code section of every --help.
const char* exitCodeHelp();

/// The parser's help with the usage line naming `rapid <command>`.
QString helpText(const QCommandLineParser& parser, std::string_view command);

/// Parses a command's arguments. False after printing --help (with the exit codes) on stdout:
/// the command is done. @throws UsageError with the parser's message.
bool parseOrHelp(QCommandLineParser& parser, const QStringList& args, std::string_view command);

/// The name in `known` nearest to the unknown option `unknown` (edit distance at most about a third
/// of its length, or one it is a prefix of), for "Did you mean --bolts?"; empty when none is near.
std::string didYouMean(std::string_view unknown, const std::vector<std::string>& known);

/// The option `--name` as written in messages.
std::string optionName(const QCommandLineOption& option);

// Option values. Each reads the option's (last) value and checks it with base/check.h, so a bad
// value reads like every other bad value in rapid, "--bolts: expected an integer in [0, 8], got
// 9", as a UsageError.

/// The value as UTF-8 (empty when the option is not set and has no default).
std::string textValue(const QCommandLineParser& parser, const QCommandLineOption& option);
/// The same for a name that ends up in a trial header or a report line (a serial, a lot):
/// one line, no control characters.
std::string nameValue(const QCommandLineParser& parser, const QCommandLineOption& option);
/// The value as a number `range` allows (e.g. base::Range::positive()).
double numberValue(const QCommandLineParser& parser, const QCommandLineOption& option,
                   const base::Range& range);
/// The same for a whole number: `range` is an .integer() range within ±2^53.
long long integerValue(const QCommandLineParser& parser, const QCommandLineOption& option,
                       const base::Range& range);
/// Any unsigned 64-bit integer (a seed).
std::uint64_t unsignedValue(const QCommandLineParser& parser, const QCommandLineOption& option);
/// A database id (a whole number > 0) written as `text`, or nullopt.
std::optional<std::int64_t> parseId(std::string_view text);
/// The same, else a UsageError "`field`: expected an integer > 0, got "text"".
std::int64_t idValue(std::string_view field, std::string_view text);

/// The value if it is one of `choices`, else a UsageError listing them.
std::string choiceValue(const QCommandLineParser& parser, const QCommandLineOption& option,
                        std::span<const std::string_view> choices);
/// --bolts and --nuts checked against the disc's rule (ident::requireDiscLoad: opposite pairs,
/// at most 3 nuts per bolt). @throws UsageError naming the option and the limit.
void requireDiscLoadOptions(int bolts, int nuts);
/// @throws UsageError "unexpected argument 'X'" if there is any positional argument.
void requireNoPositional(const QCommandLineParser& parser);
/// @throws UsageError naming the two options if both are set.
void requireExclusive(const QCommandLineParser& parser, const QCommandLineOption& a,
                      const QCommandLineOption& b);

/// findDataFile (app/data_dir.h) for `option` (e.g. "--channel-map"), or a UsageError that names
/// the option, the value, the directory searched and the names known there.
std::filesystem::path requireDataFile(const std::string& name_or_file, const std::string& subdir,
                                      std::string_view option, std::string_view what);

/// The database a query names: `db_path`, else the default (store/store.h). A query never creates
/// one, so a mistyped --db leaves nothing behind. @throws StoreFailure when there is none.
std::filesystem::path existingDatabase(const std::string& db_path);

struct Command {
  std::string_view name;
  std::string_view summary;
  /// `args` starts with "rapid <name>" so QCommandLineParser prints the right usage line.
  /// Returns on success; throws a CommandError (or lets a library error through) otherwise.
  void (*run)(const QStringList& args);
};

/// Every command, in the order `rapid --help` lists them.
std::span<const Command> commands();

// Commands (one cmd_*.cpp each).
void runIdentify(const QStringList& args);
void runDb(const QStringList& args);
void runBatch(const QStringList& args);
void runExport(const QStringList& args);
void runReport(const QStringList& args);
void runRun(const QStringList& args);
void runReplay(const QStringList& args);
void runDevices(const QStringList& args);
void runDesign(const QStringList& args);
void runSim(const QStringList& args);
/// `rapid sim skysweeper` (cmd_sim_skysweeper.cpp); runSim hands it the arguments.
void runSimSkySweeper(const QStringList& args);
void runSpindown(const QStringList& args);
void runRig(const QStringList& args);
void runRobot(const QStringList& args);

}  // namespace rapid::app
