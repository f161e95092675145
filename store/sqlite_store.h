#pragma once
// The embedded store: one SQLite file (the default backend of store/store.h).
//
// Schema versions (PRAGMA user_version), applied in order by migrate():
//   1  motors, rig_calibrations, trials, identifications
//   2  lots, lot_trials, and the query indices
//   3  validations
//   4  trials.source_codec (zstd for new blobs) and trials.content_sha256, the duplicate key
//      (trialContentSha256), filled for the rows already there
//   5  identifications.r_ohm and the voltage residuals nullable (torque-only fits)
//   6  trial blobs may be "columns1" (no table change)
//   7  the index trials_summary, so that the result and lot queries never read a trial's row
//   8  trial blobs may be "columns2" (no table change)
//   9  the trials keyed by XXH3-128: trials.xxh128 (exact bytes) and content_xxh128 (the
//      duplicate candidates), filled for the rows already there; sha256 nullable (old rows
//      keep it), content_sha256 dropped; one key index (why: the comment of v9 in the .cpp)
// The connection runs in WAL mode with foreign keys on and a busy timeout, so several `rapid`
// processes can write one database; each trial and its identification commit in one
// BEGIN IMMEDIATE transaction (the write lock is taken up front, so two writers queue on the
// busy timeout instead of deadlocking on a read-to-write upgrade).
//
// SQLite is used through SQLiteCpp (Debian libsqlitecpp-dev): RAII Database, Statement and
// Transaction. Its exceptions become DatabaseError at this class's boundary, so no caller
// depends on SQLite.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include "store/store.h"

namespace SQLite {
class Database;
class Statement;
}  // namespace SQLite

namespace rapid::store {

class SqliteStore final : public Store {
 public:
  static constexpr int kSchemaVersion = 9;
  /// The log a background pass waits for, 8 MiB; the commit copies the rest at four times that
  /// (docs/benchmarks.md, "fourteenth session": 10,000 short trials 7-13 % faster than a pass
  /// every 2-4 MiB at 8 or 16 KiB pages, the 1,000 long trials within the noise).
  static constexpr std::int64_t kCheckpointBytes = std::int64_t{8} << 20;

  struct Options {
    /// Migrate up to this version only (tests build older databases with it).
    int target_version = kSchemaVersion;
    int busy_timeout_ms = 30000;
    /// checkpointInBackground(): a background pass starts each time the log has grown by this
    /// many pages, and the commit that finds four times as many copies the rest itself so that
    /// the log restarts. 0 (the default): the pages of kCheckpointBytes, whatever the
    /// database's page size (1,024 of 8 KiB, 512 of 16 KiB). Tests make it small.
    int checkpoint_frames = 0;
    /// Called before a migration that reads every stored trial (store.h MigrationNotice).
    MigrationObserver on_long_migration = {};
  };

  /// Opens or creates the database (creating parent directories), sets WAL, foreign keys and
  /// the busy timeout, and migrates it. @throws StoreError for a database newer than this
  /// rapid, DatabaseError when SQLite fails.
  explicit SqliteStore(const std::filesystem::path& path);
  SqliteStore(const std::filesystem::path& path, const Options& options);
  ~SqliteStore() override;
  SqliteStore(const SqliteStore&) = delete;
  SqliteStore& operator=(const SqliteStore&) = delete;

  [[nodiscard]] int schemaVersion();
  /// Applies the migrations above the current version up to `target_version`, each in its own
  /// transaction.
  void migrate(int target_version);

  ImportResult importTrial(const TrialImport& input) override;
  std::int64_t ensureLot(std::string_view name) override;
  std::int64_t addValidation(const ValidationRecord& validation) override;
  [[nodiscard]] std::vector<MotorRow> motors(const QueryFilter& filter) override;
  [[nodiscard]] std::vector<TrialRow> trials(const QueryFilter& filter) override;
  [[nodiscard]] std::vector<ResultRow> results(const QueryFilter& filter) override;
  void forEachResult(const QueryFilter& filter,
                     const std::function<void(const ResultRow&)>& row) override;
  [[nodiscard]] std::vector<LotRow> lots(const QueryFilter& filter) override;
  [[nodiscard]] std::optional<TrialRow> trial(std::int64_t id) override;
  [[nodiscard]] std::optional<ResultRow> result(std::int64_t id) override;
  [[nodiscard]] std::optional<RigRow> rig(std::int64_t id) override;
  [[nodiscard]] std::vector<std::int64_t> lotTrialIds(std::string_view lot) override;
  [[nodiscard]] std::string trialSourceBytes(std::int64_t id) override;
  std::int64_t addIdentification(const IdentificationAdd& input) override;
  std::int64_t importRigCalibration(const RigRecord& rig) override;
  [[nodiscard]] std::string rigSourceBytes(std::int64_t id) override;
  [[nodiscard]] std::optional<std::int64_t> trialIdByXxh128(std::string_view xxh128) override;
  [[nodiscard]] std::optional<std::int64_t> trialIdBySha256(std::string_view sha256) override;
  void checkWritable() override;
  /// Moves the WAL checkpoints to a thread and connection of the store's own (see Store).
  void checkpointInBackground() override;
  /// The pages of log between two background passes (Options::checkpoint_frames, or the pages
  /// of kCheckpointBytes); 0 before checkpointInBackground().
  [[nodiscard]] int backgroundCheckpointFrames() const;

  /// The connection itself, for tests that inspect or damage the file on purpose.
  [[nodiscard]] SQLite::Database& database() { return *db_; }

 private:
  std::int64_t upsertMotor(const daq::TrialMetadata& metadata);
  std::int64_t upsertRig(const RigRecord& rig);
  std::int64_t ensureLotInTransaction(std::string_view name);
  std::int64_t insertIdentification(std::int64_t trial_id, const IdentificationRecord& rec,
                                    std::optional<std::int64_t> rig_id);
  /// A prepared statement of this connection, kept for the next call (reset it after use).
  SQLite::Statement& reused(std::string_view sql);
  struct StatementCache;
  class BackgroundCheckpointer;
  std::filesystem::path path_;
  int busy_timeout_ms_;
  MigrationObserver on_long_migration_;
  int checkpoint_frames_;
  std::unique_ptr<SQLite::Database> db_;
  std::unique_ptr<StatementCache> statements_;
  std::unique_ptr<BackgroundCheckpointer> checkpointer_;  ///< after checkpointInBackground()
  std::string last_rig_bytes_, last_rig_sha256_;          ///< upsertRig's last rig and its hash
};

}  // namespace rapid::store
