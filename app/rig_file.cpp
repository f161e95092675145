#include "app/rig_file.h"

#include <array>

#include "base/check.h"
#include "base/file.h"
#include "base/json.h"

namespace rapid::app {
namespace {

constexpr std::string_view kSchema = "rapid-rig";
constexpr int kSchemaVersion = 1;

struct Field {
  std::string_view key;
  double ident::RigCalibration::*member;
  std::string_view unit;
};

constexpr std::array<Field, 5> kFields{{
    {"jb_kgm2", &ident::RigCalibration::jb_kgm2, "kg*m^2"},
    {"alpha_nm", &ident::RigCalibration::alpha_nm, "N*m"},
    {"beta_per_s2", &ident::RigCalibration::beta_per_s2, "N*m/(kg*m^2) = 1/s^2"},
    {"jbolt_kgm2", &ident::RigCalibration::jbolt_kgm2, "kg*m^2"},
    {"jnut_kgm2", &ident::RigCalibration::jnut_kgm2, "kg*m^2"},
}};

}  // namespace

RigFile parseRigFile(std::string_view json_text, std::string_view source) {
  const base::JsonDocument doc(json_text, std::string(source));
  const base::JsonValue root = doc.root();
  if (!root.json().is_object()) root.fail("a JSON object");
  root.onlyKeys({"jb_kgm2", "alpha_nm", "beta_per_s2", "jbolt_kgm2", "jnut_kgm2", "schema",
                 "schema_version", "units", "provenance"});
  static_assert(kFields.size() == 5, "the key list above names every field");
  if (const auto v = root.find("schema")) v->expectString(kSchema);
  if (const auto v = root.find("schema_version");
      v && (!v->json().is_number_integer() || v->json() != kSchemaVersion)) {
    v->fail("1");
  }

  RigFile out;
  const base::Range range = base::Range::nonNegative();
  for (const auto& f : kFields) out.rig.*f.member = root.at(f.key, range.describe()).number(range);
  if (const auto v = root.find("provenance")) out.provenance = v->object().json();
  return out;
}

ident::RigCalibration parseRigCalibration(std::string_view json_text, std::string_view source) {
  return parseRigFile(json_text, source).rig;
}

RigFile readRigFileWithProvenance(const std::filesystem::path& path) {
  return parseRigFile(base::readFile(path), path.string());
}

ident::RigCalibration readRigFile(const std::filesystem::path& path) {
  return readRigFileWithProvenance(path).rig;
}

std::string formatRigFile(const ident::RigCalibration& rig, const nlohmann::json& provenance) {
  if (!provenance.is_object()) {
    throw base::InvalidValue("rig provenance", "a JSON object", provenance.dump());
  }
  nlohmann::ordered_json doc;
  doc["schema"] = kSchema;
  doc["schema_version"] = kSchemaVersion;
  nlohmann::ordered_json units = nlohmann::ordered_json::object();
  for (const auto& f : kFields) {
    const double v =
        base::require("rig " + std::string(f.key), rig.*f.member, base::Range::nonNegative());
    doc[std::string(f.key)] = v;
    units[std::string(f.key)] = f.unit;
  }
  doc["units"] = units;
  doc["provenance"] = nlohmann::ordered_json::parse(provenance.dump());
  return doc.dump(2) + "\n";
}

void writeRigFile(const std::filesystem::path& path, const ident::RigCalibration& rig,
                  const nlohmann::json& provenance) {
  base::writeFileAtomically(path, formatRigFile(rig, provenance));
}

}  // namespace rapid::app
