#pragma once
// The one style of every `--json` output (docs/cli-json.md): one object per run on stdout, first
// "schema": "rapid-<command>" and "schema_version", then the result. Quantities carry their SI
// unit in the key (`r_ohm`, `time_s`), an estimate's standard error is `<key>_se`, and a value
// that was not identified (or does not apply) is null, never left out.

#include <optional>
#include <string_view>

#include <nlohmann/json.hpp>

#include "ident/motor_fit.h"

namespace rapid::app {

/// Key order is kept as written, so "schema" comes first and related keys stay together.
using Json = nlohmann::ordered_json;

inline constexpr int kCliJsonVersion = 1;

/// {"schema": "rapid-<name>", "schema_version": 1}; `name` is the command ("identify") or the
/// command and its action ("db-trials").
Json jsonDocument(std::string_view name);

/// `key` = value and `key_se` = standard error; both null for nullopt.
void putEstimate(Json& j, std::string_view key, const ident::ParameterEstimate& e);
void putEstimate(Json& j, std::string_view key, const std::optional<ident::ParameterEstimate>& e);

/// The value, or null for nullopt or a non-finite value.
Json numberOrNull(std::optional<double> v);

/// Pretty-printed (two spaces) on stdout with a trailing newline.
void printJson(const Json& j);

}  // namespace rapid::app
