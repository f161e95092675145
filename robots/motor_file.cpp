#include "robots/motor_file.h"

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <system_error>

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

using Json = nlohmann::json;
using OrderedJson = nlohmann::ordered_json;

/// Carries the source name so every message reads "source: /pointer: expected …, got …".
class Reader {
 public:
  explicit Reader(std::string_view source) : source_(source) {}

  [[noreturn]] void fail(const std::string& pointer, const std::string& expected,
                         const std::string& got) const {
    throw std::runtime_error(source_ + ": " + pointer + ": expected " + expected + ", got " + got);
  }

  /// Quotes a string; built with append because GCC 12 gives a false -Wrestrict on "\"" + s.
  static std::string quoted(std::string_view s) {
    std::string out;
    out.reserve(s.size() + 2);
    out.push_back('"');
    out.append(s);
    out.push_back('"');
    return out;
  }

  static std::string describe(const Json& j) {
    if (j.is_string()) return quoted(j.get<std::string>());
    std::string text = j.dump();
    if (text.size() > 60) text = text.substr(0, 57) + "...";
    return std::string(j.type_name()) + " " + text;
  }

  const Json& require(const Json& obj, const std::string& key, const std::string& expected) const {
    const auto it = obj.find(key);
    if (it == obj.end()) fail("/" + key, expected, "nothing (field missing)");
    return *it;
  }

  double number(const Json& j, const std::string& pointer, const std::string& expected) const {
    if (!j.is_number()) fail(pointer, expected, describe(j));
    return j.get<double>();
  }

  double positive(const Json& j, const std::string& pointer) const {
    const double v = number(j, pointer, "a positive number");
    if (!(v > 0.0)) fail(pointer, "a positive number", Json(v).dump());
    return v;
  }

  double nonNegative(const Json& j, const std::string& pointer) const {
    const double v = number(j, pointer, "a non-negative number");
    if (!(v >= 0.0)) fail(pointer, "a non-negative number", Json(v).dump());
    return v;
  }

  std::string string(const Json& j, const std::string& pointer) const {
    if (!j.is_string()) fail(pointer, "a string", describe(j));
    return j.get<std::string>();
  }

  Estimate estimate(const Json& root, const std::string& key, std::string_view unit,
                    bool strictly_positive) const {
    const std::string ptr = "/" + key;
    const Json& j = require(root, key, "an object {\"value\", \"se\", \"unit\"}");
    if (!j.is_object()) fail(ptr, "an object {\"value\", \"se\", \"unit\"}", describe(j));
    Estimate e;
    const Json& v = require(j, "value", "a number");
    e.value = strictly_positive ? positive(v, ptr + "/value") : nonNegative(v, ptr + "/value");
    if (const auto se = j.find("se"); se != j.end() && !se->is_null()) {
      e.se = nonNegative(*se, ptr + "/se");
    }
    if (const auto u = j.find("unit"); u != j.end()) {
      const std::string got = string(*u, ptr + "/unit");
      if (got != unit) fail(ptr + "/unit", quoted(unit), quoted(got));
    }
    return e;
  }

  void checkDerived(const Json& root, const std::string& block, const std::string& key,
                    double expected) const {
    const auto b = root.find(block);
    if (b == root.end()) return;
    const std::string ptr = "/" + block + "/" + key;
    if (!b->is_object()) fail("/" + block, "an object", describe(*b));
    const auto f = b->find(key);
    if (f == b->end()) return;
    if (!f->is_object() || !f->contains("value"))
      fail(ptr, "an object {\"value\", \"unit\"}", describe(*f));
    const double stored = number((*f)["value"], ptr + "/value", "a number");
    if (std::abs(stored - expected) > kDerivedRelTol * std::abs(expected)) {
      fail(
          ptr + "/value",
          Json(expected).dump() + " (recomputed from the primary values; the file is inconsistent)",
          Json(stored).dump());
    }
  }

 private:
  std::string source_;
};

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
  const Reader rd(source);
  Json root;
  try {
    root = Json::parse(json_text);
  } catch (const Json::parse_error& e) {
    // Translate the byte offset into line:column so an editor can jump to it.
    std::size_t line = 1;
    std::size_t column = 1;
    const std::size_t end = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, json_text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (json_text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    throw std::runtime_error(std::string(source) + ":" + std::to_string(line) + ":" +
                             std::to_string(column) + ": not valid JSON (" + e.what() + ")");
  }
  if (!root.is_object()) rd.fail("", "a JSON object", Reader::describe(root));

  const std::string schema =
      rd.string(rd.require(root, "schema", "\"rapid-motor-params\""), "/schema");
  if (schema != kSchema) rd.fail("/schema", "\"rapid-motor-params\"", Reader::quoted(schema));
  const Json& version = rd.require(root, "schema_version", "1");
  if (!version.is_number_integer() || version.get<long long>() != kSchemaVersion) {
    rd.fail("/schema_version", "1", Reader::describe(version));
  }
  if (const auto side = root.find("reference_side"); side != root.end()) {
    const std::string s = rd.string(*side, "/reference_side");
    if (s != "output_shaft") rd.fail("/reference_side", "\"output_shaft\"", Reader::quoted(s));
  }

  MotorParameters m;
  m.model = rd.string(rd.require(root, "model", "a string"), "/model");
  if (const auto it = root.find("serial"); it != root.end()) m.serial = rd.string(*it, "/serial");
  if (const auto it = root.find("lot"); it != root.end()) m.lot = rd.string(*it, "/lot");
  if (const auto it = root.find("gear_ratio"); it != root.end() && !it->is_null()) {
    m.gear_ratio = rd.positive(*it, "/gear_ratio");
  }
  m.supply_v = rd.positive(rd.require(root, "supply_v", "a positive number"), "/supply_v");
  m.r_ohm = rd.estimate(root, "r_ohm", "ohm", true);
  m.k_nm_per_a = rd.estimate(root, "k_nm_per_a", "N*m/A", true);
  m.je_kgm2 = rd.estimate(root, "je_kgm2", "kg*m^2", false);
  m.b_nm_s = rd.estimate(root, "b_nm_s", "N*m*s", false);
  m.cm_nm = rd.estimate(root, "cm_nm", "N*m", false);
  if (const auto it = root.find("inductance_h"); it != root.end() && !it->is_null()) {
    m.inductance_h = rd.nonNegative(*it, "/inductance_h");
  }
  if (const auto it = root.find("stiction_nm"); it != root.end() && !it->is_null()) {
    m.stiction_nm = rd.nonNegative(*it, "/stiction_nm");
  }
  if (const auto it = root.find("provenance"); it != root.end()) {
    if (!it->is_object()) rd.fail("/provenance", "an object", Reader::describe(*it));
    m.provenance = *it;
  }

  rd.checkDerived(root, "derived", "stall_torque_nm", m.stallTorqueNm());
  rd.checkDerived(root, "derived", "backemf_damping_nm_s", m.backEmfDampingNmS());
  if (m.gear_ratio) {
    const double g = *m.gear_ratio;
    rd.checkDerived(root, "motor_side", "k_nm_per_a", m.k_nm_per_a.value / g);
    rd.checkDerived(root, "motor_side", "je_kgm2", m.je_kgm2.value / (g * g));
    rd.checkDerived(root, "motor_side", "b_nm_s", m.b_nm_s.value / (g * g));
    rd.checkDerived(root, "motor_side", "cm_nm", m.cm_nm.value / g);
  }
  return m;
}

MotorParameters readMotorFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the motor parameter file");
  // rdbuf() into a stringstream rather than istreambuf_iterator: GCC 12 flags the latter with a
  // false -Wnull-dereference.
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  if (in.bad()) throw std::runtime_error(path.string() + ": read error");
  return parseMotorParameters(text, path.string());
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
  const std::string text = formatMotorParameters(motor);
  std::random_device rd;
  std::filesystem::path tmp = path;
  tmp += ".tmp-" + std::to_string(rd());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(tmp.string() + ": cannot create a temporary file");
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.flush();
    if (!out) {
      out.close();
      std::error_code ignore;
      std::filesystem::remove(tmp, ignore);
      throw std::runtime_error(tmp.string() + ": write failed");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignore;
    std::filesystem::remove(tmp, ignore);
    throw std::runtime_error(path.string() + ": cannot rename the temporary file into place (" +
                             ec.message() + ")");
  }
}

}  // namespace rapid::robots
