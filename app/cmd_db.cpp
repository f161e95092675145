// rapid db: queries of the store (motors, trials, results, lots), one trial in detail, and the
// export of a stored trial back to its exact CSV bytes.

#include <QCommandLineParser>

#include <cinttypes>
#include <cstdio>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/cli.h"
#include "app/header_export.h"
#include "base/file.h"
#include "store/store.h"

namespace rapid::app {

using store::DatabaseError;
using store::QueryFilter;
using store::ResultRow;
using store::Store;
using store::StoreError;
using store::TrialRow;

namespace {

struct DbOptions {
  std::string action;  ///< motors | trials | results | lots | show | export-trial
  std::string id;      ///< show / export-trial
  std::string db_path;
  QueryFilter filter;
  bool json = false;
  bool result = false;  ///< show: ID is a result id
  std::string out;
};

constexpr const char* kDbDescription =
    "Query the rapid store.\n\n"
    "  rapid db motors  [--serial S] [--model M] [--lot L]        motors and their trial counts\n"
    "  rapid db trials  [--serial S] [--model M] [--lot L] [--status complete|aborted]\n"
    "  rapid db results [--serial S] [--model M] [--lot L] [--status ...]   identifications\n"
    "  rapid db lots    [--lot L]\n"
    "  rapid db show ID [--result]     trial ID with its identifications (or result ID)\n"
    "  rapid db export-trial ID --out FILE   the trial's exact original CSV bytes\n\n"
    "k, J, b, c are at the gearbox output shaft (the shaft the encoder measures). J_E and c_M\n"
    "exist only for identifications made with a rig calibration.\n"
    "The database is --db PATH, else $XDG_DATA_HOME/rapid/rapid.db, else\n"
    "~/.local/share/rapid/rapid.db.";

std::string num(double v) {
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

nlohmann::json estimateJson(const ident::ParameterEstimate& e, const char* unit) {
  return {{"value", e.value}, {"se", e.se}, {"unit", unit}};
}

nlohmann::json resultJson(const ResultRow& r) {
  nlohmann::json j;
  j["id"] = r.id;
  j["trial_id"] = r.trial_id;
  j["trial_file"] = r.trial_name;
  j["motor_model"] = r.motor_model;
  j["motor_serial"] = r.motor_serial;
  j["gear_ratio"] = r.gear_ratio ? nlohmann::json(*r.gear_ratio) : nlohmann::json(nullptr);
  j["reference_side"] = "output_shaft";
  j["method"] = r.method;
  j["r_ohm"] = estimateJson(r.r_ohm, "ohm");
  j["k_nm_per_a"] = estimateJson(r.k_nm_per_a, "N*m/A");
  j["js_kgm2"] = estimateJson(r.js_kgm2, "kg*m^2");
  j["b_nm_s"] = estimateJson(r.b_nm_s, "N*m*s");
  j["cs_nm"] = estimateJson(r.cs_nm, "N*m");
  j["je_kgm2"] = r.je_kgm2 ? estimateJson(*r.je_kgm2, "kg*m^2") : nlohmann::json(nullptr);
  j["cm_nm"] = r.cm_nm ? estimateJson(*r.cm_nm, "N*m") : nlohmann::json(nullptr);
  j["rig_id"] = r.rig_id ? nlohmann::json(*r.rig_id) : nlohmann::json(nullptr);
  j["mse_v2"] = r.mse_v2;
  j["rmse_v"] = r.rmse_v;
  j["mse_nm2"] = r.mse_nm2;
  j["rmse_nm"] = r.rmse_nm;
  j["r2"] = r.r2;
  j["condition_number"] = r.condition_number;
  j["n_used"] = r.n_used;
  j["software_version"] = r.software_version;
  j["created_at"] = r.created_at;
  return j;
}

nlohmann::json trialJson(const TrialRow& t) {
  nlohmann::json j;
  j["id"] = t.id;
  j["file"] = t.source_name;
  j["sha256"] = t.sha256;
  j["motor_model"] = t.motor_model;
  j["motor_serial"] = t.motor_serial;
  j["kind"] = t.kind;
  j["status"] = t.status;
  j["aborted_reason"] = t.aborted_reason ? nlohmann::json(*t.aborted_reason) : nullptr;
  j["samples"] = t.samples;
  j["sample_rate_hz"] = t.sample_rate_hz;
  j["disc_bolts"] = t.disc_bolts;
  j["disc_nuts"] = t.disc_nuts;
  j["imported_at"] = t.imported_at;
  j["metadata"] = nlohmann::json::parse(t.metadata_json);
  return j;
}

int list(Store& store, const DbOptions& o) {
  if (o.action == "motors") {
    const auto rows = store.motors(o.filter);
    if (o.json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& m : rows) {
        j.push_back({{"id", m.id},
                     {"model", m.model},
                     {"serial", m.serial},
                     {"gear_ratio", m.gear_ratio ? nlohmann::json(*m.gear_ratio) : nullptr},
                     {"nominal_v", m.nominal_v ? nlohmann::json(*m.nominal_v) : nullptr},
                     {"trials", m.trials}});
      }
      std::printf("%s\n", j.dump(2).c_str());
      return kExitOk;
    }
    std::vector<std::vector<std::string>> t{
        {"id", "serial", "model", "gear", "nominal_V", "trials"}};
    for (const auto& m : rows) {
      t.push_back({std::to_string(m.id), m.serial, m.model, optNum(m.gear_ratio),
                   optNum(m.nominal_v), std::to_string(m.trials)});
    }
    printTable(t);
  } else if (o.action == "trials") {
    const auto rows = store.trials(o.filter);
    if (o.json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& r : rows) j.push_back(trialJson(r));
      std::printf("%s\n", j.dump(2).c_str());
      return kExitOk;
    }
    std::vector<std::vector<std::string>> t{
        {"id", "serial", "model", "kind", "status", "samples", "file", "imported_at"}};
    for (const auto& r : rows) {
      t.push_back({std::to_string(r.id), r.motor_serial, r.motor_model, r.kind, r.status,
                   std::to_string(r.samples), r.source_name, r.imported_at});
    }
    printTable(t);
  } else if (o.action == "results") {
    const auto rows = store.results(o.filter);
    if (o.json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& r : rows) j.push_back(resultJson(r));
      std::printf("%s\n", j.dump(2).c_str());
      return kExitOk;
    }
    std::vector<std::vector<std::string>> t{{"id", "trial", "serial", "method", "r_ohm",
                                             "k_nm_per_a", "js_kgm2", "b_nm_s", "cs_nm", "je_kgm2",
                                             "cm_nm", "mse_v2", "R2"}};
    for (const auto& r : rows) {
      t.push_back({std::to_string(r.id), std::to_string(r.trial_id), r.motor_serial, r.method,
                   num(r.r_ohm.value), num(r.k_nm_per_a.value), num(r.js_kgm2.value),
                   num(r.b_nm_s.value), num(r.cs_nm.value), r.je_kgm2 ? num(r.je_kgm2->value) : "-",
                   r.cm_nm ? num(r.cm_nm->value) : "-", num(r.mse_v2), num(r.r2)});
    }
    printTable(t);
  } else {  // lots
    const auto rows = store.lots(o.filter);
    if (o.json) {
      nlohmann::json j = nlohmann::json::array();
      for (const auto& l : rows) {
        j.push_back({{"id", l.id},
                     {"name", l.name},
                     {"created_at", l.created_at},
                     {"trials", l.trials},
                     {"motors", l.motors}});
      }
      std::printf("%s\n", j.dump(2).c_str());
      return kExitOk;
    }
    std::vector<std::vector<std::string>> t{{"id", "lot", "motors", "trials", "created_at"}};
    for (const auto& l : rows) {
      t.push_back({std::to_string(l.id), l.name, std::to_string(l.motors), std::to_string(l.trials),
                   l.created_at});
    }
    printTable(t);
  }
  return kExitOk;
}

bool parseId(const std::string& text, std::int64_t& id) {
  try {
    std::size_t used = 0;
    id = std::stoll(text, &used);
    return used == text.size() && id > 0;
  } catch (const std::exception&) {
    return false;
  }
}

int show(Store& store, const DbOptions& o, std::int64_t id) {
  if (o.result) {
    const auto r = store.result(id);
    if (!r) {
      std::fprintf(stderr, "rapid db show: no result with id %" PRId64 "\n", id);
      return kExitInvalidInput;
    }
    nlohmann::json j = resultJson(*r);
    j["report"] = nlohmann::json::parse(r->report_json, nullptr, false);
    std::printf("%s\n", j.dump(2).c_str());
    return kExitOk;
  }
  const auto t = store.trial(id);
  if (!t) {
    std::fprintf(stderr, "rapid db show: no trial with id %" PRId64 "\n", id);
    return kExitInvalidInput;
  }
  std::vector<ResultRow> results;
  for (auto& r : store.results({.motor_serial = t->motor_serial})) {
    if (r.trial_id == id) results.push_back(std::move(r));
  }
  if (o.json) {
    nlohmann::json j = trialJson(*t);
    j["identifications"] = nlohmann::json::array();
    for (const auto& r : results) j["identifications"].push_back(resultJson(r));
    std::printf("%s\n", j.dump(2).c_str());
    return kExitOk;
  }
  std::printf("trial %" PRId64 ": %s\n  motor: %s, serial %s\n  %s, %s%s, %" PRId64
              " samples at %g Hz, %" PRId64 " bolts, %" PRId64
              " nuts\n  sha256 %s\n"
              "  imported %s\n",
              t->id, t->source_name.c_str(), t->motor_model.c_str(), t->motor_serial.c_str(),
              t->kind.c_str(), t->status.c_str(),
              t->aborted_reason ? (" (" + *t->aborted_reason + ")").c_str() : "", t->samples,
              t->sample_rate_hz, t->disc_bolts, t->disc_nuts, t->sha256.c_str(),
              t->imported_at.c_str());
  if (results.empty()) std::printf("  no identification\n");
  for (const auto& r : results) {
    std::printf("  result %" PRId64 " (%s, rapid %s, %s), output-shaft side:\n", r.id,
                r.method.c_str(), r.software_version.c_str(), r.created_at.c_str());
    auto line = [](const char* name, const ident::ParameterEstimate& e, const char* unit) {
      std::printf("    %-4s = %.6g +- %.2g %s\n", name, e.value, e.se, unit);
    };
    line("r", r.r_ohm, "ohm");
    line("k", r.k_nm_per_a, "N*m/A");
    line("J_S", r.js_kgm2, "kg*m^2");
    line("b", r.b_nm_s, "N*m*s");
    line("c_S", r.cs_nm, "N*m");
    if (r.je_kgm2) line("J_E", *r.je_kgm2, "kg*m^2");
    if (r.cm_nm) line("c_M", *r.cm_nm, "N*m");
    std::printf("    MSE %.4g V^2, %.4g (N*m)^2; R^2 %.4f; %" PRId64 " samples used\n", r.mse_v2,
                r.mse_nm2, r.r2, r.n_used);
  }
  return kExitOk;
}

}  // namespace

int runDb(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kDbDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("action", "motors | trials | results | lots | show | export-trial");
  parser.addPositionalArgument("id", "trial id (show, export-trial)", "[ID]");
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
  if (const auto done = parseArguments(parser, args, "db")) return *done;
  const QStringList pos = parser.positionalArguments();
  DbOptions o;
  if (pos.isEmpty()) {
    std::fprintf(stderr, "rapid db: missing action\n\n%s", qPrintable(helpText(parser, "db")));
    return kExitUsage;
  }
  o.action = pos.at(0).toStdString();
  const bool needs_id = o.action == "show" || o.action == "export-trial";
  const bool is_list =
      o.action == "motors" || o.action == "trials" || o.action == "results" || o.action == "lots";
  if (!needs_id && !is_list) {
    std::fprintf(stderr, "rapid db: unknown action '%s'\n\n%s", o.action.c_str(),
                 qPrintable(helpText(parser, "db")));
    return kExitUsage;
  }
  if (pos.size() != (needs_id ? 2 : 1)) {
    std::fprintf(stderr, "rapid db %s: expected %s\n", o.action.c_str(),
                 needs_id ? "one ID" : "no positional arguments");
    return kExitUsage;
  }
  std::int64_t id = 0;
  if (needs_id && !parseId(pos.at(1).toStdString(), id)) {
    std::fprintf(stderr, "rapid db %s: ID '%s': expected a positive integer\n", o.action.c_str(),
                 qPrintable(pos.at(1)));
    return kExitUsage;
  }
  o.db_path = parser.value(db_opt).toStdString();
  o.filter.motor_serial = parser.value(serial_opt).toStdString();
  o.filter.model = parser.value(model_opt).toStdString();
  o.filter.lot = parser.value(lot_opt).toStdString();
  o.filter.status = parser.value(status_opt).toStdString();
  o.json = parser.isSet(json_opt);
  o.result = parser.isSet(result_opt);
  o.out = parser.value(out_opt).toStdString();
  if (!o.filter.status.empty() && o.filter.status != "complete" && o.filter.status != "aborted") {
    std::fprintf(stderr, "rapid db: --status '%s': expected complete or aborted\n",
                 o.filter.status.c_str());
    return kExitUsage;
  }
  if (o.action == "export-trial" && o.out.empty()) {
    std::fprintf(stderr, "rapid db export-trial: --out FILE is required\n");
    return kExitUsage;
  }
  try {
    const std::filesystem::path db_path =
        o.db_path.empty() ? store::defaultDatabasePath() : std::filesystem::path(o.db_path);
    // Queries never create a database: a mistyped --db must not leave an empty one behind.
    if (!std::filesystem::exists(db_path)) {
      std::fprintf(stderr, "%s: no database at '%s' (rapid batch creates it; or pass --db PATH)\n",
                   "rapid db", db_path.string().c_str());
      return kExitStore;
    }
    const std::unique_ptr<Store> opened = store::openStore(db_path);
    Store& store = *opened;
    if (is_list) return list(store, o);
    if (o.action == "show") return show(store, o, id);
    if (!store.trial(id)) {
      std::fprintf(stderr, "rapid db export-trial: no trial with id %" PRId64 "\n", id);
      return kExitInvalidInput;
    }
    const std::string bytes = store.trialSourceBytes(id);
    try {
      base::writeFileAtomically(o.out, bytes);
    } catch (const std::runtime_error& e) {
      std::fprintf(stderr, "rapid db export-trial: %s\n", e.what());
      return kExitInvalidInput;
    }
    std::fprintf(stderr, "rapid db export-trial: trial %" PRId64 " -> %s (%zu bytes)\n", id,
                 o.out.c_str(), bytes.size());
    return kExitOk;
  } catch (const DatabaseError& e) {
    std::fprintf(stderr, "rapid db: database error: %s\n", e.what());
    return kExitStore;
  } catch (const StoreError& e) {
    std::fprintf(stderr, "rapid db: %s\n", e.what());
    return kExitStore;
  } catch (const std::filesystem::filesystem_error& e) {
    std::fprintf(stderr, "rapid db: %s\n", e.what());
    return kExitStore;
  }
}

}  // namespace rapid::app
