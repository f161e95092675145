#pragma once
// Reader of the mechanical parameter file, mechanical/rapid_params.scad: the single source of
// truth for both the OpenSCAD sources (which `include` it) and rapid's bolt/nut inertia.
//
// The file is a strict subset of OpenSCAD. Every line is blank, a `//` comment, or
//     name = number; // unit, meaning
// name: [a-z][a-z0-9_]*; number: [+-]?digits[.digits][(e|E)[+-]?digits]; the trailing comment
// (the unit) is required. Anything else, and a repeated name, is an error reported as
// "file:line:column: what was expected, what was found".

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "ident/disc_loads.h"

namespace rapid::app {

struct RigParam {
  std::string name;
  double value = 0.0;
  std::string comment;  ///< the trailing comment, trimmed: "mm, outer radius ..."
  std::size_t line = 0;
};

class RigParams {
 public:
  RigParams() = default;
  RigParams(std::string source, std::vector<RigParam> params)
      : source_(std::move(source)), params_(std::move(params)) {}

  /// Value of `name`; throws base::InputError "<source>: missing parameter 'name'".
  [[nodiscard]] double get(std::string_view name) const;
  /// A whole number (e.g. hole_count); throws if absent or not an integer.
  [[nodiscard]] int getInt(std::string_view name) const;
  [[nodiscard]] const RigParam* find(std::string_view name) const;
  [[nodiscard]] const std::vector<RigParam>& params() const { return params_; }
  [[nodiscard]] const std::string& source() const { return source_; }

 private:
  std::string source_;
  std::vector<RigParam> params_;
};

/// Parses the text. @throws base::InputError with source:line:column.
RigParams parseRigParams(std::string_view text, std::string_view source);
RigParams readRigParams(const std::filesystem::path& path);

/// The shipped parameter file: <data>/rapid_params.scad (app/data_dir.h), the installed copy of
/// mechanical/rapid_params.scad.
std::filesystem::path defaultRigParamsPath();

/// The bolt/nut geometry in SI units (the file is in mm). @throws base::InputError naming the
/// source and parameter when one is missing or out of range.
ident::BoltNutGeometry boltNutGeometry(const RigParams& params);

}  // namespace rapid::app
