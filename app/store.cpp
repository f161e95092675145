#include "app/store.h"

#include <QByteArray>
#include <QCryptographicHash>
#include <QDateTime>

#include <array>
#include <cmath>
#include <cstdlib>
#include <regex>
#include <stdexcept>
#include <string>

#include <nlohmann/json.hpp>

namespace rapid::app {

namespace {

// Migration i (1-based) takes a database from user_version i-1 to i. Never edit a released
// migration: add a new one and bump Store::kSchemaVersion.
constexpr std::array<std::string_view, Store::kSchemaVersion> kMigrations{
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
};

constexpr int kCompressionLevel = 1;

std::string nowUtc() {
  return QDateTime::currentDateTimeUtc().toString(Qt::ISODateWithMs).toStdString();
}

std::string kindName(daq::TrialKind kind) {
  return kind == daq::TrialKind::kSpindown ? "spindown" : "sweep";
}

// The column list shared by results() and result(); resultFromRow reads it in this order.
constexpr std::string_view kResultSelect = R"sql(
SELECT i.id, i.trial_id, i.rig_id, m.model, m.serial, i.method, i.software_version, i.created_at,
       t.source_name, m.gear_ratio, t.supply_nominal_v,
       i.r_ohm, i.r_ohm_se, i.k_nm_per_a, i.k_nm_per_a_se, i.js_kgm2, i.js_kgm2_se,
       i.b_nm_s, i.b_nm_s_se, i.cs_nm, i.cs_nm_se, i.je_kgm2, i.je_kgm2_se, i.cm_nm, i.cm_nm_se,
       i.mse_v2, i.rmse_v, i.mse_nm2, i.rmse_nm, i.r2, i.condition_number, i.n_used, i.report_json
FROM identifications i JOIN trials t ON t.id = i.trial_id JOIN motors m ON m.id = t.motor_id
)sql";

ResultRow resultFromRow(const sqlite::Statement& st) {
  ResultRow r;
  r.id = st.getInt(0);
  r.trial_id = st.getInt(1);
  r.rig_id = st.getOptInt(2);
  r.motor_model = st.getText(3);
  r.motor_serial = st.getText(4);
  r.method = st.getText(5);
  r.software_version = st.getText(6);
  r.created_at = st.getText(7);
  r.trial_name = st.getText(8);
  r.gear_ratio = st.getOptDouble(9);
  r.supply_nominal_v = st.getOptDouble(10);
  r.r_ohm = {st.getDouble(11), st.getDouble(12)};
  r.k_nm_per_a = {st.getDouble(13), st.getDouble(14)};
  r.js_kgm2 = {st.getDouble(15), st.getDouble(16)};
  r.b_nm_s = {st.getDouble(17), st.getDouble(18)};
  r.cs_nm = {st.getDouble(19), st.getDouble(20)};
  if (!st.isNull(21)) r.je_kgm2 = ident::ParameterEstimate{st.getDouble(21), st.getDouble(22)};
  if (!st.isNull(23)) r.cm_nm = ident::ParameterEstimate{st.getDouble(23), st.getDouble(24)};
  r.mse_v2 = st.getDouble(25);
  r.rmse_v = st.getDouble(26);
  r.mse_nm2 = st.getDouble(27);
  r.rmse_nm = st.getDouble(28);
  r.r2 = st.getDouble(29);
  r.condition_number = st.getDouble(30);
  r.n_used = st.getInt(31);
  r.report_json = st.getText(32);
  return r;
}

// Shared WHERE clause: ?1 serial, ?2 model substring, ?3 lot name, ?4 status (empty = any).
constexpr std::string_view kTrialFilter = R"sql(
 (?1 = '' OR m.serial = ?1) AND (?2 = '' OR instr(m.model, ?2) > 0)
 AND (?3 = '' OR t.id IN (SELECT lt.trial_id FROM lot_trials lt JOIN lots l ON l.id = lt.lot_id
                          WHERE l.name = ?3))
 AND (?4 = '' OR t.status = ?4)
)sql";

void bindFilter(sqlite::Statement& st, const QueryFilter& f) {
  st.bind(1, f.motor_serial).bind(2, f.model).bind(3, f.lot).bind(4, f.status);
}

constexpr std::string_view kTrialSelect = R"sql(
SELECT t.id, t.source_name, t.sha256, m.model, m.serial, t.kind, t.status, t.imported_at,
       t.aborted_reason, t.samples, t.sample_rate_hz, t.disc_bolts, t.disc_nuts, t.metadata_json
FROM trials t JOIN motors m ON m.id = t.motor_id
)sql";

TrialRow trialFromRow(const sqlite::Statement& st) {
  TrialRow t;
  t.id = st.getInt(0);
  t.source_name = st.getText(1);
  t.sha256 = st.getText(2);
  t.motor_model = st.getText(3);
  t.motor_serial = st.getText(4);
  t.kind = st.getText(5);
  t.status = st.getText(6);
  t.imported_at = st.getText(7);
  t.aborted_reason = st.getOptText(8);
  t.samples = st.getInt(9);
  t.sample_rate_hz = st.getDouble(10);
  t.disc_bolts = st.getInt(11);
  t.disc_nuts = st.getInt(12);
  t.metadata_json = st.getText(13);
  return t;
}

}  // namespace

std::filesystem::path defaultDatabasePath() {
  // XDG Base Directory spec: a relative XDG_DATA_HOME is invalid and must be ignored.
  const char* xdg = std::getenv("XDG_DATA_HOME");
  if (xdg != nullptr && *xdg != '\0' && std::filesystem::path(xdg).is_absolute()) {
    return std::filesystem::path(xdg) / "rapid" / "rapid.db";
  }
  const char* home = std::getenv("HOME");
  if (home == nullptr || *home == '\0') {
    throw StoreError("neither XDG_DATA_HOME nor HOME is set; pass --db PATH");
  }
  return std::filesystem::path(home) / ".local" / "share" / "rapid" / "rapid.db";
}

std::optional<double> gearRatioOf(const daq::TrialMetadata& metadata) {
  if (const auto text = metadata.get("gear_ratio")) {
    std::size_t used = 0;
    double value = 0.0;
    try {
      value = std::stod(*text, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != text->size() || !std::isfinite(value) || value <= 0.0) {
      throw std::invalid_argument("metadata gear_ratio: expected a positive number, got '" + *text +
                                  "'");
    }
    return value;
  }
  static const std::regex kRatio(R"((^|[^0-9.])([0-9]+(\.[0-9]+)?)\s*:\s*1([^0-9]|$))");
  const std::string model = metadata.motor();
  std::smatch m;
  if (std::regex_search(model, m, kRatio)) {
    const double value = std::stod(m[2].str());
    if (value > 0.0) return value;
  }
  return std::nullopt;
}

std::string sha256Hex(std::string_view bytes) {
  const QByteArray digest =
      QCryptographicHash::hash(QByteArrayView(bytes.data(), static_cast<qsizetype>(bytes.size())),
                               QCryptographicHash::Sha256);
  return digest.toHex().toStdString();
}

Store::Store(const std::filesystem::path& path) : Store(path, Options{}) {}

Store::Store(const std::filesystem::path& path, const Options& options)
    : db_([&] {
        if (path != ":memory:" && path.has_parent_path()) {
          std::filesystem::create_directories(path.parent_path());
        }
        return sqlite::Connection(path.string());
      }()) {
  db_.setBusyTimeout(options.busy_timeout_ms);
  if (path != ":memory:") {
    // WAL: readers never block the writer and a crash (kill -9) mid-transaction rolls back on
    // the next open. journal_mode answers with the mode actually in effect.
    sqlite::Statement wal = db_.prepare("PRAGMA journal_mode=WAL");
    if (!wal.step() || wal.getText(0) != "wal") {
      throw StoreError("cannot switch '" + path.string() + "' to WAL journal mode");
    }
  }
  db_.exec("PRAGMA foreign_keys=ON; PRAGMA synchronous=NORMAL;");
  migrate(options.target_version);
}

int Store::schemaVersion() {
  return static_cast<int>(db_.queryInt("PRAGMA user_version"));
}

void Store::migrate(int target_version) {
  if (target_version < 0 || target_version > kSchemaVersion) {
    throw StoreError("schema version " + std::to_string(target_version) +
                     " requested; this rapid knows versions 0.." + std::to_string(kSchemaVersion));
  }
  for (;;) {
    // Re-read inside the write lock: another process may have migrated meanwhile.
    sqlite::Transaction tx(db_);
    const int current = schemaVersion();
    if (current > kSchemaVersion) {
      throw StoreError("database '" + db_.path() + "' has schema version " +
                       std::to_string(current) + ", newer than this rapid (" +
                       std::to_string(kSchemaVersion) + "); upgrade rapid");
    }
    if (current >= target_version) return;  // tx rolls back an empty transaction
    db_.exec(kMigrations[static_cast<std::size_t>(current)]);
    db_.exec("PRAGMA user_version=" + std::to_string(current + 1));
    tx.commit();
  }
}

std::int64_t Store::upsertMotor(const daq::TrialMetadata& metadata) {
  sqlite::Statement st = db_.prepare(R"sql(
INSERT INTO motors(model, serial, gear_ratio, nominal_v, created_at) VALUES(?1, ?2, ?3, ?4, ?5)
ON CONFLICT(model, serial) DO UPDATE
  SET gear_ratio = COALESCE(motors.gear_ratio, excluded.gear_ratio),
      nominal_v = COALESCE(motors.nominal_v, excluded.nominal_v)
RETURNING id)sql");
  st.bind(1, metadata.motor())
      .bind(2, metadata.motorSerial())
      .bind(3, gearRatioOf(metadata))
      .bind(4, metadata.supplyNominalV())
      .bind(5, nowUtc());
  if (!st.step()) throw StoreError("motor upsert returned no id");
  return st.getInt(0);
}

std::int64_t Store::upsertRig(const RigRecord& rig) {
  const std::string hash = sha256Hex(rig.source_bytes);
  sqlite::Statement find = db_.prepare("SELECT id FROM rig_calibrations WHERE sha256 = ?1");
  find.bind(1, hash);
  if (find.step()) return find.getInt(0);
  const std::string now = nowUtc();
  sqlite::Statement st = db_.prepare(R"sql(
INSERT INTO rig_calibrations(sha256, source_name, source_bytes, calibrated_at, jb_kgm2, alpha_nm,
                             beta_per_s2, jbolt_kgm2, jnut_kgm2, imported_at)
VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10))sql");
  const auto& c = rig.calibration;
  st.bind(1, hash)
      .bind(2, rig.source_name)
      .bindBlob(3, rig.source_bytes)
      .bind(4, rig.calibrated_at.empty() ? now : rig.calibrated_at)
      .bind(5, c.jb_kgm2)
      .bind(6, c.alpha_nm)
      .bind(7, c.beta_per_s2)
      .bind(8, c.jbolt_kgm2)
      .bind(9, c.jnut_kgm2)
      .bind(10, now);
  st.run();
  return db_.lastInsertRowId();
}

std::int64_t Store::ensureLot(std::string_view name) {
  sqlite::Statement ins =
      db_.prepare("INSERT INTO lots(name, created_at) VALUES(?1, ?2) ON CONFLICT(name) DO NOTHING");
  ins.bind(1, name).bind(2, nowUtc());
  ins.run();
  sqlite::Statement find = db_.prepare("SELECT id FROM lots WHERE name = ?1");
  find.bind(1, name);
  if (!find.step()) throw StoreError("lot '" + std::string(name) + "' vanished after insert");
  return find.getInt(0);
}

ImportResult Store::importTrial(const TrialImport& input) {
  if (input.trial == nullptr) throw std::invalid_argument("importTrial: trial is null");
  const daq::Trial& trial = *input.trial;
  const daq::TrialMetadata& md = trial.metadata;
  const std::string hash = sha256Hex(input.source_bytes);

  sqlite::Transaction tx(db_);
  ImportResult out;
  sqlite::Statement find = db_.prepare(
      "SELECT id, (SELECT COUNT(*) FROM identifications WHERE trial_id = trials.id) "
      "FROM trials WHERE sha256 = ?1");
  find.bind(1, hash);
  bool need_identification = input.identification.has_value();
  if (find.step()) {
    out.trial_id = find.getInt(0);
    out.duplicate = true;
    need_identification = need_identification && find.getInt(1) == 0;
  } else {
    const std::int64_t motor_id = upsertMotor(md);
    // zlib level 1: the single writer must keep up with the identification workers, and on
    // trial CSVs level 1 costs a fraction of the default's CPU for a slightly larger blob
    // (docs/benchmarks.md, "Batch").
    const QByteArray packed =
        qCompress(reinterpret_cast<const uchar*>(input.source_bytes.data()),
                  static_cast<qsizetype>(input.source_bytes.size()), kCompressionLevel);
    nlohmann::json meta = nlohmann::json::array();
    for (const auto& [key, value] : md.entries()) meta.push_back({key, value});
    const auto aborted = md.aborted();
    sqlite::Statement st = db_.prepare(R"sql(
INSERT INTO trials(motor_id, sha256, source_name, source_size, source_z, kind, status,
                   aborted_reason, samples, sample_rate_hz, encoder_cpr, disc_bolts, disc_nuts,
                   supply_nominal_v, metadata_json, imported_at)
VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16))sql");
    st.bind(1, motor_id)
        .bind(2, hash)
        .bind(3, input.source_name)
        .bind(4, static_cast<std::int64_t>(input.source_bytes.size()))
        .bindBlob(5, std::string_view(packed.constData(), static_cast<std::size_t>(packed.size())))
        .bind(6, kindName(md.trialKind()))
        .bind(7, aborted ? "aborted" : "complete")
        .bind(8, aborted)
        .bind(9, static_cast<std::int64_t>(trial.size()))
        .bind(10, md.sampleRateHz())
        .bind(11, md.encoderCpr())
        .bind(12, md.discBolts())
        .bind(13, md.discNuts())
        .bind(14, md.supplyNominalV())
        .bind(15, meta.dump())
        .bind(16, nowUtc());
    st.run();
    out.trial_id = db_.lastInsertRowId();
  }

  if (need_identification) {
    if (before_identification_insert) before_identification_insert();
    const IdentificationRecord& rec = *input.identification;
    std::optional<std::int64_t> rig_id;
    if (input.rig) rig_id = upsertRig(*input.rig);
    const ident::FitReport& f = rec.fit;
    sqlite::Statement st = db_.prepare(R"sql(
INSERT INTO identifications(trial_id, rig_id, method, r_ohm, r_ohm_se, k_nm_per_a, k_nm_per_a_se,
  js_kgm2, js_kgm2_se, b_nm_s, b_nm_s_se, cs_nm, cs_nm_se, je_kgm2, je_kgm2_se, cm_nm, cm_nm_se,
  k_was_given, mse_v2, rmse_v, mse_nm2, rmse_nm, r2, condition_number, n_total, n_used,
  software_version, created_at, report_json)
VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20,
       ?21, ?22, ?23, ?24, ?25, ?26, ?27, ?28, ?29))sql");
    st.bind(1, out.trial_id)
        .bind(2, rig_id)
        .bind(3, std::string(ident::toString(f.method)))
        .bind(4, f.r_ohm.value)
        .bind(5, f.r_ohm.se)
        .bind(6, f.k_nm_per_a.value)
        .bind(7, f.k_nm_per_a.se)
        .bind(8, f.js_kgm2.value)
        .bind(9, f.js_kgm2.se)
        .bind(10, f.b_nm_s.value)
        .bind(11, f.b_nm_s.se)
        .bind(12, f.cs_nm.value)
        .bind(13, f.cs_nm.se);
    if (rec.own) {
      st.bind(14, rec.own->je_kgm2.value)
          .bind(15, rec.own->je_kgm2.se)
          .bind(16, rec.own->cm_nm.value)
          .bind(17, rec.own->cm_nm.se);
    } else {
      st.bindNull(14).bindNull(15).bindNull(16).bindNull(17);
    }
    st.bind(18, f.k_was_given ? 1 : 0)
        .bind(19, f.mse_v2)
        .bind(20, f.rmse_v)
        .bind(21, f.mse_nm2)
        .bind(22, f.rmse_nm)
        .bind(23, f.r2)
        .bind(24, f.condition_number)
        .bind(25, static_cast<std::int64_t>(f.n_total))
        .bind(26, static_cast<std::int64_t>(f.n_used))
        .bind(27, RAPID_VERSION)
        .bind(28, nowUtc())
        .bind(29, rec.report_json.empty() ? std::string("{}") : rec.report_json);
    st.run();
    out.identification_id = db_.lastInsertRowId();
  }

  if (!input.lot.empty()) {
    const std::int64_t lot_id = ensureLot(input.lot);
    sqlite::Statement st =
        db_.prepare("INSERT OR IGNORE INTO lot_trials(lot_id, trial_id) VALUES(?1, ?2)");
    st.bind(1, lot_id).bind(2, out.trial_id);
    st.run();
  }
  tx.commit();
  return out;
}

std::vector<MotorRow> Store::motors(const QueryFilter& filter) {
  sqlite::Statement st = db_.prepare(std::string(R"sql(
SELECT m.id, m.model, m.serial, m.gear_ratio, m.nominal_v,
       (SELECT COUNT(*) FROM trials t WHERE t.motor_id = m.id AND )sql") +
                                     std::string(kTrialFilter) + R"sql() AS n
FROM motors m
WHERE (?1 = '' OR m.serial = ?1) AND (?2 = '' OR instr(m.model, ?2) > 0)
ORDER BY m.model, m.serial)sql");
  bindFilter(st, filter);
  std::vector<MotorRow> out;
  while (st.step()) {
    MotorRow r{st.getInt(0),       st.getText(1),      st.getText(2),
               st.getOptDouble(3), st.getOptDouble(4), st.getInt(5)};
    // A lot or status filter lists only the motors with matching trials.
    if ((!filter.lot.empty() || !filter.status.empty()) && r.trials == 0) continue;
    out.push_back(std::move(r));
  }
  return out;
}

std::vector<TrialRow> Store::trials(const QueryFilter& filter) {
  sqlite::Statement st = db_.prepare(std::string(kTrialSelect) + " WHERE " +
                                     std::string(kTrialFilter) + " ORDER BY t.id");
  bindFilter(st, filter);
  std::vector<TrialRow> out;
  while (st.step()) out.push_back(trialFromRow(st));
  return out;
}

std::optional<TrialRow> Store::trial(std::int64_t id) {
  sqlite::Statement st = db_.prepare(std::string(kTrialSelect) + " WHERE t.id = ?1");
  st.bind(1, id);
  if (!st.step()) return std::nullopt;
  return trialFromRow(st);
}

std::vector<ResultRow> Store::results(const QueryFilter& filter) {
  sqlite::Statement st = db_.prepare(std::string(kResultSelect) + " WHERE " +
                                     std::string(kTrialFilter) + " ORDER BY i.id");
  bindFilter(st, filter);
  std::vector<ResultRow> out;
  while (st.step()) out.push_back(resultFromRow(st));
  return out;
}

std::optional<ResultRow> Store::result(std::int64_t id) {
  sqlite::Statement st = db_.prepare(std::string(kResultSelect) + " WHERE i.id = ?1");
  st.bind(1, id);
  if (!st.step()) return std::nullopt;
  return resultFromRow(st);
}

std::optional<RigRow> Store::rig(std::int64_t id) {
  sqlite::Statement st = db_.prepare(
      "SELECT id, source_name, calibrated_at, sha256, jb_kgm2, alpha_nm, beta_per_s2, "
      "jbolt_kgm2, jnut_kgm2 FROM rig_calibrations WHERE id = ?1");
  st.bind(1, id);
  if (!st.step()) return std::nullopt;
  RigRow r;
  r.id = st.getInt(0);
  r.source_name = st.getText(1);
  r.calibrated_at = st.getText(2);
  r.sha256 = st.getText(3);
  r.calibration = {st.getDouble(4), st.getDouble(5), st.getDouble(6), st.getDouble(7),
                   st.getDouble(8)};
  return r;
}

std::vector<LotRow> Store::lots(const QueryFilter& filter) {
  sqlite::Statement st = db_.prepare(R"sql(
SELECT l.id, l.name, l.created_at, COUNT(lt.trial_id), COUNT(DISTINCT t.motor_id)
FROM lots l LEFT JOIN lot_trials lt ON lt.lot_id = l.id LEFT JOIN trials t ON t.id = lt.trial_id
WHERE (?1 = '' OR l.name = ?1)
GROUP BY l.id ORDER BY l.name)sql");
  st.bind(1, filter.lot);
  std::vector<LotRow> out;
  while (st.step()) {
    out.push_back({st.getInt(0), st.getText(1), st.getText(2), st.getInt(3), st.getInt(4)});
  }
  return out;
}

std::vector<std::int64_t> Store::lotTrialIds(std::string_view lot) {
  sqlite::Statement st = db_.prepare(
      "SELECT lt.trial_id FROM lot_trials lt JOIN lots l ON l.id = lt.lot_id WHERE l.name = ?1 "
      "ORDER BY lt.trial_id");
  st.bind(1, lot);
  std::vector<std::int64_t> out;
  while (st.step()) out.push_back(st.getInt(0));
  return out;
}

std::string Store::trialSourceBytes(std::int64_t id) {
  sqlite::Statement st =
      db_.prepare("SELECT source_z, source_size, sha256 FROM trials WHERE id = ?1");
  st.bind(1, id);
  if (!st.step()) throw StoreError("no trial with id " + std::to_string(id));
  const std::string packed = st.getBlob(0);
  const QByteArray bytes =
      qUncompress(QByteArray(packed.data(), static_cast<qsizetype>(packed.size())));
  std::string out(bytes.constData(), static_cast<std::size_t>(bytes.size()));
  // Verify against the stored hash: a damaged blob must not pass for the original file.
  if (static_cast<std::int64_t>(out.size()) != st.getInt(1) || sha256Hex(out) != st.getText(2)) {
    throw StoreError("trial " + std::to_string(id) +
                     ": stored bytes do not match their SHA-256; the database is damaged");
  }
  return out;
}

}  // namespace rapid::app
