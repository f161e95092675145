#include "app/rig_file.h"

#include "daq/file_io.h"

#include <array>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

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

constexpr std::array<std::string_view, 4> kOtherKeys{"schema", "schema_version", "provenance",
                                                     "units"};

[[noreturn]] void fail(std::string_view source, std::string_view pointer, const std::string& what) {
  std::string msg(source);
  msg += ": ";
  msg += pointer;
  msg += ": ";
  msg += what;
  throw std::runtime_error(msg);
}

// JSON pointer of a top-level key. (Built with append: GCC 12 warns falsely, -Wrestrict, on
// `"/" + std::string` here.)
std::string pointerOf(std::string_view key) {
  std::string p = "/";
  p.append(key);
  return p;
}

std::string shown(const nlohmann::json& v) {
  std::string s = v.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

}  // namespace

RigFile parseRigFile(std::string_view json_text, std::string_view source) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(json_text.begin(), json_text.end());
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is the 1-based offset of the offending character; report line:column too.
    std::size_t line = 1, column = 1;
    const std::size_t end = std::min<std::size_t>(e.byte > 0 ? e.byte - 1 : 0, json_text.size());
    for (std::size_t i = 0; i < end; ++i) {
      if (json_text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    throw std::runtime_error(std::string(source) + ":" + std::to_string(line) + ":" +
                             std::to_string(column) + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object()) fail(source, "/", "expected a JSON object, got " + shown(doc));

  for (const auto& [key, value] : doc.items()) {
    bool known = false;
    for (const auto& f : kFields) known = known || key == f.key;
    for (const auto& k : kOtherKeys) known = known || key == k;
    if (!known) {
      fail(source, pointerOf(key),
           "unknown field (expected jb_kgm2, alpha_nm, beta_per_s2, jbolt_kgm2, jnut_kgm2, "
           "schema, schema_version, units, provenance)");
    }
  }
  if (auto it = doc.find("schema"); it != doc.end() && *it != kSchema) {
    fail(source, "/schema", "expected \"rapid-rig\", got " + shown(*it));
  }
  if (auto it = doc.find("schema_version"); it != doc.end() && *it != kSchemaVersion) {
    fail(source, "/schema_version", "expected 1, got " + shown(*it));
  }

  RigFile out;
  for (const auto& f : kFields) {
    const std::string pointer = pointerOf(f.key);
    auto it = doc.find(std::string(f.key));
    if (it == doc.end()) fail(source, pointer, "missing (expected a non-negative number)");
    // JSON cannot hold NaN or infinity, so a number here is finite.
    if (!it->is_number() || it->get<double>() < 0.0) {
      fail(source, pointer, "expected a non-negative number, got " + shown(*it));
    }
    out.rig.*f.member = it->get<double>();
  }
  if (auto it = doc.find("provenance"); it != doc.end()) {
    if (!it->is_object()) fail(source, "/provenance", "expected an object, got " + shown(*it));
    out.provenance = *it;
  }
  return out;
}

ident::RigCalibration parseRigCalibration(std::string_view json_text, std::string_view source) {
  return parseRigFile(json_text, source).rig;
}

RigFile readRigFileWithProvenance(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path.string() + ": read error");
  return parseRigFile(text.str(), path.string());
}

ident::RigCalibration readRigFile(const std::filesystem::path& path) {
  return readRigFileWithProvenance(path).rig;
}

std::string formatRigFile(const ident::RigCalibration& rig, const nlohmann::json& provenance) {
  if (!provenance.is_object()) {
    throw std::invalid_argument("rig provenance: expected a JSON object, got " + shown(provenance));
  }
  nlohmann::ordered_json doc;
  doc["schema"] = kSchema;
  doc["schema_version"] = kSchemaVersion;
  nlohmann::ordered_json units = nlohmann::ordered_json::object();
  for (const auto& f : kFields) {
    const double v = rig.*f.member;
    if (!std::isfinite(v) || v < 0.0) {
      throw std::invalid_argument("rig " + std::string(f.key) +
                                  ": expected a non-negative finite number, got " +
                                  std::to_string(v));
    }
    doc[std::string(f.key)] = v;
    units[std::string(f.key)] = f.unit;
  }
  doc["units"] = units;
  doc["provenance"] = nlohmann::ordered_json::parse(provenance.dump());
  return doc.dump(2) + "\n";
}

void writeRigFile(const std::filesystem::path& path, const ident::RigCalibration& rig,
                  const nlohmann::json& provenance) {
  daq::writeFileAtomically(path, formatRigFile(rig, provenance));
}

}  // namespace rapid::app
