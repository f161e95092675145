// The store functions the bench's record needs (issue 16): re-identifying a stored trial, rig
// calibrations stored on their own, finding a trial by its key, and the write check made
// before a motor moves.

#include <SQLiteCpp/SQLiteCpp.h>
#include <gtest/gtest.h>

#include <string>

#include "daq/trial_file.h"
#include "store/sqlite_store.h"
#include "tests/app/batch_trials_fixture.h"
#include "tests/temp_dir.h"

namespace rapid::store {
namespace {

using rapid::testing::TempDir;

struct Imported {
  daq::Trial trial;
  std::string bytes;
};

Imported simTrial(const std::string& serial, std::uint64_t seed) {
  testing::SimTrialSpec spec;
  spec.serial = serial;
  spec.seed = seed;
  spec.duration_s = 2.0;
  std::string bytes = daq::formatTrial(testing::simulatedTrial(spec));
  return {daq::parseTrial(bytes, "sim.csv"), bytes};
}

IdentificationRecord record(double r_ohm, bool with_own) {
  IdentificationRecord rec;
  rec.fit.r_ohm = {r_ohm, 0.01};
  rec.fit.k_nm_per_a = {0.36, 0.001};
  rec.fit.js_kgm2 = {1.9e-3, 1e-5};
  rec.fit.b_nm_s = {9.5e-4, 1e-5};
  rec.fit.cs_nm = {7.4e-3, 1e-4};
  if (with_own) rec.own = ident::MotorOwnParameters{{1.7e-3, 2e-5}, {3.1e-3, 1e-4}};
  rec.report_json = "{}";
  return rec;
}

RigRecord rigRecord(const std::string& bytes) {
  return {{3.37e-5, 1.72e-3, 2.68, 5.0e-5, 3.65e-5}, "rig.json", bytes, "2026-01-01T00:00:00Z"};
}

TEST(BenchRecord, ReidentifyingAStoredTrialAddsAnIdentificationBesideTheFirst) {
  SqliteStore store(":memory:");
  const Imported t = simTrial("S1", 3);
  TrialImport in;
  in.source_name = "a.csv";
  in.source_bytes = t.bytes;
  in.metadata = &t.trial.metadata;
  in.samples = t.trial.size();
  in.identification = record(3.9, false);
  const ImportResult first = store.importTrial(in);
  ASSERT_TRUE(first.identification_id);

  const std::int64_t second = store.addIdentification(
      {first.trial_id, record(4.1, true), rigRecord(R"({"jb_kgm2": 3.37e-5})"), std::nullopt});
  EXPECT_NE(second, *first.identification_id);
  const auto rows = store.results({});
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].trial_id, first.trial_id);
  EXPECT_EQ(rows[1].trial_id, first.trial_id);
  EXPECT_FALSE(rows[0].je_kgm2);
  ASSERT_TRUE(rows[1].je_kgm2);
  EXPECT_DOUBLE_EQ(rows[1].je_kgm2->value, 1.7e-3);
  ASSERT_TRUE(rows[1].rig_id);
  EXPECT_DOUBLE_EQ(rows[1].r_ohm.value, 4.1);
}

TEST(BenchRecord, AStoredCalibrationIsUsedByIdAndStoredOncePerFile) {
  SqliteStore store(":memory:");
  const std::string bytes = R"({"schema": "rapid-rig", "provenance": {"trials": []}})";
  const std::int64_t rig = store.importRigCalibration(rigRecord(bytes));
  EXPECT_EQ(store.importRigCalibration(rigRecord(bytes)), rig);
  EXPECT_EQ(store.rigSourceBytes(rig), bytes);
  EXPECT_THROW((void)store.rigSourceBytes(rig + 1), StoreError);

  const Imported t = simTrial("S2", 4);
  TrialImport in;
  in.source_name = "b.csv";
  in.source_bytes = t.bytes;
  in.metadata = &t.trial.metadata;
  in.samples = t.trial.size();
  const ImportResult stored = store.importTrial(in);
  EXPECT_FALSE(stored.identification_id);
  EXPECT_EQ(store.trialIdByXxh128(xxh128Hex(t.bytes)), stored.trial_id);
  EXPECT_FALSE(store.trialIdByXxh128(xxh128Hex("other")));
  // Only the trials stored before schema v9 have a SHA-256 (OpensADatabaseWrittenAtSchemaV8...).
  EXPECT_FALSE(store.trialIdBySha256(sha256Hex(t.bytes)));

  store.addIdentification({stored.trial_id, record(3.8, true), std::nullopt, rig});
  const auto rows = store.results({});
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].rig_id, rig);
  // Unknown ids are refused and nothing is written.
  EXPECT_THROW(store.addIdentification({stored.trial_id, record(3.8, true), std::nullopt, rig + 7}),
               StoreError);
  EXPECT_THROW(store.addIdentification({stored.trial_id + 9, record(3.8, false), {}, {}}),
               StoreError);
  EXPECT_EQ(store.results({}).size(), 1u);
}

TEST(BenchRecord, WriteCheckPassesOnAFreeDatabaseAndFailsWhileAnotherWriterHoldsIt) {
  TempDir dir("bench-record");
  const auto path = dir / "rapid.db";
  SqliteStore store(path, {.target_version = SqliteStore::kSchemaVersion, .busy_timeout_ms = 50});
  store.checkWritable();
  EXPECT_EQ(store.schemaVersion(), SqliteStore::kSchemaVersion);  // rolled back, unchanged
  SqliteStore other(path);
  SQLite::Transaction hold(other.database(), SQLite::TransactionBehavior::IMMEDIATE);
  try {
    store.checkWritable();
    ADD_FAILURE() << "the write check passed while another connection held the write lock";
  } catch (const DatabaseError& e) {
    EXPECT_TRUE(e.busy()) << e.what();
  }
}

}  // namespace
}  // namespace rapid::store
