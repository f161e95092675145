// rapid replay: a recorded trial through the same acquisition pipeline as `rapid run` (the replay
// backend checks every duty the session writes against the recording), then identification.

#include <QCommandLineParser>

#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cmd_run_common.h"
#include "app/rig_file.h"
#include "daq/backend_replay.h"
#include "daq/session.h"
#include "daq/trial_file.h"

namespace rapid::app {

namespace {
constexpr const char* kReplayDescription =
    "Play a recorded trial through the acquisition pipeline of 'rapid run' (as fast as possible,\n"
    "or at its recorded rate with --realtime), write what the session records, then identify\n"
    "it. A duty the session writes that differs from the recorded one is a device error naming\n"
    "the row.\n\n"
    "  rapid replay trial.csv [--out replayed.csv] [--realtime] [--no-identify] [--rig RIG]\n"
    "  rapid replay --recover run.csv.partial     (after a crash: writes run.csv)";
}  // namespace

int runReplay(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kReplayDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("trial", "recorded trial file", "TRIAL.csv");
  const QCommandLineOption out_opt("out", "trial file to write (default <name>.replay.csv)",
                                   "FILE");
  const QCommandLineOption realtime_opt("realtime", "pace at the recorded sample rate");
  const QCommandLineOption no_identify_opt("no-identify", "only replay");
  const QCommandLineOption rig_opt("rig", "rig file: also recover J_E and c_M", "FILE");
  const QCommandLineOption recover_opt(
      "recover",
      "TRIAL is a crashed run's <out>.partial: write the recovered trial (torn last "
      "row dropped, marked aborted) to <out> or --out, and stop");
  parser.addOptions({out_opt, realtime_opt, no_identify_opt, rig_opt, recover_opt});
  if (const auto done = parseArguments(parser, args, "replay")) return *done;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() != 1) {
    std::fprintf(stderr, "rapid replay: expected exactly one TRIAL.csv (got %d)\n",
                 static_cast<int>(pos.size()));
    return kExitUsage;
  }
  const std::filesystem::path in = pos.at(0).toStdString();
  std::filesystem::path out = parser.value(out_opt).toStdString();
  if (parser.isSet(recover_opt)) {
    if (out.empty()) {
      if (in.extension() != ".partial") {
        std::fprintf(stderr, "rapid replay --recover: %s is not a .partial file; give --out\n",
                     in.c_str());
        return kExitUsage;
      }
      out = in;
      out.replace_extension();  // run.csv.partial -> run.csv
    }
    if (std::filesystem::exists(out)) {
      std::fprintf(stderr, "rapid replay --recover: %s exists; not overwriting it\n", out.c_str());
      return kExitUsage;
    }
    try {
      const daq::Trial recovered = daq::recoverPartialTrial(in);
      daq::writeTrialFile(out, recovered);
      std::printf("recovered %zu rows to %s (marked aborted: %s)\n", recovered.size(), out.c_str(),
                  recovered.metadata.aborted().value_or("").c_str());
      return kExitOk;
    } catch (const daq::TrialFormatError& e) {
      std::fprintf(stderr, "rapid replay --recover: %s\n", e.what());
      return kExitInvalidInput;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "rapid replay --recover: %s\n", e.what());
      return kExitInvalidInput;
    }
  }
  if (out.empty()) {
    out = in.filename();
    out.replace_extension(".replay.csv");
  }
  std::error_code ec;
  if (std::filesystem::equivalent(in, out, ec)) {
    std::fprintf(stderr, "rapid replay: --out %s is the recording itself\n", out.c_str());
    return kExitUsage;
  }

  daq::Trial trial;
  std::optional<ident::RigCalibration> rig;
  try {
    trial = daq::readTrialFile(in);
    if (parser.isSet(rig_opt)) rig = readRigFile(parser.value(rig_opt).toStdString());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rapid replay: %s\n", e.what());
    return kExitInvalidInput;
  }
  const std::vector<double> duties = trial.duty;
  daq::SessionOptions so;
  so.sample_rate_hz = trial.metadata.sampleRateHz();
  so.realtime = parser.isSet(realtime_opt);
  // The recording's own limits were enforced when it was made; replay data cannot hurt a motor.
  so.limits.max_current_a = 1e9;
  so.limits.max_speed_rad_s = 1e9;
  StopSignalGuard stop_guard;
  so.stop_request = stop_guard.flag();
  so.on_progress = makeProgressPrinter("rapid replay");
  daq::ReplayBackend backend(std::move(trial), in.string());
  try {
    const daq::SessionReport report = daq::runSession(backend, duties, {}, out, so);
    return finishRun("rapid replay", report, !parser.isSet(no_identify_opt), rig ? &*rig : nullptr);
  } catch (const std::exception& e) {
    return reportSessionException("rapid replay", e);
  }
}

}  // namespace rapid::app
