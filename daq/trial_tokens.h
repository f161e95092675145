#pragma once
// A trial file's exact bytes in numeric form (issue 15, third pass): what the trial reader saw
// while it parsed, kept so that the store can hold the samples as numbers and re-create the
// original text from them, byte for byte, with no floating-point formatting.
//
// The form is a bijective tokenisation of the files inside a grammar (the one every rapid
// writer and most hand-made files use):
//   - `head`: every byte before the first data row, verbatim (a byte-order mark, the metadata,
//     the column names, their line ends);
//   - each data row: five fields, each ['-'] ("0" | [1-9][0-9]*) ['.' [0-9]+]
//     [('e' | 'E') ['+' | '-'] [0-9]{1,4}], at most 18 significant digits and 60 after the
//     point (encoder_counts: no point, no exponent), separated by ',';
//   - every row ended the same way (LF or CRLF), the last one with or without its line end.
// A file outside it (leading zeros, ".5", more than 18 significant digits, a CR alone, mixed
// line ends, blank lines at the end, ...)
// still parses exactly as before; its tokens are just not `valid`, and the store keeps that
// file's bytes with a general-purpose codec instead.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace rapid::daq {

/// One field as printed: the digits without the point as a signed integer, how many of them
/// follow the point, and how the exponent (if any) was written. value = mantissa ×
/// 10^(exponent − fraction_digits).
struct FieldToken {
  std::int64_t mantissa = 0;  ///< |mantissa| < 10^18, negative when printed with '-'
  std::int16_t exponent = 0;  ///< the printed exponent's value (0 without one)
  std::uint8_t fraction_digits = 0;
  std::uint8_t form = 0;  ///< the kForm* bits below

  static constexpr std::uint8_t kFormNegativeZero = 1U << 0U;   ///< "-0", "-0.00": '-', mantissa 0
  static constexpr std::uint8_t kFormExponent = 1U << 1U;       ///< has an exponent part
  static constexpr std::uint8_t kFormUpperE = 1U << 2U;         ///< written 'E', not 'e'
  static constexpr std::uint8_t kFormExponentPlus = 1U << 3U;   ///< "e+05"
  static constexpr std::uint8_t kFormExponentMinus = 1U << 4U;  ///< "e-05" (exponent < 0, or "e-0")
  static constexpr unsigned kFormWidthShift = 5U;  ///< bits 5-7: digits of the exponent, 1..4
};

inline constexpr std::size_t kTokenColumns = 5;  ///< time_s, duty, supply_v, current_a, counts
using TokenRow = std::array<FieldToken, kTokenColumns>;

struct TrialTokens {
  bool valid = false;          ///< false: the file is outside the grammar (file comment)
  std::string head;            ///< the bytes before the first data row
  bool crlf = false;           ///< rows end in "\r\n" (else "\n")
  bool final_line_end = true;  ///< the last row has its line end
  std::vector<TokenRow> rows;  ///< one per data row

  void clear() {
    valid = false;
    head.clear();
    crlf = false;
    final_line_end = true;
    rows.clear();
  }
};

/// The exact text the tokens stand for (the inverse of the reader's tokenisation).
/// Precondition: tokens.valid.
std::string formatTrialTokens(const TrialTokens& tokens);

/// The tokens in a compact byte layout for the store (before its entropy stage): per column,
/// the mantissas as zigzag varints of their differences, scaled to the column's largest number
/// of decimals where that fits (so 0.09, 0.1, 0.11 differ by one), and the forms as bytes that
/// are almost all zero for a writer that prints the shortest form. Written at the start of
/// `buffer` (grown as needed, never shrunk, so that a caller encoding one trial after another
/// does not zero-fill it each time); returns the number of bytes. Precondition: tokens.valid.
std::size_t encodeTrialTokens(const TrialTokens& tokens, std::string& buffer);

/// The tokens back from encodeTrialTokens' bytes; nullopt for bytes it did not write (a
/// damaged blob): never reads past `bytes`.
std::optional<TrialTokens> decodeTrialTokens(std::string_view bytes);

}  // namespace rapid::daq
