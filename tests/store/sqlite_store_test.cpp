// The SQLite store: schema migrations (also of a database an older rapid wrote), bit-exact trial
// round trip (also of blobs written before the store left app/ and before zstd), all-or-nothing
// writes, duplicate detection by content, queries, and SQLite failures
// reported as DatabaseError.

#include "store/sqlite_store.h"

#include <SQLiteCpp/SQLiteCpp.h>
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <zstd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "base/file.h"
#include "daq/trial_file.h"
#include "daq/trial_tokens.h"
#include "store/trial_codec.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace rapid::store {
namespace {

using rapid::testing::TempDir;

// A small hand-made trial file, deliberately NOT canonical (BOM, CRLF, trailing zeros, no final
// newline): the store must give back these exact bytes, not a re-formatted equivalent.
const std::string kOddTrialBytes =
    "\xEF\xBB\xBF# rapid-trial: 1\r\n"
    "# trial_kind: sweep\r\n"
    "# motor: Maxon A-max 22 64:1\r\n"
    "# motor_serial: A7\r\n"
    "# supply_nominal_v: 9.0\r\n"
    "time_s,duty,supply_v,current_a,encoder_counts\r\n"
    "0.00,0.10,9.000,0.0100,0\r\n"
    "0.01,0.20,8.990,0.0200,3\r\n"
    "0.02,0.30,8.980,0.0300,9";

/// tests/store/fixtures/rapid-v<version>.db (a database an older rapid wrote; README there),
/// copied to dir/old.db for a test to migrate, and checked to be at that schema version.
std::filesystem::path copyOfOldDatabase(const TempDir& dir, int version) {
  const auto path = dir / "old.db";
  std::filesystem::copy_file(std::string(RAPID_SOURCE_DIR) + "/tests/store/fixtures/rapid-v" +
                                 std::to_string(version) + ".db",
                             path);
  SQLite::Database raw(path.string());
  EXPECT_EQ(raw.execAndGet("PRAGMA user_version").getInt(), version);
  return path;
}

ident::FitReport fakeFit(double r_ohm) {
  ident::FitReport f;
  f.r_ohm = {r_ohm, 0.01};
  f.k_nm_per_a = {0.361, 0.001};
  f.js_kgm2 = {1.9e-3, 1e-5};
  f.b_nm_s = {9.5e-4, 1e-5};
  f.cs_nm = {7.4e-3, 1e-4};
  f.mse_v2 = 0.01;
  f.rmse_v = 0.1;
  f.mse_nm2 = 6.25e-8;
  f.rmse_nm = 2.5e-4;
  f.r2 = 0.994;
  f.n_total = 3;
  f.n_used = 3;
  return f;
}

struct Imported {
  daq::Trial trial;
  std::string bytes;
};

Imported oddTrial() {
  return {daq::parseTrial(kOddTrialBytes, "odd.csv"), kOddTrialBytes};
}

Imported simTrial(const std::string& serial, std::uint64_t seed, double duration_s = 2.0) {
  testing::SimTrialSpec spec;
  spec.serial = serial;
  spec.seed = seed;
  spec.duration_s = duration_s;
  daq::Trial t = testing::simulatedTrial(spec);
  std::string bytes = daq::formatTrial(t);
  return {daq::parseTrial(bytes, "sim.csv"), bytes};
}

TrialImport importOf(const Imported& t, const std::string& lot = {},
                     std::optional<double> r_ohm = 3.9) {
  TrialImport in;
  in.source_name = "trial.csv";
  in.source_bytes = t.bytes;
  in.metadata = &t.trial.metadata;
  in.samples = t.trial.size();
  in.lot = lot;
  if (r_ohm) in.identification = IdentificationRecord{fakeFit(*r_ohm), std::nullopt, "{}"};
  return in;
}

std::int64_t queryInt(SqliteStore& s, const std::string& sql) {
  return s.database().execAndGet(sql).getInt64();
}

/// What an older rapid wrote for one identified trial, with SQL, so a test can migrate it: below
/// schema v4 the v1 columns only (a qcompress blob, no codec, no content key); at v4-v8 also a
/// zstd blob and its content_sha256. The motor is the trial's. Returns the identification id.
std::int64_t importAsOldRapid(SqliteStore& s, const Imported& t, const std::string& lot,
                              int version) {
  SQLite::Database& db = s.database();
  const daq::TrialMetadata& md = t.trial.metadata;
  SQLite::Statement motor(db,
                          "INSERT INTO motors(model, serial, created_at) VALUES(?1, ?2, 'then') "
                          "ON CONFLICT DO NOTHING");
  motor.bind(1, std::string(md.motor()));
  motor.bind(2, std::string(md.motorSerial()));
  motor.exec();
  const bool v4 = version >= 4;
  SQLite::Statement trial(db, std::string(R"sql(
INSERT INTO trials(motor_id, sha256, source_name, source_size, source_z, kind, status, samples,
                   sample_rate_hz, encoder_cpr, disc_bolts, disc_nuts, supply_nominal_v,
                   metadata_json, imported_at)sql") +
                                  (v4 ? ", source_codec, content_sha256" : "") + R"sql()
VALUES((SELECT id FROM motors WHERE serial = ?5), ?1, 'trial.csv', ?2, ?3, 'sweep', 'complete',
       ?4, 100, 2500, 0, 0, ?6, '[]', 'then')sql" +
                                  (v4 ? ", 'zstd', ?7" : "") + ")");
  std::string blob;
  if (v4) {
    compressTrialBytes(t.bytes, blob);
  } else {
    blob = qcompressTrialBytes(t.bytes, 6);
  }
  trial.bind(1, sha256Hex(t.bytes));
  trial.bind(2, static_cast<std::int64_t>(t.bytes.size()));
  trial.bind(3, blob.data(), static_cast<int>(blob.size()));
  trial.bind(4, static_cast<std::int64_t>(t.trial.size()));
  trial.bind(5, std::string(md.motorSerial()));
  if (const auto v = md.supplyNominalV()) {
    trial.bind(6, *v);
  } else {
    trial.bind(6);
  }
  if (v4) trial.bind(7, trialContentSha256(t.bytes));
  trial.exec();
  const std::int64_t trial_id = db.getLastInsertRowid();
  db.exec(
      "INSERT INTO identifications(trial_id, method, r_ohm, r_ohm_se, k_nm_per_a, "
      "k_nm_per_a_se, js_kgm2, js_kgm2_se, b_nm_s, b_nm_s_se, cs_nm, cs_nm_se, k_was_given, "
      "mse_v2, rmse_v, mse_nm2, rmse_nm, r2, condition_number, n_total, n_used, "
      "software_version, created_at, report_json) VALUES(" +
      std::to_string(trial_id) +
      ", 'weighted', 3.9, 0.01, 0.361, 0.001, 1.9e-3, 1e-5, 9.5e-4, 1e-5, 7.4e-3, 1e-4, 0, "
      "0.01, 0.1, 6.25e-8, 2.5e-4, 0.994, 10, 3, 3, 'old', 'then', '{}')");
  const std::int64_t id = db.getLastInsertRowid();
  if (!lot.empty()) {
    db.exec("INSERT OR IGNORE INTO lots(name, created_at) VALUES('" + lot + "', 'then')");
    db.exec("INSERT INTO lot_trials(lot_id, trial_id) SELECT id, " + std::to_string(trial_id) +
            " FROM lots WHERE name = '" + lot + "'");
  }
  return id;
}

std::int64_t count(SqliteStore& s, const std::string& table) {
  return queryInt(s, "SELECT COUNT(*) FROM " + table);
}

TEST(Store, FreshDatabaseIsAtLatestVersionWithWalAndForeignKeys) {
  TempDir dir("store");
  SqliteStore store(dir / "sub/dir/rapid.db");  // parent directories are created
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(queryInt(store, "PRAGMA foreign_keys"), 1);
  EXPECT_EQ(store.database().execAndGet("PRAGMA journal_mode").getString(), "wal");
  for (const char* table :
       {"motors", "rig_calibrations", "trials", "identifications", "lots", "lot_trials"}) {
    EXPECT_EQ(
        queryInt(store,
                 std::string("SELECT COUNT(*) FROM sqlite_master WHERE type='table' AND name='") +
                     table + "'"),
        1)
        << table;
  }
}

TEST(Store, ANewDatabaseHas8KiBPagesAndAnOldOneKeepsItsOwn) {
  // 8 KiB pages halve the log each commit writes for the table and index pages it rewrites,
  // against 16 KiB (docs/benchmarks.md, "fourteenth session"); a database that exists keeps the
  // page size it has (16 KiB from the second to the thirteenth session, 4 KiB before).
  TempDir dir("store");
  {
    SqliteStore store(dir / "new.db");
    EXPECT_EQ(queryInt(store, "PRAGMA page_size"), 8192);
    const Imported t = simTrial("P1", 12);
    const auto r = store.importTrial(importOf(t));
    EXPECT_EQ(store.trialSourceBytes(r.trial_id), t.bytes);
  }
  SqliteStore reopened(dir / "new.db");
  EXPECT_EQ(queryInt(reopened, "PRAGMA page_size"), 8192);
  SqliteStore old(copyOfOldDatabase(dir, 3));
  EXPECT_EQ(queryInt(old, "PRAGMA page_size"), 4096);
  const Imported t = simTrial("P2", 13);
  const auto r = old.importTrial(importOf(t));
  EXPECT_EQ(old.trialSourceBytes(r.trial_id), t.bytes);
  EXPECT_EQ(old.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
}

TEST(Store, MigratesAVersion1DatabaseKeepingItsRows) {
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  const Imported t = oddTrial();
  {
    SqliteStore v1(path, SqliteStore::Options{.target_version = 1});
    ASSERT_EQ(v1.schemaVersion(), 1);
    EXPECT_EQ(
        queryInt(v1, "SELECT COUNT(*) FROM sqlite_master WHERE name IN ('lots', 'lot_trials')"), 0);
    importAsOldRapid(v1, t, {}, 1);  // no lot: a v1 database can hold it
  }
  SqliteStore v2(path);
  EXPECT_EQ(v2.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(count(v2, "trials"), 1);
  EXPECT_EQ(count(v2, "identifications"), 1);
  EXPECT_EQ(
      queryInt(v2, "SELECT COUNT(*) FROM sqlite_master WHERE type='index' AND name LIKE '%_by_%'"),
      6);  // v2's four, trials_by_content (v4, on content_xxh128 since v9), trials_by_sha256 (v9)
  // The v2 feature works on the migrated data: the old trial can join a lot.
  v2.importTrial(importOf(t, "lot-A"));
  EXPECT_EQ(v2.lotTrialIds("lot-A").size(), 1u);
  EXPECT_EQ(v2.trialSourceBytes(v2.lotTrialIds("lot-A").front()), t.bytes);
}

ident::ValidationReport fakeValidation(double speed_fit_pct, bool poor) {
  ident::ValidationReport v;
  v.n_samples = 3;
  v.speed_fit_pct = speed_fit_pct;
  v.current_fit_pct = std::numeric_limits<double>::quiet_NaN();  // e.g. a torque-only model
  v.estimation_speed_fit_pct = 99.5;
  v.voltage_rmse_v = std::numeric_limits<double>::quiet_NaN();
  v.torque_rmse_nm = 3e-4;
  v.poor = poor;
  if (poor) v.reason = "speed fit below 90 %";
  return v;
}

TEST(Store, MigratesAVersion2DatabaseAndKeepsValidationsBesideTheirIdentification) {
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  const Imported t = oddTrial();
  std::int64_t id = 0;
  {
    SqliteStore v2(path, SqliteStore::Options{.target_version = 2});
    id = importAsOldRapid(v2, t, "lot-A", 2);
    EXPECT_EQ(queryInt(v2, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'validations'"), 0);
  }
  SqliteStore v3(path);
  EXPECT_EQ(v3.schemaVersion(), SqliteStore::kSchemaVersion);
  const auto before = v3.result(id);
  ASSERT_TRUE(before);
  EXPECT_EQ(before->validations, 0);
  EXPECT_FALSE(before->worst_validation_speed_fit_pct);

  v3.addValidation({id, std::nullopt, "b.csv", fakeValidation(97.0, false)});
  v3.addValidation({id, std::nullopt, "c.csv", fakeValidation(71.5, true)});
  const auto after = v3.result(id);
  ASSERT_TRUE(after);
  EXPECT_EQ(after->validations, 2);
  EXPECT_EQ(after->worst_validation_speed_fit_pct, 71.5);
  EXPECT_EQ(after->poor_validation_reason, "speed fit below 90 %");
  // Figures that do not apply are NULL, not a made-up number.
  EXPECT_EQ(queryInt(v3,
                     "SELECT COUNT(*) FROM validations WHERE current_fit_pct IS NULL AND "
                     "voltage_rmse_v IS NULL AND torque_rmse_nm IS NOT NULL"),
            2);
  EXPECT_THROW(v3.addValidation({id + 100, std::nullopt, "d.csv", fakeValidation(99.0, false)}),
               StoreError);
  EXPECT_EQ(count(v3, "validations"), 2);
}

/// Pages a connection had to read from the file (not its page cache) since the last call.
int pagesReadSinceLastCall(SqliteStore& s) {
  int misses = 0, highwater = 0;
  sqlite3_db_status(s.database().getHandle(), SQLITE_DBSTATUS_CACHE_MISS, &misses, &highwater, 1);
  return misses;
}

TEST(Store, MigratesAVersion6DatabaseSoThatResultsNeverReadATrialRow) {
  // Schema v7 (issue 15, sixth pass): the result and lot queries read what they need of a trial
  // from the index trials_summary. Reading a column stored after a trial's blob from the row
  // itself walks the blob's overflow pages: a 60 s trial (about 60 KB of blob) spans several
  // pages.
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  constexpr int kTrials = 16;
  std::vector<Imported> trials;
  for (int i = 0; i < kTrials; ++i) {
    testing::SimTrialSpec spec;
    spec.serial = "L" + std::to_string(i % 4);
    spec.seed = 100 + static_cast<std::uint64_t>(i);
    spec.duration_s = 60.0;
    daq::Trial t = testing::simulatedTrial(spec);
    std::string bytes = daq::formatTrial(t);
    trials.push_back({daq::parseTrial(bytes, "long.csv"), bytes});
  }
  {
    SqliteStore v6(path, SqliteStore::Options{.target_version = 6});
    ASSERT_EQ(v6.schemaVersion(), 6);
    // What rapid 6 wrote, by SQL (this rapid's import writes schema v9's table).
    for (const Imported& t : trials) importAsOldRapid(v6, t, "lot-A", 6);
    EXPECT_EQ(queryInt(v6, "SELECT COUNT(*) FROM sqlite_master WHERE name = 'trials_summary'"), 0);
  }
  SqliteStore v7(path);
  EXPECT_EQ(v7.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(queryInt(v7,
                     "SELECT COUNT(*) FROM sqlite_master WHERE type = 'index' AND name = "
                     "'trials_summary'"),
            1);
  EXPECT_EQ(v7.database().execAndGet("PRAGMA integrity_check").getString(), "ok");

  // What reading the rows in full costs, on a cold connection: every blob's overflow pages.
  // Up to schema v8 reading supply_nominal_v from the rows cost as much (it came after the
  // blob); since v9 the blob is the last column, and the row's first page holds the others.
  int from_rows = 0;
  {
    SqliteStore s(path);
    (void)pagesReadSinceLastCall(s);
    EXPECT_EQ(queryInt(s, "SELECT COUNT(substr(source_z, -1)) FROM trials NOT INDEXED"), kTrials);
    from_rows = pagesReadSinceLastCall(s);
  }
  ASSERT_GT(from_rows, 3 * kTrials) << "the trials are too short to span overflow pages";
  {
    SqliteStore s(path);
    (void)pagesReadSinceLastCall(s);
    EXPECT_GT(queryInt(s, "SELECT COUNT(supply_nominal_v) FROM trials NOT INDEXED"), 0);
    EXPECT_LE(pagesReadSinceLastCall(s), kTrials + 2) << "a blob's overflow pages were read";
  }

  SqliteStore s(path);
  (void)pagesReadSinceLastCall(s);
  const std::vector<ResultRow> rows = s.results({.lot = "lot-A"});
  const int pages = pagesReadSinceLastCall(s);
  ASSERT_EQ(rows.size(), trials.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].motor_serial, trials[i].trial.metadata.motorSerial());
    EXPECT_EQ(rows[i].supply_nominal_v, trials[i].trial.metadata.supplyNominalV());
    EXPECT_EQ(rows[i].trial_name, "trial.csv");
  }
  // The identifications, motors, lots and the index: a few pages, not the trials' blobs.
  EXPECT_LT(pages * 4, from_rows) << pages << " pages read for the results, " << from_rows
                                  << " for the same column from the rows";
  (void)pagesReadSinceLastCall(s);
  const std::vector<LotRow> lots = s.lots({.lot = "lot-A"});
  ASSERT_EQ(lots.size(), 1u);
  EXPECT_EQ(lots.front().trials, kTrials);
  EXPECT_EQ(lots.front().motors, 4);
  EXPECT_LT(pagesReadSinceLastCall(s), kTrials / 2);
}

TEST(Store, RefusesADatabaseFromANewerRapid) {
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  { SqliteStore s(path); }
  {
    SQLite::Database raw(path.string(), SQLite::OPEN_READWRITE);
    raw.exec("PRAGMA user_version=99");
  }
  try {
    SqliteStore s(path);
    FAIL() << "expected StoreError";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("schema version 99"), std::string::npos) << e.what();
  }
}

TEST(Store, TrialRoundTripIsBitExact) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  const Imported odd = oddTrial();
  const Imported sim = simTrial("S1", 7);
  const auto a = store.importTrial(importOf(odd));
  const auto b = store.importTrial(importOf(sim));
  EXPECT_EQ(store.trialSourceBytes(a.trial_id), kOddTrialBytes);
  EXPECT_EQ(store.trialSourceBytes(b.trial_id), sim.bytes);
  const auto row = store.trial(a.trial_id);
  ASSERT_TRUE(row);
  EXPECT_EQ(row->motor_serial, "A7");
  EXPECT_EQ(row->samples, 3);
  EXPECT_EQ(row->status, "complete");
  EXPECT_EQ(row->xxh128, xxh128Hex(kOddTrialBytes));
  EXPECT_EQ(row->sha256, "") << "trials stored since schema v9 have no SHA-256";
}

TEST(Store, InMemoryDatabaseWorksForTests) {
  SqliteStore store(":memory:");
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  const auto id = store.importTrial(importOf(oddTrial(), "lot-M")).trial_id;
  EXPECT_EQ(store.trialSourceBytes(id), kOddTrialBytes);
  EXPECT_EQ(store.results({.lot = "lot-M"}).size(), 1u);
}

TEST(Store, DamagedTrialBlobIsDetectedNotReturned) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  const auto id = store.importTrial(importOf(oddTrial())).trial_id;
  // Swap in the blob of a different trial: the hash check must catch it.
  const auto other = store.importTrial(importOf(simTrial("S1", 3))).trial_id;
  SQLite::Statement st(
      store.database(),
      "UPDATE trials SET source_z = (SELECT source_z FROM trials WHERE id = ?2) WHERE id = ?1");
  st.bind(1, id);
  st.bind(2, other);
  st.exec();
  EXPECT_THROW((void)store.trialSourceBytes(id), StoreError);
}

TEST(Store, AFailureBetweenTrialAndIdentificationLeavesNeither) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  // A fault injected by SQLite itself between the trial row and its identification.
  store.database().exec(
      "CREATE TEMP TRIGGER fault BEFORE INSERT ON identifications "
      "BEGIN SELECT RAISE(ABORT, 'injected fault'); END");
  const Imported t = oddTrial();
  EXPECT_THROW(store.importTrial(importOf(t, "lot-A")), DatabaseError);
  EXPECT_EQ(count(store, "trials"), 0);
  EXPECT_EQ(count(store, "identifications"), 0);
  EXPECT_EQ(count(store, "motors"), 0);
  EXPECT_EQ(count(store, "lots"), 0);
  // The same store works afterwards: the transaction was rolled back, not left open.
  store.database().exec("DROP TRIGGER fault");
  const auto ok = store.importTrial(importOf(t, "lot-A"));
  EXPECT_FALSE(ok.duplicate);
  EXPECT_TRUE(ok.identification_id);
  EXPECT_EQ(count(store, "trials"), 1);
  EXPECT_EQ(count(store, "identifications"), 1);
}

TEST(Store, DuplicateImportIsDetectedByHash) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  const Imported t = oddTrial();
  const auto first = store.importTrial(importOf(t, "lot-A"));
  const auto again = store.importTrial(importOf(t, "lot-B"));
  EXPECT_FALSE(first.duplicate);
  EXPECT_TRUE(again.duplicate);
  EXPECT_EQ(again.trial_id, first.trial_id);
  EXPECT_FALSE(again.identification_id);
  EXPECT_EQ(count(store, "trials"), 1);
  EXPECT_EQ(count(store, "identifications"), 1);
  // Membership of the second lot is recorded; the trial is not copied.
  EXPECT_EQ(store.lotTrialIds("lot-A"), store.lotTrialIds("lot-B"));
  // One changed byte is a different trial.
  Imported changed = t;
  changed.bytes.back() = '8';
  changed.trial = daq::parseTrial(changed.bytes, "changed.csv");
  EXPECT_FALSE(store.importTrial(importOf(changed)).duplicate);
  EXPECT_EQ(count(store, "trials"), 2);
}

TEST(Store, QueriesFilterByMotorLotAndStatus) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  std::vector<Imported> trials;
  trials.push_back(simTrial("M1", 1));
  trials.push_back(simTrial("M1", 2));
  trials.push_back(simTrial("M2", 3));
  Imported aborted = simTrial("M2", 4);
  aborted.trial.metadata.set("aborted", "current limit");
  aborted.bytes = daq::formatTrial(aborted.trial);
  trials.push_back(aborted);
  for (std::size_t i = 0; i < trials.size(); ++i) {
    store.importTrial(importOf(trials[i], i < 3 ? "lot-A" : "lot-B", 3.8 + 0.1 * double(i)));
  }
  EXPECT_EQ(store.motors({}).size(), 2u);
  EXPECT_EQ(store.trials({}).size(), 4u);
  EXPECT_EQ(store.trials({.motor_serial = "M1"}).size(), 2u);
  EXPECT_EQ(store.trials({.lot = "lot-B"}).size(), 1u);
  EXPECT_EQ(store.trials({.status = "aborted"}).size(), 1u);
  EXPECT_EQ(store.trials({.status = "aborted"}).front().aborted_reason, "current limit");
  EXPECT_EQ(store.results({.model = "A-max"}).size(), 4u);
  EXPECT_EQ(store.results({.model = "Faulhaber"}).size(), 0u);
  const auto m2 = store.results({.motor_serial = "M2", .lot = "lot-A"});
  ASSERT_EQ(m2.size(), 1u);
  EXPECT_NEAR(m2.front().r_ohm.value, 4.0, 1e-12);
  ASSERT_TRUE(m2.front().gear_ratio);
  EXPECT_NEAR(*m2.front().gear_ratio, 64.0, 1e-12);
  EXPECT_EQ(m2.front().software_version, RAPID_VERSION);
  const auto lots = store.lots({});
  ASSERT_EQ(lots.size(), 2u);
  EXPECT_EQ(lots[0].name, "lot-A");
  EXPECT_EQ(lots[0].trials, 3);
  EXPECT_EQ(lots[0].motors, 2);
  EXPECT_EQ(store.motors({.lot = "lot-B"}).size(), 1u);
  EXPECT_FALSE(store.result(999));
  EXPECT_THROW((void)store.trialSourceBytes(999), StoreError);
}

TEST(Store, AListOfResultsLeavesTheirReportsToTheSingleResult) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  const Imported t = simTrial("M1", 1);
  TrialImport in = importOf(t, "lot-A");
  in.identification->report_json = R"({"n_still": 12, "warnings": []})";
  const std::int64_t id = *store.importTrial(in).identification_id;
  const auto listed = store.results({.lot = "lot-A"});
  ASSERT_EQ(listed.size(), 1u);
  EXPECT_EQ(listed.front().id, id);
  EXPECT_NEAR(listed.front().r_ohm.value, 3.9, 1e-12);  // every other column is read
  EXPECT_EQ(listed.front().report_json, "");
  const auto one = store.result(id);
  ASSERT_TRUE(one);
  EXPECT_EQ(one->report_json, in.identification->report_json);
  EXPECT_NEAR(one->r_ohm.value, 3.9, 1e-12);
  EXPECT_EQ(one->validations, listed.front().validations);
}

TEST(Store, ResultsStreamInIdOrderAndTheNewestOfEachTrialOnRequest) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  const std::int64_t a = store.importTrial(importOf(simTrial("M1", 1), "lot-A", 3.8)).trial_id;
  const std::int64_t b = store.importTrial(importOf(simTrial("M1", 2), "lot-A", 3.9)).trial_id;
  // Trial a identified again, twice: its newest identification is the last one.
  for (const double r : {4.0, 4.1}) {
    store.addIdentification({.trial_id = a,
                             .identification = IdentificationRecord{fakeFit(r), std::nullopt, "{}"},
                             .rig = std::nullopt,
                             .rig_id = std::nullopt});
  }
  const auto all = store.results({.lot = "lot-A"});
  ASSERT_EQ(all.size(), 4u);
  std::vector<ResultRow> streamed;
  store.forEachResult({.lot = "lot-A"}, [&](const ResultRow& r) { streamed.push_back(r); });
  ASSERT_EQ(streamed.size(), all.size());
  for (std::size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(streamed[i].id, all[i].id);
    EXPECT_EQ(streamed[i].r_ohm.value, all[i].r_ohm.value);
    if (i > 0) {
      EXPECT_GT(all[i].id, all[i - 1].id);
    }
  }
  const auto newest = store.results({.lot = "lot-A", .newest_per_trial = true});
  ASSERT_EQ(newest.size(), 2u);
  EXPECT_EQ(newest[0].trial_id, b);
  EXPECT_NEAR(newest[0].r_ohm.value, 3.9, 1e-12);
  EXPECT_EQ(newest[1].trial_id, a);
  EXPECT_NEAR(newest[1].r_ohm.value, 4.1, 1e-12);
  EXPECT_EQ(store.results({.motor_serial = "M2", .newest_per_trial = true}).size(), 0u);
}

TEST(Store, RigCalibrationIsStoredOnceAndLinked) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  RigRecord rig{{2.3e-4, 2.0e-3, 1.0, 1.0e-5, 2.0e-6}, "rig.json", "{\"rig\": 1}", "2026-01-02"};
  const Imported a = simTrial("M1", 1), b = simTrial("M1", 2);
  TrialImport ia = importOf(a), ib = importOf(b);
  ia.rig = rig;
  ib.rig = rig;
  ia.identification->own = ident::MotorOwnParameters{{1.7e-3, 2e-5}, {5.1e-3, 1e-4}};
  const auto ra = store.importTrial(ia);
  const auto rb = store.importTrial(ib);
  EXPECT_EQ(count(store, "rig_calibrations"), 1);
  const auto res_a = store.result(*ra.identification_id);
  const auto res_b = store.result(*rb.identification_id);
  ASSERT_TRUE(res_a && res_b && res_a->rig_id);
  EXPECT_EQ(res_a->rig_id, res_b->rig_id);
  ASSERT_TRUE(res_a->je_kgm2 && res_a->cm_nm);
  EXPECT_NEAR(res_a->je_kgm2->value, 1.7e-3, 1e-15);
  EXPECT_FALSE(res_b->je_kgm2);
  const auto rig_row = store.rig(*res_a->rig_id);
  ASSERT_TRUE(rig_row);
  EXPECT_EQ(rig_row->calibrated_at, "2026-01-02");
  EXPECT_NEAR(rig_row->calibration.beta_per_s2, 1.0, 1e-15);
  EXPECT_EQ(rig_row->sha256, sha256Hex("{\"rig\": 1}"));
  // Another rig file after it (the store keeps the last one's hash) is a row of its own, and
  // the first again is the first row.
  RigRecord other = rig;
  other.source_bytes = "{\"rig\": 2}";
  const Imported c = simTrial("M1", 3), d = simTrial("M1", 4);
  TrialImport ic = importOf(c), id = importOf(d);
  ic.rig = other;
  id.rig = rig;
  const auto rc = store.importTrial(ic);
  const auto rd = store.importTrial(id);
  EXPECT_EQ(count(store, "rig_calibrations"), 2);
  const auto other_id = store.result(*rc.identification_id)->rig_id;
  ASSERT_TRUE(other_id);
  EXPECT_NE(other_id, res_a->rig_id);
  EXPECT_EQ(store.rig(*other_id)->sha256, sha256Hex("{\"rig\": 2}"));
  EXPECT_EQ(store.result(*rd.identification_id)->rig_id, res_a->rig_id);
}

TEST(Store, SqliteFailuresAreDatabaseErrorsNamingFileOperationAndSql) {
  TempDir dir("store");
  SqliteStore store(dir / "rapid.db");
  store.database().exec("DROP TABLE lot_trials; DROP TABLE lots");
  try {
    (void)store.lots({});
    FAIL() << "expected DatabaseError";
  } catch (const DatabaseError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find((dir / "rapid.db").string() + ": list lots: no such table: lots"),
              std::string::npos)
        << what;
    EXPECT_NE(what.find("in SQL: \nSELECT l.id, l.name"), std::string::npos) << what;
    EXPECT_FALSE(e.busy());
  }
}

// Another writer holds the write lock (BEGIN IMMEDIATE) past the busy timeout: the import fails
// as busy, and nothing of it is stored.
TEST(Store, ALockHeldPastTheBusyTimeoutIsABusyDatabaseError) {
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  SqliteStore store(path, SqliteStore::Options{.busy_timeout_ms = 50});
  {
    SQLite::Database other(path.string(), SQLite::OPEN_READWRITE);
    const SQLite::Transaction holding(other, SQLite::TransactionBehavior::IMMEDIATE);
    try {
      (void)store.importTrial(importOf(oddTrial()));
      FAIL() << "expected DatabaseError";
    } catch (const DatabaseError& e) {
      EXPECT_TRUE(e.busy()) << e.what();
      EXPECT_NE(std::string(e.what()).find("import trial.csv"), std::string::npos) << e.what();
    }
  }  // the holder rolls back
  EXPECT_EQ(count(store, "trials"), 0);
  EXPECT_NO_THROW((void)store.importTrial(importOf(oddTrial())));
}

// Databases written before the store left app/ hold blobs made by Qt's qCompress (a 4-byte
// big-endian length, then zlib). This one was made by Qt 6.4 (Debian 12):
//   qCompress(text, 1).toHex() for the text below.
TEST(Store, ReadsTrialBlobsWrittenByQCompress) {
  const std::string text =
      "# rapid-trial: 1\ntime_s,duty,supply_v,current_a,encoder_counts\n0,0.1,9,0.01,0\n";
  const std::string qt_hex =
      "0000004e78010dc43b0ac0200c00d0dd53085dd312c7f632413483e08f9814bc7dfb86777889b3e453a5c4faf8e"
      "0b434a605d974c3b239eba617928970578ac03d8dcc426958d7e510f00a70ff6300741f43a619f4";
  SqliteStore store(":memory:");
  const Imported t{daq::parseTrial(text, "q.csv"), text};
  const auto id = store.importTrial(importOf(t)).trial_id;
  SQLite::Statement st(store.database(), "UPDATE trials SET source_z = X'" + qt_hex +
                                             "', source_codec = 'qcompress' WHERE id = ?1");
  st.bind(1, id);
  ASSERT_EQ(st.exec(), 1);
  EXPECT_EQ(store.trialSourceBytes(id), text);
  EXPECT_EQ(store.database()
                .execAndGet("SELECT hex(substr(source_z, 1, 4)) || source_codec FROM trials")
                .getString(),
            "0000004Eqcompress");
  // What this store writes since schema v8 is one zstd frame (its magic number first) of the
  // trial's tokens, then their low residual bytes, the codec recorded beside it; a file outside the
  // tokens' grammar (here a leading zero) is one zstd frame of its text, as since schema v4.
  SqliteStore fresh(":memory:");
  fresh.importTrial(importOf(t));
  const std::string odd = text + "0.01,0.1,09,0.01,0\n";
  fresh.importTrial(importOf(Imported{daq::parseTrial(odd, "odd.csv"), odd}));
  SQLite::Statement codecs(fresh.database(),
                           "SELECT hex(substr(source_z, 1, 4)) || source_codec FROM trials "
                           "ORDER BY id");
  ASSERT_TRUE(codecs.executeStep());
  EXPECT_EQ(codecs.getColumn(0).getString(), "28B52FFDcolumns2");
  ASSERT_TRUE(codecs.executeStep());
  EXPECT_EQ(codecs.getColumn(0).getString(), "28B52FFDzstd");
  EXPECT_EQ(fresh.trialSourceBytes(1), text);
  EXPECT_EQ(fresh.trialSourceBytes(2), odd);
}

TEST(Store, ZstdBlobsAreSmallerThanTheZlibLevel1TheyReplace) {
  // The database must not grow with the codec change (issue 15): on a simulated trial the zstd
  // blob is smaller than the zlib level 1 blob every rapid before schema v4 wrote.
  const Imported t = simTrial("Z1", 11);
  std::string zstd;
  compressTrialBytes(t.bytes, zstd);
  const std::string zlib1 = qcompressTrialBytes(t.bytes, 1);
  EXPECT_LT(zstd.size(), zlib1.size());
  EXPECT_EQ(decompressTrialBytes("zstd", zstd.data(), zstd.size()), t.bytes);
  EXPECT_EQ(decompressTrialBytes("qcompress", zlib1.data(), zlib1.size()), t.bytes);
  EXPECT_FALSE(decompressTrialBytes("lz4", zstd.data(), zstd.size()));
  EXPECT_FALSE(decompressTrialBytes("zstd", zlib1.data(), zlib1.size()));
  // A blob of one codec read as another is refused, never returned as the trial.
  const PreparedTrialBytes p = prepareTrialBytes(t.bytes);
  ASSERT_EQ(p.codec, "columns2");
  EXPECT_EQ(decompressTrialBytes("columns2", p.blob.data(), p.blob.size()), t.bytes);
  EXPECT_FALSE(decompressTrialBytes("columns2", zstd.data(), zstd.size()));
  EXPECT_FALSE(decompressTrialBytes("columns1", zstd.data(), zstd.size()));
  EXPECT_FALSE(decompressTrialBytes("columns1", p.blob.data(), p.blob.size()));
  EXPECT_NE(decompressTrialBytes("zstd", p.blob.data(), p.blob.size()), t.bytes);
}

TEST(Store, TrialBlobsAreNoLargerThanZstdLevel1) {
  // Issue 15: the store's faster zstd parameters (level -1, Huffman-coded literals, a small hash
  // table) must not make the database larger than the level 1 blobs of schema v4's first
  // release; and the tokens (columns1 since the third pass, columns2 since the seventh) make it
  // smaller still. Ten simulated trials
  // of different motors and lengths, compared in total and each.
  std::size_t ours = 0, level1 = 0, columns = 0;
  for (int i = 0; i < 10; ++i) {
    testing::SimTrialSpec spec;
    spec.serial = std::string(1, static_cast<char>('A' + i));
    spec.seed = 20 + static_cast<std::uint64_t>(i);
    spec.duration_s = 10.0 + 5.0 * i;  // 1,000 to 5,500 rows
    const std::string bytes = daq::formatTrial(testing::simulatedTrial(spec));
    std::string zstd;
    compressTrialBytes(bytes, zstd);
    std::string one(ZSTD_compressBound(bytes.size()), '\0');
    const std::size_t n = ZSTD_compress(one.data(), one.size(), bytes.data(), bytes.size(), 1);
    ASSERT_FALSE(ZSTD_isError(n));
    one.resize(n);
    // Each within 0.5 % (a short trial may land either side), the lot smaller.
    EXPECT_LE(zstd.size(), one.size() * 1005 / 1000) << "trial " << i;
    EXPECT_EQ(decompressTrialBytes("zstd", zstd.data(), zstd.size()), bytes);
    const PreparedTrialBytes p = prepareTrialBytes(bytes);
    EXPECT_EQ(p.codec, "columns2");
    EXPECT_EQ(decompressTrialBytes(p.codec, p.blob.data(), p.blob.size()), bytes);
    ours += zstd.size();
    level1 += one.size();
    columns += p.blob.size();
  }
  EXPECT_LT(ours, level1);
  std::printf("columns2 / zstd level 1: %.3f\n",
              static_cast<double>(columns) / static_cast<double>(level1));
  EXPECT_LT(columns, level1 * 3 / 4);
}

// rapid batch's checkpoints on a thread and connection of the store's own (docs/benchmarks.md,
// "fifth pass"), with a pass every 32 pages of log instead of 1,000 so that a few dozen imports
// run through every path: background passes while the writer commits, the commit copying the
// rest of a long log, the log restarting. Whatever the interleaving, every committed trial is
// readable by another connection at once and after the store closes, byte for byte, and the
// file is sound; closing leaves no log behind.
TEST(Store, CheckpointsInTheBackgroundKeepEveryCommittedTrialWhole) {
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  std::vector<Imported> trials;
  for (std::uint64_t seed = 1; seed <= 60; ++seed) trials.push_back(simTrial("B1", seed));
  std::vector<std::int64_t> ids;
  {
    SqliteStore::Options options;
    options.checkpoint_frames = 32;
    SqliteStore store(path, options);
    store.checkpointInBackground();
    SqliteStore reader(path);
    for (const Imported& t : trials) {
      const ImportResult r = store.importTrial(importOf(t, "L"));
      ASSERT_FALSE(r.duplicate);
      ids.push_back(r.trial_id);
      EXPECT_EQ(reader.trialSourceBytes(r.trial_id), t.bytes);
    }
    EXPECT_EQ(reader.lotTrialIds("L").size(), trials.size());
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "rapid.db-wal"));
  SqliteStore reopened(path);
  EXPECT_EQ(reopened.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
  ASSERT_EQ(reopened.lotTrialIds("L"), ids);
  for (std::size_t k = 0; k < trials.size(); ++k) {
    EXPECT_EQ(reopened.trialSourceBytes(ids[k]), trials[k].bytes) << "trial " << k;
  }
  EXPECT_EQ(reopened.results({.lot = "L"}).size(), trials.size());
}

// The log restarts instead of growing (docs/benchmarks.md, "thirteenth session"): once it holds
// four times the pass interval, a commit copies the rest and the next transaction writes the log
// from its beginning again. 200 imports append some 1,700 pages; a log never restarted would end
// that long, and deleting it at the close and writing into its new blocks cost a batch ~0.1 s.
TEST(Store, TheBackgroundCheckpointsKeepTheLogShort) {
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  const auto wal = dir / "rapid.db-wal";
  std::vector<Imported> trials;
  for (std::uint64_t seed = 1; seed <= 200; ++seed) trials.push_back(simTrial("W1", seed));
  SqliteStore::Options options;
  options.checkpoint_frames = 32;
  SqliteStore store(path, options);
  store.checkpointInBackground();
  // A page and its frame header.
  const auto frame_bytes = static_cast<std::uintmax_t>(queryInt(store, "PRAGMA page_size")) + 24;
  std::uintmax_t longest = 0;
  std::size_t restarts = 0;
  std::optional<std::uint32_t> previous;  // the sequence number after the last import
  for (const Imported& t : trials) {
    ASSERT_FALSE(store.importTrial(importOf(t, "L")).duplicate);
    // The file does not shrink when the log restarts: SQLite writes a new header, whose
    // checkpoint sequence number (bytes 12-15, big-endian) goes up by one each restart.
    std::string header(32, '\0');
    std::ifstream(wal, std::ios::binary).read(header.data(), 32);
    std::uint32_t sequence = 0;
    for (std::size_t b = 12; b < 16; ++b) {
      sequence = (sequence << 8U) | static_cast<unsigned char>(header[b]);
    }
    if (previous && sequence != *previous) ++restarts;
    previous = sequence;
    longest = std::max(longest, std::filesystem::file_size(wal));
  }
  std::printf("log: %zu restarts, longest %ju frames\n", restarts, (longest - 32) / frame_bytes);
  EXPECT_GE(restarts, 2U);
  // With the commit's own copy disabled the log never restarts and ends 1,723 frames long. How
  // long it gets before a restart depends on how much CPU the background pass gets: 218-563
  // frames alone, 236-841 with two runs of this test at once on two cores (2026-12-18), so the
  // bound is well above those and well below the log that never restarts.
  EXPECT_LT(longest, 1'200 * frame_bytes) << "the log grew instead of restarting";
}

// A reader that holds its snapshot while the background passes run makes them copy only the
// frames before it: their last gathered pages go out at the pass's end (store/wal_append_vfs.h,
// the one case where a copy is written after SQLite's last write call). Every trial must still
// read back whole, while the store is open and after it closed and removed the log.
TEST(Store, AReaderHoldingItsSnapshotsDuringTheBackgroundPassesLosesNothing) {
  TempDir dir("store");
  const auto path = dir / "rapid.db";
  std::vector<Imported> trials;
  for (std::uint64_t seed = 1; seed <= 40; ++seed) {
    // 1,000 samples: blobs of a few pages, appended one after another.
    trials.push_back(simTrial("R" + std::to_string(seed % 3), seed, 10.0));
  }
  std::vector<std::int64_t> ids;
  {
    SqliteStore::Options options;
    options.checkpoint_frames = 16;
    SqliteStore store(path, options);
    store.checkpointInBackground();
    sqlite3* reader = nullptr;
    ASSERT_EQ(sqlite3_open_v2(path.c_str(), &reader, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
    for (std::size_t i = 0; i < trials.size(); ++i) {
      if (i % 4 == 0) {  // a new snapshot, held over the next four imports
        if (i > 0) {
          ASSERT_EQ(sqlite3_exec(reader, "COMMIT", nullptr, nullptr, nullptr), SQLITE_OK);
        }
        ASSERT_EQ(
            sqlite3_exec(reader, "BEGIN; SELECT COUNT(*) FROM trials", nullptr, nullptr, nullptr),
            SQLITE_OK);
      }
      ids.push_back(store.importTrial(importOf(trials[i], "L")).trial_id);
    }
    ASSERT_EQ(sqlite3_exec(reader, "COMMIT", nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(reader);
    for (std::size_t i = 0; i < trials.size(); ++i) {
      EXPECT_EQ(store.trialSourceBytes(ids[i]), trials[i].bytes) << i;
    }
  }
  EXPECT_FALSE(std::filesystem::exists(path.string() + "-wal"));
  SqliteStore reopened(path);
  EXPECT_EQ(reopened.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
  for (std::size_t i = 0; i < trials.size(); ++i) {
    EXPECT_EQ(reopened.trialSourceBytes(ids[i]), trials[i].bytes) << i;
  }
}

// The background passes come every 8 MiB of log whatever the page size (docs/benchmarks.md,
// "fourteenth session"), unless the options say how many pages.
TEST(Store, TheBackgroundPassIntervalIsEightMiBOfPages) {
  TempDir dir("store");
  SqliteStore fresh(dir / "new.db");
  EXPECT_EQ(fresh.backgroundCheckpointFrames(), 0);
  fresh.checkpointInBackground();
  EXPECT_EQ(fresh.backgroundCheckpointFrames(), 1024);  // 8 KiB pages
  SqliteStore old(copyOfOldDatabase(dir, 3));           // 4 KiB pages
  old.checkpointInBackground();
  EXPECT_EQ(old.backgroundCheckpointFrames(), 2048);
  SqliteStore::Options options;
  options.checkpoint_frames = 32;
  SqliteStore small(dir / "small.db", options);
  small.checkpointInBackground();
  EXPECT_EQ(small.backgroundCheckpointFrames(), 32);
}

TEST(Store, APreparedImportStoresTheSameAsAPlainOne) {
  const Imported t = oddTrial();
  SqliteStore store(":memory:");
  TrialImport in = importOf(t);
  in.prepared = prepareTrialBytes(t.bytes);
  in.source_bytes.clear();  // a prepared import needs only the prepared form
  const auto r = store.importTrial(in);
  EXPECT_FALSE(r.duplicate);
  EXPECT_EQ(store.trialSourceBytes(r.trial_id), t.bytes);
  EXPECT_TRUE(store.importTrial(importOf(t)).duplicate);
}

TEST(TrialContentXxh128, IgnoresExactlyWhatTheTrialReaderIgnores) {
  const std::string lf = "# rapid-trial: 1\ntime_s,duty\n0,0.5\n0.01,0.25\n";
  EXPECT_EQ(trialContentXxh128(lf), xxh128Hex(lf));  // a normal file: its plain XXH3-128
  EXPECT_TRUE(isTrialNormalForm(lf));
  for (const std::string& copy :
       {std::string("# rapid-trial: 1\r\ntime_s,duty\r\n0,0.5\r\n0.01,0.25\r\n"),
        "\xEF\xBB\xBF" + lf, std::string("# rapid-trial: 1\ntime_s,duty\n0,0.5\n0.01,0.25"),
        std::string("# rapid-trial: 1\ntime_s,duty\n0,0.5\n0.01,0.25\r"),
        std::string("\xEF\xBB\xBF# rapid-trial: 1\r\ntime_s,duty\n0,0.5\r\n0.01,0.25")}) {
    EXPECT_FALSE(isTrialNormalForm(copy)) << copy;
    EXPECT_EQ(trialNormalForm(copy), lf) << copy;
    EXPECT_EQ(trialContentXxh128(copy), xxh128Hex(lf)) << copy;
    EXPECT_EQ(trialContentSha256(copy), sha256Hex(lf)) << copy;  // the v4-v8 key, alike
  }
  // A changed sample, a CR inside a line, a BOM not at the start: different trials.
  for (const std::string& other :
       {std::string("# rapid-trial: 1\ntime_s,duty\n0,0.5\n0.01,0.26\n"),
        std::string("# rapid-trial: 1\ntime_s,duty\n0,0.5\r0.01,0.25\n"),
        std::string("# rapid-trial: 1\n\xEF\xBB\xBFtime_s,duty\n0,0.5\n0.01,0.25\n")}) {
    EXPECT_NE(trialNormalForm(other), lf) << other;
    EXPECT_NE(trialContentXxh128(other), xxh128Hex(lf)) << other;
  }
  EXPECT_EQ(trialNormalForm("a\rb\r\n"), "a\rb\n") << "a lone CR inside a line is kept";
  EXPECT_EQ(trialNormalForm(""), "");
}

TEST(TrialContentXxh128, HashedPieceByPieceIsTheHashOfTheNormalForm) {
  // XXH3 takes other code paths above 16, 128 and 240 bytes and across its 1,024-byte stripes'
  // blocks: CRLF files of many sizes, hashed in pieces, against the one-shot hash of the
  // normal form built by hand (not by trialNormalForm).
  std::string lf, crlf;
  for (int row = 0; row < 400; ++row) {
    const std::string line = std::to_string(row * 0.01) + ",0.5," + std::to_string(row * 7);
    lf += line + "\n";
    crlf += line + "\r\n";
    if (row % 37 == 0) {
      EXPECT_EQ(trialContentXxh128(crlf), xxh128Hex(lf)) << row;
      EXPECT_EQ(trialContentXxh128("\xEF\xBB\xBF" + crlf), xxh128Hex(lf)) << row;
    }
  }
  EXPECT_EQ(trialContentXxh128(crlf.substr(0, crlf.size() - 2)), xxh128Hex(lf));
}

// xxh128sum (Debian package xxhash, 0.8.1) of the same bytes: the key a user checks an exported
// trial with must be the one the store prints.
TEST(Xxh128Hex, IsWhatXxh128sumPrints) {
  EXPECT_EQ(xxh128Hex(""), "99aa06d3014798d86001c324468d497f");  // printf '' | xxh128sum
  EXPECT_EQ(xxh128Hex("abc"), "06b05ab6733a618578af5f94892f3950");
  // tests/store/fixtures/rapid-v8.db's first trial: xxh128sum of head -n 416
  // fixtures/trials/amax22-sim-01.csv (README there), 19 KB: XXH3's long-input path.
  const std::string full = base::readFile(RAPID_SOURCE_DIR "/fixtures/trials/amax22-sim-01.csv");
  std::size_t end = 0;
  for (int line = 0; line < 416; ++line) end = full.find('\n', end) + 1;
  EXPECT_EQ(xxh128Hex(full.substr(0, end)), "2d431d6eb06c4b665ce721023c6a9bf1");
}

TEST(Store, CrlfAndBomCopiesOfATrialAreOneTrialAndExportTheirOwnFirstBytes) {
  const Imported lf = simTrial("C1", 5);
  std::string crlf;
  for (const char c : lf.bytes) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  const std::string bom = "\xEF\xBB\xBF" + lf.bytes;
  SqliteStore store(":memory:");
  const Imported crlf_t{daq::parseTrial(crlf, "crlf.csv"), crlf};
  const Imported bom_t{daq::parseTrial(bom, "bom.csv"), bom};
  const auto first = store.importTrial(importOf(crlf_t, "L"));
  const auto second = store.importTrial(importOf(lf, "L"));
  const auto third = store.importTrial(importOf(bom_t, "L"));
  EXPECT_FALSE(first.duplicate);
  EXPECT_TRUE(second.duplicate);
  EXPECT_TRUE(third.duplicate);
  EXPECT_EQ(second.duplicate_of, "trial.csv");
  EXPECT_EQ(second.trial_id, first.trial_id);
  EXPECT_EQ(third.trial_id, first.trial_id);
  EXPECT_EQ(count(store, "trials"), 1);
  EXPECT_EQ(count(store, "identifications"), 1);
  EXPECT_EQ(store.trialSourceBytes(first.trial_id), crlf);  // the bytes first stored, exactly
}

TEST(Store, OpensADatabaseWrittenBeforeSchemaV4AndFindsItsCopiesByContent) {
  // tests/store/fixtures/rapid-v3.db: written by rapid at 59243dc (schema v3, qcompress blobs),
  // `rapid batch` of a 400-row trial as LF, CRLF and BOM copies (then three trials) and one
  // other trial (README there).
  TempDir dir("store");
  SqliteStore store(copyOfOldDatabase(dir, 3));
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(count(store, "trials"), 4);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE source_codec = 'qcompress'"), 4);
  // The three copies now share one content key (they stay three rows: nothing is deleted), and
  // every old blob still exports bit-exactly (trialSourceBytes checks the XXH3-128 the v9
  // migration gave it, from bytes it checked against their SHA-256).
  EXPECT_EQ(queryInt(store, "SELECT COUNT(DISTINCT content_xxh128) FROM trials"), 2);
  const std::string lf = store.trialSourceBytes(3);
  EXPECT_EQ(sha256Hex(lf), "87469b0eaba033d4bc3dbb1365f277bfb872ccba09ead557d0b0acfd70407088");
  EXPECT_EQ(store.trialSourceBytes(1), "\xEF\xBB\xBF" + lf);
  EXPECT_EQ(sha256Hex(store.trialSourceBytes(2)),
            "c066b3bc596c2bf03e41ea8420bdd815e9a392fe99a7299df3880ee4236b2595");
  EXPECT_EQ(store.results({.lot = "old-lot"}).size(), 4u);
  // A fourth copy (LF, no final newline) is found as the first stored of them.
  std::string copy = lf.substr(0, lf.size() - 1);
  const Imported t{daq::parseTrial(copy, "copy.csv"), copy};
  const auto r = store.importTrial(importOf(t, "old-lot"));
  EXPECT_TRUE(r.duplicate);
  EXPECT_EQ(r.trial_id, 1);
  EXPECT_EQ(r.duplicate_of, "amax2-bom.csv");
  EXPECT_EQ(count(store, "trials"), 4);
  EXPECT_EQ(store.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
}

/// A torque-only fit as ident reports it: k given, no voltage balance (r and its residuals NaN).
ident::FitReport torqueOnlyFit() {
  ident::FitReport f = fakeFit(3.9);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  f.torque_only = true;
  f.k_was_given = true;
  f.r_ohm = {nan, nan};
  f.mse_v2 = nan;
  f.rmse_v = nan;
  return f;
}

TEST(Store, OpensADatabaseWrittenAtSchemaV4AndStoresTorqueOnlyFitsBesideItsRows) {
  // tests/store/fixtures/rapid-v4.db: written by rapid at d424bd3 (schema v4, r NOT NULL),
  // `rapid batch --validate` of two trials of one motor: two identifications, each validated on
  // the other trial (README there). v5 rebuilds the identifications table: every row, the
  // validations that refer to it and the lot must come through.
  TempDir dir("store");
  const auto path = copyOfOldDatabase(dir, 4);
  {
    SQLite::Database raw(path.string());
    ASSERT_EQ(raw.execAndGet("SELECT \"notnull\" FROM pragma_table_info('identifications') "
                             "WHERE name = 'r_ohm'")
                  .getInt(),
              1);
  }
  SqliteStore store(path);
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(count(store, "identifications"), 2);
  EXPECT_EQ(count(store, "validations"), 2);
  const auto first = store.result(1);
  ASSERT_TRUE(first);
  EXPECT_EQ(first->r_ohm.value, 3.8527996621781746);  // the stored double
  EXPECT_EQ(first->k_nm_per_a.value, 0.36102002306319575);
  EXPECT_EQ(first->validations, 1);
  EXPECT_TRUE(first->je_kgm2.has_value()) << "the batch had a rig";
  EXPECT_EQ(store.results({.lot = "v4-lot"}).size(), 2u);
  EXPECT_EQ(queryInt(store,
                     "SELECT \"notnull\" FROM pragma_table_info('identifications') WHERE name = "
                     "'r_ohm'"),
            0);
  EXPECT_EQ(queryInt(store,
                     "SELECT COUNT(*) FROM sqlite_master WHERE type = 'index' AND name = "
                     "'identifications_by_trial'"),
            1);
  EXPECT_EQ(queryInt(store, "PRAGMA foreign_keys"), 1) << "back on after the rebuild";
  EXPECT_EQ(store.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM pragma_foreign_key_check"), 0);

  // A torque-only identification now stores, and reads back with r and the voltage residuals
  // not applicable (NaN), the rest as given.
  const auto added = store.addIdentification(
      {.trial_id = 2,
       .identification = IdentificationRecord{torqueOnlyFit(), std::nullopt, "{}"},
       .rig = std::nullopt,
       .rig_id = std::nullopt});
  const auto torque_only = store.result(added);
  ASSERT_TRUE(torque_only);
  EXPECT_TRUE(std::isnan(torque_only->r_ohm.value));
  EXPECT_TRUE(std::isnan(torque_only->r_ohm.se));
  EXPECT_TRUE(std::isnan(torque_only->mse_v2));
  EXPECT_TRUE(std::isnan(torque_only->rmse_v));
  EXPECT_DOUBLE_EQ(torque_only->k_nm_per_a.value, 0.361);
  EXPECT_DOUBLE_EQ(torque_only->rmse_nm, 2.5e-4);
  EXPECT_EQ(queryInt(store,
                     "SELECT COUNT(*) FROM identifications WHERE r_ohm IS NULL AND "
                     "mse_v2 IS NULL AND rmse_v IS NULL"),
            1);
  // Deleting a trial still cascades to its identifications and their validations.
  store.database().exec("DELETE FROM trials WHERE id = 1");
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM validations WHERE identification_id = 1"), 0);
}

TEST(Store, OpensADatabaseWrittenAtSchemaV5AndExportsItsZstdBlobsBitExact) {
  // tests/store/fixtures/rapid-v5.db: written by rapid at 8f93b99 (schema v5, every blob one
  // zstd frame of the text), `rapid batch` of four 400-row trials: LF, CRLF, no final line
  // end, and one with a leading zero (README there). Schema v6 changes no table: the old blobs
  // stay as they are and export bit-exactly; new imports are stored as tokens (columns2 since
  // schema v8).
  TempDir dir("store");
  SqliteStore store(copyOfOldDatabase(dir, 5));
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE source_codec = 'zstd'"), 4);
  const std::string full = base::readFile(RAPID_SOURCE_DIR "/fixtures/trials/amax22-sim-01.csv");
  std::size_t end = 0;
  for (int line = 0; line < 416; ++line) end = full.find('\n', end) + 1;
  EXPECT_EQ(store.trialSourceBytes(1), full.substr(0, end)) << "the first 416 lines of the fixture";
  const std::array<const char*, 4> sha256{
      "bc4c6c7940cc318b9a7c1d882cf733bb357a5fed23b6e79512fba4e951f9a690",
      "32a7f0f091af4496146b642dd00e380bb69b8ed428dd671df346e913b2ad61ea",
      "caa0d5eca52df5fdb573d3b6dde4828d72e4fcb673f8336cd1b0c1c55032799e",
      "a197578225555407659be1f2cb60b6b890a5ebe7da88844528068b92d9ccc473"};
  for (std::int64_t id = 1; id <= 4; ++id) {
    EXPECT_EQ(sha256Hex(store.trialSourceBytes(id)), sha256[static_cast<std::size_t>(id - 1)])
        << "trial " << id;
  }
  // The same files imported now: found as the trials already there (the content key is the
  // hash of the bytes, unchanged), nothing rewritten.
  const std::string lf = store.trialSourceBytes(1);
  EXPECT_TRUE(store.importTrial(importOf(Imported{daq::parseTrial(lf, "a.csv"), lf})).duplicate);
  // A new trial goes in as tokens beside the old text blobs, and both export exactly.
  const auto r = store.importTrial(importOf(Imported{daq::parseTrial(full, "full.csv"), full}));
  EXPECT_FALSE(r.duplicate);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE source_codec = 'columns2'"), 1);
  EXPECT_EQ(store.trialSourceBytes(r.trial_id), full);
  EXPECT_EQ(store.trialSourceBytes(1), lf);
  EXPECT_EQ(store.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
}

TEST(Store, OpensADatabaseWrittenAtSchemaV7AndExportsItsColumns1BlobsBitExact) {
  // tests/store/fixtures/rapid-v7.db: written by rapid at f152817 (schema v7, every trial blob
  // "columns1": one zstd frame of the tokens' layout 1), `rapid batch` of four trials (README
  // there): 2,000-row heads of the three fixture trials with LF, CRLF and no final line end, and
  // a 400-row one with the forms layout 1 keeps per field (a trailing zero, "-0.000",
  // exponents). Schema v8 changes no table: those blobs export bit-exactly beside new
  // "columns2" ones, and "columns2" stores the same bytes in no more room than f152817 did.
  TempDir dir("store");
  SqliteStore store(copyOfOldDatabase(dir, 7));
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE source_codec = 'columns1'"), 4);
  // The sources: the first 2,016 lines (16 of head, 2,000 rows) of each fixture trial, the
  // second with CRLF line ends, the third without its final line end; the fourth's SHA-256 is
  // sha256sum's of the file the fixture was made from.
  std::array<std::string, 3> heads;
  for (std::size_t i = 0; i < heads.size(); ++i) {
    const std::string full =
        base::readFile(std::string(RAPID_SOURCE_DIR) + "/fixtures/trials/amax22-sim-0" +
                       std::to_string(i + 1) + ".csv");
    std::size_t end = 0;
    for (int line = 0; line < 2016; ++line) end = full.find('\n', end) + 1;
    heads[i] = full.substr(0, end);
  }
  std::string crlf;
  for (const char ch : heads[1]) crlf += ch == '\n' ? std::string("\r\n") : std::string(1, ch);
  heads[1] = crlf;
  heads[2].pop_back();
  for (std::int64_t id = 1; id <= 3; ++id) {
    EXPECT_EQ(store.trialSourceBytes(id), heads[static_cast<std::size_t>(id - 1)]) << id;
  }
  const std::string forms = store.trialSourceBytes(4);
  EXPECT_EQ(sha256Hex(forms), "599cbae9d659a4c9eca9919be2e7503a24ae9ed2a5b61f6a0a543d1df0d23ba8");
  for (const char* field : {"0.050,", ",-0.000,", ",9.0E+00,", ",8.99990e0,"}) {
    EXPECT_NE(forms.find(field), std::string::npos) << field;
  }
  // Each stored again now: "columns2", back byte for byte, and no larger than f152817's blob.
  std::int64_t old_total = 0, new_total = 0;
  for (std::int64_t id = 1; id <= 4; ++id) {
    const std::string bytes = store.trialSourceBytes(id);
    SQLite::Statement old_blob(store.database(),
                               "SELECT source_z FROM trials WHERE id = " + std::to_string(id));
    ASSERT_TRUE(old_blob.executeStep());
    const int old_size = old_blob.getColumn(0).getBytes();
    const PreparedTrialBytes p = prepareTrialBytes(bytes);
    ASSERT_EQ(p.codec, "columns2") << id;
    EXPECT_EQ(decompressTrialBytes(p.codec, p.blob.data(), p.blob.size()), bytes) << id;
    EXPECT_LE(static_cast<int>(p.blob.size()), old_size) << id;
    old_total += old_size;
    new_total += static_cast<std::int64_t>(p.blob.size());
    // Layout 1 itself, out of the old frame: every truncation refused, flipped bits refused
    // or decoded within bounds (ASan would see a read past the end).
    const char* z = static_cast<const char*>(old_blob.getColumn(0).getBlob());
    std::string layout(ZSTD_getFrameContentSize(z, static_cast<std::size_t>(old_size)), '\0');
    ASSERT_EQ(ZSTD_decompress(layout.data(), layout.size(), z, static_cast<std::size_t>(old_size)),
              layout.size());
    ASSERT_EQ(layout[0], '\x01') << "layout 1";
    const auto tokens = daq::decodeTrialTokens(layout);
    ASSERT_TRUE(tokens.has_value());
    EXPECT_EQ(daq::formatTrialTokens(*tokens), bytes);
    for (std::size_t n = 0; n < layout.size(); n += 1 + n / 16) {
      EXPECT_FALSE(daq::decodeTrialTokens(std::string_view(layout).substr(0, n)).has_value()) << n;
    }
    for (std::size_t i = 0; i < 100; ++i) {
      std::string damaged = layout;
      damaged[(i * 7919) % damaged.size()] ^= static_cast<char>(1U << (i % 8));
      if (const auto back = daq::decodeTrialTokens(damaged)) (void)daq::formatTrialTokens(*back);
    }
  }
  std::printf("columns2 / columns1 (f152817) on the four: %.4f\n",
              static_cast<double>(new_total) / static_cast<double>(old_total));
  // A new trial goes in as columns2 beside the old blobs, and both export exactly.
  const std::string full = base::readFile(RAPID_SOURCE_DIR "/fixtures/trials/amax22-sim-01.csv");
  EXPECT_TRUE(store.importTrial(importOf(Imported{daq::parseTrial(heads[0], "a.csv"), heads[0]}))
                  .duplicate);
  const auto r = store.importTrial(importOf(Imported{daq::parseTrial(full, "full.csv"), full}));
  EXPECT_FALSE(r.duplicate);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE source_codec = 'columns2'"), 1);
  EXPECT_EQ(store.trialSourceBytes(r.trial_id), full);
  EXPECT_EQ(store.trialSourceBytes(1), heads[0]);
  EXPECT_EQ(store.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
}

/// The indices of table trials, by name.
std::vector<std::string> trialIndices(SqliteStore& s) {
  SQLite::Statement st(
      s.database(),
      "SELECT name FROM sqlite_master WHERE type = 'index' AND tbl_name = 'trials' "
      "ORDER BY name");
  std::vector<std::string> names;
  while (st.executeStep()) names.push_back(st.getColumn(0).getString());
  return names;
}

TEST(Store, OneKeyIndexIsWrittenPerTrialAndNoneForTheExactBytes) {
  // Schema v9: the content key is the one index the import path needs; the exact bytes' key
  // has none (v8 kept sha256's UNIQUE autoindex beside it), and the old rows' sha256 index is
  // partial, so that a new row adds nothing to it.
  SqliteStore store(":memory:");
  EXPECT_EQ(trialIndices(store), (std::vector<std::string>{"trials_by_content", "trials_by_motor",
                                                           "trials_by_sha256", "trials_summary"}));
  for (std::uint64_t seed = 1; seed <= 40; ++seed) store.importTrial(importOf(simTrial("K", seed)));
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE sha256 IS NULL"), 40);
  // dbstat (Debian's SQLite has it): the partial index holds no cell, the content key 40.
  EXPECT_EQ(queryInt(store, "SELECT SUM(ncell) FROM dbstat WHERE name = 'trials_by_sha256'"), 0);
  EXPECT_EQ(queryInt(store, "SELECT SUM(ncell) FROM dbstat WHERE name = 'trials_by_content'"), 40);
  EXPECT_EQ(
      queryInt(store, "SELECT \"notnull\" FROM pragma_table_info('trials') WHERE name = 'sha256'"),
      0);
  EXPECT_EQ(queryInt(store,
                     "SELECT COUNT(*) FROM pragma_table_info('trials') WHERE name = "
                     "'content_sha256'"),
            0);
}

TEST(Store, ATrialWithAnotherTrialsContentKeyIsStoredNotCalledADuplicate) {
  // A collision of content keys, accidental or crafted, made here by giving trial B the key of
  // trial A: the store compares the stored bytes before it calls B a duplicate, so B is stored,
  // and a real copy of either is still found, as the trial whose bytes it has.
  SqliteStore store(":memory:");
  const Imported a = simTrial("X1", 21);
  const Imported b = simTrial("X2", 22);
  ASSERT_NE(trialNormalForm(a.bytes), trialNormalForm(b.bytes));
  const auto first = store.importTrial(importOf(a, "L"));
  auto forged = [&](const Imported& t) {
    TrialImport in = importOf(t, "L");
    in.prepared = prepareTrialBytes(t.bytes);
    in.prepared->content_xxh128 = trialContentXxh128(a.bytes);
    return in;
  };
  const auto second = store.importTrial(forged(b));
  EXPECT_FALSE(second.duplicate) << "a key is only a candidate";
  EXPECT_NE(second.trial_id, first.trial_id);
  EXPECT_EQ(count(store, "trials"), 2);
  EXPECT_EQ(count(store, "identifications"), 2);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(DISTINCT content_xxh128) FROM trials"), 1);
  EXPECT_EQ(store.trialSourceBytes(first.trial_id), a.bytes);
  EXPECT_EQ(store.trialSourceBytes(second.trial_id), b.bytes);
  // Two candidates under one key: a CRLF copy of B (given that key too) is B, not A; the
  // prepared form alone is enough to compare (no source bytes).
  std::string crlf;
  for (const char c : b.bytes) crlf += c == '\n' ? std::string("\r\n") : std::string(1, c);
  const Imported b_crlf{daq::parseTrial(crlf, "b-crlf.csv"), crlf};
  TrialImport copy = forged(b_crlf);
  copy.source_bytes.clear();
  const auto third = store.importTrial(copy);
  EXPECT_TRUE(third.duplicate);
  EXPECT_EQ(third.trial_id, second.trial_id);
  // And A again, with its own key, is A.
  const auto fourth = store.importTrial(importOf(a, "L"));
  EXPECT_TRUE(fourth.duplicate);
  EXPECT_EQ(fourth.trial_id, first.trial_id);
  EXPECT_EQ(count(store, "trials"), 2);
}

TEST(Store, TwoTrialsWithOneExactKeyAreBothStoredAndALookupByItAsksForAnId) {
  SqliteStore store(":memory:");
  const Imported a = simTrial("Y1", 31);
  const Imported b = simTrial("Y2", 32);
  const auto first = store.importTrial(importOf(a));
  EXPECT_EQ(store.trialIdByXxh128(xxh128Hex(a.bytes)), first.trial_id);
  EXPECT_FALSE(store.trialIdByXxh128(xxh128Hex(b.bytes)));
  TrialImport in = importOf(b);
  in.prepared = prepareTrialBytes(b.bytes);
  in.prepared->xxh128 = xxh128Hex(a.bytes);  // a crafted collision of the exact bytes' key
  const auto second = store.importTrial(in);
  EXPECT_FALSE(second.duplicate);
  try {
    (void)store.trialIdByXxh128(xxh128Hex(a.bytes));
    ADD_FAILURE() << "an ambiguous key named one trial";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("name the trial by its id"), std::string::npos)
        << e.what();
  }
  // The key is the check of the exported bytes: B's bytes do not have it, so they are refused.
  EXPECT_EQ(store.trialSourceBytes(first.trial_id), a.bytes);
  EXPECT_THROW((void)store.trialSourceBytes(second.trial_id), StoreError);
}

/// The files tests/store/fixtures/rapid-v8.db was made from (README there): the first 416 lines
/// of the fixture trials 1-3 (the second with CRLF line ends, the third without its final line
/// end), the first with serial A22-009 and a leading zero in its second row, and the first with
/// a byte-order mark (found by rapid 8 as a copy of the first, so not a row).
std::array<std::string, 5> v8FixtureSources() {
  std::array<std::string, 5> files;
  for (std::size_t i = 0; i < 3; ++i) {
    const std::string full =
        base::readFile(std::string(RAPID_SOURCE_DIR) + "/fixtures/trials/amax22-sim-0" +
                       std::to_string(i + 1) + ".csv");
    std::size_t end = 0;
    for (int line = 0; line < 416; ++line) end = full.find('\n', end) + 1;
    files[i] = full.substr(0, end);
  }
  std::string crlf;
  for (const char ch : files[1]) crlf += ch == '\n' ? std::string("\r\n") : std::string(1, ch);
  files[1] = crlf;
  files[2].pop_back();
  std::string odd = files[0];
  odd.replace(odd.find("A22-001"), 7, "A22-009");
  const std::size_t row2 = odd.find('\n', odd.find("\n0,0,") + 1) + 1;
  odd.replace(row2, odd.find('\n', row2) - row2, "0.01,0.5,09,0,0");
  files[3] = odd;
  files[4] = "\xEF\xBB\xBF" + files[0];
  return files;
}

TEST(Store, AMigrationThatReadsEveryTrialIsAnnouncedOnceBeforeItRuns) {
  // v9 reads every stored trial: openStore's observer hears of it first, with the versions and
  // the count of trials (the v8 fixture holds 4 rows), and only then does the migration run.
  TempDir dir("store");
  const auto path = copyOfOldDatabase(dir, 8);
  std::vector<MigrationNotice> notices;
  int version_when_announced = -1;
  {
    const auto opened = openStore(path, [&](const MigrationNotice& n) {
      notices.push_back(n);
      SQLite::Database other(path.string(), SQLite::OPEN_READONLY);
      version_when_announced = other.execAndGet("PRAGMA user_version").getInt();
    });
    ASSERT_EQ(notices.size(), 1U);
    EXPECT_EQ(notices[0].database, path);
    EXPECT_EQ(notices[0].from_version, 8);
    EXPECT_EQ(notices[0].to_version, SqliteStore::kSchemaVersion);
    EXPECT_EQ(notices[0].trials, 4);
    EXPECT_EQ(version_when_announced, 8);  // announced before, not after
  }
  // Migrated already, and a new database (no trial to read): nothing to announce.
  notices.clear();
  (void)openStore(path, [&](const MigrationNotice& n) { notices.push_back(n); });
  (void)openStore(dir / "new.db", [&](const MigrationNotice& n) { notices.push_back(n); });
  EXPECT_TRUE(notices.empty());
}

TEST(Store, OpensADatabaseWrittenAtSchemaV8AndKeysItsTrialsByXxh128) {
  // tests/store/fixtures/rapid-v8.db: written by rapid at ead64b7 (schema v8, trials keyed by
  // SHA-256: sha256 NOT NULL UNIQUE and content_sha256), `rapid batch --rig` of five files, one
  // a BOM copy (README there). v9 rebuilds the trials table: every row, blob, identification,
  // lot membership and SHA-256 must come through, with the XXH3 keys xxh128sum gives.
  TempDir dir("store");
  const auto path = copyOfOldDatabase(dir, 8);
  {
    SQLite::Database raw(path.string());
    ASSERT_EQ(raw.execAndGet("SELECT \"notnull\" FROM pragma_table_info('trials') WHERE name = "
                             "'sha256'")
                  .getInt(),
              1);
  }
  const std::array<std::string, 5> files = v8FixtureSources();
  // sha256sum and xxh128sum of the five files.
  const std::array<const char*, 4> sha256{
      "bc4c6c7940cc318b9a7c1d882cf733bb357a5fed23b6e79512fba4e951f9a690",
      "32a7f0f091af4496146b642dd00e380bb69b8ed428dd671df346e913b2ad61ea",
      "caa0d5eca52df5fdb573d3b6dde4828d72e4fcb673f8336cd1b0c1c55032799e",
      "a197578225555407659be1f2cb60b6b890a5ebe7da88844528068b92d9ccc473"};
  const std::array<const char*, 4> xxh128{
      "2d431d6eb06c4b665ce721023c6a9bf1", "37f1089f1548b77788a812160e8dc520",
      "ea30babf80c4bbe8e76598acf4c3010b", "6ed017637aa0ca3b4f1538d136f81c95"};
  SqliteStore store(path);
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(count(store, "trials"), 4);
  EXPECT_EQ(count(store, "identifications"), 4);
  EXPECT_EQ(store.results({.lot = "v8-lot"}).size(), 4u);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE source_codec = 'columns2'"), 3);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE source_codec = 'zstd'"), 1);
  for (std::int64_t id = 1; id <= 4; ++id) {
    const auto i = static_cast<std::size_t>(id - 1);
    EXPECT_EQ(store.trialSourceBytes(id), files[i]) << "trial " << id;
    const auto row = store.trial(id);
    ASSERT_TRUE(row);
    EXPECT_EQ(row->sha256, sha256[i]) << "an old row keeps its SHA-256";
    EXPECT_EQ(row->xxh128, xxh128[i]);
    EXPECT_EQ(xxh128Hex(files[i]), xxh128[i]);
    EXPECT_EQ(store.trialIdBySha256(sha256[i]), id);
    EXPECT_EQ(store.trialIdByXxh128(xxh128[i]), id);  // 2 (CRLF) and 3 by the scan
  }
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE content_xxh128 = xxh128"), 2)
      << "the two files in normal form";
  EXPECT_EQ(trialIndices(store), (std::vector<std::string>{"trials_by_content", "trials_by_motor",
                                                           "trials_by_sha256", "trials_summary"}));
  EXPECT_EQ(queryInt(store, "PRAGMA foreign_keys"), 1) << "back on after the rebuild";
  EXPECT_EQ(store.database().execAndGet("PRAGMA integrity_check").getString(), "ok");
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM pragma_foreign_key_check"), 0);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM sqlite_temp_master"), 0);
  EXPECT_EQ(queryInt(store, "PRAGMA freelist_count"), 0) << "the old table's pages given back";

  // Dedup works on the old rows: the BOM copy, and an LF copy of the CRLF trial.
  const auto bom = store.importTrial(
      importOf(Imported{daq::parseTrial(files[4], "e-bom.csv"), files[4]}, "v8-lot"));
  EXPECT_TRUE(bom.duplicate);
  EXPECT_EQ(bom.trial_id, 1);
  EXPECT_EQ(bom.duplicate_of, "a-lf.csv");
  const std::string lf = trialNormalForm(files[1]);
  const auto copy = store.importTrial(importOf(Imported{daq::parseTrial(lf, "b.csv"), lf}));
  EXPECT_TRUE(copy.duplicate);
  EXPECT_EQ(copy.trial_id, 2);
  // A new trial goes in with its XXH3 keys and no SHA-256, beside the old rows.
  const Imported fresh = simTrial("N1", 41);
  const auto r = store.importTrial(importOf(fresh, "v8-lot"));
  EXPECT_FALSE(r.duplicate);
  EXPECT_EQ(store.trial(r.trial_id)->sha256, "");
  EXPECT_EQ(store.trial(r.trial_id)->xxh128, xxh128Hex(fresh.bytes));
  EXPECT_FALSE(store.trialIdBySha256(sha256Hex(fresh.bytes)));
  EXPECT_EQ(store.trialSourceBytes(r.trial_id), fresh.bytes);
  EXPECT_EQ(store.lotTrialIds("v8-lot"), (std::vector<std::int64_t>{1, 2, 3, 4, r.trial_id}));
  // Deleting a trial still cascades to its identifications.
  store.database().exec("DELETE FROM trials WHERE id = 4");
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM identifications WHERE trial_id = 4"), 0);
}

TEST(Store, MigrationV9LeavesADamagedOldTrialWithoutKeysAndItsExportRefused) {
  // A blob that no longer decodes to its SHA-256's bytes (trial 1 given trial 3's blob, in the
  // v8 file itself): the migration gives it no XXH3 keys rather than keys of the wrong bytes,
  // the export still refuses it (by its SHA-256), and it is never anyone's duplicate.
  TempDir dir("store");
  const auto path = copyOfOldDatabase(dir, 8);
  {
    SQLite::Database raw(path.string(), SQLite::OPEN_READWRITE);
    raw.exec(
        "UPDATE trials SET source_z = (SELECT source_z FROM trials WHERE id = 3), "
        "source_codec = (SELECT source_codec FROM trials WHERE id = 3) WHERE id = 1");
  }
  SqliteStore store(path);
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);
  EXPECT_EQ(queryInt(store, "SELECT COUNT(*) FROM trials WHERE xxh128 IS NULL"), 1);
  EXPECT_EQ(store.trial(1)->xxh128, "");
  try {
    (void)store.trialSourceBytes(1);
    ADD_FAILURE() << "a damaged trial was exported";
  } catch (const StoreError& e) {
    EXPECT_NE(std::string(e.what()).find("SHA-256"), std::string::npos) << e.what();
  }
  const std::array<std::string, 5> files = v8FixtureSources();
  EXPECT_EQ(store.trialSourceBytes(3), files[2]);
  const auto again =
      store.importTrial(importOf(Imported{daq::parseTrial(files[0], "a-lf.csv"), files[0]}));
  EXPECT_FALSE(again.duplicate) << "the damaged row does not hold these bytes any more";
  EXPECT_EQ(store.trialSourceBytes(again.trial_id), files[0]);
}

TEST(Store, ATorqueOnlyIdentificationIsStoredWithTheTrial) {
  TempDir dir("store");
  SqliteStore store(dir / "t.db");
  const Imported t = oddTrial();
  TrialImport in = importOf(t, "lot-T", std::nullopt);
  in.identification = IdentificationRecord{torqueOnlyFit(), std::nullopt, "{}"};
  const auto r = store.importTrial(in);
  ASSERT_TRUE(r.identification_id);
  const auto row = store.result(*r.identification_id);
  ASSERT_TRUE(row);
  EXPECT_TRUE(std::isnan(row->r_ohm.value));
  EXPECT_DOUBLE_EQ(row->js_kgm2.value, 1.9e-3);
}

TEST(Store, OpenStoreGivesTheSqliteBackendForAPath) {
  TempDir dir("store");
  const std::unique_ptr<Store> store = openStore(dir / "opened.db");
  const auto id = store->importTrial(importOf(oddTrial(), "lot-O")).trial_id;
  EXPECT_EQ(store->trialSourceBytes(id), kOddTrialBytes);
  EXPECT_EQ(store->lotTrialIds("lot-O"), std::vector<std::int64_t>{id});
  EXPECT_NE(dynamic_cast<SqliteStore*>(store.get()), nullptr);
}

// FIPS 180-2 examples (an independent truth for the hash the store deduplicates by).
TEST(Sha256Hex, MatchesThePublishedTestVectors) {
  EXPECT_EQ(sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

TEST(Store, DefaultPathFollowsXdgDataHome) {
  const char* old = std::getenv("XDG_DATA_HOME");
  const std::string saved = old != nullptr ? old : "";
  ::setenv("XDG_DATA_HOME", "/tmp/xdg-test", 1);
  EXPECT_EQ(defaultDatabasePath(), std::filesystem::path("/tmp/xdg-test/rapid/rapid.db"));
  ::setenv("XDG_DATA_HOME", "relative/ignored", 1);
  EXPECT_EQ(defaultDatabasePath().filename(), "rapid.db");
  EXPECT_NE(defaultDatabasePath().string().find(".local/share/rapid"), std::string::npos);
  if (old != nullptr) {
    ::setenv("XDG_DATA_HOME", saved.c_str(), 1);
  } else {
    ::unsetenv("XDG_DATA_HOME");
  }
}

}  // namespace
}  // namespace rapid::store
