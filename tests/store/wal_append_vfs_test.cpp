// The VFS that gathers a transaction's WAL frames into few writes (store/wal_append_vfs.h):
// what a connection through it leaves in the files must be what SQLite's own VFS leaves, at
// every moment another reader or a crash can see them.

#include "store/wal_append_vfs.h"

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <sys/resource.h>

#include <csignal>
#include <cstdint>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "base/file.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace rapid::store {
namespace {

using rapid::testing::TempDir;

class Connection {
 public:
  Connection(const std::filesystem::path& path, const char* vfs) {
    const int rc =
        sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, vfs);
    if (rc != SQLITE_OK) throw std::runtime_error(sqlite3_errstr(rc));
  }
  ~Connection() { sqlite3_close(db_); }
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  /// The result code of `sql`.
  int exec(const std::string& sql) {
    return sqlite3_exec(db_, sql.c_str(), nullptr, nullptr, nullptr);
  }
  void insert(std::int64_t id, const std::vector<unsigned char>& blob) {
    sqlite3_stmt* st = nullptr;
    ASSERT_EQ(
        sqlite3_prepare_v2(db_, "INSERT OR REPLACE INTO t(id, b) VALUES(?1, ?2)", -1, &st, nullptr),
        SQLITE_OK);
    sqlite3_bind_int64(st, 1, id);
    sqlite3_bind_blob(st, 2, blob.data(), static_cast<int>(blob.size()), SQLITE_STATIC);
    last_rc_ = sqlite3_step(st);
    sqlite3_finalize(st);
  }
  [[nodiscard]] int lastRc() const { return last_rc_; }
  /// A passive checkpoint's result code.
  int checkpoint() {
    return sqlite3_wal_checkpoint_v2(db_, nullptr, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  }
  std::vector<unsigned char> blob(std::int64_t id) {
    sqlite3_stmt* st = nullptr;
    std::vector<unsigned char> out;
    if (sqlite3_prepare_v2(db_, "SELECT b FROM t WHERE id = ?1", -1, &st, nullptr) != SQLITE_OK) {
      return out;
    }
    sqlite3_bind_int64(st, 1, id);
    if (sqlite3_step(st) == SQLITE_ROW) {
      const auto* p = static_cast<const unsigned char*>(sqlite3_column_blob(st, 0));
      out.assign(p, p + sqlite3_column_bytes(st, 0));
    }
    sqlite3_finalize(st);
    return out;
  }
  std::string text(const std::string& sql) {
    sqlite3_stmt* st = nullptr;
    std::string out;
    if (sqlite3_prepare_v2(db_, sql.c_str(), -1, &st, nullptr) != SQLITE_OK) return "(error)";
    if (sqlite3_step(st) == SQLITE_ROW) {
      const unsigned char* t = sqlite3_column_text(st, 0);
      out = t != nullptr ? reinterpret_cast<const char*>(t) : "";
    }
    sqlite3_finalize(st);
    return out;
  }

 private:
  sqlite3* db_ = nullptr;
  int last_rc_ = SQLITE_OK;
};

std::vector<unsigned char> randomBlob(std::size_t bytes, std::uint32_t seed) {
  std::mt19937 random(seed);
  std::vector<unsigned char> b(bytes);
  for (auto& c : b) c = static_cast<unsigned char>(random());
  return b;
}

/// A database with 16 KiB pages in WAL mode that never checkpoints by itself, so that every
/// committed transaction stays in the log, where only the VFS put it.
void makeLoggedTable(Connection& c) {
  ASSERT_EQ(c.exec("PRAGMA page_size=16384"), SQLITE_OK);
  ASSERT_EQ(c.text("PRAGMA journal_mode=WAL"), "wal");
  ASSERT_EQ(c.exec("PRAGMA wal_autocheckpoint=0; PRAGMA synchronous=NORMAL;"), SQLITE_OK);
  ASSERT_EQ(c.exec("CREATE TABLE t(id INTEGER PRIMARY KEY, b BLOB NOT NULL)"), SQLITE_OK);
}

/// The database and its log copied as a crash would leave them (no wal-index: whoever opens the
/// copy rebuilds it from the log's frames and checksums, as after a power cut), while `live`
/// still has it open.
std::filesystem::path crashImage(const std::filesystem::path& live, const TempDir& dir) {
  const auto image = dir / "image.db";
  std::filesystem::copy_file(live, image);
  std::filesystem::copy_file(live.string() + "-wal", image.string() + "-wal");
  return image;
}

/// The file-size limit of the process set to `bytes` (SIGXFSZ ignored, so that a write past it
/// fails with EFBIG) until destroyed.
class FileSizeLimit {
 public:
  explicit FileSizeLimit(std::uintmax_t bytes) {
    const bool got = ::getrlimit(RLIMIT_FSIZE, &old_) == 0;
    handler_ = std::signal(SIGXFSZ, SIG_IGN);
    rlimit small = old_;
    small.rlim_cur = static_cast<rlim_t>(bytes);
    ok_ = got && ::setrlimit(RLIMIT_FSIZE, &small) == 0;
  }
  ~FileSizeLimit() {
    ::setrlimit(RLIMIT_FSIZE, &old_);
    std::signal(SIGXFSZ, handler_);
  }
  FileSizeLimit(const FileSizeLimit&) = delete;
  FileSizeLimit& operator=(const FileSizeLimit&) = delete;
  /// Whether the limit was read and set.
  [[nodiscard]] bool ok() const { return ok_; }

 private:
  rlimit old_{};
  void (*handler_)(int) = nullptr;
  bool ok_ = false;
};

TEST(WalAppendVfs, ACommitIsAFewSystemWritesAndACrashImageHoldsEveryCommittedRow) {
  TempDir dir("wal-vfs");
  const auto path = dir / "db.sqlite";
  Connection c(path, walAppendVfsName());
  makeLoggedTable(c);
  const WalAppendCounts before = walAppendCounts();
  std::vector<std::vector<unsigned char>> blobs;
  for (std::uint32_t i = 0; i < 20; ++i) {
    blobs.push_back(randomBlob(60'000 + 7'919 * i, i));  // 4-14 pages of overflow each
    c.insert(i, blobs.back());
    ASSERT_EQ(c.lastRc(), SQLITE_DONE) << i;
  }
  const WalAppendCounts after = walAppendCounts();
  const auto requested = after.requested_writes - before.requested_writes;
  const auto written = after.system_writes - before.system_writes;
  // Two writes a frame asked for (header, page), at most seven frames a system write.
  EXPECT_GE(requested, 20U * 2U * 5U);
  EXPECT_LE(written * 5, requested) << written << " system writes for " << requested;

  const auto image = crashImage(path, dir);
  Connection recovered(image, nullptr);  // SQLite's own VFS
  EXPECT_EQ(recovered.text("PRAGMA integrity_check"), "ok");
  EXPECT_EQ(recovered.text("SELECT COUNT(*) FROM t"), "20");
  for (std::uint32_t i = 0; i < 20; ++i) EXPECT_EQ(recovered.blob(i), blobs[i]) << i;
}

TEST(WalAppendVfs, FramesSpilledAndRewrittenInOneTransactionAreInTheLogBeforeItCommits) {
  // A page cache of a few pages makes SQLite write frames before the commit (a spill) and then
  // rewrite some of them in place and recompute the log's checksums from there: writes that
  // are not appends, which the VFS must pass on before the commit is visible.
  TempDir dir("wal-vfs");
  const auto path = dir / "db.sqlite";
  Connection c(path, walAppendVfsName());
  makeLoggedTable(c);
  ASSERT_EQ(c.exec("PRAGMA cache_size=4"), SQLITE_OK);
  std::vector<std::vector<unsigned char>> blobs(12);
  ASSERT_EQ(c.exec("BEGIN"), SQLITE_OK);
  for (std::uint32_t round = 0; round < 3; ++round) {
    for (std::uint32_t i = 0; i < blobs.size(); ++i) {
      blobs[i] = randomBlob(40'000 + 1'000 * i, 100 * round + i);
      c.insert(i, blobs[i]);  // rounds 1 and 2 rewrite what round 0 spilled
      ASSERT_EQ(c.lastRc(), SQLITE_DONE);
    }
  }
  ASSERT_EQ(c.exec("COMMIT"), SQLITE_OK);
  // At once: the commit's last write is SQLite rewriting checksums, and nothing after it may be
  // what passes it on.
  const auto image = crashImage(path, dir);
  {
    Connection recovered(image, nullptr);
    EXPECT_EQ(recovered.text("PRAGMA integrity_check"), "ok");
    EXPECT_EQ(recovered.text("SELECT COUNT(*) FROM t"), "12");
    for (std::uint32_t i = 0; i < blobs.size(); ++i) EXPECT_EQ(recovered.blob(i), blobs[i]) << i;
  }
  // The live connection reads the same through the VFS, and goes on.
  for (std::uint32_t i = 0; i < blobs.size(); ++i) EXPECT_EQ(c.blob(i), blobs[i]) << i;
  ASSERT_EQ(c.exec("INSERT INTO t(id, b) VALUES(100, x'0102')"), SQLITE_OK);
  EXPECT_EQ(c.text("SELECT COUNT(*) FROM t"), "13");
}

TEST(WalAppendVfs, AWriteThatFailsFailsItsTransactionAndNoCommittedOne) {
  TempDir dir("wal-vfs");
  const auto path = dir / "db.sqlite";
  Connection c(path, walAppendVfsName());
  makeLoggedTable(c);
  const auto kept = randomBlob(50'000, 1);
  c.insert(1, kept);
  ASSERT_EQ(c.lastRc(), SQLITE_DONE);
  // A file-size limit just past the log as it is: the next transaction's buffered frames cannot
  // all be written.
  const auto log_bytes = std::filesystem::file_size(path.string() + "-wal");
  int failed_rc = SQLITE_OK;
  {
    const FileSizeLimit limit(log_bytes + 40'000);
    ASSERT_TRUE(limit.ok());
    c.insert(2, randomBlob(200'000, 2));
    failed_rc = c.lastRc();
  }
  EXPECT_TRUE(failed_rc == SQLITE_FULL || (failed_rc & 0xFF) == SQLITE_IOERR) << failed_rc;

  // The failed transaction is gone, the committed one stays, and the connection goes on.
  EXPECT_EQ(c.text("SELECT COUNT(*) FROM t"), "1");
  const auto next = randomBlob(30'000, 3);
  c.insert(3, next);
  ASSERT_EQ(c.lastRc(), SQLITE_DONE);
  const auto image = crashImage(path, dir);
  Connection recovered(image, nullptr);
  EXPECT_EQ(recovered.text("PRAGMA integrity_check"), "ok");
  EXPECT_EQ(recovered.text("SELECT group_concat(id) FROM t"), "1,3");
  EXPECT_EQ(recovered.blob(1), kept);
  EXPECT_EQ(recovered.blob(3), next);
}

/// The same lot-like history on `c`: blobs appended, a checkpoint, some replaced (their pages
/// reused: copies that are not appends), more appended, then a checkpoint again.
void writeHistory(Connection& c) {
  makeLoggedTable(c);
  for (std::uint32_t i = 0; i < 30; ++i) {
    c.insert(i, randomBlob(50'000 + 6'007 * i, i));
    ASSERT_EQ(c.lastRc(), SQLITE_DONE) << i;
  }
  ASSERT_EQ(c.checkpoint(), SQLITE_OK);
  for (std::uint32_t i = 0; i < 40; ++i) {
    const std::uint32_t id = i % 4 == 0 ? i / 4 : 30 + i;  // every fourth replaces an old row
    c.insert(id, randomBlob(30'000 + 5'003 * i, 1'000 + i));
    ASSERT_EQ(c.lastRc(), SQLITE_DONE) << i;
  }
  ASSERT_EQ(c.checkpoint(), SQLITE_OK);
}

TEST(WalAppendVfs, ACheckpointCopiesInAFewCallsAndLeavesTheFileSQLitesOwnVfsLeaves) {
  TempDir dir("wal-vfs");
  const auto ours = dir / "ours.db";
  const auto theirs = dir / "theirs.db";
  WalAppendCounts before{}, after{};
  {
    Connection c(ours, walAppendVfsName());
    before = walAppendCounts();
    writeHistory(c);
    after = walAppendCounts();
  }
  {
    Connection c(theirs, nullptr);  // SQLite's own VFS, the same statements
    writeHistory(c);
  }
  // Both closed, so both fully checkpointed: the same bytes, page for page.
  const std::string a = base::readFile(ours), b = base::readFile(theirs);
  ASSERT_GT(a.size(), 3'000'000U);
  EXPECT_TRUE(a == b) << a.size() << " / " << b.size() << " bytes";
  // A page a call asked for (8 KiB reads of the log, 16 KiB writes of the database), at most
  // seven a call passed on; the appended pages are most of them.
  const auto reads = after.copy_reads - before.copy_reads;
  const auto system_reads = after.copy_system_reads - before.copy_system_reads;
  const auto writes = after.copy_writes - before.copy_writes;
  const auto system_writes = after.copy_system_writes - before.copy_system_writes;
  EXPECT_GE(reads, 150U);
  EXPECT_GE(writes, 150U);
  EXPECT_LE(system_reads * 3, reads) << system_reads << " reads passed on for " << reads;
  EXPECT_LE(system_writes * 3, writes) << system_writes << " writes passed on for " << writes;
}

TEST(WalAppendVfs, APassAfterTheLogRestartedReadsTheNewFramesNotWhatWasReadAhead) {
  // A pass reads each page's latest frame in page order, page 1 first, and a commit writes its
  // pages in page order, page 1 first. The first pass copies a short log (the table, then a
  // row with overflow) and ends holding that row's commit read ahead, from its page 1 on. The
  // log then restarts from its beginning: two rows that change only the table's page (one
  // frame each), then one with overflow, whose page 1 falls inside what the first pass read
  // ahead. The second pass reads that page first, and must read it, and the rest, from the
  // file (checked: without the pass number the database ends with one row of the four).
  TempDir dir("wal-vfs");
  const auto path = dir / "db.sqlite";
  std::vector<std::vector<unsigned char>> blobs;
  {
    Connection c(path, walAppendVfsName());
    makeLoggedTable(c);
    blobs.push_back(randomBlob(20'000, 1));
    c.insert(0, blobs.back());
    ASSERT_EQ(c.lastRc(), SQLITE_DONE);
    ASSERT_EQ(c.checkpoint(), SQLITE_OK);
    const auto first_log = std::filesystem::file_size(path.string() + "-wal");
    for (const std::size_t bytes : {std::size_t{10}, std::size_t{12}, std::size_t{30'000}}) {
      blobs.push_back(randomBlob(bytes, static_cast<std::uint32_t>(10 + blobs.size())));
      c.insert(static_cast<std::int64_t>(blobs.size()) - 1, blobs.back());  // restarts the log
      ASSERT_EQ(c.lastRc(), SQLITE_DONE);
    }
    // The restarted log reuses the first one's offsets (its last frames past them).
    ASSERT_LE(std::filesystem::file_size(path.string() + "-wal"), first_log + 2 * (16'384 + 24));
    ASSERT_EQ(c.exec("PRAGMA wal_checkpoint(TRUNCATE)"), SQLITE_OK);
    ASSERT_EQ(std::filesystem::file_size(path.string() + "-wal"), 0U);  // all in the database
  }
  Connection check(path, nullptr);
  EXPECT_EQ(check.text("PRAGMA integrity_check"), "ok");
  EXPECT_EQ(check.text("SELECT COUNT(*) FROM t"), "4");
  for (std::uint32_t i = 0; i < blobs.size(); ++i) EXPECT_EQ(check.blob(i), blobs[i]) << i;
}

/// A copy pass that cannot write every page, with the limit `room` bytes past the database's
/// size as it is, or, with `room` 0, one byte short of its size after the pass (only the last
/// page fails, which goes out with the file's last write): the checkpoint fails, nothing of it
/// counts as copied, and the next one copies every row.
void checkFailedCopy(std::uintmax_t room) {
  TempDir dir("wal-vfs");
  const auto path = dir / "db.sqlite";
  Connection c(path, walAppendVfsName());
  makeLoggedTable(c);
  std::vector<std::vector<unsigned char>> blobs;
  for (std::uint32_t i = 0; i < 12; ++i) {
    blobs.push_back(randomBlob(70'000 + 4'001 * i, 50 + i));
    c.insert(i, blobs.back());
    ASSERT_EQ(c.lastRc(), SQLITE_DONE);
  }
  const auto limit_bytes = room > 0 ? std::filesystem::file_size(path) + room
                                    : std::stoull(c.text("PRAGMA page_count")) * 16'384 - 1;
  int failed_rc = SQLITE_OK;
  {
    const FileSizeLimit limit(limit_bytes);
    ASSERT_TRUE(limit.ok());
    failed_rc = c.checkpoint();
  }
  EXPECT_TRUE(failed_rc == SQLITE_FULL || (failed_rc & 0xFF) == SQLITE_IOERR) << failed_rc;
  ASSERT_EQ(c.checkpoint(), SQLITE_OK);
  ASSERT_EQ(c.exec("PRAGMA wal_checkpoint(TRUNCATE)"), SQLITE_OK);
  Connection check(path, nullptr);
  EXPECT_EQ(check.text("PRAGMA integrity_check"), "ok");
  for (std::uint32_t i = 0; i < blobs.size(); ++i) EXPECT_EQ(check.blob(i), blobs[i]) << i;
}

TEST(WalAppendVfs, ACopyThatCannotBeWrittenFailsItsCheckpointAndTheNextCopiesEverything) {
  {
    SCOPED_TRACE("room for a few pages");
    checkFailedCopy(200'000);
  }
  {
    SCOPED_TRACE("room for all but the last page");
    checkFailedCopy(0);
  }
}

TEST(WalAppendVfsDeathTest, APartialPassWhoseLastPagesCannotBeWrittenStopsTheProcess) {
  // A reader still on an older snapshot makes the pass copy only the frames before it, so the
  // pass ends below the file's end and its last pages go out at SQLITE_FCNTL_CKPT_DONE, whose
  // result SQLite ignores. The limit lets every page but the last of those be written.
  TempDir dir("wal-vfs");
  const auto path = dir / "db.sqlite";
  EXPECT_DEATH(
      {
        Connection c(path, walAppendVfsName());
        makeLoggedTable(c);
        for (std::uint32_t i = 0; i < 6; ++i) c.insert(i, randomBlob(60'000, 70 + i));
        Connection reader(path, walAppendVfsName());
        if (reader.exec("BEGIN") != SQLITE_OK) std::abort();
        const auto pages = std::stoull(reader.text("PRAGMA page_count"));  // holds the snapshot
        for (std::uint32_t i = 6; i < 12; ++i) c.insert(i, randomBlob(60'000, 70 + i));
        const FileSizeLimit limit(pages * 16'384 - 1);
        std::fprintf(stderr, "checkpoint: %d\n", c.checkpoint());  // not reached
      },
      "cannot write the database file in a checkpoint");
  // The database and its log as before the pass: every committed row is there.
  Connection check(path, nullptr);
  EXPECT_EQ(check.text("PRAGMA integrity_check"), "ok");
  EXPECT_EQ(check.text("SELECT COUNT(*) FROM t"), "12");
}

}  // namespace
}  // namespace rapid::store
