#pragma once
// The rapid store: motors, rig calibrations, trials (their exact source bytes, so a trial exports
// back to its CSV bit-exactly), identifications and lots.
//
// `Store` is the interface the commands use; `openStore(location)` picks the backend. Today there
// is one, the embedded SQLite file (store/sqlite_store.h). A multi-bench lab outgrows one SQLite
// file; the path there is a server database behind this same interface, not a shared file.
//
// Every backend guarantees: a trial, its motor, rig, identification and lot membership are
// stored together or not at all; the same trial stored again (the same bytes, or the same
// samples and metadata with other line endings or a byte-order mark: trialNormalForm) is
// detected and not duplicated, exactly: a content key only finds the candidates, and a trial is
// a duplicate only when a candidate's stored bytes, in normal form, equal the new file's;
// trialSourceBytes() returns exactly the bytes imported (checked against their XXH3-128).
// Failures are StoreError; a failure of the database itself is its subclass DatabaseError.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "daq/trial.h"
#include "daq/trial_tokens.h"
#include "ident/motor_fit.h"
#include "ident/rig.h"
#include "ident/validation.h"

namespace rapid::store {

/// A store failure that is not the database's (a database from a newer rapid, an unknown id, a
/// damaged blob).
class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The database itself failed (SQLite: an error code other than OK). what() names the database
/// and the operation.
class DatabaseError : public StoreError {
 public:
  DatabaseError(const std::string& what, bool busy) : StoreError(what), busy_(busy) {}
  /// Another writer held the lock past the busy timeout.
  [[nodiscard]] bool busy() const { return busy_; }

 private:
  bool busy_;
};

/// `$XDG_DATA_HOME/rapid/rapid.db` (an absolute XDG_DATA_HOME only, as the XDG spec says), else
/// `~/.local/share/rapid/rapid.db`. @throws StoreError when neither is set.
std::filesystem::path defaultDatabasePath();

/// SHA-256 of `bytes`, lower-case hex (OpenSSL's libcrypto: the CPU's SHA instructions where
/// it has them). Rig calibrations are keyed by it, and trials stored before schema v9 keep it.
std::string sha256Hex(std::string_view bytes);

/// XXH3-128 of `bytes` (libxxhash, seed 0), lower-case hex in its canonical (big-endian) form:
/// exactly what `xxh128sum FILE` prints (Debian package xxhash). The key of a trial's exact
/// bytes since schema v9, which exports are checked against: corruption detection, not
/// security, which is all a check of the store's own blobs needs (sqlite_store.cpp, v9).
std::string xxh128Hex(std::string_view bytes);

/// The form in which two trial files are the same trial: the bytes with a leading UTF-8
/// byte-order mark dropped, every CRLF line end read as LF (a CR ending the file too) and a
/// missing final line end added. These are exactly the differences the trial reader ignores,
/// so a CRLF or BOM copy of a file (what an editor or a Windows share makes of it) has the
/// normal form of the original. A file with none of them is its own normal form.
std::string trialNormalForm(std::string_view bytes);
/// True when trialNormalForm(bytes) == bytes (no BOM, no CR, a final LF, or empty).
bool isTrialNormalForm(std::string_view bytes);

/// How the store finds the candidates for a trial it may already hold: xxh128Hex of
/// trialNormalForm(bytes), hashed piece by piece without the copy. For a file in normal form
/// (all that rapid writes) it is xxh128Hex(bytes). Equal keys are only candidates: the store
/// compares the normal forms themselves before it calls a trial a duplicate.
std::string trialContentXxh128(std::string_view bytes);
/// The same key by SHA-256, the duplicate key of schema versions 4 to 8 (their migration
/// fills it; nothing after it reads it).
std::string trialContentSha256(std::string_view bytes);

/// A trial file's bytes made ready for the store: both keys and the compressed blob. Costly
/// (hashing and compression are most of an import's CPU), so `rapid batch` prepares them on its
/// worker threads and the one database writer only inserts.
struct PreparedTrialBytes {
  std::int64_t size = 0;       ///< of the exact bytes
  std::string xxh128;          ///< xxh128Hex of the exact bytes
  std::string content_xxh128;  ///< trialContentXxh128
  std::string codec;           ///< how `blob` is compressed (store/trial_codec.h)
  std::string blob;            ///< the exact bytes, compressed
};
/// Tokenises `bytes` with the trial reader (daq::parseTrial) and stores the tokens when they are
/// valid ("columns2"), else the bytes ("zstd"); bytes the reader refuses are stored as text.
PreparedTrialBytes prepareTrialBytes(std::string_view bytes);
/// The same into `out`, reusing its buffers: a caller that prepares one trial after another
/// allocates (and page-faults in) the blob's memory once.
void prepareTrialBytes(std::string_view bytes, PreparedTrialBytes& out);
/// The same with the tokens the caller's reader made of exactly these bytes
/// (daq::TrialFileReader::tokens()), so they are not parsed twice.
void prepareTrialBytes(std::string_view bytes, const daq::TrialTokens& tokens,
                       PreparedTrialBytes& out);

struct RigRecord {
  ident::RigCalibration calibration;
  std::string source_name;    ///< file it came from
  std::string source_bytes;   ///< exact file bytes (deduplicated by their hash)
  std::string calibrated_at;  ///< ISO 8601; the file's date if it has one, else import time
};

/// One identification of one trial, as the store keeps it.
struct IdentificationRecord {
  ident::FitReport fit;
  std::optional<ident::MotorOwnParameters> own;  ///< J_E, c_M, when a rig calibration was given
  std::string report_json;                       ///< the full report, for `rapid db show`
};

struct TrialImport {
  std::string source_name;   ///< file name (or a label when the trial came from a device)
  std::string source_bytes;  ///< the exact trial file bytes; exported back verbatim
  /// What the store reads of source_bytes parsed (daq::Trial): its metadata and its row count.
  /// Not the trial itself, so that rapid batch's workers keep theirs (docs/store.md).
  const daq::TrialMetadata* metadata = nullptr;
  std::size_t samples = 0;
  std::optional<IdentificationRecord> identification;
  std::optional<RigRecord> rig;  ///< calibration the identification used
  std::string lot;               ///< lot to add the trial to (empty: none)
  /// prepareTrialBytes(source_bytes), when the caller computed it already (then source_bytes
  /// may be left empty: the store uses only this).
  std::optional<PreparedTrialBytes> prepared;
};

/// The check of one identification on another trial of the same motor (`rapid batch --validate`).
struct ValidationRecord {
  std::int64_t identification_id = 0;
  std::optional<std::int64_t> trial_id;  ///< the validation trial, when it is stored
  std::string source_name;               ///< its file name
  ident::ValidationReport report;
};

/// A further identification of a trial already stored (`rapid identify --trial ID`).
struct IdentificationAdd {
  std::int64_t trial_id = 0;
  IdentificationRecord identification;
  std::optional<RigRecord> rig;        ///< calibration used, from a file (stored once)
  std::optional<std::int64_t> rig_id;  ///< or one already stored (`--rig-calibration ID`)
};

struct ImportResult {
  std::int64_t trial_id = 0;
  std::optional<std::int64_t> identification_id;
  /// The trial was already stored (its normal form equals a stored trial's); nothing new but
  /// lot membership (and an identification if it had none).
  bool duplicate = false;
  std::string duplicate_of;  ///< with duplicate: the source name the stored trial came with
};

struct MotorRow {
  std::int64_t id = 0;
  std::string model, serial;
  std::optional<double> gear_ratio, nominal_v;
  std::int64_t trials = 0;
};

struct TrialRow {
  std::int64_t id = 0;
  std::string source_name, xxh128, motor_model, motor_serial, kind, status, imported_at;
  /// Trials stored before schema v9 only (users may have named them by it); empty for the others.
  std::string sha256;
  std::optional<std::string> aborted_reason;
  std::int64_t samples = 0;
  double sample_rate_hz = 0.0;
  std::int64_t disc_bolts = 0, disc_nuts = 0;
  std::string metadata_json;  ///< every `# key: value` line, as a JSON array of [key, value]
};

struct ResultRow {
  std::int64_t id = 0, trial_id = 0;
  std::optional<std::int64_t> rig_id;
  std::string motor_model, motor_serial, method, software_version, created_at, trial_name;
  std::optional<double> gear_ratio, supply_nominal_v;
  ident::ParameterEstimate r_ohm, k_nm_per_a, js_kgm2, b_nm_s, cs_nm;
  std::optional<ident::ParameterEstimate> je_kgm2, cm_nm;
  double mse_v2 = 0, rmse_v = 0, mse_nm2 = 0, rmse_nm = 0, r2 = 0, condition_number = 0;
  std::int64_t n_used = 0;
  std::string report_json;  ///< the stored report (JSON); read by Store::result() only
  /// Its validations on other trials (addValidation): how many, the worst speed fit, and the
  /// reason of the first poor one (empty when none is poor).
  std::int64_t validations = 0;
  std::optional<double> worst_validation_speed_fit_pct;
  std::string poor_validation_reason;
};

struct LotRow {
  std::int64_t id = 0;
  std::string name, created_at;
  std::int64_t trials = 0, motors = 0;
};

struct RigRow {
  std::int64_t id = 0;
  std::string source_name, calibrated_at, sha256;
  ident::RigCalibration calibration;
};

/// Filters for the list queries; empty fields match everything.
struct QueryFilter {
  std::string motor_serial{};
  std::string model{};  ///< substring match
  std::string lot{};
  std::string status{};  ///< "complete" or "aborted"
  /// Results only: the newest identification of each trial (a trial re-identified with
  /// `rapid identify --trial` counts once, with its latest result).
  bool newest_per_trial = false;
};

/// What every store backend provides. Methods throw StoreError (DatabaseError for the
/// database's own failures).
class Store {
 public:
  virtual ~Store() = default;

  /// Stores a trial, its motor, rig, identification and lot membership in ONE transaction. The
  /// same trial imported again (its trialNormalForm equal to a stored trial's, the candidates
  /// found by trialContentXxh128) is not duplicated: the existing trial id is returned (and
  /// added to the lot, and identified if it was not).
  /// @throws std::invalid_argument when input.metadata is null.
  virtual ImportResult importTrial(const TrialImport& input) = 0;
  /// The id of lot `name`, created if missing.
  virtual std::int64_t ensureLot(std::string_view name) = 0;
  /// Stores a validation beside its identification; returns its id.
  /// @throws StoreError for an unknown identification id.
  virtual std::int64_t addValidation(const ValidationRecord& validation) = 0;

  [[nodiscard]] virtual std::vector<MotorRow> motors(const QueryFilter& filter) = 0;
  [[nodiscard]] virtual std::vector<TrialRow> trials(const QueryFilter& filter) = 0;
  /// The identifications that match, in id order, without their reports (report_json empty:
  /// a list is a lot's summary or table, which never reads them; result() has each one's).
  [[nodiscard]] virtual std::vector<ResultRow> results(const QueryFilter& filter) = 0;
  /// The same rows handed to `row` one at a time as the query steps, none kept: a summary of a
  /// lot of any size holds what it needs of each, not the rows.
  virtual void forEachResult(const QueryFilter& filter,
                             const std::function<void(const ResultRow&)>& row) = 0;
  [[nodiscard]] virtual std::vector<LotRow> lots(const QueryFilter& filter) = 0;
  [[nodiscard]] virtual std::optional<TrialRow> trial(std::int64_t id) = 0;
  /// One identification, with its report.
  [[nodiscard]] virtual std::optional<ResultRow> result(std::int64_t id) = 0;
  [[nodiscard]] virtual std::optional<RigRow> rig(std::int64_t id) = 0;
  /// Trial ids of a lot (empty when there is no such lot).
  [[nodiscard]] virtual std::vector<std::int64_t> lotTrialIds(std::string_view lot) = 0;
  /// Adds an identification to a stored trial (with the calibration it used) in one
  /// transaction; returns its id. @throws StoreError for an unknown trial or rig id.
  virtual std::int64_t addIdentification(const IdentificationAdd& input) = 0;
  /// Stores a rig calibration (once per distinct file: its SHA-256); returns its id.
  virtual std::int64_t importRigCalibration(const RigRecord& rig) = 0;
  /// The exact bytes the rig calibration was stored from. @throws StoreError for an unknown id.
  [[nodiscard]] virtual std::string rigSourceBytes(std::int64_t id) = 0;
  /// The id of the trial stored from bytes with this XXH3-128 (xxh128Hex), if any.
  /// @throws StoreError when two stored trials have it (different bytes with one key: name the
  /// trial by its id).
  [[nodiscard]] virtual std::optional<std::int64_t> trialIdByXxh128(std::string_view xxh128) = 0;
  /// The id of the trial stored from bytes with this SHA-256, if any: only trials stored before
  /// schema v9 have one.
  [[nodiscard]] virtual std::optional<std::int64_t> trialIdBySha256(std::string_view sha256) = 0;
  /// Fails unless the database can be written now: takes the write lock and writes inside a
  /// transaction it rolls back. Commands that run a motor call it before the motor moves.
  /// @throws DatabaseError (read-only file or directory, a lock held past the busy timeout).
  virtual void checkWritable() = 0;
  /// For a long run of imports (rapid batch): the copying of committed transactions from the
  /// write-ahead log into the database file, and its fsyncs, happen on a thread of the store's
  /// own from now on, so that an import never waits for the disk. What is durable when does
  /// not change (a committed trial is in the log either way). A backend without a log ignores
  /// it. @throws DatabaseError when the second connection cannot be opened.
  virtual void checkpointInBackground() {}
  /// The exact bytes the trial was imported from. @throws StoreError for an unknown id or bytes
  /// that no longer match their XXH3-128 key.
  [[nodiscard]] virtual std::string trialSourceBytes(std::int64_t id) = 0;
};

/// A schema migration about to read every stored trial once (v4 and v9 do: seconds per
/// thousand trials, minutes for a large database), announced before it starts so that a command
/// can say why it is slow. The store itself prints nothing.
struct MigrationNotice {
  std::filesystem::path database;
  int from_version = 0, to_version = 0;
  std::int64_t trials = 0;
};
using MigrationObserver = std::function<void(const MigrationNotice&)>;

/// Opens (creating if missing) the store at `location`. A file path, or ":memory:" for a
/// throw-away database: the SQLite backend. `on_long_migration`, if set, is called before a
/// migration that reads every trial (MigrationNotice).
std::unique_ptr<Store> openStore(const std::filesystem::path& location,
                                 const MigrationObserver& on_long_migration = {});

}  // namespace rapid::store
