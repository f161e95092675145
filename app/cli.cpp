#include "app/cli.h"
#include "app/data_dir.h"

#include <QCoreApplication>
#include <QRegularExpression>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "app/header_export.h"
#include "base/error.h"
#include "base/file.h"
#include "base/format.h"
#include "daq/backend.h"
#include "ident/disc_loads.h"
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

namespace {

/// Levenshtein distance (insert, delete, substitute), for "did you mean". Hand-rolled: a dozen
/// lines over two short option names; no Debian library offers it smaller.
std::size_t editDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = above;
    }
  }
  return row[b.size()];
}

/// The options `parser` knows, read from its help text (QCommandLineParser does not list them).
std::vector<std::string> knownOptionNames(const QCommandLineParser& parser) {
  std::vector<std::string> names;
  const QRegularExpression option(QStringLiteral("(?:^|[ ,])--([a-z0-9][a-z0-9-]*)"));
  for (const QString& line : parser.helpText().split('\n')) {
    if (!line.startsWith(QStringLiteral("  -"))) continue;  // option lines only
    auto it = option.globalMatch(line.section(QStringLiteral("  "), 1, 1));
    while (it.hasNext()) names.push_back(it.next().captured(1).toStdString());
  }
  return names;
}

}  // namespace

std::string didYouMean(std::string_view unknown, const std::vector<std::string>& known) {
  std::string best;
  std::size_t best_distance = std::max<std::size_t>(2, unknown.size() / 3) + 1;
  for (const std::string& name : known) {
    const std::size_t d = editDistance(unknown, name);
    const bool prefix =
        name.size() > unknown.size() && name.compare(0, unknown.size(), unknown) == 0;
    if (d < best_distance || (prefix && best.empty())) {
      best = name;
      best_distance = d;
    }
  }
  return best;
}

bool parseOrHelp(QCommandLineParser& parser, const QStringList& args, std::string_view command) {
  // --help first: it must work even next to an argument that does not parse. --help-all (which
  // Qt lists) prints the same: a command has no Qt-specific options to add.
  if (args.contains("--help") || args.contains("-h") || args.contains("--help-all")) {
    std::printf("%s\n%s", qPrintable(helpText(parser, command)), exitCodeHelp());
    return false;
  }
  if (!parser.parse(args)) {
    std::string message = parser.errorText().toStdString();
    const QStringList unknown = parser.unknownOptionNames();
    if (unknown.size() == 1) {
      const std::string hint =
          didYouMean(unknown.constFirst().toStdString(), knownOptionNames(parser));
      if (!hint.empty()) message += " Did you mean --" + hint + "?";
    }
    throw UsageError(message);
  }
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

void requireDiscLoadOptions(int bolts, int nuts) {
  try {
    ident::requireDiscLoad(bolts, nuts);
  } catch (const base::InvalidValue& e) {
    throw UsageError(base::InvalidValue("--" + e.field(), e.constraint(), e.value()).what());
  }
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
  static const std::array<Command, 13> kCommands{{
      {"run", "acquire a sweep (sim or comedi), stream the trial, identify it", &runRun},
      {"replay", "play a recorded trial through the acquisition pipeline", &runReplay},
      {"devices", "list comedi devices and check them against a channel map", &runDevices},
      {"identify", "identify motor parameters from a recorded sweep trial", &runIdentify},
      {"batch", "identify and store a lot of motors' trials in parallel; print the lot summary",
       &runBatch},
      {"db", "query the store: motors, trials, results, lots; export a stored trial", &runDb},
      {"report", "HTML report (inline SVG) or text summary of a trial, calibration or lot",
       &runReport},
      {"export", "export motor parameters as JSON or a C header for firmware", &runExport},
      {"design", "design the LQR controllers of a robot (mip, switchblade, switchbot)", &runDesign},
      {"sim", "simulate a robot (mip, switchblade, switchbot, skysweeper) in closed loop", &runSim},
      {"robot", "evaluate a robot model at one state (M, F, constrained q'')", &runRobot},
      {"spindown", "calibrate the bare rig (J_B, alpha, beta) from spin-down trials", &runSpindown},
      {"rig", "disc loads: bolt/nut inertia, the 35 loads, a load for a motor", &runRig},
  }};
  return kCommands;
}

std::filesystem::path requireDataFile(const std::string& name_or_file, const std::string& subdir,
                                      std::string_view option, std::string_view what) {
  if (auto found = findDataFile(name_or_file, subdir)) return *found;
  throw UsageError(std::string(option) + " '" + name_or_file + "': no such " + std::string(what) +
                   " file, and not a name in " + (dataDir() / subdir).string() +
                   " (known:" + knownDataNames(subdir) + ")");
}

}  // namespace rapid::app
