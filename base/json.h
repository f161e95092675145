#pragma once
// Reading a JSON document (a motor file, a rig file, a channel map) so that every error, from a
// stray comma to a negative inertia, reads the same:
//
//   motor.json:7:16: /k_nm_per_a/value: expected a finite number > 0, got -0.3
//   rig.json:3:3: /jb_kgm2: expected a finite number >= 0, got nothing (missing)
//   map.json:4:1: /current: expected ',' or '}', got "\"supply\""
//
// nlohmann_json parses (strict RFC 8259: no comments, no trailing commas) through its SAX
// interface while this reader records the byte offset of every value, so a check made after the
// parse still names the line and column of the value it refuses. Duplicate keys and nesting
// deeper than kMaxJsonDepth are refused at the parse.
//
//   const base::JsonDocument doc(text, "rig.json");
//   const base::JsonValue root = doc.root().object();
//   root.onlyKeys({"schema", "jb_kgm2"});
//   const double jb = root.at("jb_kgm2").number(base::Range::nonNegative());

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "base/check.h"
#include "base/error.h"
#include "base/format.h"

namespace rapid::base {

inline constexpr std::size_t kMaxJsonDepth = 64;

class JsonValue;

/// A parsed document: the values, the source name and where each value starts.
/// Neither copyable nor movable: JsonValues point into it.
class JsonDocument {
 public:
  /// @throws InputError "source:line:column: /pointer: expected …, got …" for text that is not
  /// JSON (the pointer names the value being read when the syntax broke).
  JsonDocument(std::string_view text, std::string source);
  JsonDocument(const JsonDocument&) = delete;
  JsonDocument& operator=(const JsonDocument&) = delete;

  /// The document's top value (pointer "").
  [[nodiscard]] JsonValue root() const;
  [[nodiscard]] const nlohmann::json& json() const { return json_; }
  [[nodiscard]] const std::string& source() const { return source_; }
  /// Where the value at `pointer` starts; for a pointer that names no value (a missing key) the
  /// nearest enclosing value that exists.
  [[nodiscard]] TextPosition position(const std::string& pointer) const;

 private:
  std::string source_;
  std::string text_;
  nlohmann::json json_;
  std::map<std::string, std::size_t> offsets_;  // JSON pointer -> byte offset of its value
};

/// Reads `path` and parses it (the path names the source). @throws FileError, InputError.
/// Returned through guaranteed copy elision: `const auto doc = readJsonFile(p);`.
[[nodiscard]] JsonDocument readJsonFile(const std::filesystem::path& path);

/// Whether keys starting with '_' are comments (skipped by onlyKeys) in a format.
enum class UnderscoreKeys { kRefused, kComments };

/// One value of a JsonDocument and its JSON pointer (RFC 6901). Each accessor checks the type
/// and, given a Range, the value; a failed check throws InputError at this value's line and
/// column: "source:line:column: <pointer>: expected <what>, got <this value>". Cheap to copy;
/// valid while its document lives.
class JsonValue {
 public:
  [[nodiscard]] const nlohmann::json& json() const { return *node_; }
  /// "" for the top value, "/motor/k_nm_per_a" below it.
  [[nodiscard]] const std::string& pointer() const { return pointer_; }
  [[nodiscard]] TextPosition position() const { return document_->position(pointer_); }

  /// @throws InputError "…: <pointer>: expected <expected>, got <this value>".
  [[noreturn]] void fail(std::string_view expected) const;
  /// @throws InputError "…: <pointer>: expected <expected>, got <got>".
  [[noreturn]] void fail(std::string_view expected, std::string_view got) const;
  /// This value as messages quote it: strings quoted, numbers shortest, containers cut.
  [[nodiscard]] std::string describe() const;

  [[nodiscard]] bool isNull() const { return node_->is_null(); }

  // Objects. Each throws "expected an object" when this value is not one.
  /// This value, checked to be an object.
  [[nodiscard]] JsonValue object() const;
  /// The member `key`, or nullopt when absent (a null member is present: see isNull()).
  [[nodiscard]] std::optional<JsonValue> find(std::string_view key) const;
  /// The member `key`; when absent @throws InputError "<pointer>/<key>: expected <expected>,
  /// got nothing (missing)" at this object.
  [[nodiscard]] JsonValue at(std::string_view key, std::string_view expected) const;
  /// The member `key` for a typed read right after it (the accessor says what it expects):
  /// when absent, the error names the key and "a value". Prefer at(key, expected).
  [[nodiscard]] JsonValue at(std::string_view key) const { return at(key, "a value"); }
  /// @throws InputError at the first member whose key is not in `known`.
  void onlyKeys(std::initializer_list<std::string_view> known,
                UnderscoreKeys underscore = UnderscoreKeys::kRefused) const;
  /// Members in key order.
  [[nodiscard]] std::vector<std::pair<std::string, JsonValue>> members() const;

  // Arrays.
  /// Elements in order; throws "expected an array" when this value is not one.
  [[nodiscard]] std::vector<JsonValue> elements() const;

  // Scalars. A number in the wrong range and a value of the wrong type both read "expected
  // <range.describe()>".
  [[nodiscard]] double number(const Range& range = Range::finite()) const;
  /// A whole number (2500 or 2500.0) in `range`.
  [[nodiscard]] std::int64_t integer(const Range& range) const;
  [[nodiscard]] bool boolean() const;
  [[nodiscard]] std::string string() const;
  /// The string value, which must equal `expected`.
  void expectString(std::string_view expected) const;
  /// Index in `choices` of this string value: "expected one of "a", "b", got "c"".
  [[nodiscard]] std::size_t oneOf(std::initializer_list<std::string_view> choices) const;

 private:
  friend class JsonDocument;
  JsonValue(const JsonDocument* document, const nlohmann::json* node, std::string pointer)
      : document_(document), node_(node), pointer_(std::move(pointer)) {}
  [[nodiscard]] JsonValue child(const std::string& key, const nlohmann::json& node) const;

  const JsonDocument* document_;
  const nlohmann::json* node_;
  std::string pointer_;
};

/// RFC 6901 escape of one pointer token ("~" -> "~0", "/" -> "~1").
[[nodiscard]] std::string jsonPointerToken(std::string_view key);

}  // namespace rapid::base
