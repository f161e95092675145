#include "base/error.h"

#include <utility>

namespace rapid::base {

namespace {

std::string located(const std::string& source, std::size_t line, std::size_t column,
                    const std::string& message) {
  std::string s = source;
  if (line > 0) {
    s += ':' + std::to_string(line);
    if (column > 0) s += ':' + std::to_string(column);
  }
  s += ": ";
  s += message;
  return s;
}

}  // namespace

InputError::InputError(std::string source, std::size_t line, std::size_t column,
                       std::string message)
    : std::runtime_error(located(source, line, column, message)),
      source_(std::move(source)),
      line_(line),
      column_(column),
      message_(std::move(message)) {}

InvalidValue::InvalidValue(std::string field, std::string constraint, std::string value)
    : std::invalid_argument(field + ": expected " + constraint + ", got " + value),
      field_(std::move(field)),
      constraint_(std::move(constraint)),
      value_(std::move(value)) {}

}  // namespace rapid::base
