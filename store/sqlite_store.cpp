#include "store/sqlite_store.h"

#include <SQLiteCpp/SQLiteCpp.h>
#include <sqlite3.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <unordered_map>
#include <utility>

#include <nlohmann/json.hpp>

#include "store/trial_codec.h"
#include "store/wal_append_vfs.h"

namespace rapid::store {

namespace {

// Migration i (1-based) takes a database from user_version i-1 to i. Never edit a released
// migration: add a new one and bump SqliteStore::kSchemaVersion.
constexpr std::array<std::string_view, SqliteStore::kSchemaVersion> kMigrations{
    // v1: the core tables.
    R"sql(
CREATE TABLE motors(
  id INTEGER PRIMARY KEY,
  model TEXT NOT NULL,
  serial TEXT NOT NULL,
  gear_ratio REAL,                 -- γ: from trial metadata gear_ratio, else "N:1" in the model
  nominal_v REAL,                  -- supply_nominal_v of its first trial that states one
  created_at TEXT NOT NULL,
  UNIQUE(model, serial));
CREATE TABLE rig_calibrations(
  id INTEGER PRIMARY KEY,
  sha256 TEXT NOT NULL UNIQUE,     -- of source_bytes: the same rig file is stored once
  source_name TEXT NOT NULL,
  source_bytes BLOB NOT NULL,
  calibrated_at TEXT NOT NULL,
  jb_kgm2 REAL NOT NULL,
  alpha_nm REAL NOT NULL,
  beta_per_s2 REAL NOT NULL,
  jbolt_kgm2 REAL NOT NULL,
  jnut_kgm2 REAL NOT NULL,
  imported_at TEXT NOT NULL);
CREATE TABLE trials(
  id INTEGER PRIMARY KEY,
  motor_id INTEGER NOT NULL REFERENCES motors(id),
  sha256 TEXT NOT NULL UNIQUE,     -- of the exact source bytes: duplicate imports are refused
  source_name TEXT NOT NULL,
  source_size INTEGER NOT NULL,
  source_z BLOB NOT NULL,          -- qCompress(source bytes): exported back verbatim
  kind TEXT NOT NULL CHECK(kind IN ('sweep', 'spindown')),
  status TEXT NOT NULL CHECK(status IN ('complete', 'aborted')),
  aborted_reason TEXT,
  samples INTEGER NOT NULL,
  sample_rate_hz REAL NOT NULL,
  encoder_cpr INTEGER NOT NULL,
  disc_bolts INTEGER NOT NULL,
  disc_nuts INTEGER NOT NULL,
  supply_nominal_v REAL,
  metadata_json TEXT NOT NULL,     -- every "# key: value" line as [[key, value], ...]
  imported_at TEXT NOT NULL);
CREATE TABLE identifications(
  id INTEGER PRIMARY KEY,
  trial_id INTEGER NOT NULL REFERENCES trials(id) ON DELETE CASCADE,
  rig_id INTEGER REFERENCES rig_calibrations(id),
  method TEXT NOT NULL,
  r_ohm REAL NOT NULL, r_ohm_se REAL NOT NULL,
  k_nm_per_a REAL NOT NULL, k_nm_per_a_se REAL NOT NULL,
  js_kgm2 REAL NOT NULL, js_kgm2_se REAL NOT NULL,
  b_nm_s REAL NOT NULL, b_nm_s_se REAL NOT NULL,
  cs_nm REAL NOT NULL, cs_nm_se REAL NOT NULL,
  je_kgm2 REAL, je_kgm2_se REAL,   -- with a rig calibration only (eq. 2.9)
  cm_nm REAL, cm_nm_se REAL,       -- with a rig calibration only (eq. 2.11)
  k_was_given INTEGER NOT NULL,
  mse_v2 REAL NOT NULL, rmse_v REAL NOT NULL,
  mse_nm2 REAL NOT NULL, rmse_nm REAL NOT NULL,
  r2 REAL NOT NULL,
  condition_number REAL NOT NULL,
  n_total INTEGER NOT NULL,
  n_used INTEGER NOT NULL,
  software_version TEXT NOT NULL,
  created_at TEXT NOT NULL,
  report_json TEXT NOT NULL);
)sql",
    // v2: lots of motors and the indices the queries need.
    R"sql(
CREATE TABLE lots(
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  created_at TEXT NOT NULL);
CREATE TABLE lot_trials(
  lot_id INTEGER NOT NULL REFERENCES lots(id) ON DELETE CASCADE,
  trial_id INTEGER NOT NULL REFERENCES trials(id) ON DELETE CASCADE,
  PRIMARY KEY(lot_id, trial_id)) WITHOUT ROWID;
CREATE INDEX lot_trials_by_trial ON lot_trials(trial_id);
CREATE INDEX trials_by_motor ON trials(motor_id);
CREATE INDEX identifications_by_trial ON identifications(trial_id);
)sql",
    // v3: validations of an identification on other trials of the same motor (issue 14).
    // NULL figures: not applicable (the current and voltage of a torque-only model).
    R"sql(
CREATE TABLE validations(
  id INTEGER PRIMARY KEY,
  identification_id INTEGER NOT NULL REFERENCES identifications(id) ON DELETE CASCADE,
  trial_id INTEGER REFERENCES trials(id) ON DELETE CASCADE,  -- the validation trial, if stored
  source_name TEXT NOT NULL,
  n_samples INTEGER NOT NULL,
  speed_fit_pct REAL,              -- MATLAB compare fit of the free-run speed, %
  current_fit_pct REAL,
  estimation_speed_fit_pct REAL,   -- the same on the identification's own trial
  estimation_current_fit_pct REAL,
  voltage_rmse_v REAL,             -- one-step-ahead balance residuals on the validation trial
  torque_rmse_nm REAL,
  poor INTEGER NOT NULL CHECK(poor IN (0, 1)),
  reason TEXT NOT NULL,
  created_at TEXT NOT NULL);
CREATE INDEX validations_by_identification ON validations(identification_id);
)sql",
    // v4 (issue 15, issue 17): the codec of each trial blob (trial_codec.h; every older blob is
    // qcompress), and the key duplicates are found by, trialContentSha256 (store.h): the same
    // samples and metadata whatever the line endings or a byte-order mark. sha256 stays the
    // hash of the exact bytes, which exports are checked against. migrate() fills
    // content_sha256 for the rows already there (fillContentHashes).
    R"sql(
ALTER TABLE trials ADD COLUMN source_codec TEXT NOT NULL DEFAULT 'qcompress';
ALTER TABLE trials ADD COLUMN content_sha256 TEXT;
CREATE INDEX trials_by_content ON trials(content_sha256);
)sql",
    // v5 (issue 16): a torque-only identification (a current-controlled drive, --torque-only)
    // has no voltage balance, so r, its standard error and the voltage residuals are NULL.
    // SQLite cannot drop a NOT NULL in place: the table is rebuilt by its documented procedure
    // (new table, copy, drop, rename), which migrate() runs with foreign keys off, so that
    // dropping the old table does not cascade into validations, and checks them before commit.
    R"sql(
CREATE TABLE identifications_v5(
  id INTEGER PRIMARY KEY,
  trial_id INTEGER NOT NULL REFERENCES trials(id) ON DELETE CASCADE,
  rig_id INTEGER REFERENCES rig_calibrations(id),
  method TEXT NOT NULL,
  r_ohm REAL, r_ohm_se REAL,       -- NULL for a torque-only fit (no voltage balance)
  k_nm_per_a REAL NOT NULL, k_nm_per_a_se REAL NOT NULL,
  js_kgm2 REAL NOT NULL, js_kgm2_se REAL NOT NULL,
  b_nm_s REAL NOT NULL, b_nm_s_se REAL NOT NULL,
  cs_nm REAL NOT NULL, cs_nm_se REAL NOT NULL,
  je_kgm2 REAL, je_kgm2_se REAL,   -- with a rig calibration only (eq. 2.9)
  cm_nm REAL, cm_nm_se REAL,       -- with a rig calibration only (eq. 2.11)
  k_was_given INTEGER NOT NULL,
  mse_v2 REAL, rmse_v REAL,        -- NULL for a torque-only fit
  mse_nm2 REAL NOT NULL, rmse_nm REAL NOT NULL,
  r2 REAL NOT NULL,
  condition_number REAL NOT NULL,
  n_total INTEGER NOT NULL,
  n_used INTEGER NOT NULL,
  software_version TEXT NOT NULL,
  created_at TEXT NOT NULL,
  report_json TEXT NOT NULL);
INSERT INTO identifications_v5 SELECT * FROM identifications;
DROP TABLE identifications;
ALTER TABLE identifications_v5 RENAME TO identifications;
CREATE INDEX identifications_by_trial ON identifications(trial_id);
)sql",
    // v6 (issue 15, third pass): trial blobs may now be "columns1" (the samples as numbers,
    // trial_codec.h). No table changes; the version is bumped so that an older rapid, which
    // cannot decode those blobs, refuses the database as newer than itself instead of calling
    // its trials damaged.
    R"sql(
-- trials.source_codec gains the value 'columns1'
)sql",
    // v7 (issue 15, sixth pass): every column the result and lot queries read from trials, in
    // one index. A trial's row holds its blob (100-300 KB), and a column stored after the blob
    // (status, supply_nominal_v) is reached only by walking the blob's overflow pages: the lot
    // summary of 1,000 trials read 6,011 pages of 16 KiB for it. Read through this index, the
    // queries never touch a trial's row (docs/benchmarks.md, "sixth pass B").
    R"sql(
CREATE INDEX trials_summary ON trials(id, motor_id, status, source_name, supply_nominal_v);
)sql",
    // v8 (issue 15, seventh pass): trial blobs may now be "columns2" (trial_codec.h). No table
    // changes; the version is bumped, as for v6, so that an older rapid refuses the database as
    // newer than itself instead of calling its trials damaged.
    R"sql(
-- trials.source_codec gains the value 'columns2'
)sql",
    // v9 (issue 15, tenth session): the trials' keys are XXH3-128 (store.h xxh128Hex), not
    // SHA-256. Why a fast non-cryptographic hash is enough, and in one respect better:
    //  - content_xxh128 (trialContentXxh128, indexed by trials_by_content) only finds the
    //    candidates: importTrial calls a trial a duplicate only after a candidate's stored
    //    bytes, decompressed and in normal form, compare equal to the new file's normal form. A
    //    collision, accidental (2^-128 for a pair) or crafted, then costs one decompression and
    //    can never make the store refuse or merge a new trial, so the key is not UNIQUE, and
    //    "duplicates detected by content" is exact where a SHA-256 key alone was probabilistic.
    //  - xxh128, of the exact bytes, is what trialSourceBytes checks an export against:
    //    corruption detection (a damaged page, a swapped blob), which a 128-bit hash of XXH3's
    //    quality does as well as SHA-256; no attacker forges the store's own blobs. Not UNIQUE
    //    either (two files with one key are stored both), and not indexed: only a report spec
    //    names a trial by it (trialIdByXxh128, a scan that reads no blob). Users check an
    //    exported trial with `xxh128sum`.
    //  - SHA-256 of every trial was 11 % of rapid batch's CPU at the SHA-NI speed (1.6 GB/s);
    //    XXH3 hashes several times faster, and a commit now updates one key index where v8 had
    //    two (sha256's UNIQUE autoindex and trials_by_content): those index pages are part of
    //    the single writer's cost per trial (docs/benchmarks.md, "tenth session").
    // The rows stored before keep their sha256 (users may have named them by it; the partial
    // index trials_by_sha256 serves that lookup and holds no new row), new rows have none, so
    // the column becomes nullable, by SQLite's documented table rebuild (new table, copy, drop,
    // rename; foreign keys off, as in v5). content_sha256 is dropped: the migration gives every
    // old row its XXH3 keys (computeXxh128Keys, run before this SQL: each blob decompressed
    // once, checked against its sha256 and hashed, into temp.trial_keys), so dedup and lookups
    // work alike for old and new rows; a row whose blob no longer decodes to its sha256 keeps
    // NULL keys (damaged: trialSourceBytes reports it). The blob moves to the last column, so
    // that reading the others never walks a blob's overflow pages.
    R"sql(
CREATE TABLE trials_v9(
  id INTEGER PRIMARY KEY,
  motor_id INTEGER NOT NULL REFERENCES motors(id),
  xxh128 TEXT,                     -- XXH3-128 of the exact source bytes: exports are checked
  content_xxh128 TEXT,             -- trialContentXxh128: finds the duplicate candidates
  sha256 TEXT,                     -- SHA-256 of the exact bytes: rows stored before v9 only
  source_name TEXT NOT NULL,
  source_size INTEGER NOT NULL,
  source_codec TEXT NOT NULL,      -- how source_z is compressed (trial_codec.h)
  kind TEXT NOT NULL CHECK(kind IN ('sweep', 'spindown')),
  status TEXT NOT NULL CHECK(status IN ('complete', 'aborted')),
  aborted_reason TEXT,
  samples INTEGER NOT NULL,
  sample_rate_hz REAL NOT NULL,
  encoder_cpr INTEGER NOT NULL,
  disc_bolts INTEGER NOT NULL,
  disc_nuts INTEGER NOT NULL,
  supply_nominal_v REAL,
  metadata_json TEXT NOT NULL,     -- every "# key: value" line as [[key, value], ...]
  imported_at TEXT NOT NULL,
  source_z BLOB NOT NULL,          -- the exact source bytes, compressed: exported back verbatim
  CHECK((xxh128 IS NOT NULL AND content_xxh128 IS NOT NULL) OR sha256 IS NOT NULL));
INSERT INTO trials_v9(id, motor_id, xxh128, content_xxh128, sha256, source_name, source_size,
                      source_codec, kind, status, aborted_reason, samples, sample_rate_hz,
                      encoder_cpr, disc_bolts, disc_nuts, supply_nominal_v, metadata_json,
                      imported_at, source_z)
  SELECT t.id, t.motor_id, k.xxh128, k.content_xxh128, t.sha256, t.source_name, t.source_size,
         t.source_codec, t.kind, t.status, t.aborted_reason, t.samples, t.sample_rate_hz,
         t.encoder_cpr, t.disc_bolts, t.disc_nuts, t.supply_nominal_v, t.metadata_json,
         t.imported_at, t.source_z
  FROM trials t LEFT JOIN temp.trial_keys k ON k.id = t.id;
DROP TABLE temp.trial_keys;
DROP TABLE trials;
ALTER TABLE trials_v9 RENAME TO trials;
CREATE INDEX trials_by_motor ON trials(motor_id);
CREATE INDEX trials_by_content ON trials(content_xxh128);
CREATE INDEX trials_by_sha256 ON trials(sha256) WHERE sha256 IS NOT NULL;
CREATE INDEX trials_summary ON trials(id, motor_id, status, source_name, supply_nominal_v);
)sql",
};

/// Runs `f`, turning SQLiteCpp's exceptions into DatabaseError naming the database and the
/// operation, so that no caller of the store depends on SQLite.
template <typename F>
auto guarded(const std::filesystem::path& db, std::string_view operation, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const SQLite::Exception& e) {
    const int primary = e.getErrorCode() & 0xff;
    throw DatabaseError(db.string() + ": " + std::string(operation) + ": " + e.what() +
                            " (sqlite code " + std::to_string(e.getErrorCode()) + ")",
                        primary == SQLITE_BUSY || primary == SQLITE_LOCKED);
  }
}

/// A prepared statement; a failure names the SQL (a schema that does not match the code).
SQLite::Statement prepare(SQLite::Database& db, const std::string& sql) {
  try {
    return SQLite::Statement(db, sql);
  } catch (const SQLite::Exception& e) {
    throw SQLite::Exception(std::string(e.what()) + " in SQL: " + sql, e.getErrorCode());
  }
}

std::string nowUtc() {
  // ISO 8601 with milliseconds, as the store always wrote it: 2026-01-02T03:04:05.678Z.
  const auto now = std::chrono::system_clock::now();
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch());
  const std::time_t seconds = std::chrono::system_clock::to_time_t(now);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  std::array<char, 80> buf{};  // room for any int the format could print
  std::snprintf(buf.data(), buf.size(), "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", utc.tm_year + 1900,
                utc.tm_mon + 1, utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec,
                static_cast<int>(ms.count() % 1000));
  return buf.data();
}

std::string kindName(daq::TrialKind kind) {
  return kind == daq::TrialKind::kSpindown ? "spindown" : "sweep";
}

void bindText(SQLite::Statement& st, int index, std::string_view text) {
  st.bind(index, std::string(text));
}

template <typename T>
void bindOptional(SQLite::Statement& st, int index, const std::optional<T>& v) {
  if (v) {
    st.bind(index, *v);
  } else {
    st.bind(index);  // NULL
  }
}

std::int64_t getInt(SQLite::Statement& st, int column) {
  return st.getColumn(column).getInt64();
}
double getDouble(SQLite::Statement& st, int column) {
  return st.getColumn(column).getDouble();
}
std::string getText(SQLite::Statement& st, int column) {
  return st.getColumn(column).getString();
}
/// A figure that is NULL where it does not apply (a torque-only fit's r): NaN, as in FitReport.
double getDoubleOrNan(SQLite::Statement& st, int column) {
  const SQLite::Column c = st.getColumn(column);
  return c.isNull() ? std::numeric_limits<double>::quiet_NaN() : c.getDouble();
}
/// Binds NULL for a figure that does not apply (NaN).
void bindDoubleOrNull(SQLite::Statement& st, int index, double v) {
  if (std::isnan(v)) {
    st.bind(index);
  } else {
    st.bind(index, v);
  }
}
std::optional<double> getOptDouble(SQLite::Statement& st, int column) {
  const SQLite::Column c = st.getColumn(column);
  if (c.isNull()) return std::nullopt;
  return c.getDouble();
}
std::optional<std::int64_t> getOptInt(SQLite::Statement& st, int column) {
  const SQLite::Column c = st.getColumn(column);
  if (c.isNull()) return std::nullopt;
  return c.getInt64();
}
std::optional<std::string> getOptText(SQLite::Statement& st, int column) {
  const SQLite::Column c = st.getColumn(column);
  if (c.isNull()) return std::nullopt;
  return c.getString();
}

// The column list shared by results() and result(); resultFromRow reads it in this order. Every
// trials column it and kTrialFilter read is in the index trials_summary (schema v7), named so
// that SQLite reads it instead of the row: the planner prefers the row by its rowid and cannot
// know that the row's later columns lie behind the blob's overflow pages. The report goes
// between the two halves: result() reads it, results() a NULL (resultSelect).
constexpr std::string_view kResultColumns = R"sql(
SELECT i.id, i.trial_id, i.rig_id, m.model, m.serial, i.method, i.software_version, i.created_at,
       t.source_name, m.gear_ratio, t.supply_nominal_v,
       i.r_ohm, i.r_ohm_se, i.k_nm_per_a, i.k_nm_per_a_se, i.js_kgm2, i.js_kgm2_se,
       i.b_nm_s, i.b_nm_s_se, i.cs_nm, i.cs_nm_se, i.je_kgm2, i.je_kgm2_se, i.cm_nm, i.cm_nm_se,
       i.mse_v2, i.rmse_v, i.mse_nm2, i.rmse_nm, i.r2, i.condition_number, i.n_used,)sql";
constexpr std::string_view kResultColumnsAfterReport = R"sql(
       (SELECT COUNT(*) FROM validations v WHERE v.identification_id = i.id),
       (SELECT MIN(v.speed_fit_pct) FROM validations v WHERE v.identification_id = i.id),
       (SELECT v.reason FROM validations v WHERE v.identification_id = i.id AND v.poor = 1
        ORDER BY v.id LIMIT 1)
FROM identifications i JOIN trials t INDEXED BY trials_summary ON t.id = i.trial_id
     JOIN motors m ON m.id = t.motor_id
)sql";

/// The results' SELECT, with each one's report (`with_report`) or without: the list queries
/// leave it out, a thousand bytes a result that a lot's summary or table never reads (a batch of
/// 20,000 trials held 22 MB of them for its summary; docs/benchmarks.md, "sixteenth session").
std::string resultSelect(bool with_report) {
  return std::string(kResultColumns) + (with_report ? " i.report_json," : " NULL,") +
         std::string(kResultColumnsAfterReport);
}

ResultRow resultFromRow(SQLite::Statement& st) {
  ResultRow r;
  r.id = getInt(st, 0);
  r.trial_id = getInt(st, 1);
  r.rig_id = getOptInt(st, 2);
  r.motor_model = getText(st, 3);
  r.motor_serial = getText(st, 4);
  r.method = getText(st, 5);
  r.software_version = getText(st, 6);
  r.created_at = getText(st, 7);
  r.trial_name = getText(st, 8);
  r.gear_ratio = getOptDouble(st, 9);
  r.supply_nominal_v = getOptDouble(st, 10);
  r.r_ohm = {getDoubleOrNan(st, 11), getDoubleOrNan(st, 12)};
  r.k_nm_per_a = {getDouble(st, 13), getDouble(st, 14)};
  r.js_kgm2 = {getDouble(st, 15), getDouble(st, 16)};
  r.b_nm_s = {getDouble(st, 17), getDouble(st, 18)};
  r.cs_nm = {getDouble(st, 19), getDouble(st, 20)};
  if (!st.getColumn(21).isNull())
    r.je_kgm2 = ident::ParameterEstimate{getDouble(st, 21), getDouble(st, 22)};
  if (!st.getColumn(23).isNull())
    r.cm_nm = ident::ParameterEstimate{getDouble(st, 23), getDouble(st, 24)};
  r.mse_v2 = getDoubleOrNan(st, 25);
  r.rmse_v = getDoubleOrNan(st, 26);
  r.mse_nm2 = getDouble(st, 27);
  r.rmse_nm = getDouble(st, 28);
  r.r2 = getDouble(st, 29);
  r.condition_number = getDouble(st, 30);
  r.n_used = getInt(st, 31);
  r.report_json = getOptText(st, 32).value_or("");
  r.validations = getInt(st, 33);
  r.worst_validation_speed_fit_pct = getOptDouble(st, 34);
  r.poor_validation_reason = getOptText(st, 35).value_or("");
  return r;
}

// Shared WHERE clause: ?1 serial, ?2 model substring, ?3 lot name, ?4 status (empty = any).
constexpr std::string_view kTrialFilter = R"sql(
 (?1 = '' OR m.serial = ?1) AND (?2 = '' OR instr(m.model, ?2) > 0)
 AND (?3 = '' OR t.id IN (SELECT lt.trial_id FROM lot_trials lt JOIN lots l ON l.id = lt.lot_id
                          WHERE l.name = ?3))
 AND (?4 = '' OR t.status = ?4)
)sql";

void bindFilter(SQLite::Statement& st, const QueryFilter& f) {
  st.bind(1, f.motor_serial);
  st.bind(2, f.model);
  st.bind(3, f.lot);
  st.bind(4, f.status);
}

constexpr std::string_view kTrialSelect = R"sql(
SELECT t.id, t.source_name, t.sha256, m.model, m.serial, t.kind, t.status, t.imported_at,
       t.aborted_reason, t.samples, t.sample_rate_hz, t.disc_bolts, t.disc_nuts, t.metadata_json,
       t.xxh128
FROM trials t JOIN motors m ON m.id = t.motor_id
)sql";

TrialRow trialFromRow(SQLite::Statement& st) {
  TrialRow t;
  t.id = getInt(st, 0);
  t.source_name = getText(st, 1);
  t.sha256 = getOptText(st, 2).value_or("");  // NULL for the trials stored since v9
  t.motor_model = getText(st, 3);
  t.motor_serial = getText(st, 4);
  t.kind = getText(st, 5);
  t.status = getText(st, 6);
  t.imported_at = getText(st, 7);
  t.aborted_reason = getOptText(st, 8);
  t.samples = getInt(st, 9);
  t.sample_rate_hz = getDouble(st, 10);
  t.disc_bolts = getInt(st, 11);
  t.disc_nuts = getInt(st, 12);
  t.metadata_json = getText(st, 13);
  t.xxh128 = getOptText(st, 14).value_or("");  // NULL only where migration v9 found damage
  return t;
}

/// Schema v4's data step: the content key of every trial stored before it. Each blob is read
/// once; one whose bytes no longer decompress keeps its byte hash as key (trialSourceBytes
/// reports the damage when it is exported).
void fillContentHashes(SQLite::Database& db) {
  SQLite::Statement rows(db,
                         "SELECT id, source_codec, source_z, sha256 FROM trials "
                         "WHERE content_sha256 IS NULL");
  SQLite::Statement set(db, "UPDATE trials SET content_sha256 = ?2 WHERE id = ?1");
  while (rows.executeStep()) {
    const SQLite::Column blob = rows.getColumn(2);
    const auto bytes = decompressTrialBytes(getText(rows, 1), blob.getBlob(),
                                            static_cast<std::size_t>(blob.getBytes()));
    set.bind(1, getInt(rows, 0));
    set.bind(2, bytes ? trialContentSha256(*bytes) : getText(rows, 3));
    set.exec();
    set.reset();
  }
}

/// Schema v9's data step, before its SQL: the XXH3 keys of every trial stored before it, into
/// temp.trial_keys (which the SQL copies into the rebuilt table, then drops). Each blob is
/// decompressed once and checked against its SHA-256 before it is hashed, so that a key always
/// stands for the bytes that were imported; a blob that fails the check gets no keys (its row
/// keeps NULL ones, and trialSourceBytes reports the damage when it is exported).
/// Returns how many rows it read.
std::int64_t computeXxh128Keys(SQLite::Database& db) {
  db.exec(
      "CREATE TEMP TABLE trial_keys(id INTEGER PRIMARY KEY, xxh128 TEXT NOT NULL, "
      "content_xxh128 TEXT NOT NULL)");
  SQLite::Statement rows(db, "SELECT id, source_codec, source_z, source_size, sha256 FROM trials");
  SQLite::Statement set(db,
                        "INSERT INTO temp.trial_keys(id, xxh128, content_xxh128) "
                        "VALUES(?1, ?2, ?3)");
  std::int64_t n = 0;
  while (rows.executeStep()) {
    ++n;
    const SQLite::Column blob = rows.getColumn(2);
    const auto bytes = decompressTrialBytes(getText(rows, 1), blob.getBlob(),
                                            static_cast<std::size_t>(blob.getBytes()));
    if (!bytes || static_cast<std::int64_t>(bytes->size()) != getInt(rows, 3) ||
        sha256Hex(*bytes) != getText(rows, 4)) {
      continue;
    }
    set.bind(1, getInt(rows, 0));
    set.bind(2, xxh128Hex(*bytes));
    set.bind(3, trialContentXxh128(*bytes));
    set.exec();
    set.reset();
  }
  return n;
}

/// The bytes of the trial being imported: its source bytes, or, when the caller passed the
/// prepared form only, those decompressed from its own blob (a duplicate's rare path).
std::string newSourceBytes(const TrialImport& input, const PreparedTrialBytes& bytes) {
  if (!input.source_bytes.empty() || bytes.size == 0) return input.source_bytes;
  auto decoded = decompressTrialBytes(bytes.codec, bytes.blob.data(), bytes.blob.size());
  if (!decoded)
    throw StoreError("import " + input.source_name + ": its prepared blob does not decode");
  return std::move(*decoded);
}

/// Resets a reused statement when the scope ends, so that no cached statement holds a read
/// snapshot (or bindings) past its use.
class ResetOnExit {
 public:
  explicit ResetOnExit(SQLite::Statement& st) : st_(st) {}
  ~ResetOnExit() {
    (void)st_.tryReset();
    try {
      st_.clearBindings();  // fails only on a misuse SQLite reports; a destructor must not throw
    } catch (const SQLite::Exception&) {
    }
  }
  ResetOnExit(const ResetOnExit&) = delete;
  ResetOnExit& operator=(const ResetOnExit&) = delete;

 private:
  SQLite::Statement& st_;
};

}  // namespace

/// The import path's statements, prepared once per connection and reused (SQLite re-prepares
/// them by itself should the schema change).
struct SqliteStore::StatementCache {
  std::unordered_map<std::string, std::unique_ptr<SQLite::Statement>> by_sql;
};

SQLite::Statement& SqliteStore::reused(std::string_view sql) {
  auto& slot = statements_->by_sql[std::string(sql)];
  if (!slot) slot = std::make_unique<SQLite::Statement>(prepare(*db_, std::string(sql)));
  return *slot;
}

/// The WAL checkpoints of the writer connection `writer`, run by a thread on a second
/// connection. Without it, SQLite checkpoints inside the commit that makes the log reach 1,000
/// pages: the commit then copies 16 MB into the database file and waits for two fsyncs, 60-140 ms
/// on this VM, and rapid batch's workers, their queue full, wait with it (docs/benchmarks.md,
/// "fifth pass"). Here a commit only reports the log's length (sqlite3_wal_hook, which also turns
/// SQLite's own automatic checkpoints off) and a PASSIVE checkpoint copies the log while the
/// writer goes on appending to it. A PASSIVE checkpoint never blocks the writer, but the log
/// restarts from its beginning only if every frame in it has been copied when a transaction
/// begins, which a checkpoint racing the writer never achieves: the writer appends faster than
/// a pass copies. So once the log holds four times the pass interval, the commit copies the
/// rest itself (what was appended during the last pass), and the next transaction restarts
/// the log. (At twice the interval, the commits copied two thirds of all the pages, on the
/// writer's thread, which is the bottleneck when the trials are short.) The log's file then stays
/// at about that length, is rewritten in place rather than grown, and deleting it at the close is
/// quick; letting it grow (to 92-165 MB over a 1,000-trial lot) made the close's syncs and the
/// deletion take about 0.1 s longer (docs/benchmarks.md, "thirteenth session").
class SqliteStore::BackgroundCheckpointer {
 public:
  /// A background pass each `checkpoint_frames` pages of log; a log of four times that
  /// restarted by the commit.
  BackgroundCheckpointer(const std::filesystem::path& path, sqlite3* writer, int busy_timeout_ms,
                         int checkpoint_frames)
      : connection_(path.string(), SQLite::OPEN_READWRITE, busy_timeout_ms, walAppendVfsName()),
        writer_(writer),
        checkpoint_frames_(std::max(checkpoint_frames, 1)),
        bound_frames_(4 * checkpoint_frames_) {
    // A connection sees the log only once it has read the database; until then its checkpoints
    // do nothing (and report a log of -1 frames).
    if (connection_.execAndGet("PRAGMA journal_mode").getString() != "wal") {
      throw StoreError("cannot checkpoint '" + path.string() +
                       "' in the background: not in WAL mode");
    }
    sqlite3_wal_hook(writer_, &BackgroundCheckpointer::onCommit, this);
    thread_ = std::thread([this] { run(); });
  }
  [[nodiscard]] int passFrames() const { return checkpoint_frames_; }
  ~BackgroundCheckpointer() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
    // The writer checkpoints by itself again; closing it (the last connection) copies the rest.
    sqlite3_wal_autocheckpoint(writer_, 1000);  // SQLite's default
  }
  BackgroundCheckpointer(const BackgroundCheckpointer&) = delete;
  BackgroundCheckpointer& operator=(const BackgroundCheckpointer&) = delete;

  /// @throws DatabaseError with the reason a background checkpoint failed, if one did.
  void throwIfFailed(const std::filesystem::path& db) {
    std::lock_guard lock(mutex_);
    if (failure_) {
      throw DatabaseError(db.string() + ": background checkpoint: " + *failure_, false);
    }
  }

 private:
  static std::string describe(int rc) {
    return std::string(sqlite3_errstr(rc)) + " (sqlite code " + std::to_string(rc) + ")";
  }
  /// The wal hook: runs on the writer's thread after each commit, `frames` the log's length.
  static int onCommit(void* self, sqlite3* writer, const char* schema, int frames) {
    auto& c = *static_cast<BackgroundCheckpointer*>(self);
    std::unique_lock lock(c.mutex_);
    if (frames < c.log_frames_) c.copied_frames_ = 0;  // the log restarted from its beginning
    c.log_frames_ = frames;
    if (c.busy_ || c.failure_) return SQLITE_OK;
    if (frames >= c.bound_frames_) {
      // A long log, and no background pass running: copying the rest here (what the writer
      // appended during the last pass) lets the next transaction restart the log. SQLITE_BUSY
      // only when another process checkpoints: the next commit tries again.
      lock.unlock();
      int log = 0, copied = 0;
      const int rc =
          sqlite3_wal_checkpoint_v2(writer, schema, SQLITE_CHECKPOINT_PASSIVE, &log, &copied);
      lock.lock();
      if (rc == SQLITE_OK) c.copied_frames_ = std::max(copied, 0);
      if (rc != SQLITE_OK && rc != SQLITE_BUSY) c.failure_ = describe(rc);
    } else if (frames - c.copied_frames_ >= c.checkpoint_frames_) {
      c.busy_ = true;
      lock.unlock();
      c.wake_.notify_one();
    }
    return SQLITE_OK;
  }

  void run() {
    std::unique_lock lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return stop_ || busy_; });
      if (stop_) return;
      lock.unlock();
      int log = 0, copied = 0;
      const int rc = sqlite3_wal_checkpoint_v2(connection_.getHandle(), nullptr,
                                               SQLITE_CHECKPOINT_PASSIVE, &log, &copied);
      lock.lock();
      busy_ = false;
      if (rc == SQLITE_OK) {
        // Copied all, the log may have restarted meanwhile (a commit saw it shorter than `log`):
        // its frames are then new ones, none copied.
        copied_frames_ = log_frames_ < log ? 0 : std::max(copied, 0);
      } else if (rc != SQLITE_BUSY) {
        failure_ = describe(rc);
        return;
      }
    }
  }

  SQLite::Database connection_;
  sqlite3* writer_;
  int checkpoint_frames_, bound_frames_;
  std::mutex mutex_;
  std::condition_variable wake_;
  int log_frames_ = 0;     ///< the log's length after the writer's last commit
  int copied_frames_ = 0;  ///< frames of the log already in the database file
  bool busy_ = false;      ///< a background pass is due or running
  bool stop_ = false;
  std::optional<std::string> failure_;
  std::thread thread_;
};

void SqliteStore::checkpointInBackground() {
  if (checkpointer_ || path_ == ":memory:") return;
  guarded(path_, "background checkpoint", [&] {
    const int frames =
        checkpoint_frames_ > 0
            ? checkpoint_frames_
            : static_cast<int>(kCheckpointBytes / db_->execAndGet("PRAGMA page_size").getInt64());
    checkpointer_ =
        std::make_unique<BackgroundCheckpointer>(path_, db_->getHandle(), busy_timeout_ms_, frames);
  });
}

int SqliteStore::backgroundCheckpointFrames() const {
  return checkpointer_ ? checkpointer_->passFrames() : 0;
}

SqliteStore::SqliteStore(const std::filesystem::path& path) : SqliteStore(path, Options{}) {}

SqliteStore::SqliteStore(const std::filesystem::path& path, const Options& options)
    : path_(path),
      busy_timeout_ms_(options.busy_timeout_ms),
      on_long_migration_(options.on_long_migration),
      checkpoint_frames_(options.checkpoint_frames),
      statements_(std::make_unique<StatementCache>()) {
  guarded(path_, "open", [&] {
    if (path != ":memory:" && path.has_parent_path()) {
      std::filesystem::create_directories(path.parent_path());
    }
    // The log's frames of a transaction in one write (store/wal_append_vfs.h).
    db_ = std::make_unique<SQLite::Database>(path.string(),
                                             SQLite::OPEN_READWRITE | SQLite::OPEN_CREATE,
                                             options.busy_timeout_ms, walAppendVfsName());
    if (path != ":memory:") {
      // 8 KiB pages for a new database (a no-op on an existing one, which keeps its size).
      // Each commit rewrites some 11 table and index pages whole besides the blob's own (page
      // 1, the trials and identifications leaves, their indices, lot_trials, motors), whatever
      // the trial's size: with 16 KiB pages about 176 KB of log a trial, twice a long trial's
      // blob and nearly all of a short one's log, every byte of it written to the disk. Against
      // 16 KiB (docs/benchmarks.md, "fourteenth session"): 10,000 trials of 1,000 samples -16 %
      // wall and -23 % file, the 1,000 long trials -2.5 % wall and -1.4 % file. 4 KiB were
      // another 4 % faster on the short trials but 3 % slower on the long ones, where SQLite's
      // checkpoint copies each page with a read and a write call of its own (the log's writes
      // are gathered: store/wal_append_vfs.h). Set before WAL: a WAL database cannot change it.
      db_->exec("PRAGMA page_size=8192");
      // WAL: readers never block the writer and a crash (kill -9) mid-transaction rolls back on
      // the next open. journal_mode answers with the mode actually in effect.
      if (db_->execAndGet("PRAGMA journal_mode=WAL").getString() != "wal") {
        throw StoreError("cannot switch '" + path.string() + "' to WAL journal mode");
      }
    }
    db_->exec("PRAGMA foreign_keys=ON; PRAGMA synchronous=NORMAL;");
  });
  migrate(options.target_version);
}

SqliteStore::~SqliteStore() {
  checkpointer_.reset();  // before the writer closes, so that it closes last and checkpoints
  statements_.reset();    // every statement is finalised before its connection closes
}

int SqliteStore::schemaVersion() {
  return guarded(path_, "schema version",
                 [&] { return db_->execAndGet("PRAGMA user_version").getInt(); });
}

void SqliteStore::migrate(int target_version) {
  if (target_version < 0 || target_version > kSchemaVersion) {
    throw StoreError("schema version " + std::to_string(target_version) +
                     " requested; this rapid knows versions 0.." + std::to_string(kSchemaVersion));
  }
  guarded(path_, "migrate", [&] {
    // A migration may rebuild a table (v5, v9): with foreign keys on, dropping the old one would
    // delete the rows that refer to it. The pragma is a no-op inside a transaction, so it is
    // switched here, each migration's references are checked before its commit, and it is
    // switched back whatever happens.
    db_->exec("PRAGMA foreign_keys=OFF");
    struct ForeignKeysBackOn {
      SQLite::Database& db;
      ~ForeignKeysBackOn() {
        try {
          db.exec("PRAGMA foreign_keys=ON");
        } catch (...) {
          // Only after a failed migration whose own error is the one to report.
        }
      }
    } const back_on{*db_};
    bool rebuilt_trials = false;
    bool announced = false;
    for (;;) {
      // Re-read inside the write lock: another process may have migrated meanwhile.
      SQLite::Transaction tx(*db_, SQLite::TransactionBehavior::IMMEDIATE);
      const int current = db_->execAndGet("PRAGMA user_version").getInt();
      if (current > kSchemaVersion) {
        throw StoreError("database '" + path_.string() + "' has schema version " +
                         std::to_string(current) + ", newer than this rapid (" +
                         std::to_string(kSchemaVersion) + "); upgrade rapid");
      }
      if (current >= target_version) break;  // tx rolls back an empty transaction
      if (const bool reads_every_trial = current + 1 == 4 || current + 1 == 9;
          reads_every_trial && !announced && on_long_migration_) {
        announced = true;
        const std::int64_t trials = db_->execAndGet("SELECT COUNT(*) FROM trials").getInt64();
        if (trials > 0) on_long_migration_({path_, current, target_version, trials});
      }
      // A new database has no rows to copy (nor the space to give back).
      if (current + 1 == 9) rebuilt_trials = computeXxh128Keys(*db_) > 0;
      db_->exec(std::string(kMigrations[static_cast<std::size_t>(current)]));
      if (current + 1 == 4) fillContentHashes(*db_);
      if (SQLite::Statement check(*db_, "PRAGMA foreign_key_check"); check.executeStep()) {
        throw StoreError("migration to schema " + std::to_string(current + 1) + " of '" +
                         path_.string() + "' left a dangling reference in table " +
                         check.getColumn(0).getString() + "; nothing was changed");
      }
      db_->exec("PRAGMA user_version=" + std::to_string(current + 1));
      tx.commit();
    }
    if (rebuilt_trials) {
      // v9 copied every trial's row into a new table: the old table's pages are free but still
      // in the file, which doubled. VACUUM gives them back (one more copy of the database,
      // atomic like any transaction). Best effort: the migration is committed, and should
      // another connection hold the lock, the free pages are only reused by the next imports
      // instead of given back.
      try {
        db_->exec("VACUUM");
      } catch (const SQLite::Exception&) {
      }
    }
  });
}

std::int64_t SqliteStore::upsertMotor(const daq::TrialMetadata& metadata) {
  SQLite::Statement& st = reused(R"sql(
INSERT INTO motors(model, serial, gear_ratio, nominal_v, created_at) VALUES(?1, ?2, ?3, ?4, ?5)
ON CONFLICT(model, serial) DO UPDATE
  SET gear_ratio = COALESCE(motors.gear_ratio, excluded.gear_ratio),
      nominal_v = COALESCE(motors.nominal_v, excluded.nominal_v)
RETURNING id)sql");
  const ResetOnExit reset(st);
  bindText(st, 1, metadata.motor());
  bindText(st, 2, metadata.motorSerial());
  bindOptional(st, 3, daq::gearRatioOf(metadata));
  bindOptional(st, 4, metadata.supplyNominalV());
  st.bind(5, nowUtc());
  if (!st.executeStep()) throw StoreError("motor upsert returned no id");
  return getInt(st, 0);
}

std::int64_t SqliteStore::upsertRig(const RigRecord& rig) {
  // rapid batch passes the same rig file with every trial: its SHA-256 once, not per import
  // (libcrypto 20 perf samples of a 1,000-trial batch before, 5 after: docs/benchmarks.md,
  // "tenth session").
  if (rig.source_bytes != last_rig_bytes_ || last_rig_sha256_.empty()) {
    last_rig_sha256_ = sha256Hex(rig.source_bytes);
    last_rig_bytes_ = rig.source_bytes;
  }
  const std::string& hash = last_rig_sha256_;
  SQLite::Statement& find = reused("SELECT id FROM rig_calibrations WHERE sha256 = ?1");
  const ResetOnExit reset(find);
  find.bind(1, hash);
  if (find.executeStep()) return getInt(find, 0);
  const std::string now = nowUtc();
  SQLite::Statement st = prepare(*db_, R"sql(
INSERT INTO rig_calibrations(sha256, source_name, source_bytes, calibrated_at, jb_kgm2, alpha_nm,
                             beta_per_s2, jbolt_kgm2, jnut_kgm2, imported_at)
VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10))sql");
  const auto& c = rig.calibration;
  st.bind(1, hash);
  st.bind(2, rig.source_name);
  st.bind(3, rig.source_bytes.data(), static_cast<int>(rig.source_bytes.size()));
  st.bind(4, rig.calibrated_at.empty() ? now : rig.calibrated_at);
  st.bind(5, c.jb_kgm2);
  st.bind(6, c.alpha_nm);
  st.bind(7, c.beta_per_s2);
  st.bind(8, c.jbolt_kgm2);
  st.bind(9, c.jnut_kgm2);
  st.bind(10, now);
  st.exec();
  return db_->getLastInsertRowid();
}

std::int64_t SqliteStore::ensureLotInTransaction(std::string_view name) {
  SQLite::Statement& find = reused("SELECT id FROM lots WHERE name = ?1");
  const ResetOnExit reset_find(find);
  bindText(find, 1, name);
  if (find.executeStep()) return getInt(find, 0);
  find.reset();
  SQLite::Statement& ins =
      reused("INSERT INTO lots(name, created_at) VALUES(?1, ?2) ON CONFLICT(name) DO NOTHING");
  const ResetOnExit reset_ins(ins);
  bindText(ins, 1, name);
  ins.bind(2, nowUtc());
  ins.exec();
  if (!find.executeStep())
    throw StoreError("lot '" + std::string(name) + "' vanished after insert");
  return getInt(find, 0);
}

std::int64_t SqliteStore::ensureLot(std::string_view name) {
  return guarded(path_, "ensure lot", [&] { return ensureLotInTransaction(name); });
}

namespace {

void bindFinite(SQLite::Statement& st, int index, double v) {
  if (std::isfinite(v)) {
    st.bind(index, v);
  } else {
    st.bind(index);  // NULL
  }
}

}  // namespace

std::int64_t SqliteStore::addValidation(const ValidationRecord& validation) {
  return guarded(path_, "store validation of " + validation.source_name, [&] {
    SQLite::Transaction tx(*db_, SQLite::TransactionBehavior::IMMEDIATE);
    SQLite::Statement find = prepare(*db_, "SELECT 1 FROM identifications WHERE id = ?1");
    find.bind(1, validation.identification_id);
    if (!find.executeStep()) {
      throw StoreError("no identification " + std::to_string(validation.identification_id) +
                       " to validate");
    }
    const ident::ValidationReport& v = validation.report;
    SQLite::Statement st = prepare(*db_, R"sql(
INSERT INTO validations(identification_id, trial_id, source_name, n_samples, speed_fit_pct,
  current_fit_pct, estimation_speed_fit_pct, estimation_current_fit_pct, voltage_rmse_v,
  torque_rmse_nm, poor, reason, created_at)
VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13))sql");
    st.bind(1, validation.identification_id);
    bindOptional(st, 2, validation.trial_id);
    st.bind(3, validation.source_name);
    st.bind(4, static_cast<std::int64_t>(v.n_samples));
    bindFinite(st, 5, v.speed_fit_pct);
    bindFinite(st, 6, v.current_fit_pct);
    bindFinite(st, 7, v.estimation_speed_fit_pct);
    bindFinite(st, 8, v.estimation_current_fit_pct);
    bindFinite(st, 9, v.voltage_rmse_v);
    bindFinite(st, 10, v.torque_rmse_nm);
    st.bind(11, v.poor ? 1 : 0);
    st.bind(12, v.reason);
    st.bind(13, nowUtc());
    st.exec();
    const std::int64_t id = db_->getLastInsertRowid();
    tx.commit();
    return id;
  });
}

std::int64_t SqliteStore::insertIdentification(std::int64_t trial_id,
                                               const IdentificationRecord& rec,
                                               std::optional<std::int64_t> rig_id) {
  const ident::FitReport& f = rec.fit;
  SQLite::Statement& st = reused(R"sql(
INSERT INTO identifications(trial_id, rig_id, method, r_ohm, r_ohm_se, k_nm_per_a, k_nm_per_a_se,
  js_kgm2, js_kgm2_se, b_nm_s, b_nm_s_se, cs_nm, cs_nm_se, je_kgm2, je_kgm2_se, cm_nm, cm_nm_se,
  k_was_given, mse_v2, rmse_v, mse_nm2, rmse_nm, r2, condition_number, n_total, n_used,
  software_version, created_at, report_json)
VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20,
       ?21, ?22, ?23, ?24, ?25, ?26, ?27, ?28, ?29))sql");
  const ResetOnExit reset(st);
  st.bind(1, trial_id);
  bindOptional(st, 2, rig_id);
  st.bind(3, std::string(ident::toString(f.method)));
  bindDoubleOrNull(st, 4, f.r_ohm.value);  // NULL for a torque-only fit (schema v5)
  bindDoubleOrNull(st, 5, f.r_ohm.se);
  st.bind(6, f.k_nm_per_a.value);
  st.bind(7, f.k_nm_per_a.se);
  st.bind(8, f.js_kgm2.value);
  st.bind(9, f.js_kgm2.se);
  st.bind(10, f.b_nm_s.value);
  st.bind(11, f.b_nm_s.se);
  st.bind(12, f.cs_nm.value);
  st.bind(13, f.cs_nm.se);
  if (rec.own) {
    st.bind(14, rec.own->je_kgm2.value);
    st.bind(15, rec.own->je_kgm2.se);
    st.bind(16, rec.own->cm_nm.value);
    st.bind(17, rec.own->cm_nm.se);
  } else {
    for (int i = 14; i <= 17; ++i) st.bind(i);
  }
  st.bind(18, f.k_was_given ? 1 : 0);
  bindDoubleOrNull(st, 19, f.mse_v2);
  bindDoubleOrNull(st, 20, f.rmse_v);
  st.bind(21, f.mse_nm2);
  st.bind(22, f.rmse_nm);
  st.bind(23, f.r2);
  st.bind(24, f.condition_number);
  st.bind(25, static_cast<std::int64_t>(f.n_total));
  st.bind(26, static_cast<std::int64_t>(f.n_used));
  st.bind(27, RAPID_VERSION);
  st.bind(28, nowUtc());
  st.bind(29, rec.report_json.empty() ? std::string("{}") : rec.report_json);
  st.exec();
  return db_->getLastInsertRowid();
}

ImportResult SqliteStore::importTrial(const TrialImport& input) {
  if (input.metadata == nullptr) throw std::invalid_argument("importTrial: metadata is null");
  if (checkpointer_) checkpointer_->throwIfFailed(path_);
  return guarded(path_, "import " + input.source_name, [&] {
    const daq::TrialMetadata& md = *input.metadata;
    // Hashes and blob before the write lock, which is then held for the inserts only.
    std::optional<PreparedTrialBytes> own;
    if (!input.prepared) own = prepareTrialBytes(input.source_bytes);
    const PreparedTrialBytes& bytes = input.prepared ? *input.prepared : *own;

    SQLite::Transaction tx(*db_, SQLite::TransactionBehavior::IMMEDIATE);
    ImportResult out;
    // The key finds the candidates (none, for all but a duplicate); a candidate is the same
    // trial only when its stored bytes, decompressed, have the new file's normal form (schema
    // v9: so that no collision of keys can make a new trial pass for a stored one).
    SQLite::Statement& find = reused(
        "SELECT id, source_name, "
        "(SELECT COUNT(*) FROM identifications WHERE trial_id = trials.id), source_codec, "
        "source_z FROM trials WHERE content_xxh128 = ?1 ORDER BY id");
    const ResetOnExit reset_find(find);
    find.bind(1, bytes.content_xxh128);
    std::optional<std::string> new_normal_form;  // made when the first candidate turns up
    bool need_identification = input.identification.has_value();
    while (find.executeStep()) {
      const SQLite::Column blob = find.getColumn(4);
      const auto blob_size = static_cast<std::size_t>(blob.getBytes());
      // The same codec and the same blob decode to the same bytes (decoding is a function), so
      // they are the same trial without decoding either: the common duplicate, a file imported
      // again (`rapid batch` re-run on a lot that grew). Otherwise (a CRLF or BOM copy, a blob
      // of an older codec), the normal forms are compared.
      const bool same_blob = getText(find, 3) == bytes.codec && blob_size == bytes.blob.size() &&
                             std::memcmp(blob.getBlob(), bytes.blob.data(), blob_size) == 0;
      if (!same_blob) {
        if (!new_normal_form) new_normal_form = trialNormalForm(newSourceBytes(input, bytes));
        const auto stored = decompressTrialBytes(getText(find, 3), blob.getBlob(), blob_size);
        if (!stored || trialNormalForm(*stored) != *new_normal_form) continue;
      }
      out.trial_id = getInt(find, 0);
      out.duplicate = true;
      out.duplicate_of = getText(find, 1);
      need_identification = need_identification && getInt(find, 2) == 0;
      break;
    }
    if (!out.duplicate) {
      const std::int64_t motor_id = upsertMotor(md);
      nlohmann::json meta = nlohmann::json::array();
      for (const auto& [key, value] : md.entries()) meta.push_back({key, value});
      const auto aborted = md.aborted();
      SQLite::Statement& st = reused(R"sql(
INSERT INTO trials(motor_id, xxh128, source_name, source_size, source_z, kind, status,
                   aborted_reason, samples, sample_rate_hz, encoder_cpr, disc_bolts, disc_nuts,
                   supply_nominal_v, metadata_json, imported_at, source_codec, content_xxh128)
VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18))sql");
      const ResetOnExit reset(st);
      st.bind(1, motor_id);
      st.bind(2, bytes.xxh128);
      st.bind(3, input.source_name);
      st.bind(4, bytes.size);
      st.bindNoCopy(5, bytes.blob.data(), static_cast<int>(bytes.blob.size()));
      st.bind(6, kindName(md.trialKind()));
      st.bind(7, aborted ? "aborted" : "complete");
      bindOptional(st, 8, aborted);
      st.bind(9, static_cast<std::int64_t>(input.samples));
      st.bind(10, md.sampleRateHz());
      st.bind(11, md.encoderCpr());
      st.bind(12, md.discBolts());
      st.bind(13, md.discNuts());
      bindOptional(st, 14, md.supplyNominalV());
      st.bind(15, meta.dump());
      st.bind(16, nowUtc());
      st.bind(17, bytes.codec);
      st.bind(18, bytes.content_xxh128);
      st.exec();
      out.trial_id = db_->getLastInsertRowid();
    }

    if (need_identification) {
      std::optional<std::int64_t> rig_id;
      if (input.rig) rig_id = upsertRig(*input.rig);
      out.identification_id = insertIdentification(out.trial_id, *input.identification, rig_id);
    }

    if (!input.lot.empty()) {
      const std::int64_t lot_id = ensureLotInTransaction(input.lot);
      SQLite::Statement& st =
          reused("INSERT OR IGNORE INTO lot_trials(lot_id, trial_id) VALUES(?1, ?2)");
      const ResetOnExit reset(st);
      st.bind(1, lot_id);
      st.bind(2, out.trial_id);
      st.exec();
    }
    tx.commit();
    return out;
  });
}

std::vector<MotorRow> SqliteStore::motors(const QueryFilter& filter) {
  return guarded(path_, "list motors", [&] {
    SQLite::Statement st = prepare(*db_, std::string(R"sql(
SELECT m.id, m.model, m.serial, m.gear_ratio, m.nominal_v,
       (SELECT COUNT(*) FROM trials t WHERE t.motor_id = m.id AND )sql") +
                                             std::string(kTrialFilter) + R"sql() AS n
FROM motors m
WHERE (?1 = '' OR m.serial = ?1) AND (?2 = '' OR instr(m.model, ?2) > 0)
ORDER BY m.model, m.serial)sql");
    bindFilter(st, filter);
    std::vector<MotorRow> out;
    while (st.executeStep()) {
      MotorRow r{getInt(st, 0),       getText(st, 1),      getText(st, 2),
                 getOptDouble(st, 3), getOptDouble(st, 4), getInt(st, 5)};
      // A lot or status filter lists only the motors with matching trials.
      if ((!filter.lot.empty() || !filter.status.empty()) && r.trials == 0) continue;
      out.push_back(std::move(r));
    }
    return out;
  });
}

std::vector<TrialRow> SqliteStore::trials(const QueryFilter& filter) {
  return guarded(path_, "list trials", [&] {
    SQLite::Statement st = prepare(
        *db_, std::string(kTrialSelect) + " WHERE " + std::string(kTrialFilter) + " ORDER BY t.id");
    bindFilter(st, filter);
    std::vector<TrialRow> out;
    while (st.executeStep()) out.push_back(trialFromRow(st));
    return out;
  });
}

std::optional<TrialRow> SqliteStore::trial(std::int64_t id) {
  return guarded(path_, "read trial " + std::to_string(id), [&]() -> std::optional<TrialRow> {
    SQLite::Statement st = prepare(*db_, std::string(kTrialSelect) + " WHERE t.id = ?1");
    st.bind(1, id);
    if (!st.executeStep()) return std::nullopt;
    return trialFromRow(st);
  });
}

std::vector<ResultRow> SqliteStore::results(const QueryFilter& filter) {
  std::vector<ResultRow> out;
  forEachResult(filter, [&](const ResultRow& r) { out.push_back(r); });
  return out;
}

void SqliteStore::forEachResult(const QueryFilter& filter,
                                const std::function<void(const ResultRow&)>& row) {
  guarded(path_, "list results", [&] {
    // ?5: the newest of each trial only, found through identifications_by_trial.
    SQLite::Statement st =
        prepare(*db_, resultSelect(false) + " WHERE " + std::string(kTrialFilter) +
                          " AND (?5 = 0 OR i.id = (SELECT MAX(n.id) FROM identifications n"
                          " WHERE n.trial_id = i.trial_id)) ORDER BY i.id");
    bindFilter(st, filter);
    st.bind(5, filter.newest_per_trial ? 1 : 0);
    while (st.executeStep()) row(resultFromRow(st));
  });
}

std::optional<ResultRow> SqliteStore::result(std::int64_t id) {
  return guarded(path_, "read result " + std::to_string(id), [&]() -> std::optional<ResultRow> {
    SQLite::Statement st = prepare(*db_, resultSelect(true) + " WHERE i.id = ?1");
    st.bind(1, id);
    if (!st.executeStep()) return std::nullopt;
    return resultFromRow(st);
  });
}

std::optional<RigRow> SqliteStore::rig(std::int64_t id) {
  return guarded(path_, "read rig " + std::to_string(id), [&]() -> std::optional<RigRow> {
    SQLite::Statement st =
        prepare(*db_,
                "SELECT id, source_name, calibrated_at, sha256, jb_kgm2, alpha_nm, beta_per_s2, "
                "jbolt_kgm2, jnut_kgm2 FROM rig_calibrations WHERE id = ?1");
    st.bind(1, id);
    if (!st.executeStep()) return std::nullopt;
    RigRow r;
    r.id = getInt(st, 0);
    r.source_name = getText(st, 1);
    r.calibrated_at = getText(st, 2);
    r.sha256 = getText(st, 3);
    r.calibration = {getDouble(st, 4), getDouble(st, 5), getDouble(st, 6), getDouble(st, 7),
                     getDouble(st, 8)};
    return r;
  });
}

std::vector<LotRow> SqliteStore::lots(const QueryFilter& filter) {
  return guarded(path_, "list lots", [&] {
    SQLite::Statement st = prepare(*db_, R"sql(
SELECT l.id, l.name, l.created_at, COUNT(lt.trial_id), COUNT(DISTINCT t.motor_id)
FROM lots l LEFT JOIN lot_trials lt ON lt.lot_id = l.id
     LEFT JOIN trials t INDEXED BY trials_summary ON t.id = lt.trial_id
WHERE (?1 = '' OR l.name = ?1)
GROUP BY l.id ORDER BY l.name)sql");
    st.bind(1, filter.lot);
    std::vector<LotRow> out;
    while (st.executeStep()) {
      out.push_back({getInt(st, 0), getText(st, 1), getText(st, 2), getInt(st, 3), getInt(st, 4)});
    }
    return out;
  });
}

std::vector<std::int64_t> SqliteStore::lotTrialIds(std::string_view lot) {
  return guarded(path_, "list the trials of a lot", [&] {
    SQLite::Statement st = prepare(
        *db_,
        "SELECT lt.trial_id FROM lot_trials lt JOIN lots l ON l.id = lt.lot_id WHERE l.name = ?1 "
        "ORDER BY lt.trial_id");
    bindText(st, 1, lot);
    std::vector<std::int64_t> out;
    while (st.executeStep()) out.push_back(getInt(st, 0));
    return out;
  });
}

std::string SqliteStore::trialSourceBytes(std::int64_t id) {
  return guarded(path_, "read trial " + std::to_string(id), [&] {
    SQLite::Statement st = prepare(
        *db_,
        "SELECT source_z, source_size, xxh128, sha256, source_codec FROM trials WHERE id = ?1");
    st.bind(1, id);
    if (!st.executeStep()) throw StoreError("no trial with id " + std::to_string(id));
    const SQLite::Column blob = st.getColumn(0);
    const auto bytes = decompressTrialBytes(getText(st, 4), blob.getBlob(),
                                            static_cast<std::size_t>(blob.getBytes()));
    // Verify against the stored key: a damaged blob must not pass for the original file. Every
    // row has its XXH3-128 but one migration v9 found damaged already, which has its SHA-256.
    const auto xxh128 = getOptText(st, 2);
    const auto sha256 = getOptText(st, 3);
    const bool intact =
        bytes && static_cast<std::int64_t>(bytes->size()) == getInt(st, 1) &&
        (xxh128 ? xxh128Hex(*bytes) == *xxh128 : sha256 && sha256Hex(*bytes) == *sha256);
    if (!intact) {
      throw StoreError("trial " + std::to_string(id) + ": stored bytes do not match their " +
                       (xxh128 ? "XXH3-128" : "SHA-256") + "; the database is damaged");
    }
    return *bytes;
  });
}

std::int64_t SqliteStore::addIdentification(const IdentificationAdd& input) {
  return guarded(path_, "add an identification to trial " + std::to_string(input.trial_id), [&] {
    SQLite::Transaction tx(*db_, SQLite::TransactionBehavior::IMMEDIATE);
    SQLite::Statement find = prepare(*db_, "SELECT 1 FROM trials WHERE id = ?1");
    find.bind(1, input.trial_id);
    if (!find.executeStep()) throw StoreError("no trial with id " + std::to_string(input.trial_id));
    std::optional<std::int64_t> rig_id = input.rig_id;
    if (rig_id) {
      SQLite::Statement rig = prepare(*db_, "SELECT 1 FROM rig_calibrations WHERE id = ?1");
      rig.bind(1, *rig_id);
      if (!rig.executeStep()) {
        throw StoreError("no rig calibration with id " + std::to_string(*rig_id));
      }
    } else if (input.rig) {
      rig_id = upsertRig(*input.rig);
    }
    const std::int64_t id = insertIdentification(input.trial_id, input.identification, rig_id);
    tx.commit();
    return id;
  });
}

std::int64_t SqliteStore::importRigCalibration(const RigRecord& rig) {
  return guarded(path_, "store rig calibration " + rig.source_name, [&] {
    SQLite::Transaction tx(*db_, SQLite::TransactionBehavior::IMMEDIATE);
    const std::int64_t id = upsertRig(rig);
    tx.commit();
    return id;
  });
}

std::string SqliteStore::rigSourceBytes(std::int64_t id) {
  return guarded(path_, "read rig calibration " + std::to_string(id), [&] {
    SQLite::Statement st = prepare(*db_, "SELECT source_bytes FROM rig_calibrations WHERE id = ?1");
    st.bind(1, id);
    if (!st.executeStep()) throw StoreError("no rig calibration with id " + std::to_string(id));
    const SQLite::Column blob = st.getColumn(0);
    return std::string(static_cast<const char*>(blob.getBlob()),
                       static_cast<std::size_t>(blob.getBytes()));
  });
}

std::optional<std::int64_t> SqliteStore::trialIdByXxh128(std::string_view xxh128) {
  return guarded(path_, "find a trial by its XXH3-128", [&]() -> std::optional<std::int64_t> {
    // No index: a scan of the rows, which reads only their first pages (the blob is their last
    // column). trials_by_content would find a file in normal form, but not every other trial
    // with the same exact key, and an ambiguous name must be refused, not resolved by chance.
    std::vector<std::int64_t> ids;
    SQLite::Statement st =
        prepare(*db_, "SELECT id FROM trials NOT INDEXED WHERE xxh128 = ?1 ORDER BY id");
    bindText(st, 1, xxh128);
    while (st.executeStep()) ids.push_back(getInt(st, 0));
    if (ids.empty()) return std::nullopt;
    if (ids.size() > 1) {
      // Different bytes with one key (a crafted collision): both were stored; which one was
      // meant, only an id says.
      throw StoreError(std::to_string(ids.size()) + " trials have XXH3-128 " + std::string(xxh128) +
                       " (trial " + std::to_string(ids[0]) + " and trial " +
                       std::to_string(ids[1]) + "); name the trial by its id");
    }
    return ids[0];
  });
}

std::optional<std::int64_t> SqliteStore::trialIdBySha256(std::string_view sha256) {
  return guarded(path_, "find a trial by its SHA-256", [&]() -> std::optional<std::int64_t> {
    // trials_by_sha256: the rows stored before schema v9, the only ones with a SHA-256.
    SQLite::Statement st = prepare(*db_, "SELECT id FROM trials WHERE sha256 = ?1 ORDER BY id");
    bindText(st, 1, sha256);
    if (!st.executeStep()) return std::nullopt;
    return getInt(st, 0);
  });
}

void SqliteStore::checkWritable() {
  guarded(path_, "check that it can be written", [&] {
    // BEGIN IMMEDIATE takes the write lock; rewriting user_version with its own value dirties a
    // page, which a read-only file or directory refuses. The rollback leaves nothing behind.
    SQLite::Transaction tx(*db_, SQLite::TransactionBehavior::IMMEDIATE);
    const int version = db_->execAndGet("PRAGMA user_version").getInt();
    db_->exec("PRAGMA user_version=" + std::to_string(version));
  });
}

}  // namespace rapid::store
