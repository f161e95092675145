#pragma once
// The two kinds of bad input every library reports, so that `main` can map each kind to its exit
// code once (3, invalid input):
//   InputError    a file or text that cannot be used, with where: "file:line:column: message"
//   InvalidValue  a value that breaks a constraint: "field: expected constraint, got value"

#include <cstddef>
#include <stdexcept>
#include <string>

namespace rapid::base {

/// Malformed input at a place in a file. what() is "source:line:column: message"; line 0 (no
/// line, e.g. an unreadable file) gives "source: message", column 0 gives "source:line: message".
class InputError : public std::runtime_error {
 public:
  InputError(std::string source, std::size_t line, std::size_t column, std::string message);
  [[nodiscard]] const std::string& source() const { return source_; }
  [[nodiscard]] std::size_t line() const { return line_; }
  [[nodiscard]] std::size_t column() const { return column_; }
  /// what() without the location.
  [[nodiscard]] const std::string& message() const { return message_; }

 private:
  std::string source_;
  std::size_t line_;
  std::size_t column_;
  std::string message_;
};

/// A value outside what a field allows (an option, a parameter). what() is
/// "field: expected constraint, got value", e.g. "SweepOptions.duration_s: expected a finite
/// number > 0, got -1". Thrown by base::require (base/check.h).
class InvalidValue : public std::invalid_argument {
 public:
  InvalidValue(std::string field, std::string constraint, std::string value);
  [[nodiscard]] const std::string& field() const { return field_; }
  [[nodiscard]] const std::string& constraint() const { return constraint_; }
  /// The offending value as the message prints it.
  [[nodiscard]] const std::string& value() const { return value_; }

 private:
  std::string field_;
  std::string constraint_;
  std::string value_;
};

}  // namespace rapid::base
