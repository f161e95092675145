#pragma once
// The rig description file (JSON, schema "rapid-rig" version 1): what `rapid spindown` writes and
// `rapid identify --rig` / `rapid rig loads --rig` read. The one reader/writer of that format.
//
//   {"schema": "rapid-rig", "schema_version": 1,
//    "jb_kgm2": 3.37e-5, "alpha_nm": 1.72e-3, "beta_per_s2": 2.68,
//    "jbolt_kgm2": 5.0e-5, "jnut_kgm2": 3.65e-5, "provenance": {...}}
//
// The five numbers are required and must be finite and non-negative; "schema" and
// "schema_version" are optional on input (checked when present); "provenance" is free-form.

#include <filesystem>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "ident/rig.h"

namespace rapid::app {

/// A rig file's contents: the calibration and where it came from.
struct RigFile {
  ident::RigCalibration rig;
  nlohmann::json provenance = nlohmann::json::object();
};

/// Parses a rig file. @throws base::InputError naming `source`, line:column, the JSON pointer of
/// the offending field and what was expected ("rig.json:3:14: /jb_kgm2: expected a finite
/// number >= 0, got -1").
RigFile parseRigFile(std::string_view json_text, std::string_view source);
/// parseRigFile(...).rig.
ident::RigCalibration parseRigCalibration(std::string_view json_text, std::string_view source);

/// Reads and parses `path` (errors name the path). @throws base::FileError, base::InputError.
RigFile readRigFileWithProvenance(const std::filesystem::path& path);
ident::RigCalibration readRigFile(const std::filesystem::path& path);

/// The file text (pretty-printed, units stated, trailing newline). @throws base::InvalidValue
/// if a value is negative or not finite, or `provenance` is not an object.
std::string formatRigFile(const ident::RigCalibration& rig,
                          const nlohmann::json& provenance = nlohmann::json::object());
/// base::writeFileAtomically. @throws base::FileError.
void writeRigFile(const std::filesystem::path& path, const ident::RigCalibration& rig,
                  const nlohmann::json& provenance = nlohmann::json::object());

}  // namespace rapid::app
