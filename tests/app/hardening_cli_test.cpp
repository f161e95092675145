// Issue 17 end to end: no impossible number with exit 0, impossible requests refused before the
// motor moves (exit 2 or 3, naming the option and the limit), and answers that help.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <sys/resource.h>

#include <csignal>
#include <filesystem>
#include <string>
#include <vector>

#include "app/cli.h"
#include "app/rig_file.h"
#include "daq/trial_file.h"
#include "tests/app/batch_process_helpers.h"
#include "tests/temp_dir.h"

namespace rapid::testing {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

const std::string kSource = RAPID_SOURCE_DIR;
const std::string kMotor = kSource + "/fixtures/motors/maxon-amax22-64.json";
const std::string kRig = kSource + "/fixtures/rig/rapid-rig.json";

std::vector<std::string> simRun(const std::filesystem::path& out,
                                std::vector<std::string> extra = {}) {
  std::vector<std::string> a{"run",        "--motor",      kMotor, "--rig",      kRig, "--serial",
                             "H1",         "--bolts",      "2",    "--duration", "10", "--out",
                             out.string(), "--no-identify"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

/// A run cut short by its current limit: the trial issue 17 found identified with J_S < 0.
std::filesystem::path abortedTrial(const TempDir& dir) {
  const auto out = dir / "aborted.csv";
  const RunResult r =
      runRapid(simRun(out, {"--duration", "60", "--max-current", "0.05"}), dir.path());
  EXPECT_EQ(r.exit_code, 6) << r.err;
  EXPECT_TRUE(daq::readTrialFile(out).metadata.aborted().has_value());
  return out;
}

TEST(Hardening, AnAbortedTrialIsRefusedByIdentifyReplayAndBatchAlike) {
  TempDir dir("hard-aborted");
  const auto aborted = abortedTrial(dir);
  const RunResult id = runRapid({"identify", aborted.string(), "--rig", kRig}, dir.path());
  EXPECT_EQ(id.exit_code, 4) << id.out;
  EXPECT_THAT(id.err, HasSubstr("the run was aborted (current limit"));
  EXPECT_THAT(id.out, Not(HasSubstr("J_S")));

  // The replay keeps the status, the reason and the original's hash, and is refused too.
  const auto replayed = dir / "replayed.csv";
  const RunResult rp =
      runRapid({"replay", aborted.string(), "--out", replayed.string()}, dir.path());
  EXPECT_EQ(rp.exit_code, 4) << rp.err;
  const daq::Trial original = daq::readTrialFile(aborted);
  const daq::Trial copy = daq::readTrialFile(replayed);
  EXPECT_EQ(copy.metadata.aborted(), original.metadata.aborted());
  EXPECT_EQ(copy.metadata.get("source_backend"), "sim");
  EXPECT_EQ(copy.metadata.get("replay_source_sha256")->size(), 64U);
  EXPECT_EQ(copy.metadata.get("motor_serial"), "H1");

  // Batch: stored, not identified, exit 4; the replayed copy no different.
  const auto db = dir / "lot.db";
  const RunResult b =
      runRapid({"batch", "--lot", "A", "--db", db.string(), aborted.string(), replayed.string()},
               dir.path());
  EXPECT_EQ(b.exit_code, 4) << b.err;
  EXPECT_THAT(b.err, HasSubstr("aborted"));
}

TEST(Hardening, ACutShortCompleteTrialIsRefusedForItsRowCountNotPrintedNegative) {
  // The first 198 rows of a 6 V sweep, without an aborted line: issue 17's J_S -0.00074.
  TempDir dir("hard-short");
  const auto full = dir / "full.csv";
  ASSERT_EQ(runRapid(simRun(full, {"--duration", "60"}), dir.path()).exit_code, 0);
  daq::Trial t = daq::readTrialFile(full);
  daq::Trial cut;
  cut.metadata = t.metadata;
  for (std::size_t k = 0; k < 198; ++k) cut.append(t.sample(k));
  daq::writeTrialFile(dir / "cut.csv", cut);
  const RunResult r = runRapid({"identify", (dir / "cut.csv").string(), "--rig", kRig}, dir.path());
  EXPECT_EQ(r.exit_code, 4) << r.out;
  EXPECT_THAT(r.err, HasSubstr("too few moving samples for"));
}

struct Refusal {
  std::vector<std::string> extra;
  int exit_code;
  std::string says;
};

TEST(Hardening, ImpossibleRunsAreRefusedBeforeTheMotorMovesNamingOptionAndLimit) {
  TempDir dir("hard-refuse");
  const auto out = dir / "t.csv";
  const std::vector<Refusal> cases{
      {{"--duration", "1e9"}, 2, "--duration: expected a number in (0, 3600]"},
      {{"--duration", "1e30"}, 2, "--duration: expected a number in (0, 3600]"},
      {{"--bolts", "3"}, 2, "--bolts: expected an even number in [0, 8]"},
      {{"--bolts", "4", "--nuts", "13"}, 2, "--nuts: expected an even number in [0, 12]"},
      {{"--bolts", "0", "--nuts", "5"}, 2, "--nuts: expected an even number in [0, 0]"},
      {{"--max-voltage", "20", "--supply-v", "9"}, 2, "--max-voltage 20: expected at most 9 V"},
      {{"--out", dir.path().string()}, 3, "is a directory"},
  };
  for (const Refusal& c : cases) {
    const RunResult r = runRapid(simRun(out, c.extra), dir.path());
    EXPECT_EQ(r.exit_code, c.exit_code) << c.says << "\n" << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.says));
    EXPECT_FALSE(std::filesystem::exists(out)) << c.says;
    EXPECT_FALSE(std::filesystem::exists(dir / "t.csv.partial")) << c.says;
  }
}

TEST(Hardening, AnExistingTrialIsOverwrittenOnlyWithForce) {
  TempDir dir("hard-force");
  const auto out = dir / "t.csv";
  ASSERT_EQ(runRapid(simRun(out), dir.path()).exit_code, 0);
  const std::string before = readText(out);
  const RunResult again = runRapid(simRun(out, {"--seed", "2"}), dir.path());
  EXPECT_EQ(again.exit_code, 3);
  EXPECT_THAT(again.err, HasSubstr("exists; not overwriting a trial (pass --force"));
  EXPECT_EQ(readText(out), before);
  EXPECT_EQ(runRapid(simRun(out, {"--seed", "2", "--force"}), dir.path()).exit_code, 0);
  EXPECT_NE(readText(out), before);
}

TEST(Hardening, AWriteThatFailsMidRunSaysWhereTheRowsAre) {
  // A file-size limit (inherited by the child; SIGXFSZ ignored, so write() fails with EFBIG)
  // stands for a disk that fills up mid-run.
  TempDir dir("hard-full");
  const auto out = dir / "t.csv";
  rlimit old_limit{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  rlimit small = old_limit;
  small.rlim_cur = 40000;
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  const RunResult r = runRapid(simRun(out, {"--duration", "60"}), dir.path());
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  std::signal(SIGXFSZ, old_handler);
  EXPECT_EQ(r.exit_code, 3) << r.err;
  const auto partial = dir / "t.csv.partial";
  EXPECT_THAT(r.err, HasSubstr("the rows recorded so far are in " + partial.string()));
  const RunResult rec = runRapid(
      {"replay", "--recover", partial.string(), "--out", (dir / "r.csv").string()}, dir.path());
  ASSERT_EQ(rec.exit_code, 0) << rec.err;
  EXPECT_GT(daq::readTrialFile(dir / "r.csv").size(), 100U);
}

TEST(Hardening, AClippedSweepRunsOnlyWhenAskedAndSaysSoInTheTrial) {
  TempDir dir("hard-clip");
  const auto out = dir / "t.csv";
  const RunResult r = runRapid(
      simRun(out, {"--max-voltage", "12", "--supply-v", "9", "--allow-clipping"}), dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const daq::Trial t = daq::readTrialFile(out);
  std::size_t at_limit = 0;
  for (const double d : t.duty) at_limit += std::abs(d) >= 1.0 ? 1U : 0U;
  ASSERT_GT(at_limit, 0U);
  const double recorded = std::stod(*t.metadata.get("sweep_clipped_fraction"));
  // The fraction the run recorded is the trial's own (the last row is the stop's duty 0).
  EXPECT_NEAR(recorded, static_cast<double>(at_limit) / static_cast<double>(t.size()),
              1.0 / static_cast<double>(t.size()));
}

TEST(Hardening, ATrialsLoadIsCheckedAgainstTheDiscRule) {
  TempDir dir("hard-load");
  const auto out = dir / "t.csv";
  ASSERT_EQ(runRapid(simRun(out, {"--duration", "60"}), dir.path()).exit_code, 0);
  daq::Trial t = daq::readTrialFile(out);
  t.metadata.set("disc_nuts", "13");
  daq::writeTrialFile(dir / "bad.csv", t);
  const RunResult r = runRapid({"identify", (dir / "bad.csv").string()}, dir.path());
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_THAT(r.err, HasSubstr("metadata disc_nuts: expected an even number in [0, 6]"));
}

TEST(Hardening, AnUnknownOptionIsOneLineWithADidYouMean) {
  TempDir dir("hard-typo");
  const RunResult r = runRapid(simRun(dir / "t.csv", {"--bolt", "2"}), dir.path());
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("Unknown option 'bolt'. Did you mean --bolts?"));
  EXPECT_THAT(r.err, Not(HasSubstr("Options:")));
  const RunResult far = runRapid({"identify", "x.csv", "--zzzzzzzz"}, dir.path());
  EXPECT_EQ(far.exit_code, 2);
  EXPECT_THAT(far.err, Not(HasSubstr("Did you mean")));
  EXPECT_EQ(app::didYouMean("max-curent", {"max-current", "max-speed"}), "max-current");
  EXPECT_EQ(app::didYouMean("rg", {"rig", "out"}), "rig");
  EXPECT_EQ(app::didYouMean("seeed", {"seed"}), "seed");
  EXPECT_EQ(app::didYouMean("json", {"rig", "out"}), "");
}

TEST(Hardening, HelpAllWorksOnEveryCommand) {
  TempDir dir("hard-help");
  for (const app::Command& c : app::commands()) {
    const RunResult r = runRapid({std::string(c.name), "--help-all"}, dir.path());
    EXPECT_EQ(r.exit_code, 0) << c.name << ": " << r.err;
    EXPECT_THAT(r.out, HasSubstr("Usage: rapid " + std::string(c.name))) << c.name;
  }
}

TEST(Hardening, ARigThatIsADirectoryAndSpreadsheetCsvsAreNamedAsSuch) {
  TempDir dir("hard-files");
  const auto out = dir / "t.csv";
  ASSERT_EQ(runRapid(simRun(out), dir.path()).exit_code, 0);
  const RunResult rig =
      runRapid({"identify", out.string(), "--rig", dir.path().string()}, dir.path());
  EXPECT_EQ(rig.exit_code, 3);
  EXPECT_THAT(rig.err, HasSubstr("s a directory"));

  // What a spreadsheet writes: quoted fields; ';' and decimal commas; decimal commas with ','.
  const std::string text = readText(out);
  const std::size_t header = text.find("time_s,");
  const std::string meta = text.substr(0, header);
  const std::string head = "time_s,duty,supply_v,current_a,encoder_counts\n";
  const std::vector<std::pair<std::string, std::string>> sheets{
      {meta + "\"time_s\",\"duty\",\"supply_v\",\"current_a\",\"encoder_counts\"\n0,0,9,0,0\n",
       "quoted field"},
      {meta + head + "0;0;9;0;0\n0,01;0;9;0;0\n", "';' between the fields"},
      {meta + head + "0,0,9,0,0\n0,01,0,9,0,0\n", "decimal commas"},
  };
  for (const auto& [bytes, says] : sheets) {
    writeText(dir / "sheet.csv", bytes);
    const RunResult r = runRapid({"identify", (dir / "sheet.csv").string()}, dir.path());
    EXPECT_EQ(r.exit_code, 3) << says;
    EXPECT_THAT(r.err, HasSubstr(says));
    EXPECT_THAT(r.err, HasSubstr("spreadsheet"));
  }
}

TEST(Hardening, ExportWritesToStdoutDefaultsToJsonAndNamesTheLot) {
  TempDir dir("hard-export");
  const RunResult json = runRapid({"export", "--from-json", kMotor, "--out", "-"}, dir.path());
  ASSERT_EQ(json.exit_code, 0) << json.err;
  const auto doc = nlohmann::json::parse(json.out);
  EXPECT_EQ(doc.at("schema"), "rapid-motor-params");

  // A motor stored in a lot: its export says which lot.
  std::vector<std::string> files;
  for (int i = 0; i < 2; ++i) {
    SimTrialSpec spec;
    spec.serial = "LOTTED";
    spec.seed = static_cast<std::uint64_t>(40 + i);
    spec.plant = plantOnRig(4.0, 0.36, 1.7e-3, 9e-4, 7e-3, app::readRigFile(kRig), 4);
    std::string name = std::to_string(i);
    name += ".csv";
    const auto path = dir / name;
    daq::writeTrialFile(path, simulatedTrial(spec));
    files.push_back(path.string());
  }
  const auto db = dir / "lots.db";
  std::vector<std::string> batch{"batch", "--lot", "L-17", "--rig", kRig, "--db", db.string()};
  batch.insert(batch.end(), files.begin(), files.end());
  ASSERT_EQ(runRapid(batch, dir.path()).exit_code, 0);
  const RunResult e = runRapid({"export", "LOTTED", "--db", db.string(), "--out", "-"}, dir.path());
  ASSERT_EQ(e.exit_code, 0) << e.err;
  EXPECT_EQ(nlohmann::json::parse(e.out).at("lot"), "L-17");
}

}  // namespace
}  // namespace rapid::testing
