// rapid db: queries of the store (motors, trials, results, lots), one trial in detail, and the
// export of a stored trial back to its exact CSV bytes.

#include <QCommandLineParser>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "app/bench_store.h"
#include "app/cli.h"
#include "app/cli_json.h"
#include "app/header_export.h"
#include "app/lot_summary.h"
#include "app/store_open.h"
#include "base/file.h"
#include "store/store.h"

namespace rapid::app {

using store::LotRow;
using store::MotorRow;
using store::QueryFilter;
using store::ResultRow;
using store::Store;
using store::TrialRow;

namespace {

constexpr const char* kDbDescription =
    "Query the rapid store.\n\n"
    "  rapid db motors  [--serial S] [--model M] [--lot L]        motors and their trial counts\n"
    "  rapid db trials  [--serial S] [--model M] [--lot L] [--status complete|aborted]\n"
    "  rapid db results [--serial S] [--model M] [--lot L] [--status ...]   identifications\n"
    "  rapid db lots    [--lot L]\n"
    "  rapid db show ID [--result]     trial ID with its identifications (or result ID)\n"
    "  rapid db export-trial ID --out FILE   the trial's exact original CSV bytes (checked\n"
    "                                  against its XXH3-128: 'xxh128sum FILE' prints the\n"
    "                                  xxh128 'db show' does)\n"
    "  rapid db lot NAME [--json]      the lot summary again (as 'rapid batch' printed it),\n"
    "                                  from the store alone, newest identification per trial\n\n"
    "k, J, b, c are at the gearbox output shaft (the shaft the encoder measures). J_E and c_M\n"
    "exist only for identifications made with a rig calibration.\n"
    "The database is --db PATH, else $XDG_DATA_HOME/rapid/rapid.db, else\n"
    "~/.local/share/rapid/rapid.db.\n"
    "--json prints one object (schema rapid-db-<action>, docs/cli-json.md).";

enum class DbAction { kMotors, kTrials, kResults, kLots, kShow, kExportTrial, kLot };

struct DbOptions {
  DbAction action = DbAction::kMotors;
  std::string action_name;
  std::int64_t id = 0;  ///< show / export-trial
  std::string db_path;  ///< empty: the default database
  QueryFilter filter;
  bool json = false;
  bool result = false;  ///< show: ID is a result id
  std::string out;      ///< export-trial
  std::string lot;      ///< lot
};

/// nullopt after --help. @throws UsageError.
std::optional<DbOptions> parseDb(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kDbDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("action",
                               "motors | trials | results | lots | show | export-trial | lot");
  parser.addPositionalArgument("id", "trial id (show, export-trial), lot name (lot)", "[ID|NAME]");
  const QCommandLineOption db_opt("db", "database file", "PATH");
  const QCommandLineOption serial_opt("serial", "only this motor serial", "S");
  const QCommandLineOption model_opt("model", "only models containing M", "M");
  const QCommandLineOption lot_opt("lot", "only trials of lot L", "L");
  const QCommandLineOption status_opt("status", "complete or aborted", "STATUS");
  const QCommandLineOption json_opt("json", "JSON output");
  const QCommandLineOption result_opt("result", "show: ID is a result (identification) id");
  const QCommandLineOption out_opt("out", "export-trial: output CSV file", "FILE");
  parser.addOptions(
      {db_opt, serial_opt, model_opt, lot_opt, status_opt, json_opt, result_opt, out_opt});
  if (!parseOrHelp(parser, args, "db")) return std::nullopt;
  const QStringList pos = parser.positionalArguments();
  if (pos.isEmpty()) throw UsageError("missing action");
  DbOptions o;
  o.action_name = pos.constFirst().toStdString();
  static const std::pair<std::string_view, DbAction> kActions[] = {
      {"motors", DbAction::kMotors},   {"trials", DbAction::kTrials},
      {"results", DbAction::kResults}, {"lots", DbAction::kLots},
      {"show", DbAction::kShow},       {"export-trial", DbAction::kExportTrial},
      {"lot", DbAction::kLot}};
  const auto found = std::find_if(std::begin(kActions), std::end(kActions),
                                  [&](const auto& a) { return a.first == o.action_name; });
  if (found == std::end(kActions)) throw UsageError("unknown action '" + o.action_name + "'");
  o.action = found->second;
  const bool needs_id = o.action == DbAction::kShow || o.action == DbAction::kExportTrial;
  const bool needs_arg = needs_id || o.action == DbAction::kLot;
  if (pos.size() != (needs_arg ? 2 : 1)) {
    throw UsageError(o.action_name + ": expected " +
                     (needs_id    ? "one ID"
                      : needs_arg ? "one lot NAME"
                                  : "no positional arguments"));
  }
  if (needs_id) o.id = idValue(o.action_name + " ID", pos.at(1).toStdString());
  if (o.action == DbAction::kLot) o.lot = pos.at(1).toStdString();
  o.db_path = textValue(parser, db_opt);
  o.filter.motor_serial = textValue(parser, serial_opt);
  o.filter.model = textValue(parser, model_opt);
  o.filter.lot = textValue(parser, lot_opt);
  if (parser.isSet(status_opt)) {
    static constexpr std::string_view kStatuses[] = {"complete", "aborted"};
    o.filter.status = choiceValue(parser, status_opt, kStatuses);
  }
  o.json = parser.isSet(json_opt);
  o.result = parser.isSet(result_opt);
  o.out = textValue(parser, out_opt);
  if (o.action == DbAction::kExportTrial && o.out.empty()) {
    throw UsageError("export-trial: --out FILE is required");
  }
  return o;
}

/// "-" for a figure that does not apply (NaN: the r and voltage MSE of a torque-only fit).
std::string num(double v) {
  if (std::isnan(v)) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

std::string optNum(const std::optional<double>& v) {
  return v ? num(*v) : "-";
}

/// Prints rows as aligned columns (the first row is the header).
void printTable(const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::size_t> width;
  for (const auto& row : rows) {
    width.resize(std::max(width.size(), row.size()), 0);
    for (std::size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  }
  for (const auto& row : rows) {
    std::string line;
    for (std::size_t c = 0; c < row.size(); ++c) {
      line += row[c];
      if (c + 1 < row.size()) line += std::string(width[c] - row[c].size() + 2, ' ');
    }
    std::printf("%s\n", line.c_str());
  }
}

Json optionalJson(const std::optional<std::int64_t>& v) {
  return v ? Json(*v) : Json(nullptr);
}

Json motorJson(const MotorRow& m) {
  return {{"id", m.id},
          {"model", m.model},
          {"serial", m.serial},
          {"gear_ratio", numberOrNull(m.gear_ratio)},
          {"nominal_v", numberOrNull(m.nominal_v)},
          {"trials", m.trials}};
}

/// The same keys as an identification report (app/identify_report.h) where they overlap.
Json resultJson(const ResultRow& r) {
  Json j;
  j["id"] = r.id;
  j["trial_id"] = r.trial_id;
  j["trial_file"] = r.trial_name;
  j["motor_model"] = r.motor_model;
  j["motor_serial"] = r.motor_serial;
  j["gear_ratio"] = numberOrNull(r.gear_ratio);
  j["reference_side"] = "output_shaft";
  j["method"] = r.method;
  putEstimate(j, "r_ohm", r.r_ohm);
  putEstimate(j, "k_nm_per_a", r.k_nm_per_a);
  putEstimate(j, "js_kgm2", r.js_kgm2);
  putEstimate(j, "b_nm_s", r.b_nm_s);
  putEstimate(j, "cs_nm", r.cs_nm);
  putEstimate(j, "je_kgm2", r.je_kgm2);
  putEstimate(j, "cm_nm", r.cm_nm);
  j["rig_id"] = optionalJson(r.rig_id);
  j["torque_only"] = std::isnan(r.r_ohm.value);  // no voltage balance: r and its MSE are null
  j["mse_v2"] = numberOrNull(r.mse_v2);
  j["rmse_v"] = numberOrNull(r.rmse_v);
  j["mse_nm2"] = r.mse_nm2;
  j["rmse_nm"] = r.rmse_nm;
  j["r2"] = r.r2;
  j["condition_number"] = r.condition_number;
  j["n_used"] = r.n_used;
  j["software_version"] = r.software_version;
  j["created_at"] = r.created_at;
  // Its checks on other trials of the motor (rapid batch --validate).
  j["validations"] = r.validations;
  j["worst_validation_speed_fit_pct"] = numberOrNull(r.worst_validation_speed_fit_pct);
  j["validation_poor"] = !r.poor_validation_reason.empty();
  if (!r.poor_validation_reason.empty()) j["poor_validation_reason"] = r.poor_validation_reason;
  return j;
}

Json trialJson(const TrialRow& t) {
  Json j;
  j["id"] = t.id;
  j["file"] = t.source_name;
  j["xxh128"] = t.xxh128.empty() ? Json(nullptr) : Json(t.xxh128);
  j["sha256"] = t.sha256.empty() ? Json(nullptr) : Json(t.sha256);  // stored before schema v9
  j["motor_model"] = t.motor_model;
  j["motor_serial"] = t.motor_serial;
  j["kind"] = t.kind;
  j["status"] = t.status;
  j["aborted_reason"] = t.aborted_reason ? Json(*t.aborted_reason) : Json(nullptr);
  j["samples"] = t.samples;
  j["sample_rate_hz"] = t.sample_rate_hz;
  j["disc_bolts"] = t.disc_bolts;
  j["disc_nuts"] = t.disc_nuts;
  j["imported_at"] = t.imported_at;
  j["metadata"] = Json::parse(t.metadata_json);
  return j;
}

Json lotJson(const LotRow& l) {
  return {{"id", l.id},
          {"name", l.name},
          {"created_at", l.created_at},
          {"trials", l.trials},
          {"motors", l.motors}};
}

/// {"schema": "rapid-db-<action>", ..., "<action>": [rows]}.
template <class Row>
void printRowsJson(const DbOptions& o, const std::vector<Row>& rows, Json (*toJson)(const Row&)) {
  Json doc = jsonDocument("db-" + o.action_name);
  Json list = Json::array();
  for (const auto& row : rows) list.push_back(toJson(row));
  doc[o.action_name] = list;
  printJson(doc);
}

void listMotors(Store& store, const DbOptions& o) {
  const auto rows = store.motors(o.filter);
  if (o.json) return printRowsJson(o, rows, &motorJson);
  std::vector<std::vector<std::string>> t{{"id", "serial", "model", "gear", "nominal_V", "trials"}};
  for (const auto& m : rows) {
    t.push_back({std::to_string(m.id), m.serial, m.model, optNum(m.gear_ratio), optNum(m.nominal_v),
                 std::to_string(m.trials)});
  }
  printTable(t);
}

void listTrials(Store& store, const DbOptions& o) {
  const auto rows = store.trials(o.filter);
  if (o.json) return printRowsJson(o, rows, &trialJson);
  std::vector<std::vector<std::string>> t{
      {"id", "serial", "model", "kind", "status", "samples", "file", "imported_at"}};
  for (const auto& r : rows) {
    t.push_back({std::to_string(r.id), r.motor_serial, r.motor_model, r.kind, r.status,
                 std::to_string(r.samples), r.source_name, r.imported_at});
  }
  printTable(t);
}

void listResults(Store& store, const DbOptions& o) {
  const auto rows = store.results(o.filter);
  if (o.json) return printRowsJson(o, rows, &resultJson);
  std::vector<std::vector<std::string>> t{{"id", "trial", "serial", "method", "r_ohm", "k_nm_per_a",
                                           "js_kgm2", "b_nm_s", "cs_nm", "je_kgm2", "cm_nm",
                                           "mse_v2", "R2", "validation"}};
  for (const auto& r : rows) {
    // The worst speed fit on the motor's other trials, POOR when flagged.
    std::string validation = "-";
    if (r.worst_validation_speed_fit_pct) {
      validation = num(*r.worst_validation_speed_fit_pct) + " %";
      if (!r.poor_validation_reason.empty()) validation += " POOR";
    }
    t.push_back({std::to_string(r.id), std::to_string(r.trial_id), r.motor_serial, r.method,
                 num(r.r_ohm.value), num(r.k_nm_per_a.value), num(r.js_kgm2.value),
                 num(r.b_nm_s.value), num(r.cs_nm.value), r.je_kgm2 ? num(r.je_kgm2->value) : "-",
                 r.cm_nm ? num(r.cm_nm->value) : "-", num(r.mse_v2), num(r.r2), validation});
  }
  printTable(t);
}

void listLots(Store& store, const DbOptions& o) {
  const auto rows = store.lots(o.filter);
  if (o.json) return printRowsJson(o, rows, &lotJson);
  std::vector<std::vector<std::string>> t{{"id", "lot", "motors", "trials", "created_at"}};
  for (const auto& l : rows) {
    t.push_back({std::to_string(l.id), l.name, std::to_string(l.motors), std::to_string(l.trials),
                 l.created_at});
  }
  printTable(t);
}

void showResult(Store& store, const DbOptions& o) {
  const auto r = store.result(o.id);
  if (!r) throw InvalidInput("show: no result with id " + std::to_string(o.id));
  // Always JSON: the stored report is itself a JSON object.
  Json doc = jsonDocument("db-result");
  doc.update(resultJson(*r));
  doc["report"] = Json::parse(r->report_json, nullptr, false);
  printJson(doc);
}

void showTrial(Store& store, const DbOptions& o) {
  const auto t = store.trial(o.id);
  if (!t) throw InvalidInput("show: no trial with id " + std::to_string(o.id));
  std::vector<ResultRow> results;
  for (auto& r : store.results({.motor_serial = t->motor_serial})) {
    if (r.trial_id == o.id) results.push_back(std::move(r));
  }
  if (o.json) {
    Json doc = jsonDocument("db-trial");
    doc.update(trialJson(*t));
    Json ids = Json::array();
    for (const auto& r : results) ids.push_back(resultJson(r));
    doc["identifications"] = ids;
    printJson(doc);
    return;
  }
  std::printf("trial %" PRId64 ": %s\n  motor: %s, serial %s\n  %s, %s%s, %" PRId64
              " samples at %g Hz, %" PRId64 " bolts, %" PRId64
              " nuts\n  xxh128 %s\n%s"
              "  imported %s\n",
              t->id, t->source_name.c_str(), t->motor_model.c_str(), t->motor_serial.c_str(),
              t->kind.c_str(), t->status.c_str(),
              t->aborted_reason ? (" (" + *t->aborted_reason + ")").c_str() : "", t->samples,
              t->sample_rate_hz, t->disc_bolts, t->disc_nuts,
              t->xxh128.empty() ? "none (damaged, see export-trial)" : t->xxh128.c_str(),
              t->sha256.empty() ? "" : ("  sha256 " + t->sha256 + "\n").c_str(),
              t->imported_at.c_str());
  if (results.empty()) std::printf("  no identification\n");
  for (const auto& r : results) {
    std::printf("  result %" PRId64 " (%s, rapid %s, %s), output-shaft side:\n", r.id,
                r.method.c_str(), r.software_version.c_str(), r.created_at.c_str());
    auto line = [](const char* name, const ident::ParameterEstimate& e, const char* unit) {
      std::printf("    %-4s = %.6g +- %.2g %s\n", name, e.value, e.se, unit);
    };
    const bool torque_only = std::isnan(r.r_ohm.value);
    if (torque_only) {
      std::printf("    r    not identified (a torque-only fit: no voltage balance)\n");
    } else {
      line("r", r.r_ohm, "ohm");
    }
    line("k", r.k_nm_per_a, torque_only ? "N*m/A (given)" : "N*m/A");
    line("J_S", r.js_kgm2, "kg*m^2");
    line("b", r.b_nm_s, "N*m*s");
    line("c_S", r.cs_nm, "N*m");
    if (r.je_kgm2) line("J_E", *r.je_kgm2, "kg*m^2");
    if (r.cm_nm) line("c_M", *r.cm_nm, "N*m");
    if (torque_only) {
      std::printf("    MSE %.4g (N*m)^2; R^2 %.4f; %" PRId64 " samples used\n", r.mse_nm2, r.r2,
                  r.n_used);
    } else {
      std::printf("    MSE %.4g V^2, %.4g (N*m)^2; R^2 %.4f; %" PRId64 " samples used\n", r.mse_v2,
                  r.mse_nm2, r.r2, r.n_used);
    }
  }
}

void exportTrial(Store& store, const DbOptions& o) {
  if (!store.trial(o.id))
    throw InvalidInput("export-trial: no trial with id " + std::to_string(o.id));
  const std::string bytes = store.trialSourceBytes(o.id);
  base::writeFileAtomically(o.out, bytes);
  if (o.json) {
    Json doc = jsonDocument("db-export-trial");
    doc["trial_id"] = o.id;
    doc["out_file"] = o.out;
    doc["bytes"] = bytes.size();
    printJson(doc);
    return;
  }
  std::fprintf(stderr, "rapid db export-trial: trial %" PRId64 " -> %s (%zu bytes)\n", o.id,
               o.out.c_str(), bytes.size());
}

void printLot(Store& store, const DbOptions& o) {
  const LotSummarizer results = storedLotSummarizer(store, o.lot);  // as rapid batch does
  if (results.empty()) {
    throw InvalidInput("lot: no identified trial in lot '" + o.lot +
                       "' (rapid db lots lists them)");
  }
  const LotSummary summary = results.finish(o.lot);
  if (o.json) {
    Json doc = jsonDocument("db-lot");
    doc["summary"] = lotSummaryJson(summary);
    printJson(doc);
    return;
  }
  std::fputs(formatLotSummaryText(summary).c_str(), stdout);
}

void db(const DbOptions& o) {
  const std::filesystem::path db_path = existingDatabase(o.db_path);
  try {
    const std::unique_ptr<Store> opened = openStoreForCommand(db_path);
    Store& store = *opened;
    switch (o.action) {
      case DbAction::kMotors:
        return listMotors(store, o);
      case DbAction::kTrials:
        return listTrials(store, o);
      case DbAction::kResults:
        return listResults(store, o);
      case DbAction::kLots:
        return listLots(store, o);
      case DbAction::kShow:
        return o.result ? showResult(store, o) : showTrial(store, o);
      case DbAction::kExportTrial:
        return exportTrial(store, o);
      case DbAction::kLot:
        return printLot(store, o);
    }
  } catch (const std::filesystem::filesystem_error& e) {
    throw StoreFailure(e.what());
  }
}

}  // namespace

void runDb(const QStringList& args) {
  if (const auto options = parseDb(args)) db(*options);
}

}  // namespace rapid::app
