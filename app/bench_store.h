#pragma once
// The bench's record (issue 16): `rapid run`, `replay`, `identify` and `spindown` keep what they
// measured in the store `rapid db` reads (--db PATH, else the default path) unless --no-store.
// The store is opened and checked writable before anything moves, so a database that cannot
// take the result stops a run before it starts (exit 7), never after the motor has run.

#include <QCommandLineOption>
#include <QCommandLineParser>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/identify_report.h"
#include "daq/trial.h"
#include "store/store.h"

namespace rapid::app {

/// --db and --no-store, added to a command's parser.
struct StoreOptionSet {
  QCommandLineOption db{"db", "store results in this database (default: the rapid store)", "PATH"};
  QCommandLineOption no_store{"no-store", "do not store the trial and its results"};
  void addTo(QCommandLineParser& parser) const { parser.addOptions({db, no_store}); }
};

struct StoreSelection {
  std::string db_path;  ///< empty: store::defaultDatabasePath()
  bool enabled = true;  ///< false with --no-store
};
/// @throws UsageError when both --db and --no-store are given.
StoreSelection storeSelection(const QCommandLineParser& parser, const StoreOptionSet& options);

/// An open store and where it is.
struct BenchStore {
  std::filesystem::path path;
  std::unique_ptr<store::Store> store;
};

/// Opens (creating) the selected store and checks that it can be written; nullopt with
/// --no-store. @throws StoreFailure naming the database and why.
std::optional<BenchStore> openBenchStore(const StoreSelection& selection);

/// What was stored of one trial.
struct StoredTrial {
  std::int64_t trial_id = 0;
  std::optional<std::int64_t> identification_id;
  std::optional<std::int64_t> rig_id;
  bool duplicate = false;  ///< the same bytes were stored before (the trial id is theirs)
};

/// A calibration for an identification: a rig file (stored once per distinct file) or one
/// already in the store.
struct RigUse {
  std::optional<store::RigRecord> record;
  std::optional<std::int64_t> stored_id;
};

/// The record of a rig file as the store keeps it: its exact bytes, its name and its date
/// (provenance "date", else empty: the store uses the import time). @throws like readRigFile.
store::RigRecord readRigRecord(const std::filesystem::path& path);

/// The store's record of an identification: the fit, J_E/c_M, and the report JSON.
store::IdentificationRecord identificationRecord(const IdentifyResult& result,
                                                 const std::string& source);

/// Stores a trial file's exact bytes (aborted runs and refused fits without an identification)
/// and, with `result`, its identification and the calibration it used. The same bytes stored
/// before keep their trial id and gain this identification. @throws StoreFailure.
StoredTrial storeTrial(BenchStore& bench, const std::string& source_name,
                       const std::string& source_bytes, const daq::Trial& trial,
                       const IdentifyResult* result, const RigUse& rig);

/// {"db", "trial_id", "identification_id", "rig_calibration_id", "duplicate"} (docs/cli-json.md).
Json storedJson(const BenchStore& bench, const StoredTrial& stored);
/// "stored in DB: trial 3, identification 7 (rig calibration 1)".
std::string storedLine(const BenchStore& bench, const StoredTrial& stored);

/// Runs `f` on the store; a store failure becomes StoreFailure naming `what`.
template <class F>
auto storing(const BenchStore& bench, std::string_view what, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const store::StoreError& e) {
    throw StoreFailure(std::string(what) + ": " + e.what());
  } catch (const std::filesystem::filesystem_error& e) {
    throw StoreFailure(bench.path.string() + ": " + std::string(what) + ": " + e.what());
  }
}

}  // namespace rapid::app
