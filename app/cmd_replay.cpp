// rapid replay: a recorded trial through the same acquisition pipeline as `rapid run` (the replay
// backend checks every duty the session writes against the recording), then identification.

#include <QCommandLineParser>

#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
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
    "  rapid replay --recover run.csv.partial     (after a crash: writes run.csv)\n\n"
    "--json prints the summary as one object (schema rapid-replay, or rapid-replay-recover;\n"
    "docs/cli-json.md).";

struct ReplayOptions {
  std::filesystem::path input;
  std::filesystem::path out;  ///< default <name>.replay.csv; with --recover, <input> less .partial
  bool realtime = false;
  bool identify = true;
  std::string rig_path;  ///< empty: no J_E, c_M
  bool recover = false;
  bool json = false;
};

/// nullopt after --help. @throws UsageError.
std::optional<ReplayOptions> parseReplay(const QStringList& args) {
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
  const QCommandLineOption json_opt("json", "print the summary as JSON");
  parser.addOptions({out_opt, realtime_opt, no_identify_opt, rig_opt, recover_opt, json_opt});
  if (!parseOrHelp(parser, args, "replay")) return std::nullopt;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() != 1) {
    throw UsageError("expected exactly one TRIAL.csv (got " + std::to_string(pos.size()) + ")");
  }
  ReplayOptions o;
  o.input = pos.constFirst().toStdString();
  o.out = textValue(parser, out_opt);
  o.realtime = parser.isSet(realtime_opt);
  o.identify = !parser.isSet(no_identify_opt);
  o.rig_path = textValue(parser, rig_opt);
  o.recover = parser.isSet(recover_opt);
  o.json = parser.isSet(json_opt);
  if (o.recover) {
    if (o.out.empty()) {
      if (o.input.extension() != ".partial") {
        throw UsageError("--recover: " + o.input.string() + " is not a .partial file; give --out");
      }
      o.out = o.input;
      o.out.replace_extension();  // run.csv.partial -> run.csv
    }
    return o;
  }
  if (o.out.empty()) {
    o.out = o.input.filename();
    o.out.replace_extension(".replay.csv");
  }
  std::error_code ec;
  if (std::filesystem::equivalent(o.input, o.out, ec)) {
    throw UsageError("--out " + o.out.string() + " is the recording itself");
  }
  return o;
}

/// After a crash: the .partial's whole rows as a valid trial marked aborted.
void recover(const ReplayOptions& o) {
  if (std::filesystem::exists(o.out)) {
    throw UsageError("--recover: " + o.out.string() + " exists; not overwriting it");
  }
  const daq::Trial recovered = daq::recoverPartialTrial(o.input);
  readingInput([&] { daq::writeTrialFile(o.out, recovered); });
  const std::string reason = recovered.metadata.aborted().value_or("");
  if (o.json) {
    Json doc = jsonDocument("replay-recover");
    doc["source"] = o.input.string();
    doc["trial_file"] = o.out.string();
    doc["rows"] = recovered.size();
    doc["aborted_reason"] = reason;
    printJson(doc);
    return;
  }
  std::printf("recovered %zu rows to %s (marked aborted: %s)\n", recovered.size(), o.out.c_str(),
              reason.c_str());
}

void replay(const ReplayOptions& o) {
  daq::Trial trial = daq::readTrialFile(o.input);
  std::optional<ident::RigCalibration> rig;
  if (!o.rig_path.empty()) rig = readRigFile(o.rig_path);
  requireWritableTrialOutput(o.out);
  const std::vector<double> duties = trial.duty;
  daq::SessionOptions so;
  so.sample_rate_hz = readingInput([&] { return trial.metadata.sampleRateHz(); }, o.input.string());
  so.realtime = o.realtime;
  // The recording's own limits were enforced when it was made; replay data cannot hurt a motor.
  so.limits.max_current_a = 1e9;
  so.limits.max_speed_rad_s = 1e9;
  StopSignalGuard stop_guard;
  so.stop_request = stop_guard.flag();
  ProgressLine progress("rapid replay");
  daq::ReplayBackend backend(std::move(trial), o.input.string());
  const daq::SessionReport report = runTrialSession(backend, duties, {}, o.out, so, progress);

  RunFinish finish;
  finish.identify = o.identify;
  finish.rig = rig ? &*rig : nullptr;
  finish.json = o.json;
  finish.document = jsonDocument("replay");
  finish.document["source"] = o.input.string();
  finishRun(report, std::move(finish));
}

}  // namespace

void runReplay(const QStringList& args) {
  const auto options = parseReplay(args);
  if (!options) return;
  if (options->recover) {
    recover(*options);
  } else {
    replay(*options);
  }
}

}  // namespace rapid::app
