// rapid: the RAPID dynamometer command line. Dispatches to one command; what escapes it becomes
// the exit code here, through reportFailure() (app/cli.h), and nowhere else.

#include <QCoreApplication>
#include <QStringList>

#include <cstdio>
#include <string>

#include "app/cli.h"
#include "app/data_dir.h"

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
  std::fprintf(out, "\nRun 'rapid <command> --help' for a command's options.\n\n%s\n%s",
               rapid::app::exitCodeHelp(), rapid::app::dataDirHelp().c_str());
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
      return app::reportFailure(c.name);
    }
  }
  std::fprintf(stderr, "rapid: unknown command '%s'\n\n", qPrintable(name));
  printTopHelp(stderr);
  return app::kExitUsage;
}
