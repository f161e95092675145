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

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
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

/// The tokens of a file's rows, column by column (issue 15, sixth pass): the reader writes each
/// field straight into its column's arrays, which are the arrays the encoder reads (before, rows
/// of 80 bytes were pushed, then gathered into columns again by the encoder). The arrays live in
/// one block grown to a power of two of rows, kept across clear() and never zero-filled, so that
/// a reader parsing one trial after another (rapid batch) touches no fresh memory once it has
/// seen its largest trial: a fresh page costs several µs on this VM (docs/benchmarks.md, fourth
/// pass).
class TrialTokens {
 public:
  bool valid = false;          ///< false: the file is outside the grammar (file comment)
  std::string head;            ///< the bytes before the first data row
  bool crlf = false;           ///< rows end in "\r\n" (else "\n")
  bool final_line_end = true;  ///< the last row has its line end

  TrialTokens() = default;
  TrialTokens(const TrialTokens& other);
  TrialTokens& operator=(const TrialTokens& other);
  TrialTokens(TrialTokens&&) noexcept = default;
  TrialTokens& operator=(TrialTokens&&) noexcept = default;
  ~TrialTokens() = default;

  /// Data rows.
  [[nodiscard]] std::size_t size() const { return rows_; }
  /// Empties the tokens (not valid, no rows, no head); the arrays keep their capacity.
  void clear();
  /// Room for `rows` rows without moving the arrays; the rows held are kept.
  void reserve(std::size_t rows) {
    if (rows > capacity_) grow(rows);
  }
  /// `rows` rows, those held kept, the new ones unset (their values are indeterminate until
  /// set: the arrays are not zero-filled).
  void resize(std::size_t rows) {
    reserve(rows);
    rows_ = rows;
  }

  /// Sets field (row, column) and folds it into the column's summaries below.
  /// Precondition: row < size(), column < kTokenColumns.
  [[gnu::always_inline]] void set(std::size_t row, std::size_t column, const FieldToken& f) {
    const std::size_t at = column * capacity_ + row;
    mantissa_[at] = f.mantissa;
    exponent_[at] = f.exponent;
    fraction_digits_[at] = f.fraction_digits;
    form_[at] = f.form;
    foldSummaries(column, f.fraction_digits, f.form);
  }
  /// The four arrays of a column from row `row` on, for a writer of whole blocks of rows (the
  /// vector row kernel, issue 15, eleventh session), which stores each column's fields of a block
  /// at once instead of set() per field. Rows from size() on must be reserved first, become part
  /// of the tokens with resize(), and are then folded into the summaries with foldSummaries();
  /// the arrays move at the next reserve() or resize() that grows them.
  struct ColumnArrays {
    std::int64_t* mantissa;
    std::int16_t* exponent;
    std::uint8_t* fraction_digits;
    std::uint8_t* form;
  };
  /// Precondition: row < capacity, column < kTokenColumns.
  [[nodiscard]] ColumnArrays columnArrays(std::size_t row, std::size_t column) {
    const std::size_t at = column * capacity_ + row;
    return {mantissa_ + at, exponent_ + at, fraction_digits_ + at, form_ + at};
  }
  /// What set() folds into column `column`'s summaries, for fields written through
  /// columnArrays(): the largest of their fraction digits, and the or of their forms.
  [[gnu::always_inline]] void foldSummaries(std::size_t column, std::uint8_t max_fraction_digits,
                                            std::uint8_t forms) {
    max_fraction_digits_[column] = std::max(max_fraction_digits_[column], max_fraction_digits);
    forms_[column] |= static_cast<std::uint8_t>(forms & ~FieldToken::kFormNegativeZero);
  }

  /// Field (row, column). Precondition: row < size(), column < kTokenColumns.
  [[nodiscard]] FieldToken field(std::size_t row, std::size_t column) const {
    const std::size_t at = column * capacity_ + row;
    return {mantissa_[at], exponent_[at], fraction_digits_[at], form_[at]};
  }

  /// A column's arrays, size() entries each; valid until the next reserve() or resize().
  [[nodiscard]] const std::int64_t* mantissa(std::size_t column) const {
    return mantissa_ + column * capacity_;
  }
  [[nodiscard]] const std::int16_t* exponent(std::size_t column) const {
    return exponent_ + column * capacity_;
  }
  [[nodiscard]] const std::uint8_t* fractionDigits(std::size_t column) const {
    return fraction_digits_ + column * capacity_;
  }
  [[nodiscard]] const std::uint8_t* form(std::size_t column) const {
    return form_ + column * capacity_;
  }
  /// The column's largest number of decimals, as set() accumulated it.
  [[nodiscard]] int maxFractionDigits(std::size_t column) const {
    return max_fraction_digits_[column];
  }
  /// Every form bit any field of the column has, but the sign of a zero (0: plain fixed-point).
  [[nodiscard]] unsigned forms(std::size_t column) const { return forms_[column]; }

 private:
  /// Room for at least `rows` rows (at least twice the capacity), the rows held kept.
  void grow(std::size_t rows);
  /// `capacity` rows, the first `keep` of each column copied over.
  void reallocate(std::size_t capacity, std::size_t keep);

  std::unique_ptr<std::byte[]> block_;  // the four arrays, each kTokenColumns × capacity_
  std::size_t capacity_ = 0, rows_ = 0;
  std::int64_t* mantissa_ = nullptr;
  std::int16_t* exponent_ = nullptr;
  std::uint8_t* fraction_digits_ = nullptr;
  std::uint8_t* form_ = nullptr;
  std::array<std::uint8_t, kTokenColumns> max_fraction_digits_{};
  std::array<std::uint8_t, kTokenColumns> forms_{};
};

/// The exact text the tokens stand for (the inverse of the reader's tokenisation).
/// Precondition: tokens.valid.
std::string formatTrialTokens(const TrialTokens& tokens);

/// The tokens in a compact byte layout for the store (layout 2, "columns2"; issue 15, seventh
/// pass): per column, the mantissas scaled to the column's largest number of decimals where
/// that fits (so 0.09, 0.1, 0.11 differ by one), their residuals of a first- or second-order
/// prediction zigzagged, and how each field was printed (bytes that are almost all zero for a
/// writer that prints the shortest form, left out when all are). Each residual is split: its low
/// bytes, close to uniform noise, go to a tail at the end of the layout (trialTokensLowTail
/// says how long), the varint of the rest before it, for the store's entropy stage. Written at
/// the start of `buffer` (grown as needed, never shrunk, so that a caller encoding one trial
/// after another does not zero-fill it each time); returns the number of bytes.
/// Precondition: tokens.valid.
/// With the kernel tokenEncoderKernel() names.
std::size_t encodeTrialTokens(const TrialTokens& tokens, std::string& buffer);

/// How encodeTrialTokens runs its per-row loops (issue 15, twelfth session): eight rows at a time
/// in AVX-512 registers (daq/trial_tokens_vector.h) or one at a time (any CPU). Both write the
/// same bytes.
enum class TokenEncoderKernel { kPortable, kVector };
/// The kernel encodeTrialTokens(tokens, buffer) uses: kVector where the CPU has the extensions,
/// unless the environment variable RAPID_TRIAL_ENCODER is "portable" when it is first asked.
TokenEncoderKernel tokenEncoderKernel();
/// Selects the kernel for every encoding from now on, in any thread (tests, benchmarks); false,
/// changing nothing, for kVector on a CPU without the extensions.
bool setTokenEncoderKernel(TokenEncoderKernel kernel);
/// encodeTrialTokens with `kernel` (kVector on a CPU without the extensions runs kPortable).
std::size_t encodeTrialTokens(const TrialTokens& tokens, std::string& buffer,
                              TokenEncoderKernel kernel);

/// How many bytes at the end of an encodeTrialTokens layout are the residuals' low bytes, which
/// no entropy coder would shrink (0 for anything else).
std::size_t trialTokensLowTail(std::string_view layout);

/// The tokens back from encodeTrialTokens' bytes, of either layout (1: "columns1", written by
/// rapid from issue 15's third to its sixth pass, or 2); nullopt for bytes it did not write (a
/// damaged blob): never reads past `bytes`.
std::optional<TrialTokens> decodeTrialTokens(std::string_view bytes);

}  // namespace rapid::daq
