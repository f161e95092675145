#include "robots/motor_file.h"

#include <cmath>
#include <optional>

#include "base/file.h"
#include "base/format.h"
#include "base/json.h"

namespace rapid::robots {

namespace {

constexpr std::string_view kSchema = "rapid-motor-params";
constexpr int kSchemaVersion = 1;
constexpr std::string_view kReferenceNote =
    "k, J_E, b and c_M refer to the shaft the dynamometer encoder measures: the gearbox output, "
    "gear included.";
// The derived blocks are recomputed on read; a file whose stored derived values disagree with its
// primary values by more than this relative amount was edited by hand and is rejected.
constexpr double kDerivedRelTol = 1e-9;

using OrderedJson = nlohmann::ordered_json;

using base::JsonValue;
using base::Range;

/// An optional number member; JSON null reads as absent.
std::optional<double> optionalNumber(const JsonValue& root, std::string_view key,
                                     const Range& range) {
  const auto v = root.find(key);
  if (!v || v->isNull()) return std::nullopt;
  return v->number(range);
}

Estimate estimate(const JsonValue& root, std::string_view key, std::string_view unit,
                  bool strictly_positive) {
  constexpr std::string_view kShape = "an object {\"value\", \"se\", \"unit\"}";
  const JsonValue j = root.at(key, kShape);
  if (!j.json().is_object()) j.fail(kShape);
  const Range range = strictly_positive ? Range::positive() : Range::nonNegative();
  Estimate e;
  e.value = j.at("value", range.describe()).number(range);
  e.se = optionalNumber(j, "se", Range::nonNegative());
  if (const auto u = j.find("unit")) u->expectString(unit);
  return e;
}

/// The derived blocks are recomputed on read; a stored value that disagrees with the one
/// recomputed from the primary values means the file was edited by hand.
void checkDerived(const JsonValue& root, std::string_view block, std::string_view key,
                  double expected) {
  const auto b = root.find(block);
  if (!b) return;
  const auto f = b->object().find(key);
  if (!f) return;
  if (!f->json().is_object() || !f->json().contains("value")) {
    f->fail("an object {\"value\", \"unit\"}");
  }
  const JsonValue value = f->at("value");
  const double stored = value.number();
  if (std::abs(stored - expected) > kDerivedRelTol * std::abs(expected)) {
    value.fail(base::shortestDecimal(expected) +
               " (recomputed from the primary values; the file is inconsistent)");
  }
}

OrderedJson valueUnit(double value, std::string_view unit) {
  OrderedJson j;
  j["value"] = value;
  j["unit"] = unit;
  return j;
}

OrderedJson estimateJson(const Estimate& e, std::string_view unit) {
  OrderedJson j;
  j["value"] = e.value;
  if (e.se) j["se"] = *e.se;
  j["unit"] = unit;
  return j;
}

}  // namespace

double MotorParameters::stallTorqueNm() const {
  return k_nm_per_a.value * supply_v / r_ohm.value;
}

double MotorParameters::backEmfDampingNmS() const {
  return k_nm_per_a.value * k_nm_per_a.value / r_ohm.value;
}

MotorParameters parseMotorParameters(std::string_view json_text, std::string_view source) {
  const base::JsonDocument doc(json_text, std::string(source));
  const JsonValue root = doc.root();
  if (!root.json().is_object()) root.fail("a JSON object");

  root.at("schema", base::quote(kSchema)).expectString(kSchema);
  if (const JsonValue v = root.at("schema_version", "1");
      !v.json().is_number_integer() || v.json() != kSchemaVersion) {
    v.fail("1");
  }
  if (const auto side = root.find("reference_side")) side->expectString("output_shaft");

  MotorParameters m;
  m.model = root.at("model", "a string").string();
  if (const auto v = root.find("serial")) m.serial = v->string();
  if (const auto v = root.find("lot")) m.lot = v->string();
  m.gear_ratio = optionalNumber(root, "gear_ratio", Range::positive());
  m.supply_v = root.at("supply_v", Range::positive().describe()).number(Range::positive());
  m.r_ohm = estimate(root, "r_ohm", "ohm", true);
  m.k_nm_per_a = estimate(root, "k_nm_per_a", "N*m/A", true);
  m.je_kgm2 = estimate(root, "je_kgm2", "kg*m^2", false);
  m.b_nm_s = estimate(root, "b_nm_s", "N*m*s", false);
  m.cm_nm = estimate(root, "cm_nm", "N*m", false);
  m.inductance_h = optionalNumber(root, "inductance_h", Range::nonNegative());
  m.stiction_nm = optionalNumber(root, "stiction_nm", Range::nonNegative());
  if (const auto v = root.find("provenance")) m.provenance = v->object().json();

  checkDerived(root, "derived", "stall_torque_nm", m.stallTorqueNm());
  checkDerived(root, "derived", "backemf_damping_nm_s", m.backEmfDampingNmS());
  if (m.gear_ratio) {
    const double g = *m.gear_ratio;
    checkDerived(root, "motor_side", "k_nm_per_a", m.k_nm_per_a.value / g);
    checkDerived(root, "motor_side", "je_kgm2", m.je_kgm2.value / (g * g));
    checkDerived(root, "motor_side", "b_nm_s", m.b_nm_s.value / (g * g));
    checkDerived(root, "motor_side", "cm_nm", m.cm_nm.value / g);
  }
  return m;
}

MotorParameters readMotorFile(const std::filesystem::path& path) {
  return parseMotorParameters(base::readFile(path), path.string());
}

std::string formatMotorParameters(const MotorParameters& motor) {
  OrderedJson j;
  j["schema"] = kSchema;
  j["schema_version"] = kSchemaVersion;
  j["model"] = motor.model;
  j["serial"] = motor.serial;
  j["lot"] = motor.lot;
  j["reference_side"] = "output_shaft";
  j["reference_note"] = kReferenceNote;
  if (motor.gear_ratio) j["gear_ratio"] = *motor.gear_ratio;
  j["supply_v"] = motor.supply_v;
  j["r_ohm"] = estimateJson(motor.r_ohm, "ohm");
  j["k_nm_per_a"] = estimateJson(motor.k_nm_per_a, "N*m/A");
  j["je_kgm2"] = estimateJson(motor.je_kgm2, "kg*m^2");
  j["b_nm_s"] = estimateJson(motor.b_nm_s, "N*m*s");
  j["cm_nm"] = estimateJson(motor.cm_nm, "N*m");
  if (motor.inductance_h) j["inductance_h"] = *motor.inductance_h;
  if (motor.stiction_nm) j["stiction_nm"] = *motor.stiction_nm;
  OrderedJson derived;
  derived["stall_torque_nm"] = valueUnit(motor.stallTorqueNm(), "N*m");
  derived["backemf_damping_nm_s"] = valueUnit(motor.backEmfDampingNmS(), "N*m*s");
  j["derived"] = derived;
  if (motor.gear_ratio) {
    const double g = *motor.gear_ratio;
    OrderedJson side;
    side["k_nm_per_a"] = valueUnit(motor.k_nm_per_a.value / g, "N*m/A");
    side["je_kgm2"] = valueUnit(motor.je_kgm2.value / (g * g), "kg*m^2");
    side["b_nm_s"] = valueUnit(motor.b_nm_s.value / (g * g), "N*m*s");
    side["cm_nm"] = valueUnit(motor.cm_nm.value / g, "N*m");
    j["motor_side"] = side;
  }
  j["provenance"] = OrderedJson::parse(motor.provenance.dump());
  return j.dump(2) + "\n";
}

void writeMotorFile(const std::filesystem::path& path, const MotorParameters& motor) {
  base::writeFileAtomically(path, formatMotorParameters(motor));
}

}  // namespace rapid::robots
