// Several processes, one database: two `rapid batch` runs at once both finish with every row
// present; a `rapid batch` killed with SIGKILL mid-transaction leaves a database that passes
// PRAGMA integrity_check and holds only whole trials (each with its identification).
//
// No test hook in rapid. The concurrency test drives the timing through SQLite's own write
// lock: it holds the lock while both processes start, so both queue on it. The kill test
// preloads tests/app/shim/sqlite_stall.cpp, which freezes the batch right after the last
// INSERT of its third import transaction (before COMMIT) and drops a marker file; the test
// confirms the batch holds the write lock and kills it there. Deterministic on any machine
// speed (an earlier version polled for the lock and missed millisecond-long transactions on a
// loaded CI machine).

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include <SQLiteCpp/SQLiteCpp.h>
#include <sqlite3.h>

#include "daq/trial_file.h"
#include "store/sqlite_store.h"
#include "tests/app/batch_process_helpers.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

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

SQLite::Database openDb(const std::filesystem::path& db) {
  SQLite::Database c(db.string(), SQLite::OPEN_READWRITE);
  c.setBusyTimeout(10000);
  return c;
}

std::int64_t queryInt(SQLite::Database& c, const std::string& sql) {
  return c.execAndGet(sql).getInt64();
}

std::int64_t query(const std::filesystem::path& db, const std::string& sql) {
  SQLite::Database c = openDb(db);
  return queryInt(c, sql);
}

/// True while another connection holds the database's write lock, i.e. is inside a write
/// transaction: a BEGIN IMMEDIATE that may not wait fails with SQLITE_BUSY then.
bool writerInsideTransaction(SQLite::Database& probe) {
  try {
    probe.exec("BEGIN IMMEDIATE");
  } catch (const SQLite::Exception& e) {
    if (e.getErrorCode() == SQLITE_BUSY) return true;
    throw;
  }
  probe.exec("ROLLBACK");
  return false;
}

TEST(BatchProcess, TwoConcurrentBatchesIntoOneDatabaseBothFinish) {
  TempDir dir("batch-conc");
  const auto files = writeSmallTrials(dir / "trials", 10);
  const auto db = dir / "shared.db";
  { store::SqliteStore created(db); }  // the schema exists before either process starts
  // A: files 0-5, B: files 4-9 (4 and 5 in both): the union is 10 trials.
  std::vector<std::string> a{"batch", "--lot", "C", "--db", db.string(), "--jobs", "1"};
  std::vector<std::string> b = a;
  a.insert(a.end(), files.begin(), files.begin() + 6);
  b.insert(b.end(), files.begin() + 4, files.end());
  RunResult ra, rb;
  {
    // Both writers start while the test holds the write lock, so both wait on it (busy timeout)
    // and then contend for it trial by trial.
    SQLite::Database holder(db.string(), SQLite::OPEN_READWRITE);
    holder.exec("BEGIN IMMEDIATE");
    RapidProcess pa(a, dir.path(), "a");
    RapidProcess pb(b, dir.path(), "b");
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    holder.exec("ROLLBACK");
    ra = pa.wait();
    rb = pb.wait();
  }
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
  const auto marker = dir / "inside-transaction";
  std::vector<std::string> args{"batch", "--lot", "K", "--db", db.string(), "--jobs", "1"};
  args.insert(args.end(), files.begin(), files.end());
  const char* asan = std::getenv("ASAN_OPTIONS");
  // The shim is preloaded ahead of the ASan runtime of a sanitized rapid.
  const std::string asan_options = std::string("ASAN_OPTIONS=") +
                                   (asan != nullptr ? std::string(asan) + ":" : "") +
                                   "verify_asan_link_order=0";
  const std::vector<std::string> stall_env{
      std::string("LD_PRELOAD=") + RAPID_SQLITE_STALL_SHIM, asan_options,
      "RAPID_STALL_SQL_PREFIX=INSERT OR IGNORE INTO lot_trials",  // the last write before COMMIT
      "RAPID_STALL_AT=3", "RAPID_STALL_MARKER=" + marker.string()};
  {
    RapidProcess p(args, dir.path(), "k", stall_env);
    // A guard against a batch that never gets there (it would fail below), not a timing bound.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
    while (!std::filesystem::exists(marker) && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    ASSERT_TRUE(std::filesystem::exists(marker))
        << "the batch never reached its third import transaction: " << readText(dir / "k.err");
    SQLite::Database probe(db.string(), SQLite::OPEN_READWRITE);
    probe.setBusyTimeout(0);
    ASSERT_TRUE(writerInsideTransaction(probe)) << "the frozen batch does not hold the write lock";
    EXPECT_EQ(query(db, "SELECT COUNT(*) FROM identifications"), 2);  // its own rows unseen
    p.kill9();
    EXPECT_EQ(p.wait().exit_code, -1);
  }
  SQLite::Database c = openDb(db);
  {
    // Scoped: a stepped statement holds a read snapshot until it is finalized.
    SQLite::Statement check(c, "PRAGMA integrity_check");
    ASSERT_TRUE(check.executeStep());
    EXPECT_EQ(check.getColumn(0).getString(), "ok");
  }
  const std::int64_t trials = queryInt(c, "SELECT COUNT(*) FROM trials");
  EXPECT_EQ(trials, 2);  // the third import, killed before its COMMIT, left nothing
  // Whole trials only: every trial has its identification and its lot membership.
  EXPECT_EQ(queryInt(c, "SELECT COUNT(*) FROM identifications"), trials);
  EXPECT_EQ(queryInt(c,
                     "SELECT COUNT(*) FROM trials t WHERE NOT EXISTS "
                     "(SELECT 1 FROM identifications i WHERE i.trial_id = t.id)"),
            0);
  EXPECT_EQ(queryInt(c, "SELECT COUNT(*) FROM lot_trials"), trials);
  // And the database is usable: the batch resumes, skipping what it already has.
  const auto resumed = runRapid(args, dir.path());
  EXPECT_EQ(resumed.exit_code, 0) << resumed.err;
  EXPECT_EQ(queryInt(c, "SELECT COUNT(*) FROM trials"), 8);
  EXPECT_EQ(queryInt(c, "SELECT COUNT(*) FROM identifications"), 8);
}

}  // namespace
}  // namespace rapid::testing
