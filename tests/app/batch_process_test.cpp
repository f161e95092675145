// Several processes, one database: two `rapid batch` runs at once both finish with every row
// present; a `rapid batch` killed with SIGKILL mid-transaction leaves a database that passes
// PRAGMA integrity_check and holds only whole trials (each with its identification).
//
// Test hook: RAPID_TEST_IMPORT_DELAY_MS=N makes `rapid batch` hold each import transaction open
// N ms between the trial row and its identification, so the kill lands inside a transaction.

#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "app/sqlite_db.h"
#include "daq/trial_file.h"
#include "tests/app/batch_process_helpers.h"
#include "tests/app/batch_trials_fixture.h"

namespace rapid::testing {
namespace {

std::vector<std::string> writeSmallTrials(const std::filesystem::path& dir, int n) {
  std::filesystem::create_directories(dir);
  std::vector<std::string> files;
  for (int i = 0; i < n; ++i) {
    SimTrialSpec spec;
    spec.serial = i % 2 == 0 ? "P1" : "P2";
    spec.seed = static_cast<std::uint64_t>(100 + i);
    spec.duration_s = 12.0;
    // Appended piecewise: "t" + std::to_string(i) trips GCC 12's false -Wrestrict.
    std::string name = "t";
    name += std::to_string(100 + i);
    name += ".csv";
    const auto path = dir / name;
    daq::writeTrialFile(path, simulatedTrial(spec));
    files.push_back(path.string());
  }
  return files;
}

std::int64_t query(const std::filesystem::path& db, const std::string& sql) {
  app::sqlite::Connection c(db.string());
  c.setBusyTimeout(10000);
  return c.queryInt(sql);
}

TEST(BatchProcess, TwoConcurrentBatchesIntoOneDatabaseBothFinish) {
  TempDir dir("batch-conc");
  const auto files = writeSmallTrials(dir / "trials", 10);
  const auto db = dir / "shared.db";
  // A: files 0-5, B: files 4-9 (4 and 5 in both): the union is 10 trials.
  std::vector<std::string> a{"batch", "--lot", "C", "--db", db.string(), "--jobs", "1"};
  std::vector<std::string> b = a;
  a.insert(a.end(), files.begin(), files.begin() + 6);
  b.insert(b.end(), files.begin() + 4, files.end());
  // Each import holds its transaction 20 ms, so the two writers really contend for the lock.
  RapidProcess pa(a, dir.path(), "a", {"RAPID_TEST_IMPORT_DELAY_MS=20"});
  RapidProcess pb(b, dir.path(), "b", {"RAPID_TEST_IMPORT_DELAY_MS=20"});
  const RunResult ra = pa.wait();
  const RunResult rb = pb.wait();
  EXPECT_EQ(ra.exit_code, 0) << ra.err;
  EXPECT_EQ(rb.exit_code, 0) << rb.err;
  EXPECT_EQ(query(db, "SELECT COUNT(*) FROM trials"), 10);
  EXPECT_EQ(query(db, "SELECT COUNT(*) FROM identifications"), 10);
  EXPECT_EQ(query(db, "SELECT COUNT(*) FROM lot_trials"), 10);
  EXPECT_EQ(query(db, "SELECT COUNT(*) FROM lots"), 1);
  EXPECT_EQ(query(db, "SELECT COUNT(*) FROM motors"), 2);
}

TEST(BatchProcess, KillMinus9MidBatchLeavesOnlyWholeTrials) {
  TempDir dir("batch-kill");
  const auto files = writeSmallTrials(dir / "trials", 8);
  const auto db = dir / "killed.db";
  std::vector<std::string> args{"batch", "--lot", "K", "--db", db.string(), "--jobs", "1"};
  args.insert(args.end(), files.begin(), files.end());
  std::int64_t committed = 0;
  {
    // 300 ms inside each transaction: the process spends most of its time mid-transaction.
    RapidProcess p(args, dir.path(), "k", {"RAPID_TEST_IMPORT_DELAY_MS=300"});
    // Wait for two committed trials, then kill while the third is inside its transaction.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (!std::filesystem::exists(db)) continue;
      try {
        committed = query(db, "SELECT COUNT(*) FROM identifications");
      } catch (const app::sqlite::Error&) {
        continue;  // schema not created yet
      }
      if (committed >= 2) break;
    }
    ASSERT_GE(committed, 2) << "the batch never committed two trials";
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    p.kill9();
    EXPECT_EQ(p.wait().exit_code, -1);
  }
  app::sqlite::Connection c(db.string());
  {
    // Scoped: a stepped statement holds a read snapshot until it is finalized.
    app::sqlite::Statement check = c.prepare("PRAGMA integrity_check");
    ASSERT_TRUE(check.step());
    EXPECT_EQ(check.getText(0), "ok");
  }
  const std::int64_t trials = c.queryInt("SELECT COUNT(*) FROM trials");
  EXPECT_GE(trials, 2);
  EXPECT_LT(trials, 8);  // killed mid-batch, not after it
  // Whole trials only: every trial has its identification and its lot membership.
  EXPECT_EQ(c.queryInt("SELECT COUNT(*) FROM identifications"), trials);
  EXPECT_EQ(c.queryInt("SELECT COUNT(*) FROM trials t WHERE NOT EXISTS "
                       "(SELECT 1 FROM identifications i WHERE i.trial_id = t.id)"),
            0);
  EXPECT_EQ(c.queryInt("SELECT COUNT(*) FROM lot_trials"), trials);
  // And the database is usable: the batch resumes, skipping what it already has.
  const auto resumed = runRapid(args, dir.path());
  EXPECT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_EQ(c.queryInt("SELECT COUNT(*) FROM trials"), 8);
  EXPECT_EQ(c.queryInt("SELECT COUNT(*) FROM identifications"), 8);
}

}  // namespace
}  // namespace rapid::testing
