// rapid: the RAPID dynamometer command line. Dispatches to one command and is the only place that
// turns a failure into an exit code (app/cli.h).

#include <QCoreApplication>
#include <QStringList>

#include <cstdio>
#include <exception>
#include <string>

#include "app/cli.h"
#include "app/header_export.h"
#include "app/sqlite_db.h"
#include "app/store.h"
#include "daq/backend.h"
#include "daq/channel_map.h"
#include "daq/trial_file.h"
#include "ident/motor_fit.h"
#include "ident/spindown.h"

namespace {

using namespace rapid;

void printTopHelp(FILE* out) {
  std::fprintf(out,
               "Usage: rapid <command> [options]\n\n"
               "RAPID brushed-DC-motor dynamometer: acquire, calibrate, identify, store, export,\n"
               "and simulate the robots that use the motors.\n\nCommands:\n");
  for (const auto& c : app::commands()) {
    std::fprintf(out, "  %-10.*s %.*s\n", static_cast<int>(c.name.size()), c.name.data(),
                 static_cast<int>(c.summary.size()), c.summary.data());
  }
  std::fprintf(out, "\nRun 'rapid <command> --help' for a command's options.\n\n%s",
               app::exitCodeHelp());
}

/// Prints "rapid <command>: <kind><message>" and returns the exit code of the failure being
/// handled: the one mapping from error kinds to exit codes. Call only from a catch block.
int reportFailure(const std::string& command) {
  const auto print = [&](const char* kind, const std::exception& e) {
    std::fprintf(stderr, "rapid %s: %s%s\n", command.c_str(), kind, e.what());
  };
  try {
    throw;
  } catch (const app::UsageError& e) {
    print("", e);
    std::fprintf(stderr, "Run 'rapid %s --help' for the options.\n", command.c_str());
    return app::kExitUsage;
  } catch (const app::InvalidInput& e) {
    print("", e);
    return app::kExitInvalidInput;
  } catch (const app::Refused& e) {
    print("", e);
    return app::kExitRefused;
  } catch (const app::DeviceFault& e) {
    print("", e);
    return app::kExitDevice;
  } catch (const app::RunAborted& e) {
    print("", e);
    return app::kExitAborted;
  } catch (const app::StoreFailure& e) {
    print("", e);
    return app::kExitStore;
  }
  // Library errors that mean the same in every command; their messages carry their context.
  catch (const daq::TrialFormatError& e) {
    print("", e);
    return app::kExitInvalidInput;
  } catch (const daq::ChannelMapError& e) {
    print("", e);
    return app::kExitInvalidInput;
  } catch (const ident::IdentificationRefused& e) {
    print("refused: ", e);
    return app::kExitRefused;
  } catch (const ident::SpindownRefused& e) {
    print("refused: ", e);
    return app::kExitRefused;
  } catch (const app::ExportRefused& e) {
    print("refused: ", e);
    return app::kExitRefused;
  } catch (const daq::DeviceError& e) {
    print("device error: ", e);
    return app::kExitDevice;
  } catch (const app::sqlite::Error& e) {
    print("database error: ", e);
    return app::kExitStore;
  } catch (const app::StoreError& e) {
    print("database error: ", e);
    return app::kExitStore;
  }
  // Anything else is a bug in rapid, whatever it says.
  catch (const std::exception& e) {
    print("internal error: ", e);
    return app::kExitInternal;
  } catch (...) {
    std::fprintf(stderr, "rapid %s: internal error: an exception of unknown type\n",
                 command.c_str());
    return app::kExitInternal;
  }
}

}  // namespace

int main(int argc, char** argv) {
  QCoreApplication application(argc, argv);
  QCoreApplication::setApplicationName("rapid");
  QCoreApplication::setApplicationVersion(RAPID_VERSION);
  const QStringList args = QCoreApplication::arguments();
  if (args.size() < 2) {
    printTopHelp(stderr);
    return app::kExitUsage;
  }
  const QString name = args.at(1);
  if (name == "--help" || name == "-h" || name == "help") {
    printTopHelp(stdout);
    return app::kExitOk;
  }
  if (name == "--version" || name == "-v") {
    std::printf("rapid %s\n", RAPID_VERSION);
    return app::kExitOk;
  }
  for (const auto& c : app::commands()) {
    if (name.toStdString() != c.name) continue;
    QStringList sub = args.mid(2);
    sub.prepend(QStringLiteral("rapid ") + name);
    try {
      c.run(sub);
      return app::kExitOk;
    } catch (...) {
      return reportFailure(std::string(c.name));
    }
  }
  std::fprintf(stderr, "rapid: unknown command '%s'\n\n", qPrintable(name));
  printTopHelp(stderr);
  return app::kExitUsage;
}
