#include "app/cli.h"

#include <QCoreApplication>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>

#include "app/header_export.h"
#include "base/error.h"
#include "base/file.h"
#include "base/format.h"
#include "daq/backend.h"
#include "ident/motor_fit.h"
#include "ident/spindown.h"
#include "store/store.h"

namespace rapid::app {

int reportFailure(std::string_view command_name, std::FILE* err) {
  const std::string command(command_name);
  const auto print = [&](const char* kind, const std::exception& e) {
    std::fprintf(err, "rapid %s: %s%s\n", command.c_str(), kind, e.what());
  };
  try {
    throw;
  } catch (const UsageError& e) {
    print("", e);
    std::fprintf(err, "Run 'rapid %s --help' for the options.\n", command.c_str());
    return kExitUsage;
  } catch (const InvalidInput& e) {
    print("", e);
    return kExitInvalidInput;
  } catch (const Refused& e) {
    print("", e);
    return kExitRefused;
  } catch (const DeviceFault& e) {
    print("", e);
    return kExitDevice;
  } catch (const RunAborted& e) {
    print("", e);
    return kExitAborted;
  } catch (const StoreFailure& e) {
    print("", e);
    return kExitStore;
  }
  // Library errors that mean the same in every command; their messages carry their context.
  catch (const base::InputError& e) {  // also daq::TrialFormatError, daq::ChannelMapError
    print("", e);
    return kExitInvalidInput;
  } catch (const base::FileError& e) {
    print("", e);
    return kExitInvalidInput;
  } catch (const base::InvalidValue& e) {
    print("", e);
    return kExitInvalidInput;
  } catch (const ident::IdentificationRefused& e) {
    print("refused: ", e);
    return kExitRefused;
  } catch (const ident::SpindownRefused& e) {
    print("refused: ", e);
    return kExitRefused;
  } catch (const ExportRefused& e) {
    print("refused: ", e);
    return kExitRefused;
  } catch (const daq::DeviceError& e) {
    print("device error: ", e);
    return kExitDevice;
  } catch (const store::StoreError& e) {  // also store::DatabaseError
    print("database error: ", e);
    return kExitStore;
  }
  // Anything else is a bug in rapid, whatever it says.
  catch (const std::exception& e) {
    print("internal error: ", e);
    return kExitInternal;
  } catch (...) {
    std::fprintf(err, "rapid %s: internal error: an exception of unknown type\n", command.c_str());
    return kExitInternal;
  }
}

const char* exitCodeHelp() {
  return "Exit codes:\n"
         "  0  success\n"
         "  1  internal error (a bug; please report it)\n"
         "  2  usage error (bad command line)\n"
         "  3  invalid input (unreadable or malformed file, unwritable output)\n"
         "  4  refused: the data cannot support the result (e.g. too little excitation)\n"
         "  5  device fault (the motor was stopped)\n"
         "  6  run aborted (limit or signal); the trial was saved and marked aborted\n"
         "  7  database error\n";
}

QString helpText(const QCommandLineParser& parser, std::string_view command) {
  // Qt writes the executable's path on the usage line; name the command instead.
  QString help = parser.helpText();
  const QStringList app_args = QCoreApplication::arguments();
  if (!app_args.isEmpty()) {
    help.replace(QStringLiteral("Usage: ") + app_args.constFirst(),
                 QStringLiteral("Usage: rapid ") +
                     QString::fromUtf8(command.data(), static_cast<int>(command.size())));
  }
  return help;
}

bool parseOrHelp(QCommandLineParser& parser, const QStringList& args, std::string_view command) {
  // --help first: it must work even next to an argument that does not parse.
  if (args.contains("--help") || args.contains("-h") || args.contains("--help-all")) {
    std::printf("%s\n%s", qPrintable(helpText(parser, command)), exitCodeHelp());
    return false;
  }
  if (!parser.parse(args)) throw UsageError(parser.errorText().toStdString());
  return true;
}

std::string optionName(const QCommandLineOption& option) {
  return "--" + option.names().constFirst().toStdString();
}

namespace {

/// A UsageError in base::InvalidValue's words: "--name: expected <constraint>, got "<text>"".
[[noreturn]] void badValue(const QCommandLineParser& parser, const QCommandLineOption& option,
                           const std::string& constraint) {
  throw UsageError(
      base::InvalidValue(optionName(option), constraint, base::quote(textValue(parser, option)))
          .what());
}

}  // namespace

std::string textValue(const QCommandLineParser& parser, const QCommandLineOption& option) {
  return parser.value(option).toStdString();
}

std::string nameValue(const QCommandLineParser& parser, const QCommandLineOption& option) {
  std::string v = textValue(parser, option);
  // A control character would break the one-line "# key: value" header of a trial file.
  if (std::any_of(v.begin(), v.end(),
                  [](char c) { return static_cast<unsigned char>(c) < 0x20; })) {
    badValue(parser, option, "a name on one line, without control characters");
  }
  return v;
}

double numberValue(const QCommandLineParser& parser, const QCommandLineOption& option,
                   const base::Range& range) {
  bool ok = false;
  const double v = parser.value(option).toDouble(&ok);
  if (!ok) badValue(parser, option, range.describe());
  try {
    return base::require(optionName(option), v, range);
  } catch (const base::InvalidValue& e) {
    throw UsageError(e.what());
  }
}

long long integerValue(const QCommandLineParser& parser, const QCommandLineOption& option,
                       const base::Range& range) {
  return static_cast<long long>(numberValue(parser, option, range));
}

std::uint64_t unsignedValue(const QCommandLineParser& parser, const QCommandLineOption& option) {
  bool ok = false;
  const std::uint64_t v = parser.value(option).toULongLong(&ok);
  if (!ok) badValue(parser, option, "an integer in [0, 2^64)");
  return v;
}

std::optional<std::int64_t> parseId(std::string_view text) {
  std::int64_t id = 0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), id);
  if (ec != std::errc{} || end != text.data() + text.size() || id <= 0) return std::nullopt;
  return id;
}

std::int64_t idValue(std::string_view field, std::string_view text) {
  if (const auto id = parseId(text)) return *id;
  throw UsageError(base::InvalidValue(std::string(field),
                                      base::Range::above(0.0).integer().describe(),
                                      base::quote(text))
                       .what());
}

std::string choiceValue(const QCommandLineParser& parser, const QCommandLineOption& option,
                        std::span<const std::string_view> choices) {
  const std::string v = textValue(parser, option);
  std::string listed;
  for (std::size_t i = 0; i < choices.size(); ++i) {
    if (choices[i] == v) return v;
    if (i > 0) listed += i + 1 == choices.size() ? " or " : ", ";
    listed += choices[i];
  }
  badValue(parser, option, listed);
}

void requireNoPositional(const QCommandLineParser& parser) {
  if (!parser.positionalArguments().isEmpty()) {
    throw UsageError("unexpected argument '" +
                     parser.positionalArguments().constFirst().toStdString() + "'");
  }
}

void requireExclusive(const QCommandLineParser& parser, const QCommandLineOption& a,
                      const QCommandLineOption& b) {
  if (parser.isSet(a) && parser.isSet(b)) {
    throw UsageError(optionName(a) + " and " + optionName(b) + " exclude each other");
  }
}

std::filesystem::path existingDatabase(const std::string& db_path) {
  const std::filesystem::path path =
      db_path.empty() ? store::defaultDatabasePath() : std::filesystem::path(db_path);
  if (!std::filesystem::exists(path)) {
    throw StoreFailure("no database at '" + path.string() +
                       "' (rapid batch creates it; or pass --db PATH)");
  }
  return path;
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
