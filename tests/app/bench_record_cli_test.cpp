// End-to-end: the bench's record (issue 16). `rapid run`, `replay`, `identify` and `spindown`
// store what they measured; the store is checked before the motor moves; a stored trial is
// re-identified with a calibration given later; a stored lot prints again; `rapid report`
// answers refused and aborted trials with exit 4 and the report written, and finds a rig
// calibration's spin-down trials by the keys its rig file names them with.

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "batch_trials_fixture.h"
#include "rapid_process.h"
#include "tests/temp_dir.h"

namespace {

using rapid::testing::runRapid;
using rapid::testing::TempDir;

using rapid::testing::kFixtureTrial;
using rapid::testing::kSourceDir;

std::vector<std::string> runArgs(const std::string& out, const std::string& db) {
  return {"run",        "--motor", "maxon-amax22-64", "--serial", "REC-1", "--bolts", "4",
          "--duration", "12",      "--out",           out,        "--db",  db,        "--json"};
}

TEST(BenchRecordCli, RunStoresTheTrialAndItsIdentificationAndNamesTheIds) {
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  const auto run = runRapid(runArgs("t.csv", db), dir.path());
  ASSERT_EQ(run.exit_code, 0) << run.err;
  const auto doc = nlohmann::json::parse(run.out);
  ASSERT_TRUE(doc["stored"].is_object()) << run.out;
  const auto trial_id = doc["stored"]["trial_id"].get<std::int64_t>();
  EXPECT_TRUE(doc["stored"]["identification_id"].is_number_integer());
  EXPECT_TRUE(doc["stored"]["rig_calibration_id"].is_number_integer());  // the sim's rig
  const auto show =
      runRapid({"db", "show", std::to_string(trial_id), "--db", db, "--json"}, dir.path());
  ASSERT_EQ(show.exit_code, 0) << show.err;
  const auto shown = nlohmann::json::parse(show.out);
  EXPECT_EQ(shown["identifications"].size(), 1u);
  EXPECT_NEAR(shown["identifications"][0]["r_ohm"].get<double>(),
              doc["identification"]["r_ohm"].get<double>(), 1e-12);
  // The stored bytes are the file's.
  const auto exported =
      runRapid({"db", "export-trial", std::to_string(trial_id), "--db", db, "--out", "back.csv"},
               dir.path());
  ASSERT_EQ(exported.exit_code, 0) << exported.err;
  EXPECT_EQ(rapid::testing::readWhole(dir / "back.csv"), rapid::testing::readWhole(dir / "t.csv"));
}

TEST(BenchRecordCli, AnUnwritableStoreStopsTheRunBeforeItStarts) {
  TempDir dir("record");
  // A directory where the database file should be: it cannot be opened as a database.
  std::filesystem::create_directories(dir / "db-is-a-dir");
  const auto run = runRapid(runArgs("t.csv", (dir / "db-is-a-dir").string()), dir.path());
  EXPECT_EQ(run.exit_code, 7) << run.err;
  EXPECT_NE(run.err.find("nothing was started"), std::string::npos) << run.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "t.csv"));  // the motor never ran
  EXPECT_FALSE(std::filesystem::exists(dir / "t.csv.partial"));
}

TEST(BenchRecordCli, NoStoreStoresNothingAndAnAbortedRunIsStoredAsAborted) {
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  auto args = runArgs("t.csv", db);
  args.erase(args.end() - 3, args.end() - 1);  // drop --db PATH
  args.push_back("--no-store");
  const auto quiet = runRapid(args, dir.path());
  ASSERT_EQ(quiet.exit_code, 0) << quiet.err;
  EXPECT_TRUE(nlohmann::json::parse(quiet.out)["stored"].is_null());
  EXPECT_FALSE(std::filesystem::exists(db));

  auto abort_args = runArgs("ab.csv", db);
  abort_args.insert(abort_args.end() - 1, {"--max-current", "0.05"});
  const auto aborted = runRapid(abort_args, dir.path());
  ASSERT_EQ(aborted.exit_code, 6) << aborted.err;
  const auto doc = nlohmann::json::parse(aborted.out);
  ASSERT_TRUE(doc["stored"].is_object());
  EXPECT_TRUE(doc["stored"]["identification_id"].is_null());
  const auto trials = runRapid({"db", "trials", "--db", db, "--json"}, dir.path());
  const auto rows = nlohmann::json::parse(trials.out)["trials"];
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0]["status"], "aborted");
  EXPECT_NE(rows[0]["aborted_reason"].get<std::string>().find("current limit"), std::string::npos);
  // Its report: exit 4, the report written, with the reason.
  const auto report = runRapid({"report", "--trial", std::to_string(rows[0]["id"].get<int>()),
                                "--db", db, "--out", "ab.html"},
                               dir.path());
  EXPECT_EQ(report.exit_code, 4) << report.err;
  const std::string html = rapid::testing::readWhole(dir / "ab.html");
  EXPECT_NE(html.find("current limit"), std::string::npos);
  EXPECT_NE(html.find("What to change"), std::string::npos);
}

TEST(BenchRecordCli, AStoredTrialGainsJeAndCmFromACalibrationGivenLater) {
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  // Identified without a rig: no J_E, c_M, and export refuses.
  const auto first = runRapid({"identify", kFixtureTrial, "--db", db, "--json"}, dir.path());
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const auto stored = nlohmann::json::parse(first.out)["stored"];
  const auto trial_id = stored["trial_id"].get<std::int64_t>();
  EXPECT_TRUE(stored["rig_calibration_id"].is_null());
  const auto refused =
      runRapid({"export", "--result", std::to_string(stored["identification_id"].get<int>()),
                "--db", db, "--format", "json", "--out", "m.json"},
               dir.path());
  EXPECT_EQ(refused.exit_code, 4) << refused.err;

  // The rig calibrated later by `rapid spindown`, stored; then the trial re-identified with it.
  std::vector<std::string> spin{"spindown"};
  for (const auto& f : std::filesystem::directory_iterator(kSourceDir / "fixtures/spindown")) {
    if (f.path().extension() == ".csv") spin.push_back(f.path().string());
  }
  spin.insert(spin.end(), {"--db", db, "--out", "rig.json"});
  const auto calibrated = runRapid(spin, dir.path());
  ASSERT_EQ(calibrated.exit_code, 0) << calibrated.err;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(calibrated.out, m, std::regex("rig calibration (\\d+)")))
      << calibrated.out;
  const std::string rig_id = m[1];
  const auto again = runRapid({"identify", "--trial", std::to_string(trial_id), "--rig-calibration",
                               rig_id, "--db", db, "--json"},
                              dir.path());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const auto doc = nlohmann::json::parse(again.out);
  EXPECT_EQ(doc["stored"]["trial_id"], trial_id);
  EXPECT_EQ(std::to_string(doc["stored"]["rig_calibration_id"].get<int>()), rig_id);
  // Fixture truth (simulated from maxon-amax22-64 on fixtures/rig): J_E = 1.7e-3 kg*m^2.
  EXPECT_NEAR(doc["je_kgm2"].get<double>(), 1.7e-3, 0.05e-3);
  // Both identifications are listed, and the new one exports.
  const auto show =
      runRapid({"db", "show", std::to_string(trial_id), "--db", db, "--json"}, dir.path());
  EXPECT_EQ(nlohmann::json::parse(show.out)["identifications"].size(), 2u);
  const auto exported =
      runRapid({"export", "--result", std::to_string(doc["stored"]["identification_id"].get<int>()),
                "--db", db, "--format", "json", "--out", "m.json"},
               dir.path());
  EXPECT_EQ(exported.exit_code, 0) << exported.err;
  // The same with the rig file itself refers to the same stored calibration.
  const auto by_file = runRapid(
      {"identify", "--trial", std::to_string(trial_id), "--rig", "rig.json", "--db", db, "--json"},
      dir.path());
  ASSERT_EQ(by_file.exit_code, 0) << by_file.err;
  EXPECT_EQ(
      std::to_string(nlohmann::json::parse(by_file.out)["stored"]["rig_calibration_id"].get<int>()),
      rig_id);
}

TEST(BenchRecordCli, AStoredTrialsReportCountsTheExclusionsItsStoredFitMade) {
  // The counts are in the stored identification's report, which only a single result carries
  // (Store::results lists them without it).
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  const auto identified = runRapid({"identify", kFixtureTrial, "--db", db, "--json"}, dir.path());
  ASSERT_EQ(identified.exit_code, 0) << identified.err;
  const auto doc = nlohmann::json::parse(identified.out);
  const std::string trial_id = std::to_string(doc["stored"]["trial_id"].get<int>());
  const auto still = doc["n_still"].get<std::size_t>(), edge = doc["n_edge"].get<std::size_t>();
  ASSERT_GT(still, 0u);
  ASSERT_GT(edge, 0u);
  const auto report =
      runRapid({"report", "--trial", trial_id, "--db", db, "--out", "t.html"}, dir.path());
  ASSERT_EQ(report.exit_code, 0) << report.err;
  const std::string html = rapid::testing::readWhole(dir / "t.html");
  EXPECT_NE(
      html.find("excluded by the fit: not moving [-]</td><td>" + std::to_string(still) + "</td>"),
      std::string::npos);
  EXPECT_NE(html.find("excluded by the fit: stencil edges, reversals [-]</td><td>" +
                      std::to_string(edge) + "</td>"),
            std::string::npos);
}

TEST(BenchRecordCli, AnExportCountsATrialIdentifiedTwiceOnceWithItsNewestIdentification) {
  // Averaging both identifications of one trial would count it twice, and their equal values
  // would give a standard error of 0.
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  const auto first = runRapid(
      {"identify", kFixtureTrial, "--rig", rapid::testing::kFixtureRig, "--db", db, "--json"},
      dir.path());
  ASSERT_EQ(first.exit_code, 0) << first.err;
  const auto stored = nlohmann::json::parse(first.out)["stored"];
  const std::string trial_id = std::to_string(stored["trial_id"].get<int>());
  const auto again = runRapid(
      {"identify", "--trial", trial_id, "--rig", rapid::testing::kFixtureRig, "--db", db, "--json"},
      dir.path());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const auto newest = nlohmann::json::parse(again.out)["stored"]["identification_id"];
  const auto motors = nlohmann::json::parse(
      runRapid({"db", "motors", "--db", db, "--json"}, dir.path()).out)["motors"];
  ASSERT_EQ(motors.size(), 1u);
  for (const std::vector<std::string>& selection :
       {std::vector<std::string>{motors[0]["serial"].get<std::string>()},
        std::vector<std::string>{"--lot", "L9"}}) {
    if (selection[0] == "--lot") {
      // The same trial in a lot: batch stores it once more (a duplicate) and adds it to L9.
      ASSERT_EQ(runRapid({"batch", kFixtureTrial, "--lot", "L9", "--db", db}, dir.path()).exit_code,
                0);
    }
    std::vector<std::string> args{"export"};
    args.insert(args.end(), selection.begin(), selection.end());
    args.insert(args.end(), {"--db", db, "--format", "json", "--out", "m.json"});
    const auto exported = runRapid(args, dir.path());
    ASSERT_EQ(exported.exit_code, 0) << selection[0] << ": " << exported.err;
    const auto file = nlohmann::json::parse(rapid::testing::readWhole(dir / "m.json"));
    const auto& trials = file["provenance"]["trials"];
    ASSERT_EQ(trials.size(), 1u) << selection[0] << ": " << file["provenance"].dump();
    EXPECT_EQ(trials[0]["result_id"], newest) << selection[0];
    EXPECT_GT(file["k_nm_per_a"]["se"].get<double>(), 0.0) << selection[0];
  }
}

TEST(BenchRecordCli, AStoredLotPrintsItsSummaryAgainWithoutTheFiles) {
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  std::vector<std::string> batch{"batch", "--lot", "L7", "--db", db};
  for (const char* f : {"amax22-sim-01.csv", "amax22-sim-02.csv", "amax22-sim-03.csv"}) {
    std::filesystem::copy_file(kSourceDir / "fixtures/trials" / f, dir / f);
    batch.push_back((dir / f).string());
  }
  const auto printed = runRapid(batch, dir.path());
  ASSERT_EQ(printed.exit_code, 0) << printed.err;
  for (const char* f : {"amax22-sim-01.csv", "amax22-sim-02.csv", "amax22-sim-03.csv"}) {
    std::filesystem::remove(dir / f);
  }
  const auto again = runRapid({"db", "lot", "L7", "--db", db}, dir.path());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(again.out, printed.out);
  const auto text = runRapid({"report", "--lot", "L7", "--db", db, "--format", "text"}, dir.path());
  EXPECT_EQ(text.exit_code, 0) << text.err;
  EXPECT_EQ(text.out, printed.out);
  EXPECT_EQ(runRapid({"db", "lot", "nope", "--db", db}, dir.path()).exit_code, 3);
}

TEST(BenchRecordCli, ABatchAgainCountsATrialReidentifiedMeanwhileOnceAsTheStoredLotDoes) {
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  std::vector<std::string> batch{"batch", "--lot", "L8", "--db", db};
  for (const char* f : {"amax22-sim-01.csv", "amax22-sim-02.csv", "amax22-sim-03.csv"}) {
    batch.push_back((kSourceDir / "fixtures/trials" / f).string());
  }
  ASSERT_EQ(runRapid(batch, dir.path()).exit_code, 0);
  // The first trial identified again (now with the rig): it has two identifications.
  const auto again = runRapid(
      {"identify", "--trial", "1", "--rig", rapid::testing::kFixtureRig, "--db", db, "--json"},
      dir.path());
  ASSERT_EQ(again.exit_code, 0) << again.err;
  const auto rerun = runRapid(batch, dir.path());  // every file already stored
  ASSERT_EQ(rerun.exit_code, 0) << rerun.err;
  EXPECT_NE(rerun.out.find("3 identified trial(s)"), std::string::npos) << rerun.out;
  const auto stored = runRapid({"db", "lot", "L8", "--db", db}, dir.path());
  ASSERT_EQ(stored.exit_code, 0) << stored.err;
  EXPECT_EQ(rerun.out, stored.out);
}

}  // namespace

namespace {

// Schema v5 (issue 16): a torque-only fit is stored with r and the voltage residuals NULL, shown
// as not identified, and export refuses it with the reason (the motor file needs r).
TEST(BenchRecordCli, ATorqueOnlyIdentificationIsStoredShownAndRefusedByExportWithItsReason) {
  TempDir dir("record");
  const std::string db = (dir / "t.db").string();
  const std::string rig = (kSourceDir / "fixtures/rig/rapid-rig.json").string();
  const auto id = runRapid({"identify", kFixtureTrial, "--torque-only", "--k-nm-per-a", "0.361",
                            "--rig", rig, "--db", db, "--json"},
                           dir.path());
  ASSERT_EQ(id.exit_code, 0) << id.err;
  const auto doc = nlohmann::json::parse(id.out);
  ASSERT_TRUE(doc["stored"]["identification_id"].is_number_integer()) << id.out;
  const auto result_id = doc["stored"]["identification_id"].get<std::int64_t>();

  const auto show = runRapid(
      {"db", "show", std::to_string(doc["stored"]["trial_id"].get<int>()), "--db", db, "--json"},
      dir.path());
  ASSERT_EQ(show.exit_code, 0) << show.err;
  const auto shown = nlohmann::json::parse(show.out)["identifications"].at(0);
  EXPECT_TRUE(shown["r_ohm"].is_null());
  EXPECT_TRUE(shown["mse_v2"].is_null());
  EXPECT_TRUE(shown["torque_only"].get<bool>());
  EXPECT_NEAR(shown["js_kgm2"].get<double>(), doc["js_kgm2"].get<double>(), 1e-15);
  const auto text = runRapid({"db", "show", "1", "--db", db}, dir.path());
  EXPECT_NE(text.out.find("r    not identified (a torque-only fit"), std::string::npos) << text.out;

  const auto report =
      runRapid({"report", "--result", std::to_string(result_id), "--db", db, "--format", "text"},
               dir.path());
  ASSERT_EQ(report.exit_code, 0) << report.err;
  EXPECT_NE(report.out.find("r not identified"), std::string::npos) << report.out;
  EXPECT_EQ(report.out.find("nan"), std::string::npos) << report.out;
  EXPECT_EQ(report.out.find("NaN"), std::string::npos) << report.out;

  const auto exported = runRapid(
      {"export", "--result", std::to_string(result_id), "--db", db, "--out", "m.json"}, dir.path());
  EXPECT_EQ(exported.exit_code, 4) << exported.err;
  EXPECT_NE(exported.err.find("torque-only fits, which have no r"), std::string::npos)
      << exported.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.json"));
}

}  // namespace

namespace {

/// The rig-calibration report's count of the coast-downs it drew (and of those it did not find).
std::string drawnNote(const std::filesystem::path& html) {
  const std::string page = rapid::testing::readText(html);
  const std::size_t at = page.find(" trial(s) drawn");
  if (at == std::string::npos) return "no note in " + html.string();
  const std::size_t from = page.rfind(". ", at) + 2;  // after the note's first sentences
  return page.substr(from, page.find('<', at) - from);
}

TEST(BenchRecordCli, AReportFindsTheSpindownTrialsOfARigFileMadeWithoutTheStore) {
  // A rig file made with --no-store names its trials by their keys only (no trial_id). Stored
  // since, they are found by "xxh128" (schema v9: new trials have no SHA-256 in the store); a
  // rig file of an older rapid, which named them by "sha256" only, draws none and says why.
  TempDir dir("record");
  const std::string db = (dir / "r.db").string();
  std::vector<std::string> files;
  for (const auto& f : std::filesystem::directory_iterator(kSourceDir / "fixtures/spindown")) {
    if (f.path().extension() == ".csv") files.push_back(f.path().string());
  }
  ASSERT_EQ(files.size(), 6u);
  std::vector<std::string> stored{"spindown"}, unstored{"spindown"};
  stored.insert(stored.end(), files.begin(), files.end());
  unstored.insert(unstored.end(), files.begin(), files.end());
  stored.insert(stored.end(), {"--db", db, "--out", "rig-stored.json"});
  unstored.insert(unstored.end(), {"--no-store", "--out", "rig.json"});
  ASSERT_EQ(runRapid(stored, dir.path()).exit_code, 0);
  ASSERT_EQ(runRapid(unstored, dir.path()).exit_code, 0);
  auto rig = nlohmann::json::parse(rapid::testing::readText(dir / "rig.json"));
  for (auto& t : rig["provenance"]["trials"]) {
    EXPECT_FALSE(t.contains("trial_id"));
    EXPECT_EQ(t["xxh128"].get<std::string>().size(), 32u);
    EXPECT_EQ(t["sha256"].get<std::string>().size(), 64u);
  }
  for (auto& t : rig["provenance"]["trials"]) t.erase("xxh128");
  rapid::testing::writeText(dir / "rig-old.json", rig.dump(2));

  // Each rig file stored as a calibration by identifying a sweep trial with it.
  ASSERT_EQ(runRapid({"batch", kFixtureTrial, "--lot", "x", "--db", db}, dir.path()).exit_code, 0);
  const auto trial = nlohmann::json::parse(
                         runRapid({"db", "trials", "--db", db, "--json"}, dir.path()).out)["trials"]
                         .back();
  for (const char* file : {"rig.json", "rig-old.json"}) {
    const auto r = runRapid({"identify", "--trial", std::to_string(trial["id"].get<int>()), "--rig",
                             file, "--db", db, "--json"},
                            dir.path());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  // Calibrations 1 (from `spindown --db`, trials named by id), 2 and 3.
  for (int id = 1; id <= 3; ++id) {
    const auto r = runRapid({"report", "--rig-calibration", std::to_string(id), "--db", db, "--out",
                             "r" + std::to_string(id) + ".html"},
                            dir.path());
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  EXPECT_EQ(drawnNote(dir / "r1.html"), "6 trial(s) drawn.");
  EXPECT_EQ(drawnNote(dir / "r2.html"), "6 trial(s) drawn.");
  EXPECT_EQ(
      drawnNote(dir / "r3.html"),
      "0 trial(s) drawn, 6 not in this store (6 named by SHA-256 only, which trials stored "
      "since schema v9 do not have: name them by &quot;xxh128&quot; or &quot;trial_id&quot;).");
}

}  // namespace
