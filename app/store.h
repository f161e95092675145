#pragma once
// The rapid store: one SQLite database holding motors, rig calibrations, trials (their exact
// source bytes, so a trial exports back to its CSV bit-exactly), identifications and lots.
//
// Schema versions (PRAGMA user_version), applied in order by migrate():
//   1  motors, rig_calibrations, trials, identifications
//   2  lots, lot_trials, and the query indices
// The connection runs in WAL mode with foreign keys on and a busy timeout, so several `rapid`
// processes can write one database; each trial and its identification commit in one transaction.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "app/sqlite_db.h"
#include "daq/trial.h"
#include "ident/motor_fit.h"
#include "ident/rig.h"

namespace rapid::app {

/// Thrown for store-level failures that are not SQLite errors (e.g. a database from a newer
/// rapid, an unknown id). SQLite failures surface as sqlite::Error.
class StoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// `$XDG_DATA_HOME/rapid/rapid.db`, else `~/.local/share/rapid/rapid.db`.
std::filesystem::path defaultDatabasePath();

/// Gear ratio γ of a motor: metadata key `gear_ratio` if present, else "N:1" parsed from the
/// model name (e.g. "Maxon A-max 22 64:1" -> 64), else unknown. Throws std::invalid_argument
/// when `gear_ratio` is present but not a positive number.
std::optional<double> gearRatioOf(const daq::TrialMetadata& metadata);

/// SHA-256 of `bytes`, lower-case hex.
std::string sha256Hex(std::string_view bytes);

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
  std::string source_name;            ///< file name (or a label when the trial came from a device)
  std::string source_bytes;           ///< the exact trial file bytes; exported back verbatim
  const daq::Trial* trial = nullptr;  ///< parsed form of source_bytes (metadata, sample count)
  std::optional<IdentificationRecord> identification;
  std::optional<RigRecord> rig;  ///< calibration the identification used
  std::string lot;               ///< lot to add the trial to (empty: none)
};

struct ImportResult {
  std::int64_t trial_id = 0;
  std::optional<std::int64_t> identification_id;
  bool duplicate = false;  ///< the same bytes were already stored; nothing new but lot membership
};

struct MotorRow {
  std::int64_t id = 0;
  std::string model, serial;
  std::optional<double> gear_ratio, nominal_v;
  std::int64_t trials = 0;
};

struct TrialRow {
  std::int64_t id = 0;
  std::string source_name, sha256, motor_model, motor_serial, kind, status, imported_at;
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
  std::string report_json;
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
};

class Store {
 public:
  static constexpr int kSchemaVersion = 2;

  struct Options {
    /// Migrate up to this version only (tests build older databases with it).
    int target_version = kSchemaVersion;
    int busy_timeout_ms = 30000;
  };

  /// Opens or creates the database (creating parent directories), sets WAL, foreign keys and
  /// the busy timeout, and migrates it. Throws StoreError for a database newer than this rapid.
  explicit Store(const std::filesystem::path& path);
  Store(const std::filesystem::path& path, const Options& options);

  [[nodiscard]] int schemaVersion();
  /// Applies the migrations above the current version up to `target_version`, each in its own
  /// transaction.
  void migrate(int target_version);

  /// Stores a trial, its motor, rig, identification and lot membership in ONE transaction. The
  /// same source bytes imported again are detected by their SHA-256: nothing is duplicated, the
  /// existing trial id is returned (and added to the lot).
  ImportResult importTrial(const TrialImport& input);
  std::int64_t ensureLot(std::string_view name);

  [[nodiscard]] std::vector<MotorRow> motors(const QueryFilter& filter = {});
  [[nodiscard]] std::vector<TrialRow> trials(const QueryFilter& filter = {});
  [[nodiscard]] std::vector<ResultRow> results(const QueryFilter& filter = {});
  [[nodiscard]] std::vector<LotRow> lots(const QueryFilter& filter = {});
  [[nodiscard]] std::optional<TrialRow> trial(std::int64_t id);
  [[nodiscard]] std::optional<ResultRow> result(std::int64_t id);
  [[nodiscard]] std::optional<RigRow> rig(std::int64_t id);
  /// Trial ids of a lot (empty when there is no such lot).
  [[nodiscard]] std::vector<std::int64_t> lotTrialIds(std::string_view lot);
  /// The exact bytes the trial was imported from. Throws StoreError for an unknown id.
  [[nodiscard]] std::string trialSourceBytes(std::int64_t id);

  /// Test hook: called inside importTrial's transaction after the trial row and before the
  /// identification row; a throwing hook must leave neither behind.
  std::function<void()> before_identification_insert;

  [[nodiscard]] sqlite::Connection& connection() { return db_; }

 private:
  std::int64_t upsertMotor(const daq::TrialMetadata& metadata);
  std::int64_t upsertRig(const RigRecord& rig);
  sqlite::Connection db_;
};

}  // namespace rapid::app
