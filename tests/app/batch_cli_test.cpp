// End to end through the real binary: `rapid batch` on simulated motors with known parameters,
// a malformed and an aborted file among them; then `rapid db` queries, the bit-exact export of
// every stored trial, duplicate detection, `rapid export` to JSON and a C header; and the two
// process tests of issue #6: two concurrent batches into one database, and kill -9 mid-batch.

#include <SQLiteCpp/SQLiteCpp.h>
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <map>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "daq/trial_file.h"
#include "robots/motor_file.h"
#include "tests/app/batch_process_helpers.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace rapid::testing {
namespace {

const std::string kRig = RAPID_SOURCE_DIR "/fixtures/rig/rapid-rig.json";

struct Truth {
  std::string serial;
  double r_ohm, k_nm_per_a, je_kgm2, b_nm_s, cm_nm;
};
const Truth kTruth[] = {{"M1", 3.9, 0.36, 1.7e-3, 9.0e-4, 5.0e-3},
                        {"M2", 3.7, 0.35, 1.6e-3, 1.0e-3, 4.0e-3}};

/// `n_per_motor` simulated 20-s sweeps per motor in `dir` (seeded, so every run is the same).
std::vector<std::filesystem::path> writeTrials(const std::filesystem::path& dir, int n_per_motor,
                                               int first_seed = 1) {
  std::filesystem::create_directories(dir);
  const ident::RigCalibration rig{3.37e-05, 0.00172, 2.68, 8.4671e-05, 2.4914e-05};
  std::vector<std::filesystem::path> files;
  int seed = first_seed;
  for (const Truth& t : kTruth) {
    for (int i = 0; i < n_per_motor; ++i, ++seed) {
      SimTrialSpec spec;
      spec.serial = t.serial;
      spec.seed = static_cast<std::uint64_t>(seed);
      spec.plant = plantOnRig(t.r_ohm, t.k_nm_per_a, t.je_kgm2, t.b_nm_s, t.cm_nm, rig, 4);
      const auto path = dir / (t.serial + "-" + std::to_string(seed) + ".csv");
      daq::writeTrialFile(path, simulatedTrial(spec));
      files.push_back(path);
    }
  }
  return files;
}

std::int64_t countRows(const std::filesystem::path& db, const std::string& sql) {
  SQLite::Database c(db.string(), SQLite::OPEN_READWRITE);
  c.setBusyTimeout(10000);
  return c.execAndGet(sql).getInt64();
}

class BatchCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir("batch-cli");
    good_ = writeTrials(*dir_ / "trials", 3);
    writeText(*dir_ / "trials" / "broken.csv", "# rapid-trial: 1\ntime_s,duty\n0,0\n");
    SimTrialSpec spec;
    spec.serial = "M1";
    spec.seed = 99;
    daq::Trial aborted = simulatedTrial(spec);
    aborted.metadata.set("aborted", "current limit");
    daq::writeTrialFile(*dir_ / "trials" / "aborted.csv", aborted);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static TempDir* dir_;
  static std::vector<std::filesystem::path> good_;
};
TempDir* BatchCli::dir_ = nullptr;
std::vector<std::filesystem::path> BatchCli::good_;

TEST_F(BatchCli, StoresIdentifiesSummarisesQueriesAndExports) {
  const auto& d = dir_->path();
  const std::string db = (d / "rapid.db").string();
  const auto batch = runRapid({"batch", (d / "trials").string(), "--lot", "L", "--rig", kRig,
                               "--db", db, "--jobs", "2", "--json"},
                              d);
  // One malformed file -> exit 3; it is reported with its reason and skipped.
  ASSERT_EQ(batch.exit_code, 3) << batch.err;
  EXPECT_NE(batch.err.find("broken.csv"), std::string::npos) << batch.err;
  EXPECT_NE(batch.err.find("aborted.csv: the run was aborted (current limit)"), std::string::npos)
      << batch.err;
  const auto j = nlohmann::json::parse(batch.out);
  std::map<std::string, int> outcomes;
  for (const auto& f : j["files"]) outcomes[f["outcome"].get<std::string>()]++;
  EXPECT_EQ(outcomes["stored"], 6);
  EXPECT_EQ(outcomes["malformed"], 1);
  EXPECT_EQ(outcomes["not_identified"], 1);

  // The summary recovers the simulated motors (truth in kTruth; 20-s noisy sweeps).
  const auto& summary = j["summary"];
  ASSERT_EQ(summary["motors"].size(), 2u);
  EXPECT_TRUE(summary["motor_own"].get<bool>());
  for (std::size_t m = 0; m < 2; ++m) {
    const auto& jm = summary["motors"][m];
    const Truth& t = kTruth[m];
    EXPECT_EQ(jm["serial"], t.serial);
    EXPECT_EQ(jm["trials"], 3);
    EXPECT_NEAR(jm["k_nm_per_a"]["mean"].get<double>(), t.k_nm_per_a, 0.01 * t.k_nm_per_a);
    EXPECT_NEAR(jm["r_ohm"]["mean"].get<double>(), t.r_ohm, 0.02 * t.r_ohm);
    EXPECT_NEAR(jm["je_kgm2"]["mean"].get<double>(), t.je_kgm2, 0.03 * t.je_kgm2);
    EXPECT_NEAR(jm["cm_nm"]["mean"].get<double>(), t.cm_nm, 0.15 * t.cm_nm);
  }

  // Queries.
  const auto trials = runRapid({"db", "trials", "--db", db, "--json"}, d);
  ASSERT_EQ(trials.exit_code, 0) << trials.err;
  // `db --json` prints one object (docs/cli-json.md) whose list is under the action's name.
  const auto trials_doc = nlohmann::json::parse(trials.out);
  EXPECT_EQ(trials_doc["schema"], "rapid-db-trials");
  const auto& jt = trials_doc["trials"];
  EXPECT_EQ(jt.size(), 7u);  // 6 identified + the aborted one, stored without identification
  const auto aborted = runRapid({"db", "trials", "--db", db, "--status", "aborted", "--json"}, d);
  EXPECT_EQ(nlohmann::json::parse(aborted.out)["trials"].size(), 1u);
  const auto results = runRapid({"db", "results", "--db", db, "--serial", "M1", "--json"}, d);
  EXPECT_EQ(nlohmann::json::parse(results.out)["results"].size(), 3u);
  const auto lots = runRapid({"db", "lots", "--db", db}, d);
  EXPECT_NE(lots.out.find("L "), std::string::npos) << lots.out;
  const auto show = runRapid({"db", "show", std::to_string(jt[0]["id"].get<int>()), "--db", db}, d);
  EXPECT_EQ(show.exit_code, 0);
  EXPECT_NE(show.out.find("J_E"), std::string::npos) << show.out;

  // Every stored trial exports back to its file, byte for byte.
  for (const auto& t : jt) {
    const auto out = d / ("export-" + std::to_string(t["id"].get<int>()) + ".csv");
    const auto r = runRapid({"db", "export-trial", std::to_string(t["id"].get<int>()), "--out",
                             out.string(), "--db", db},
                            d);
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_EQ(readText(out), readText(d / "trials" / t["file"].get<std::string>())) << t["file"];
  }

  // The same files again, into another lot: nothing is stored twice.
  std::vector<std::string> again{"batch", "--lot", "L2", "--rig", kRig, "--db", db};
  for (const auto& f : good_) again.push_back(f.string());
  const auto second = runRapid(again, d);
  EXPECT_EQ(second.exit_code, 0) << second.err;
  EXPECT_NE(second.err.find("0 stored, 6 already stored"), std::string::npos) << second.err;
  EXPECT_EQ(countRows(db, "SELECT COUNT(*) FROM trials"), 7);
  EXPECT_EQ(countRows(db, "SELECT COUNT(*) FROM identifications"), 6);

  // Export: JSON through robots/motor_file.h, and a header that compiles as C99.
  const auto json_out = d / "m1.json";
  const auto ex =
      runRapid({"export", "M1", "--format", "json", "--out", json_out.string(), "--db", db}, d);
  ASSERT_EQ(ex.exit_code, 0) << ex.err;
  const auto m1 = robots::readMotorFile(json_out);
  EXPECT_NEAR(m1.k_nm_per_a.value, 0.36, 0.0036);
  ASSERT_TRUE(m1.gear_ratio);
  EXPECT_NEAR(*m1.gear_ratio, 64.0, 1e-12);  // parsed from "Maxon A-max 22 64:1"
  EXPECT_EQ(m1.provenance["trials"].size(), 3u);
  EXPECT_EQ(m1.provenance["rig_calibrations"].size(), 1u);
  // A single result by its id keeps that fit's own standard errors.
  const auto one = nlohmann::json::parse(results.out)["results"][0];
  const auto one_json = d / "one.json";
  const auto er = runRapid({"export", std::to_string(one["id"].get<int>()), "--format", "json",
                            "--out", one_json.string(), "--db", db},
                           d);
  ASSERT_EQ(er.exit_code, 0) << er.err;
  const auto single = robots::readMotorFile(one_json);
  EXPECT_NEAR(single.k_nm_per_a.value, one["k_nm_per_a"].get<double>(), 1e-15);
  ASSERT_TRUE(single.k_nm_per_a.se);
  EXPECT_NEAR(*single.k_nm_per_a.se, one["k_nm_per_a_se"].get<double>(), 1e-18);
  const auto shown = runRapid(
      {"db", "show", "--result", std::to_string(one["id"].get<int>()), "--db", db, "--json"}, d);
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_TRUE(nlohmann::json::parse(shown.out)["report"].is_object());

  const auto header = d / "lot.h";
  const auto eh = runRapid(
      {"export", "--lot", "L", "--format", "header", "--out", header.string(), "--db", db}, d);
  ASSERT_EQ(eh.exit_code, 0) << eh.err;
  writeText(
      d / "use.c",
      "#include \"lot.h\"\nint main(void) { return RAPID_MOTOR_K_NM_PER_A > 0.3 ? 0 : 1; }\n");
  EXPECT_EQ(
      std::system(("gcc -std=c99 -Wall -Wextra -Wpedantic -Werror -o " + (d / "use").string() +
                   " " + (d / "use.c").string() + " && " + (d / "use").string())
                      .c_str()),
      0);
  // The lot header says where it came from.
  EXPECT_NE(readText(header).find("lot L"), std::string::npos);
}

TEST_F(BatchCli, CrlfAndBomCopiesOfATrialAreStoredOnceAndReportedAsDuplicates) {
  const auto& d = dir_->path();
  const auto dir = d / "copies";
  std::filesystem::create_directories(dir);
  const std::string lf = readText(good_.front());
  std::string crlf;
  for (const char c : lf) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  writeText(dir / "a-lf.csv", lf);
  writeText(dir / "b-crlf.csv", crlf);
  std::string bom = "\xEF\xBB\xBF";
  bom.append(lf);
  writeText(dir / "c-bom.csv", bom);
  const std::string db = (d / "copies.db").string();
  const auto batch =
      runRapid({"batch", dir.string(), "--lot", "C", "--db", db, "--jobs", "1", "--json"}, d);
  ASSERT_EQ(batch.exit_code, 0) << batch.err;
  const auto j = nlohmann::json::parse(batch.out);
  std::map<std::string, std::string> outcome;
  for (const auto& f : j["files"]) {
    outcome[std::filesystem::path(f["file"].get<std::string>()).filename().string()] =
        f["outcome"].get<std::string>();
  }
  EXPECT_EQ(outcome["a-lf.csv"], "stored");
  EXPECT_EQ(outcome["b-crlf.csv"], "duplicate");
  EXPECT_EQ(outcome["c-bom.csv"], "duplicate");
  EXPECT_EQ(countRows(db, "SELECT COUNT(*) FROM trials"), 1);
  EXPECT_EQ(countRows(db, "SELECT COUNT(*) FROM identifications"), 1);
  EXPECT_EQ(j["summary"]["motors"][0]["trials"], 1);
  for (const char* copy : {"b-crlf.csv", "c-bom.csv"}) {
    std::string expected(copy);
    expected.append(": the same trial (samples and metadata) as stored trial 1, 'a-lf.csv'");
    EXPECT_NE(batch.err.find(expected), std::string::npos) << batch.err;
  }
}

TEST_F(BatchCli, AFolderOfManyFilesGoesOnPastTheOnesThatAreNotTrials) {
  // The 10,000-file case is a benchmark run (docs/benchmarks.md, "Big folders"); here 40 short
  // trials, a binary file and a text file named .csv among them.
  const auto& d = dir_->path();
  const auto dir = d / "many";
  std::filesystem::create_directories(dir);
  for (int i = 0; i < 40; ++i) {
    SimTrialSpec spec;
    spec.serial = std::array{"F0", "F1", "F2", "F3"}[static_cast<std::size_t>(i % 4)];
    spec.seed = static_cast<std::uint64_t>(1000 + i);
    spec.duration_s = 10.0;
    std::string name = std::to_string(100 + i);
    name.append(".csv");
    daq::writeTrialFile(dir / name, simulatedTrial(spec));
  }
  writeText(dir / "120-photo.csv", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16));
  writeText(dir / "130-notes.csv", "motor looked fine\nnothing else to say\n");
  const std::string db = (d / "many.db").string();
  const auto batch =
      runRapid({"batch", dir.string(), "--lot", "F", "--db", db, "--jobs", "2", "--json"}, d);
  EXPECT_EQ(batch.exit_code, 3) << batch.err;  // some input malformed
  const auto j = nlohmann::json::parse(batch.out);
  EXPECT_EQ(j["files"].size(), 42u);
  EXPECT_EQ(j["counts"]["malformed"], 2);
  EXPECT_EQ(j["counts"]["stored"].get<int>() + j["counts"]["not_identified"].get<int>(), 40);
  EXPECT_EQ(countRows(db, "SELECT COUNT(*) FROM trials"), 40);
  // One clear line per bad file: its path and what is wrong, with the line where it applies.
  for (const char* bad : {"120-photo.csv: ", "130-notes.csv: "}) {
    const auto at = batch.err.find(bad);
    ASSERT_NE(at, std::string::npos) << batch.err;
    const std::size_t end = batch.err.find('\n', at);
    ASSERT_NE(end, std::string::npos);
    EXPECT_GT(end - at, std::strlen(bad) + 10) << batch.err.substr(at, end - at);
  }
  // The binary file's first line is shown escaped (its 0x89 is no UTF-8), so the line stays
  // valid UTF-8.
  EXPECT_NE(batch.err.find("got \"\\x89PNG\" (line 1, column 1)"), std::string::npos) << batch.err;
}

TEST_F(BatchCli, ValidateChecksEachIdentificationOnTheMotorsOtherTrials) {
  const TempDir dir("batch-validate");
  const auto& d = dir.path();
  writeTrials(d / "trials", 2, 40);  // M1 and M2, two trials each
  // A third "M1" trial that is really motor M2: M1's models should not explain it.
  SimTrialSpec spec;
  spec.serial = "M1";
  spec.seed = 77;
  const ident::RigCalibration rig{3.37e-05, 0.00172, 2.68, 8.4671e-05, 2.4914e-05};
  const Truth& m2 = kTruth[1];
  spec.plant = plantOnRig(m2.r_ohm, 0.8 * m2.k_nm_per_a, 2.0 * m2.je_kgm2, 3.0 * m2.b_nm_s,
                          2.0 * m2.cm_nm, rig, 4);
  daq::writeTrialFile(d / "trials" / "M1-impostor.csv", simulatedTrial(spec));
  const std::string db = (d / "rapid.db").string();
  const auto batch = runRapid(
      {"batch", (d / "trials").string(), "--lot", "V", "--db", db, "--validate", "--json"}, d);
  ASSERT_EQ(batch.exit_code, 0) << batch.err;
  // M1: 3 trials, 3 x 2 validations; M2: 2 trials, 2 x 1.
  EXPECT_EQ(countRows(d / "rapid.db", "SELECT COUNT(*) FROM validations"), 8);
  const auto batch_json = nlohmann::json::parse(batch.out);
  EXPECT_EQ(batch_json["validations"]["run"], 8);
  EXPECT_EQ(batch_json["validations"]["not_possible"], 0);
  const auto summary = batch_json["summary"];
  EXPECT_EQ(summary["validated"], 5);
  std::set<std::string> poor_trials;
  for (const auto& p : summary["poor_validations"]) {
    EXPECT_EQ(p["serial"], "M1");
    EXPECT_LT(p["worst_speed_fit_pct"].get<double>(), 90.0);
    poor_trials.insert(p["trial"].get<std::string>());
  }
  // Both genuine M1 identifications fail on the impostor, and the impostor's on them; M2's pass.
  EXPECT_EQ(poor_trials.size(), 3u) << summary.dump(2);
  EXPECT_EQ(countRows(d / "rapid.db",
                      "SELECT COUNT(*) FROM validations v JOIN identifications i ON "
                      "i.id = v.identification_id JOIN trials t ON t.id = i.trial_id JOIN motors "
                      "m ON m.id = t.motor_id WHERE m.serial = 'M2' AND v.poor = 0"),
            2);
  const auto text =
      runRapid({"batch", (d / "trials").string(), "--lot", "V2", "--db", db, "--validate"}, d);
  EXPECT_NE(text.out.find("POOR M1"), std::string::npos) << text.out;
  const auto results = runRapid({"db", "results", "--db", db, "--serial", "M2", "--json"}, d);
  ASSERT_EQ(results.exit_code, 0) << results.err;
  const auto m2_results = nlohmann::json::parse(results.out)["results"];
  ASSERT_EQ(m2_results.size(), 2u);
  for (const auto& r : m2_results) {
    EXPECT_EQ(r["validations"], 1);
    EXPECT_GT(r["worst_validation_speed_fit_pct"].get<double>(), 90.0);
    EXPECT_FALSE(r["validation_poor"].get<bool>());
  }
  const auto table = runRapid({"db", "results", "--db", db, "--serial", "M1"}, d);
  EXPECT_NE(table.out.find("POOR"), std::string::npos) << table.out;
}

TEST_F(BatchCli, ExportRefusesWithoutRigAndRejectsBadArguments) {
  const auto& d = dir_->path();
  const std::string db = (d / "norig.db").string();
  std::vector<std::string> args{"batch", "--lot", "N", "--db", db, "--csv"};
  args.push_back(good_.front().string());
  const auto batch = runRapid(args, d);
  ASSERT_EQ(batch.exit_code, 0) << batch.err;
  EXPECT_NE(batch.out.find("N,M1,js_kgm2,kg*m^2,1,"), std::string::npos) << batch.out;
  const auto ex = runRapid(
      {"export", "M1", "--format", "json", "--out", (d / "x.json").string(), "--db", db}, d);
  EXPECT_EQ(ex.exit_code, 4) << ex.err;
  EXPECT_NE(ex.err.find("rig calibration"), std::string::npos) << ex.err;
  EXPECT_FALSE(std::filesystem::exists(d / "x.json"));  // nothing half-written
  EXPECT_EQ(runRapid({"export", "NOPE", "--format", "json", "--out", "x", "--db", db}, d).exit_code,
            3);
  EXPECT_EQ(runRapid({"export", "M1", "--format", "pdf", "--out", "x", "--db", db}, d).exit_code,
            2);
  EXPECT_EQ(runRapid({"batch", good_.front().string(), "--db", db}, d).exit_code, 2);  // no --lot
  EXPECT_EQ(runRapid({"db", "show", "abc", "--db", db}, d).exit_code, 2);
  EXPECT_EQ(runRapid({"db", "show", "999", "--db", db}, d).exit_code, 3);
  // Queries never create a database (a mistyped --db must not leave an empty one).
  EXPECT_EQ(runRapid({"db", "motors", "--db", (d / "typo.db").string()}, d).exit_code, 7);
  EXPECT_FALSE(std::filesystem::exists(d / "typo.db"));
  const auto help = runRapid({"batch", "--help"}, d);
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_NE(help.out.find("Exit codes"), std::string::npos);
}

}  // namespace
}  // namespace rapid::testing
