#pragma once
// How values are quoted in messages, and where a byte offset sits in a text. One form for the
// whole project, so every error reads the same.

#include <cstddef>
#include <string>
#include <string_view>

namespace rapid::base {

/// The shortest decimal text that reads back to exactly `v` (std::to_chars): 1e-09, 0.1, 64,
/// inf, -inf, nan. How trial files write numbers and how messages and metadata quote them.
[[nodiscard]] std::string shortestDecimal(double v);

/// Longest piece of a value a message quotes, in bytes; longer values end in "...".
inline constexpr std::size_t kQuoteMaxBytes = 40;

/// `s` in double quotes with JSON escapes (\" \\ \n \t \uXXXX for other control characters),
/// a byte that is not part of a well-formed UTF-8 character as \xNN (a binary file's first
/// line stays readable and valid UTF-8), cut after kQuoteMaxBytes bytes (never inside a UTF-8
/// sequence) and marked "..." when cut.
[[nodiscard]] std::string quote(std::string_view s);

/// A 1-based line and column in a text. Columns count characters (UTF-8 code points), so they
/// match what an editor shows; a tab is one column.
struct TextPosition {
  std::size_t line = 1;
  std::size_t column = 1;
};

/// Position of byte `offset` in `text`; an offset at or past the end gives the position just
/// after the last character (where "end of input" is reported).
[[nodiscard]] TextPosition textPosition(std::string_view text, std::size_t offset);

}  // namespace rapid::base
