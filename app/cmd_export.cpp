// rapid export: identified parameters of a motor, a lot or one result, as the motor parameter
// JSON file (robots/motor_file.h) or a C header for controller firmware.

#include <QCommandLineParser>

#include <algorithm>
#include <cinttypes>
#include <cstdio>
#include <memory>
#include <set>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/header_export.h"
#include "app/lot_summary.h"
#include "app/store_open.h"
#include "base/file.h"
#include "robots/motor_file.h"
#include "store/store.h"

namespace rapid::app {

using store::Store;

namespace {

constexpr const char* kExportDescription =
    "Export identified motor parameters for controller builds and the robot library.\n\n"
    "  rapid export MOTOR_SERIAL|RESULT_ID [--format json|header] --out FILE|-\n"
    "  rapid export --lot NAME             [--format json|header] --out FILE|-\n"
    "  rapid export --from-json motor.json --format header --out FILE   (no database)\n\n"
    "A bare argument is a motor serial if such a motor is stored, else a result id; use\n"
    "--serial or --result when both would match.\n"
    "A motor or lot export is the mean over the newest identification of each of its trials\n"
    "(a trial identified again counts once), with se = sample std/sqrt(N); a single result\n"
    "keeps its own standard errors. Only identifications made with a rig calibration count\n"
    "(J_E and c_M need it, eqs. 2.9 and 2.11).\n\n"
    "Every value is at the gearbox OUTPUT shaft (the shaft the encoder measures, gear included).\n"
    "Gear ratio: trial metadata key gear_ratio, else 'N:1' in the motor model name, else unknown;\n"
    "when known, motor-side equivalents (k/g, J/g^2, b/g^2, c/g) are written too.\n"
    "Supply voltage for sigma = k*V/r, zeta = k^2/r: --supply-v, else the trials' "
    "supply_nominal_v.\n"
    "--format defaults to json; --out - writes the file to stdout. The file's lot is the lot\n"
    "exported, or the one lot all the selected trials belong to.\n"
    "--json prints what was written as one object (schema rapid-export, docs/cli-json.md).";

struct ExportOptions {
  /// Exactly one of these names what to export.
  std::string target, lot, serial, result, from_json;
  std::int64_t result_id = 0;  ///< --result, checked
  std::string format;          ///< "json" | "header"
  std::string out;
  std::string db_path;  ///< empty: the default database
  std::string prefix = "RAPID_MOTOR";
  std::optional<double> supply_v;
  bool json = false;
};

/// nullopt after --help. @throws UsageError.
std::optional<ExportOptions> parseExport(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kExportDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("target", "motor serial or result id", "[MOTOR_SERIAL|RESULT_ID]");
  const QCommandLineOption lot_opt("lot", "export the lot's mean", "NAME");
  const QCommandLineOption serial_opt("serial", "export this motor serial", "S");
  const QCommandLineOption result_opt("result", "export this result (identification) id", "ID");
  const QCommandLineOption json_in_opt("from-json", "convert a motor parameter file", "FILE");
  const QCommandLineOption format_opt("format", "json (default) or header", "FORMAT", "json");
  const QCommandLineOption supply_opt("supply-v", "supply voltage for sigma (V)", "V");
  const QCommandLineOption prefix_opt("prefix", "header macro prefix (default RAPID_MOTOR)",
                                      "NAME");
  const QCommandLineOption out_opt("out", "output file (written atomically), or - for stdout",
                                   "FILE|-");
  const QCommandLineOption db_opt("db", "database file", "PATH");
  const QCommandLineOption json_opt("json", "print what was written as JSON");
  parser.addOptions({lot_opt, serial_opt, result_opt, json_in_opt, format_opt, supply_opt,
                     prefix_opt, out_opt, db_opt, json_opt});
  if (!parseOrHelp(parser, args, "export")) return std::nullopt;
  ExportOptions o;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() > 1) throw UsageError("expected at most one MOTOR_SERIAL|RESULT_ID");
  if (!pos.isEmpty()) o.target = pos.constFirst().toStdString();
  o.lot = textValue(parser, lot_opt);
  o.serial = textValue(parser, serial_opt);
  o.result = textValue(parser, result_opt);
  o.from_json = textValue(parser, json_in_opt);
  if (!o.result.empty()) o.result_id = idValue("--result", o.result);
  o.out = textValue(parser, out_opt);
  o.db_path = textValue(parser, db_opt);
  o.json = parser.isSet(json_opt);
  if (parser.isSet(prefix_opt)) o.prefix = textValue(parser, prefix_opt);
  const int sources = int(!o.target.empty()) + int(!o.lot.empty()) + int(!o.serial.empty()) +
                      int(!o.result.empty()) + int(!o.from_json.empty());
  if (sources != 1) {
    throw UsageError(
        "give exactly one of MOTOR_SERIAL|RESULT_ID, --lot, --serial, --result, --from-json (got " +
        std::to_string(sources) + ")");
  }
  static constexpr std::string_view kFormats[] = {"json", "header"};
  o.format = choiceValue(parser, format_opt, kFormats);
  if (o.out.empty()) throw UsageError("--out FILE is required (- writes to stdout)");
  if (o.out == "-" && o.json) {
    throw UsageError("--out - and --json exclude each other (both write to stdout)");
  }
  if (parser.isSet(supply_opt))
    o.supply_v = numberValue(parser, supply_opt, base::Range::positive());
  return o;
}

/// The one lot every result's trial belongs to, else empty (no lot, or several).
std::string lotOfResults(Store& store, const std::vector<store::ResultRow>& results) {
  std::set<std::int64_t> trial_ids;
  for (const auto& r : results) trial_ids.insert(r.trial_id);
  std::string found;
  for (const store::LotRow& lot : store.lots({})) {
    std::set<std::int64_t> members;
    for (const std::int64_t id : store.lotTrialIds(lot.name)) members.insert(id);
    if (!std::includes(members.begin(), members.end(), trial_ids.begin(), trial_ids.end())) {
      continue;
    }
    if (!found.empty()) return {};  // in two lots: which one it came from is not known
    found = lot.name;
  }
  return found;
}

/// The stored identifications the options name, with the rig calibrations they used.
ExportSelection select(Store& store, const ExportOptions& o) {
  ExportSelection sel;
  std::string serial = o.serial;
  std::int64_t result_id = o.result_id;
  if (!o.target.empty()) {
    const bool is_motor = !store.motors({.motor_serial = o.target}).empty();
    const std::optional<std::int64_t> id = parseId(o.target);
    const bool is_result = id && store.result(*id).has_value();
    if (is_motor && is_result) {
      throw UsageError("'" + o.target +
                       "' is both a motor serial and a result id; use --serial or --result");
    }
    if (!is_motor && !is_result) {
      throw InvalidInput("'" + o.target + "' is neither a stored motor serial nor a result id");
    }
    if (is_motor) serial = o.target;
    if (is_result) result_id = *id;
  }
  // A lot or a motor: the newest identification of each of its trials, as the lot summary
  // counts them (a trial re-identified with a later rig calibration or other options is one
  // trial, not two).
  if (!o.lot.empty()) {
    if (store.lots({.lot = o.lot}).empty()) throw InvalidInput("no lot named '" + o.lot + "'");
    sel.what = "lot '" + o.lot + "'";
    sel.lot = o.lot;
    sel.results = store.results(lotFilter(o.lot));
  } else if (!serial.empty()) {
    sel.what = "motor '" + serial + "'";
    sel.results = store.results({.motor_serial = serial, .newest_per_trial = true});
    if (store.motors({.motor_serial = serial}).empty()) {
      throw InvalidInput("no motor with serial '" + serial + "'");
    }
  } else {
    auto r = store.result(result_id);
    if (!r) throw InvalidInput("no result with id " + std::to_string(result_id));
    sel.what = "result " + std::to_string(result_id);
    sel.results.push_back(std::move(*r));
  }
  if (sel.results.empty()) throw Refused(sel.what + " has no identification results");
  if (sel.lot.empty()) sel.lot = lotOfResults(store, sel.results);
  std::set<std::int64_t> rig_ids;
  for (const auto& r : sel.results) {
    if (r.rig_id && (r.je_kgm2 && r.cm_nm)) rig_ids.insert(*r.rig_id);
  }
  for (const auto id : rig_ids) {
    if (auto rig = store.rig(id)) sel.rigs.push_back(std::move(*rig));
  }
  return sel;
}

/// The motor to export and a phrase saying where it came from.
struct ExportSource {
  robots::MotorParameters motor;
  std::string what;
};

ExportSource fromStore(const ExportOptions& o) {
  const std::filesystem::path db_path = existingDatabase(o.db_path);
  ExportSource out;
  try {
    const std::unique_ptr<Store> opened = openStoreForCommand(db_path);
    Store& store = *opened;
    const ExportSelection sel = select(store, o);
    out.what = sel.what;
    out.motor = aggregateMotorParameters(sel, o.supply_v);
  } catch (const std::filesystem::filesystem_error& e) {
    throw StoreFailure(e.what());
  }
  // The exported file must be one the robot library accepts (positive r, k, J; b, c >= 0).
  try {
    (void)robots::parseMotorParameters(robots::formatMotorParameters(out.motor), "exported");
  } catch (const std::runtime_error& e) {
    throw Refused(std::string("refused, the parameters are not physical: ") + e.what());
  } catch (const std::invalid_argument& e) {
    throw Refused(std::string("refused, the parameters are not physical: ") + e.what());
  }
  return out;
}

void writeExport(const ExportOptions& o, const robots::MotorParameters& motor) {
  std::string text;
  if (o.format == "json") {
    text = robots::formatMotorParameters(motor);
  } else {
    try {
      text = formatMotorHeader(motor, HeaderOptions{o.prefix});
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
  }
  if (o.out == "-") {
    std::fwrite(text.data(), 1, text.size(), stdout);
    std::fflush(stdout);
    return;
  }
  base::writeFileAtomically(o.out, text);
}

void exportMotor(const ExportOptions& o) {
  ExportSource source;
  if (!o.from_json.empty()) {
    source.motor = robots::readMotorFile(o.from_json);
    if (o.supply_v) source.motor.supply_v = *o.supply_v;
    source.what = o.from_json;
  } else {
    source = fromStore(o);
  }
  const robots::MotorParameters& motor = source.motor;
  writeExport(o, motor);
  if (o.json) {
    Json doc = jsonDocument("export");
    doc["selection"] = source.what;
    doc["format"] = o.format;
    doc["out_file"] = o.out;
    doc["model"] = motor.model;
    doc["serial"] = motor.serial.empty() ? Json(nullptr) : Json(motor.serial);
    doc["lot"] = motor.lot.empty() ? Json(nullptr) : Json(motor.lot);
    doc["gear_ratio"] = numberOrNull(motor.gear_ratio);
    doc["k_nm_per_a"] = motor.k_nm_per_a.value;
    // The parameter file itself (schema rapid-motor-params), whatever the output format.
    doc["motor"] = Json::parse(robots::formatMotorParameters(motor));
    printJson(doc);
    return;
  }
  std::fprintf(stderr, "rapid export: %s %s -> %s (k = %.4g N*m/A at the output shaft%s)\n",
               motor.model.c_str(), motor.serial.empty() ? motor.lot.c_str() : motor.serial.c_str(),
               o.out == "-" ? "stdout" : o.out.c_str(), motor.k_nm_per_a.value,
               motor.gear_ratio ? ", gear ratio known" : ", gear ratio unknown");
}

}  // namespace

void runExport(const QStringList& args) {
  if (const auto options = parseExport(args)) exportMotor(*options);
}

}  // namespace rapid::app
