// Several processes, one database: two `rapid batch` runs at once both finish with every row
// present; a `rapid batch` killed with SIGKILL mid-transaction leaves a database that passes
// PRAGMA integrity_check and holds only whole trials (each with its identification).
//
// No test hook in rapid: the tests drive the timing through SQLite's own write lock. The
// concurrency test holds the lock while both processes start, so both queue on it; the kill
// test watches for the batch holding the lock (a probe transaction that may not wait fails
// with SQLITE_BUSY exactly then) and kills it at that moment, inside an import transaction.

#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <SQLiteCpp/SQLiteCpp.h>
#include <sqlite3.h>

#include "daq/trial_file.h"
#include "store/sqlite_store.h"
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
  std::vector<std::string> args{"batch", "--lot", "K", "--db", db.string(), "--jobs", "1"};
  args.insert(args.end(), files.begin(), files.end());
  std::int64_t committed = 0;
  bool killed_inside = false;
  {
    RapidProcess p(args, dir.path(), "k");
    // Wait for two committed trials, then kill while the next one is inside its transaction.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < deadline && committed < 2) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (!std::filesystem::exists(db)) continue;
      try {
        committed = query(db, "SELECT COUNT(*) FROM identifications");
      } catch (const SQLite::Exception&) {
        continue;  // schema not created yet
      }
    }
    ASSERT_GE(committed, 2) << "the batch never committed two trials";
    SQLite::Database probe(db.string(), SQLite::OPEN_READWRITE);
    probe.setBusyTimeout(0);
    while (std::chrono::steady_clock::now() < deadline) {
      if (writerInsideTransaction(probe)) {
        p.kill9();
        killed_inside = true;
        break;
      }
      // No pause: an import transaction lasts only a millisecond or so. A probe that gets the
      // lock holds it for microseconds; a batch that meets it waits in its busy handler and
      // retries.
      std::this_thread::yield();
    }
    ASSERT_TRUE(killed_inside) << "never saw the batch inside a transaction";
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
  EXPECT_GE(trials, 2);
  EXPECT_LT(trials, 8);  // killed mid-batch, not after it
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
