// rapid export: identified parameters of a motor, a lot or one result, as the motor parameter
// JSON file (robots/motor_file.h) or a C header for controller firmware.

#include <QCommandLineParser>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <set>
#include <string>

#include "app/cli.h"
#include "app/header_export.h"
#include "base/file.h"
#include "robots/motor_file.h"
#include "store/store.h"

namespace rapid::app {

using store::DatabaseError;
using store::Store;
using store::StoreError;

namespace {

constexpr const char* kExportDescription =
    "Export identified motor parameters for controller builds and the robot library.\n\n"
    "  rapid export MOTOR_SERIAL|RESULT_ID --format json|header --out FILE\n"
    "  rapid export --lot NAME             --format json|header --out FILE\n"
    "  rapid export --from-json motor.json --format header --out FILE   (no database)\n\n"
    "A bare argument is a motor serial if such a motor is stored, else a result id; use\n"
    "--serial or --result when both would match.\n"
    "A motor or lot export is the mean over its identifications, with se = sample std/sqrt(N);\n"
    "a single result keeps its own standard errors. Only identifications made with a rig\n"
    "calibration count (J_E and c_M need it, eqs. 2.9 and 2.11).\n\n"
    "Every value is at the gearbox OUTPUT shaft (the shaft the encoder measures, gear included).\n"
    "Gear ratio: trial metadata key gear_ratio, else 'N:1' in the motor model name, else unknown;\n"
    "when known, motor-side equivalents (k/g, J/g^2, b/g^2, c/g) are written too.\n"
    "Supply voltage for sigma = k*V/r, zeta = k^2/r: --supply-v, else the trials' "
    "supply_nominal_v.";

struct ExportOptions {
  std::string target, lot, serial, result, from_json, format, out, db_path;
  std::string prefix = "RAPID_MOTOR";
  std::optional<double> supply_v;
};

bool parseId(const std::string& text, std::int64_t& id) {
  if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos) return false;
  try {
    id = std::stoll(text);
    return id > 0;
  } catch (const std::exception&) {
    return false;
  }
}

struct Failure {
  int code;
  std::string message;
};

ExportSelection select(Store& store, const ExportOptions& o) {
  ExportSelection sel;
  std::string serial = o.serial;
  std::int64_t result_id = 0;
  if (!o.result.empty() && !parseId(o.result, result_id)) {
    throw Failure{kExitUsage, "--result '" + o.result + "': expected a positive integer"};
  }
  if (!o.target.empty()) {
    const bool is_motor = !store.motors({.motor_serial = o.target}).empty();
    std::int64_t id = 0;
    const bool is_result = parseId(o.target, id) && store.result(id).has_value();
    if (is_motor && is_result) {
      throw Failure{kExitUsage, "'" + o.target +
                                    "' is both a motor serial and a result id; use --serial or "
                                    "--result"};
    }
    if (!is_motor && !is_result) {
      throw Failure{kExitInvalidInput,
                    "'" + o.target + "' is neither a stored motor serial nor a result id"};
    }
    if (is_motor) serial = o.target;
    if (is_result) result_id = id;
  }
  if (!o.lot.empty()) {
    if (store.lots({.lot = o.lot}).empty()) {
      throw Failure{kExitInvalidInput, "no lot named '" + o.lot + "'"};
    }
    sel.what = "lot '" + o.lot + "'";
    sel.lot = o.lot;
    sel.results = store.results({.lot = o.lot});
  } else if (!serial.empty()) {
    sel.what = "motor '" + serial + "'";
    sel.results = store.results({.motor_serial = serial});
    if (store.motors({.motor_serial = serial}).empty()) {
      throw Failure{kExitInvalidInput, "no motor with serial '" + serial + "'"};
    }
  } else {
    auto r = store.result(result_id);
    if (!r) throw Failure{kExitInvalidInput, "no result with id " + std::to_string(result_id)};
    sel.what = "result " + std::to_string(result_id);
    sel.results.push_back(std::move(*r));
  }
  if (sel.results.empty()) {
    throw Failure{kExitRefused, sel.what + " has no identification results"};
  }
  std::set<std::int64_t> rig_ids;
  for (const auto& r : sel.results) {
    if (r.rig_id && (r.je_kgm2 && r.cm_nm)) rig_ids.insert(*r.rig_id);
  }
  for (const auto id : rig_ids) {
    if (auto rig = store.rig(id)) sel.rigs.push_back(std::move(*rig));
  }
  return sel;
}

}  // namespace

int runExport(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(QString::fromUtf8(kExportDescription));
  parser.addHelpOption();
  parser.addPositionalArgument("target", "motor serial or result id", "[MOTOR_SERIAL|RESULT_ID]");
  const QCommandLineOption lot_opt("lot", "export the lot's mean", "NAME");
  const QCommandLineOption serial_opt("serial", "export this motor serial", "S");
  const QCommandLineOption result_opt("result", "export this result (identification) id", "ID");
  const QCommandLineOption json_in_opt("from-json", "convert a motor parameter file", "FILE");
  const QCommandLineOption format_opt("format", "json or header", "FORMAT");
  const QCommandLineOption supply_opt("supply-v", "supply voltage for sigma (V)", "V");
  const QCommandLineOption prefix_opt("prefix", "header macro prefix (default RAPID_MOTOR)",
                                      "NAME");
  const QCommandLineOption out_opt("out", "output file (written atomically)", "FILE");
  const QCommandLineOption db_opt("db", "database file", "PATH");
  parser.addOptions({lot_opt, serial_opt, result_opt, json_in_opt, format_opt, supply_opt,
                     prefix_opt, out_opt, db_opt});
  if (const auto done = parseArguments(parser, args, "export")) return *done;
  ExportOptions o;
  const QStringList pos = parser.positionalArguments();
  if (pos.size() > 1) {
    std::fprintf(stderr, "rapid export: expected at most one MOTOR_SERIAL|RESULT_ID\n");
    return kExitUsage;
  }
  if (!pos.isEmpty()) o.target = pos.at(0).toStdString();
  o.lot = parser.value(lot_opt).toStdString();
  o.serial = parser.value(serial_opt).toStdString();
  o.result = parser.value(result_opt).toStdString();
  o.from_json = parser.value(json_in_opt).toStdString();
  o.format = parser.value(format_opt).toStdString();
  o.out = parser.value(out_opt).toStdString();
  o.db_path = parser.value(db_opt).toStdString();
  if (parser.isSet(prefix_opt)) o.prefix = parser.value(prefix_opt).toStdString();
  const int sources = int(!o.target.empty()) + int(!o.lot.empty()) + int(!o.serial.empty()) +
                      int(!o.result.empty()) + int(!o.from_json.empty());
  if (sources != 1) {
    std::fprintf(stderr,
                 "rapid export: give exactly one of MOTOR_SERIAL|RESULT_ID, --lot, --serial, "
                 "--result, --from-json (got %d)\n",
                 sources);
    return kExitUsage;
  }
  if (o.format != "json" && o.format != "header") {
    std::fprintf(stderr, "rapid export: --format '%s': expected json or header\n",
                 o.format.c_str());
    return kExitUsage;
  }
  if (o.out.empty()) {
    std::fprintf(stderr, "rapid export: --out FILE is required\n");
    return kExitUsage;
  }
  if (parser.isSet(supply_opt)) {
    bool ok = false;
    const double v = parser.value(supply_opt).toDouble(&ok);
    if (!ok || !std::isfinite(v) || v <= 0.0) {
      std::fprintf(stderr, "rapid export: --supply-v '%s': expected a positive voltage\n",
                   qPrintable(parser.value(supply_opt)));
      return kExitUsage;
    }
    o.supply_v = v;
  }

  robots::MotorParameters motor;
  try {
    if (!o.from_json.empty()) {
      motor = robots::readMotorFile(o.from_json);
      if (o.supply_v) motor.supply_v = *o.supply_v;
    } else {
      const std::filesystem::path db_path =
          o.db_path.empty() ? store::defaultDatabasePath() : std::filesystem::path(o.db_path);
      // Queries never create a database: a mistyped --db must not leave an empty one behind.
      if (!std::filesystem::exists(db_path)) {
        std::fprintf(stderr,
                     "%s: no database at '%s' (rapid batch creates it; or pass --db PATH)\n",
                     "rapid export", db_path.string().c_str());
        return kExitStore;
      }
      const std::unique_ptr<Store> opened = store::openStore(db_path);
      Store& store = *opened;
      motor = aggregateMotorParameters(select(store, o), o.supply_v);
      // The exported file must be one the robot library accepts (positive r, k, J; b, c >= 0).
      (void)robots::parseMotorParameters(robots::formatMotorParameters(motor), "exported");
    }
  } catch (const Failure& f) {
    std::fprintf(stderr, "rapid export: %s\n", f.message.c_str());
    return f.code;
  } catch (const ExportRefused& e) {
    std::fprintf(stderr, "rapid export: refused: %s\n", e.what());
    return kExitRefused;
  } catch (const DatabaseError& e) {
    std::fprintf(stderr, "rapid export: database error: %s\n", e.what());
    return kExitStore;
  } catch (const StoreError& e) {
    std::fprintf(stderr, "rapid export: %s\n", e.what());
    return kExitStore;
  } catch (const std::filesystem::filesystem_error& e) {
    std::fprintf(stderr, "rapid export: %s\n", e.what());
    return kExitStore;
  } catch (const std::runtime_error& e) {
    // readMotorFile's messages name the file and field; for a stored export this is the
    // validation of the aggregated values (e.g. a negative friction estimate).
    std::fprintf(stderr, "rapid export: %s: %s\n",
                 o.from_json.empty() ? "refused, the parameters are not physical" : "invalid input",
                 e.what());
    return o.from_json.empty() ? kExitRefused : kExitInvalidInput;
  }

  try {
    if (o.format == "json") {
      robots::writeMotorFile(o.out, motor);
    } else {
      base::writeFileAtomically(o.out, formatMotorHeader(motor, HeaderOptions{o.prefix}));
    }
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "rapid export: %s\n", e.what());
    return kExitUsage;
  } catch (const std::runtime_error& e) {
    std::fprintf(stderr, "rapid export: %s\n", e.what());
    return kExitInvalidInput;
  }
  std::fprintf(stderr, "rapid export: %s %s -> %s (k = %.4g N*m/A at the output shaft%s)\n",
               motor.model.c_str(), motor.serial.empty() ? motor.lot.c_str() : motor.serial.c_str(),
               o.out.c_str(), motor.k_nm_per_a.value,
               motor.gear_ratio ? ", gear ratio known" : ", gear ratio unknown");
  return kExitOk;
}

}  // namespace rapid::app
