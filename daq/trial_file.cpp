#include "daq/trial_file.h"

#include <fast_float/fast_float.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <system_error>
#include <utility>

#include "base/check.h"
#include "base/file.h"
#include "base/format.h"
#include "daq/trial_decimal.h"
#include "daq/trial_rows_vector.h"

namespace rapid::daq {

namespace {

constexpr std::array<std::string_view, 5> kColumns{"time_s", "duty", "supply_v", "current_a",
                                                   "encoder_counts"};
constexpr std::size_t kNumColumns = kColumns.size();

using base::quote;

/// Appends data row `row` (trial's next) that passed the row checks, with the scalar rows (the
/// vector rows, daq/trial_rows_vector.cpp, do the same for 16 rows at once): its time step from
/// `previous_time_s` recorded as a gap when above `gap_limit_s` (the line is exact: every data row
/// is one line, from `first_data_line`), then its five values.
[[gnu::always_inline]] inline void appendCheckedRow(Trial& trial, std::size_t row,
                                                    double gap_limit_s, std::size_t first_data_line,
                                                    double previous_time_s,
                                                    const std::array<double, 4>& v,
                                                    std::int64_t counts) {
  if (row > 0) {
    const double dt_s = v[0] - previous_time_s;
    if (dt_s > gap_limit_s) [[unlikely]] {
      trial.gaps.push_back({row, first_data_line + row, dt_s});
    }
  }
  trial.time_s.push_back(v[0]);
  trial.duty.push_back(v[1]);
  trial.supply_v.push_back(v[2]);
  trial.current_a.push_back(v[3]);
  trial.encoder_counts.push_back(counts);
}

bool isKeyChar(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-' || c == '.';
}

/// Checks the value of a key the format defines, with the same rules as the typed accessors
/// (daq/trial.cpp). @throws std::invalid_argument naming key and value.
void validateKnownKey(const std::string& key, const std::string& value) {
  TrialMetadata m;
  m.set(key, value);
  if (key == "trial_kind") (void)m.trialKind();
  if (key == "sample_rate_hz") (void)m.sampleRateHz();
  if (key == "encoder_cpr") (void)m.encoderCpr();
  if (key == "disc_bolts") (void)m.discBolts();
  if (key == "disc_nuts") (void)m.discNuts();
  if (key == "supply_nominal_v") (void)m.supplyNominalV();
}

void validateMetadataForWriting(const TrialMetadata& metadata) {
  for (const auto& [key, value] : metadata.entries()) {
    if (key.empty() || !std::all_of(key.begin(), key.end(), isKeyChar)) {
      throw std::invalid_argument("trial metadata key " + quote(key) +
                                  ": expected letters, digits, '_', '-' or '.'");
    }
    if (key == "rapid-trial") {
      if (value == std::to_string(kTrialFormatVersion)) continue;  // the writer writes it anyway
      throw std::invalid_argument("trial metadata rapid-trial: " + quote(value) +
                                  " is not the format version the writer writes (1)");
    }
    if (value.find_first_of("\r\n") != std::string::npos) {
      throw std::invalid_argument("trial metadata " + key + ": value must fit on one line, got " +
                                  quote(value));
    }
    validateKnownKey(key, value);
  }
}

TrialMetadata checkedForWriting(TrialMetadata metadata) {
  validateMetadataForWriting(metadata);
  return metadata;
}

/// The rules the reader enforces on a row, for the writers (so a written file always reads).
void validateSample(const Sample& s, std::size_t row, bool has_previous, double previous_time_s) {
  auto fail = [row](const std::string& what) {
    throw std::invalid_argument("trial row " + std::to_string(row) + ": " + what);
  };
  const std::array<std::pair<const char*, double>, 4> values{{{"time_s", s.time_s},
                                                              {"duty", s.duty},
                                                              {"supply_v", s.supply_v},
                                                              {"current_a", s.current_a}}};
  for (const auto& [name, v] : values) {
    if (!std::isfinite(v)) fail(std::string(name) + " is not finite");
  }
  if (std::abs(s.duty) > 1.0) fail("duty " + base::shortestDecimal(s.duty) + " outside [-1, 1]");
  if (has_previous && !(s.time_s > previous_time_s)) {
    fail("time_s " + base::shortestDecimal(s.time_s) + " does not increase (previous " +
         base::shortestDecimal(previous_time_s) + ")");
  }
}

void appendNumber(std::string& out, double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);  // shortest round trip
  out.append(buf.data(), r.ptr);
}

void appendNumber(std::string& out, std::int64_t v) {
  std::array<char, 24> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  out.append(buf.data(), r.ptr);
}

void appendRow(std::string& out, const Sample& s) {
  appendNumber(out, s.time_s);
  out += ',';
  appendNumber(out, s.duty);
  out += ',';
  appendNumber(out, s.supply_v);
  out += ',';
  appendNumber(out, s.current_a);
  out += ',';
  appendNumber(out, s.encoder_counts);
  out += '\n';
}

std::string headerText(const TrialMetadata& metadata) {
  std::string out = "# rapid-trial: " + std::to_string(kTrialFormatVersion) + "\n";
  for (const auto& [key, value] : metadata.entries()) {
    if (key != "rapid-trial") out += "# " + key + ": " + value + "\n";
  }
  out += kTrialHeader;
  out += '\n';
  return out;
}

std::filesystem::path withSuffix(const std::filesystem::path& p, std::string_view suffix) {
  std::filesystem::path r = p;
  r += std::string(suffix);
  return r;
}

/// base::readFile, its failure reported as the format's error (line 0: no position).
void readTrialBytes(const std::filesystem::path& path, std::string& bytes) {
  try {
    base::readFile(path, bytes);
  } catch (const base::FileError& e) {
    throw TrialFormatError(path.string(), 0, 0, e.reason());
  }
}

/// The row kernel every reader uses from its next file on (trialRowKernel, setTrialRowKernel).
std::atomic<TrialRowKernel>& rowKernelSetting() {
  static std::atomic<TrialRowKernel> kernel = [] {
    const char* forced = std::getenv("RAPID_TRIAL_ROWS");
    const bool portable = forced != nullptr && std::string_view(forced) == "portable";
    return detail::vectorRowsSupported() && !portable ? TrialRowKernel::kVector
                                                      : TrialRowKernel::kPortable;
  }();
  return kernel;
}

// ---------------------------------------------------------------------------------------------
// The reader: one pass over the bytes, fields parsed in place: the four real columns with
// fast_float::from_chars (the algorithm libstdc++'s std::from_chars wraps, but inlined: 17 %
// faster on the whole reader, docs/benchmarks.md "Trial file reader"), the counts with
// std::from_chars. One difference from std::from_chars: a decimal below the smallest subnormal
// (e.g. 1e-400) reads as 0 rather than out of range, as strtod rounds it.

bool isDigit(char c) {
  return c >= '0' && c <= '9';
}

/// Appends the decimal digits at `p` to `mantissa`, eight bytes at a time: each load finds how
/// many of its bytes are digits without a branch per byte (the digit counts of a row's fields
/// vary, so a loop per digit mispredicts its exit at nearly every field), and fast_float's SWAR
/// helper reads them. Returns how many digits there were. `mantissa` wraps beyond 19 digits
/// (the caller refuses those fields).
[[gnu::always_inline]] inline int scanDigits(const char*& p, const char* end,
                                             std::uint64_t& mantissa) {
  static constexpr std::array<std::uint64_t, 8> kPow10u{1,     10,     100,     1000,
                                                        10000, 100000, 1000000, 10000000};
  const char* const first = p;
  while (end - p >= 8) {
    std::uint64_t word = 0;
    std::memcpy(&word, p, sizeof word);  // little-endian: the first byte is the lowest
    // A byte is a digit iff its high nibble is 3 before and after adding 6 (0x30..0x39); a
    // carry out of a byte >= 0xFA only reaches the bytes after it, past the first non-digit.
    const std::uint64_t not_digit = ((word & 0xF0F0F0F0F0F0F0F0U) |
                                     (((word + 0x0606060606060606U) & 0xF0F0F0F0F0F0F0F0U) >> 4U)) ^
                                    0x3333333333333333U;
    if (not_digit == 0) {
      mantissa = mantissa * 100000000U + fast_float::parse_eight_digits_unrolled(word);
      p += 8;
      continue;
    }
    const auto digits = static_cast<unsigned>(std::countr_zero(not_digit)) / 8U;
    if (digits > 0) {
      // The digits moved to the top bytes, '0's below them: the same number in eight digits.
      const unsigned shift = 8U * (8U - digits);
      const std::uint64_t padded = (word << shift) | (0x3030303030303030U >> (64U - shift));
      mantissa = mantissa * kPow10u[digits] + fast_float::parse_eight_digits_unrolled(padded);
      p += digits;
    }
    return static_cast<int>(p - first);
  }
  for (; p != end && isDigit(*p); ++p) mantissa = mantissa * 10 + static_cast<unsigned>(*p - '0');
  return static_cast<int>(p - first);
}

/// Scans the field at `p` in the grammar of daq/trial_tokens.h: fills `token` and `value` and
/// returns the end of the field (the first byte after it), or nullptr when the text is outside
/// that grammar or its value is not finite (the caller then reads the field the general way,
/// which decides whether it is valid). `value` is the double fast_float reads from the same text,
/// by fast_float's own steps on the mantissa and exponent scanned here (daq/trial_decimal.h).
[[gnu::always_inline]] inline const char* scanField(const char* p, const char* end,
                                                    FieldToken& token, double& value) {
  const char* const start = p;
  const bool negative = p != end && *p == '-';
  if (negative) ++p;
  if (p == end || !isDigit(*p)) return nullptr;
  std::uint64_t mantissa = 0;
  int significant = 0;  // digits from the first non-zero one: at most 18 fit the token
  if (*p == '0') {
    ++p;
    if (p != end && isDigit(*p)) return nullptr;  // a leading zero
  } else {
    significant = scanDigits(p, end, mantissa);
  }
  int fraction = 0;
  if (p != end && *p == '.') {
    const char* const first = ++p;
    if (mantissa == 0) {
      while (p != end && *p == '0') ++p;  // zeros after "0." are decimals, not digits of note
    }
    significant += scanDigits(p, end, mantissa);
    fraction = static_cast<int>(p - first);
    if (fraction == 0 || fraction > 60) return nullptr;
  }
  if (significant > 18) return nullptr;
  int exponent = 0;
  std::uint8_t form = negative && mantissa == 0 ? FieldToken::kFormNegativeZero : 0;
  if (p != end && (*p == 'e' || *p == 'E')) {
    form |= FieldToken::kFormExponent | (*p == 'E' ? FieldToken::kFormUpperE : 0);
    ++p;
    const bool exponent_negative = p != end && *p == '-';
    if (p != end && (*p == '+' || *p == '-')) {
      form |= exponent_negative ? FieldToken::kFormExponentMinus : FieldToken::kFormExponentPlus;
      ++p;
    }
    const char* const first = p;
    for (; p != end && isDigit(*p); ++p) {
      if (p - first == 4) return nullptr;
      exponent = exponent * 10 + (*p - '0');
    }
    const auto width = static_cast<unsigned>(p - first);
    if (width == 0) return nullptr;
    form |= static_cast<std::uint8_t>(width << FieldToken::kFormWidthShift);
    if (exponent_negative) exponent = -exponent;
  }
  if (!detail::decimalToDouble(negative, mantissa, exponent - fraction, value)) {
    // Eisel-Lemire refused (fast_float's from_chars then does the slow exact comparison on the
    // text), or the value is infinite: that goes to the general reader, which says why it is
    // refused.
    const auto r = fast_float::from_chars(start, p, value);
    if (r.ec != std::errc() || r.ptr != p || !std::isfinite(value)) return nullptr;
  }
  const auto signed_mantissa = static_cast<std::int64_t>(mantissa);
  token.mantissa = negative ? -signed_mantissa : signed_mantissa;
  token.exponent = static_cast<std::int16_t>(exponent);
  token.fraction_digits = static_cast<std::uint8_t>(fraction);
  token.form = form;
  return p;
}

class Parser {
 public:
  /// `tokens`, when given, receives the file's tokens (daq/trial_tokens.h).
  Parser(std::string_view bytes, std::string_view source, TrialTokens* tokens = nullptr)
      : begin_(bytes.data()),
        p_(bytes.data()),
        end_(bytes.data() + bytes.size()),
        source_(source),
        tokens_(tokens) {}

  /// Parses into `trial`, replacing its contents (the column vectors keep their capacity).
  void run(Trial& trial);

 private:
  [[noreturn]] void fail(const char* at, const std::string& message) const {
    const std::string_view before(line_start_, static_cast<std::size_t>(at - line_start_));
    throw TrialFormatError(std::string(source_), line_,
                           base::textPosition(before, before.size()).column, message);
  }
  /// End of the current line's content (before "\r\n" or "\n"), from line_start_.
  [[nodiscard]] const char* lineContentEnd() const {
    const char* nl = static_cast<const char*>(
        std::memchr(line_start_, '\n', static_cast<std::size_t>(end_ - line_start_)));
    const char* e = nl != nullptr ? nl : end_;
    if (e > line_start_ && e[-1] == '\r') --e;
    return e;
  }
  /// Moves to the start of the next line; returns false at end of input.
  bool nextLine() {
    const char* nl = static_cast<const char*>(
        std::memchr(line_start_, '\n', static_cast<std::size_t>(end_ - line_start_)));
    ++line_;
    if (nl == nullptr) {
      line_start_ = end_;
      return false;
    }
    line_start_ = nl + 1;
    return line_start_ < end_;
  }
  void parseMetadataLine(std::string_view line, TrialMetadata& metadata);
  void parseHeader(std::string_view line);
  void parseRows(Trial& trial, double gap_limit_s);
  [[noreturn]] void failField(const char* field_start, std::size_t index);
  void failIfSpreadsheet(const char* line_start, std::string_view line) const;
  void checkTrailingBlankLines();
  /// The field starting at `start`: up to the next ',' or the end of the line.
  [[nodiscard]] std::string_view fieldText(const char* start) const {
    const char* line_end = lineContentEnd();
    const char* e = start;
    while (e < line_end && *e != ',') ++e;
    return {start, static_cast<std::size_t>(e - start)};
  }

  enum class LineEnd { kNone, kLf, kCrlf };  // of the data rows so far

  const char* begin_;
  const char* p_;
  const char* end_;
  std::string_view source_;
  TrialTokens* tokens_;
  bool in_grammar_ = true;  // every row so far is in the tokens' grammar
  LineEnd line_end_ = LineEnd::kNone;
  const char* line_start_ = nullptr;
  std::size_t line_ = 1;
  std::size_t header_line_ = 0;
  std::vector<std::pair<std::string, std::size_t>> key_lines_;
};

void Parser::run(Trial& trial) {
  if (tokens_ != nullptr) tokens_->clear();
  if (end_ - p_ >= 3 && std::memcmp(p_, "\xEF\xBB\xBF", 3) == 0) p_ += 3;  // UTF-8 BOM
  line_start_ = p_;
  trial.metadata = TrialMetadata{};
  for (auto* column : {&trial.time_s, &trial.duty, &trial.supply_v, &trial.current_a}) {
    column->clear();
  }
  trial.encoder_counts.clear();
  trial.gaps.clear();
  bool only_blank = true;
  for (const char* c = p_; c < end_; ++c) {
    if (*c != '\n' && *c != '\r') {
      only_blank = false;
      break;
    }
  }
  if (only_blank) fail(line_start_, "empty file: expected '# rapid-trial: 1' as the first line");

  // Metadata block.
  bool first = true;
  for (;;) {
    const char* e = lineContentEnd();
    const std::string_view line(line_start_, static_cast<std::size_t>(e - line_start_));
    if (first) {
      if (!line.starts_with("# rapid-trial:")) {
        fail(line_start_, "expected '# rapid-trial: 1' as the first line, got " + quote(line));
      }
      std::string_view v = line.substr(std::string_view("# rapid-trial:").size());
      const char* vstart = line_start_ + (line.size() - v.size());
      if (v.starts_with(' ')) {
        v.remove_prefix(1);
        ++vstart;
      }
      if (v != "1") {
        fail(vstart, "unsupported trial format version " + quote(v) + ", expected 1");
      }
      key_lines_.emplace_back("rapid-trial", line_);
      first = false;
    } else if (line.starts_with('#')) {
      parseMetadataLine(line, trial.metadata);
    } else {
      break;
    }
    if (!nextLine()) {
      fail(end_, "metadata only: expected the header row '" + std::string(kTrialHeader) + "'");
    }
  }

  {
    const char* e = lineContentEnd();
    const std::string_view line(line_start_, static_cast<std::size_t>(e - line_start_));
    if (line.empty()) {
      fail(line_start_, "expected the header row '" + std::string(kTrialHeader) +
                            "' after the metadata, got a blank line");
    }
    parseHeader(line);
  }

  // Gaps are time steps above 1.5 sample periods, found while the rows are read.
  const double gap_limit_s = 1.5 / trial.metadata.sampleRateHz();  // validated where it was read
  if (nextLine()) {
    parseRows(trial, gap_limit_s);
  } else if (tokens_ != nullptr) {
    tokens_->head.assign(begin_, end_);  // no rows: the whole file is its head
  }
  if (tokens_ != nullptr) {
    tokens_->crlf = line_end_ == LineEnd::kCrlf;
    tokens_->valid = in_grammar_;
    if (!in_grammar_) tokens_->clear();
  }
}

void Parser::parseMetadataLine(std::string_view line, TrialMetadata& metadata) {
  const std::string expected = "malformed metadata line: expected '# key: value'";
  if (!line.starts_with("# ")) fail(line_start_ + 1, expected + ", got " + quote(line));
  std::size_t i = 2;
  while (i < line.size() && isKeyChar(line[i])) ++i;
  if (i == 2) fail(line_start_ + 2, expected + " with a key of letters, digits, '_', '-' or '.'");
  if (i >= line.size() || line[i] != ':') {
    fail(line_start_ + i, expected + " (':' after the key), got " + quote(line));
  }
  const std::string key(line.substr(2, i - 2));
  std::size_t vpos = i + 1;
  if (vpos < line.size() && line[vpos] == ' ') ++vpos;
  std::string value(line.substr(vpos));
  if (const auto cr = value.find('\r'); cr != std::string::npos) {
    fail(line_start_ + vpos + cr, "stray carriage return inside a metadata value");
  }
  for (const auto& [k, l] : key_lines_) {
    if (k == key) {
      fail(line_start_ + 2,
           "duplicated metadata key " + quote(key) + " (first on line " + std::to_string(l) + ")");
    }
  }
  try {
    validateKnownKey(key, value);
  } catch (const std::invalid_argument& e) {
    fail(line_start_ + vpos, e.what());
  }
  key_lines_.emplace_back(key, line_);
  metadata.set(key, std::move(value));
}

void Parser::parseHeader(std::string_view line) {
  const std::string expected = "; expected exactly '" + std::string(kTrialHeader) + "'";
  failIfSpreadsheet(line_start_, line);
  if (line.starts_with('#')) {
    fail(line_start_,
         "expected the header row '" + std::string(kTrialHeader) + "', got " + quote(line));
  }
  std::array<std::size_t, kNumColumns> seen_at{};  // 1-based column of each name, 0 = not seen
  std::vector<std::pair<std::size_t, std::size_t>> order;  // (column index, char column)
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = line.find(',', start);
    const std::string_view name = line.substr(
        start, comma == std::string_view::npos ? std::string_view::npos : comma - start);
    const auto it = std::find(kColumns.begin(), kColumns.end(), name);
    if (it == kColumns.end()) fail(line_start_ + start, "unknown column " + quote(name) + expected);
    const auto idx = static_cast<std::size_t>(it - kColumns.begin());
    if (seen_at[idx] != 0) {
      fail(line_start_ + start, "duplicated column " + quote(name) + " (also at column " +
                                    std::to_string(seen_at[idx]) + ")" + expected);
    }
    seen_at[idx] = start + 1;
    order.emplace_back(idx, start);
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  for (std::size_t c = 0; c < kNumColumns; ++c) {
    if (seen_at[c] == 0) {
      fail(line_start_ + line.size(),
           "missing column '" + std::string(kColumns[c]) + "'" + expected);
    }
  }
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (order[k].first != k) {
      fail(line_start_ + order[k].second,
           "column " + quote(kColumns[order[k].first]) + " out of order: field " +
               std::to_string(k + 1) + " must be '" + std::string(kColumns[k]) + "'" + expected);
    }
  }
  header_line_ = line_;
}

void Parser::parseRows(Trial& trial, double gap_limit_s) {
  // Reserve from the first row's length: rows of one trial are of similar width, and a guess that
  // is short only costs the vectors one regrowth.
  {
    const char* e = lineContentEnd();
    const auto row_bytes = static_cast<std::size_t>(e - line_start_) + 1;
    const auto remaining = static_cast<std::size_t>(end_ - line_start_);
    // Rounded up to a power of two: a reader that parses one trial after another (rapid batch)
    // then regrows its buffers a few times per lot, not at every trial longer than all before,
    // and each regrowth of the tokens (80 bytes a row) page-faults in fresh memory at several
    // µs a page on this VM. Only what is written is touched, so the rounding costs no memory.
    const std::size_t rows =
        std::bit_ceil(remaining / std::max<std::size_t>(row_bytes, 10) * 9 / 8 + 16);
    trial.reserve(rows);
    if (tokens_ != nullptr) {
      tokens_->head.assign(begin_, line_start_);
      tokens_->reserve(rows);
    }
  }
  // The tokens go straight into their columns (daq/trial_tokens.h); a row that leaves the
  // grammar half-way leaves the tokens invalid, and they are cleared at the end.
  TrialTokens* const tokens = tokens_;  // written row by row: resize(), then set() each field
  // The end and the grammar flag in locals: the tokens' byte stores may alias any member, so
  // the compiler would reload them after each field.
  const char* const end = end_;
  bool in_grammar = in_grammar_;
  double previous_time_s = 0.0;
  std::size_t previous_line = 0;
  const char* p = line_start_;
  const bool vector_rows = trialRowKernel() == TrialRowKernel::kVector;
  // After the kernel took no row, it is tried again 2, 4, ... 64 rows later: a file whose rows
  // are none of its form (exponents in every row, say) then costs an attempt per 64 rows, not
  // one per row (12 % more parse CPU in that case).
  std::size_t vector_from_row = 0;
  unsigned vector_misses = 0;
  for (;;) {
    // The vector kernel takes the rows of its form (daq/trial_rows_vector.h) until one is not;
    // this loop reads that one (and decides whether it is malformed), then hands back.
    if (vector_rows && in_grammar && line_end_ != LineEnd::kCrlf &&
        trial.time_s.size() >= vector_from_row) {
      detail::RowLoop loop{trial, tokens, gap_limit_s, header_line_ + 1, previous_time_s};
      const std::size_t rows_before = trial.time_s.size();
      p = detail::parseRowsVector(p, end, loop);
      if (const std::size_t taken = trial.time_s.size() - rows_before; taken > 0) {
        line_ += taken;
        previous_line = line_ - 1;
        previous_time_s = loop.previous_time_s;
        line_end_ = LineEnd::kLf;
        vector_misses = 0;
      } else {
        vector_misses = std::min(vector_misses + 1, 6U);
        vector_from_row = rows_before + (std::size_t{1} << vector_misses);
      }
    }
    line_start_ = p;
    if (p == end) {
      in_grammar_ = in_grammar;
      return;
    }
    if (*p == '\n' || *p == '\r') {
      in_grammar_ = false;  // blank lines at the end: kept by the general codec
      checkTrailingBlankLines();
      return;
    }
    if (*p == '#') {
      fail(p, "metadata line after the header row: metadata must come before the header");
    }
    std::array<double, 4> v{};
    std::array<const char*, kNumColumns> field{};
    const std::size_t row = trial.time_s.size();
    if (tokens && in_grammar) tokens->resize(row + 1);
    FieldToken token;
    for (std::size_t f = 0; f < 4; ++f) {
      field[f] = p;
      if (in_grammar) {
        const char* q = scanField(p, end, token, v[f]);
        if (q != nullptr && q != end && *q == ',') {  // scanField's values are finite
          if (tokens) tokens->set(row, f, token);
          p = q + 1;
          continue;
        }
        in_grammar = false;  // the general reader decides whether the field is valid
      }
      const auto r = fast_float::from_chars(p, end, v[f]);
      if (r.ec != std::errc() || r.ptr == end || *r.ptr != ',' || !std::isfinite(v[f])) {
        failField(p, f);
      }
      p = r.ptr + 1;
    }
    std::int64_t counts = 0;
    field[4] = p;
    double counts_as_double = 0.0;  // scanField reads it; the counts are the integer mantissa
    const char* q = in_grammar ? scanField(p, end, token, counts_as_double) : nullptr;
    if (q != nullptr && token.fraction_digits == 0 &&
        (token.form & FieldToken::kFormExponent) == 0) {
      counts = token.mantissa;
      if (tokens) tokens->set(row, 4, token);
      p = q;
    } else {
      in_grammar = false;
      const auto r = std::from_chars(p, end, counts);
      if (r.ec != std::errc()) failField(field[4], 4);
      p = r.ptr;
    }
    if (p != end) {
      if (*p == '\n') {
        ++p;
        in_grammar = in_grammar && line_end_ != LineEnd::kCrlf;
        line_end_ = LineEnd::kLf;
      } else if (*p == '\r' && (p + 1 == end || p[1] == '\n')) {
        in_grammar = in_grammar && p + 1 != end && line_end_ != LineEnd::kLf;
        line_end_ = LineEnd::kCrlf;
        p += (p + 1 == end) ? 1 : 2;
      } else {
        failField(field[4], 4);
      }
    } else if (tokens_ != nullptr) {
      tokens_->final_line_end = false;
    }
    if (row > 0) {
      if (!(v[0] > previous_time_s)) {
        const std::string where = " (line " + std::to_string(previous_line) + " has " +
                                  base::shortestDecimal(previous_time_s) + ")";
        if (v[0] == previous_time_s) {
          fail(field[0], "duplicated time_s " + quote(fieldText(field[0])) + where);
        }
        fail(field[0], "time_s goes backwards: " + quote(fieldText(field[0])) + where);
      }
    }
    if (std::abs(v[1]) > 1.0) {
      fail(field[1], "duty " + quote(fieldText(field[1])) + " outside [-1, 1]");
    }
    // The gaps in the row loop rather than a pass after it (which re-read the time column).
    appendCheckedRow(trial, row, gap_limit_s, header_line_ + 1, previous_time_s, v, counts);
    previous_time_s = v[0];
    previous_line = line_;
    ++line_;
  }
}

// What spreadsheets write (issue 17): quoted fields, or in a decimal-comma locale ';' between the
// fields and ',' as the decimal point. Said so, rather than "expected a number".
void Parser::failIfSpreadsheet(const char* line_start, std::string_view line) const {
  if (const std::size_t quote_at = line.find('"'); quote_at != std::string_view::npos) {
    fail(line_start + quote_at,
         "quoted field (a spreadsheet's CSV export?): a trial file holds plain, unquoted values; "
         "save the sheet as CSV without quotes, or export the trial with rapid");
  }
  if (const std::size_t semicolon = line.find(';'); semicolon != std::string_view::npos) {
    fail(line_start + semicolon,
         "';' between the fields (a spreadsheet in a decimal-comma locale?): a trial file "
         "separates fields with ',' and writes the decimal point as '.'");
  }
}

// Slow path: work out what is wrong with field `index` that starts at `field_start`.
void Parser::failField(const char* field_start, std::size_t index) {
  const char* line_end = lineContentEnd();
  const std::string_view text = fieldText(field_start);
  const char* fe = field_start + text.size();
  const std::string name(kColumns[index]);
  failIfSpreadsheet(line_start_, std::string_view(line_start_, line_end - line_start_));
  const std::string expected_fields =
      ", expected " + std::to_string(kNumColumns) + " (" + std::string(kTrialHeader) + ")";
  if (fe == line_end && index + 1 < kNumColumns) {
    const std::size_t fields = index + 1;
    fail(line_end, "row has " + std::to_string(fields) + " field" + (fields == 1 ? "" : "s") +
                       expected_fields);
  }
  std::int64_t n = 0;
  const auto ri = std::from_chars(text.data(), text.data() + text.size(), n);
  const bool whole_integer = ri.ec == std::errc() && ri.ptr == text.data() + text.size();
  if (index + 1 == kNumColumns && fe < line_end && whole_integer) {
    std::size_t fields = kNumColumns;
    for (const char* c = fe; c < line_end; ++c) fields += (*c == ',') ? 1 : 0;
    fail(fe + 1, "row has " + std::to_string(fields) + " fields" + expected_fields +
                     "; decimal commas (a spreadsheet in a decimal-comma locale)? the decimal "
                     "point must be '.'");
  }
  if (text.empty()) fail(field_start, "empty " + name + " field: expected a number");
  if (index + 1 == kNumColumns) {
    if (ri.ec == std::errc::result_out_of_range) {
      fail(field_start, "encoder_counts " + quote(text) + " is out of the 64-bit integer range");
    }
    fail(field_start, "expected an integer for encoder_counts, got " + quote(text));
  }
  double d = 0.0;
  const auto r = std::from_chars(text.data(), text.data() + text.size(), d);
  const bool whole = r.ptr == text.data() + text.size();
  if (r.ec == std::errc::result_out_of_range) {
    fail(field_start, name + " " + quote(text) + " is out of the range of a double");
  }
  if (r.ec == std::errc() && whole && !std::isfinite(d)) {
    fail(field_start, "expected a finite number for " + name + ", got " + quote(text));
  }
  fail(field_start, "expected a number for " + name + ", got " + quote(text));
}

void Parser::checkTrailingBlankLines() {
  const std::size_t blank_line = line_;
  for (const char* c = line_start_; c < end_; ++c) {
    if (*c == '\n') {
      ++line_;
    } else if (*c != '\r') {
      line_start_ = c;
      fail(c, "data after a blank line (line " + std::to_string(blank_line) +
                  "): only trailing blank lines are allowed");
    }
  }
}

}  // namespace

TrialRowKernel trialRowKernel() {
  return rowKernelSetting().load(std::memory_order_relaxed);
}

bool setTrialRowKernel(TrialRowKernel kernel) {
  if (kernel == TrialRowKernel::kVector && !detail::vectorRowsSupported()) return false;
  rowKernelSetting().store(kernel, std::memory_order_relaxed);
  return true;
}

Trial parseTrial(std::string_view bytes, std::string_view source_name) {
  Trial trial;
  Parser(bytes, source_name).run(trial);
  return trial;
}

Trial parseTrial(std::string_view bytes, std::string_view source_name, TrialTokens& tokens) {
  Trial trial;
  try {
    Parser(bytes, source_name, &tokens).run(trial);
  } catch (...) {
    tokens.clear();
    throw;
  }
  return trial;
}

Trial readTrialFile(const std::filesystem::path& path) {
  std::string bytes;
  readTrialBytes(path, bytes);
  return parseTrial(bytes, path.string());
}

const Trial& TrialFileReader::read(const std::filesystem::path& path) {
  try {
    std::string_view bytes;
    try {
      bytes = bytes_.read(path);
    } catch (const base::FileError& e) {  // as readTrialBytes: the format's error, line 0
      throw TrialFormatError(path.string(), 0, 0, e.reason());
    }
    Parser(bytes, path.string(), &tokens_).run(trial_);
  } catch (...) {
    trial_ = Trial{};  // never leave a half-parsed trial behind
    tokens_.clear();
    throw;
  }
  return trial_;
}

std::string formatTrial(const Trial& trial) {
  const std::size_t n = trial.time_s.size();
  if (trial.duty.size() != n || trial.supply_v.size() != n || trial.current_a.size() != n ||
      trial.encoder_counts.size() != n) {
    throw std::invalid_argument("trial columns differ in length: time_s " + std::to_string(n) +
                                ", duty " + std::to_string(trial.duty.size()) + ", supply_v " +
                                std::to_string(trial.supply_v.size()) + ", current_a " +
                                std::to_string(trial.current_a.size()) + ", encoder_counts " +
                                std::to_string(trial.encoder_counts.size()));
  }
  validateMetadataForWriting(trial.metadata);
  std::string out = headerText(trial.metadata);
  out.reserve(out.size() + n * 48);
  for (std::size_t i = 0; i < n; ++i) {
    const Sample s = trial.sample(i);
    validateSample(s, i, i > 0, i > 0 ? trial.time_s[i - 1] : 0.0);
    appendRow(out, s);
  }
  return out;
}

void writeTrialFile(const std::filesystem::path& path, const Trial& trial) {
  base::writeFileAtomically(path, formatTrial(trial));
}

Trial recoverPartialTrial(const std::filesystem::path& partial_path, std::string_view reason) {
  std::string bytes;
  readTrialBytes(partial_path, bytes);
  const std::size_t last_nl = bytes.rfind('\n');
  bytes.resize(last_nl == std::string::npos ? 0 : last_nl + 1);  // drop a torn last line
  Trial trial = parseTrial(bytes, partial_path.string());
  if (!trial.metadata.aborted()) trial.metadata.set("aborted", std::string(reason));
  return trial;
}

// ---------------------------------------------------------------------------------------------

TrialStreamWriter::TrialStreamWriter(std::filesystem::path out, TrialMetadata metadata)
    : out_(std::move(out)),
      metadata_(checkedForWriting(std::move(metadata))),
      file_(withSuffix(out_, ".partial")) {
  file_.write(headerText(metadata_));
  buffer_.reserve(64 * 1024);
}

TrialStreamWriter::~TrialStreamWriter() {
  if (file_.isOpen()) {
    // Unfinished: hand over what we have and leave the .partial, as a crash would.
    try {
      file_.write(buffer_);
    } catch (const base::FileError&) {  // a destructor cannot report it; the rows are lost
    }
  }
}

std::filesystem::path TrialStreamWriter::partialPath() const {
  return withSuffix(out_, ".partial");
}

void TrialStreamWriter::append(const Sample& s) {
  if (finished_) throw std::logic_error("TrialStreamWriter::append after finish");
  validateSample(s, rows_, rows_ > 0, last_time_s_);
  appendRow(buffer_, s);
  last_time_s_ = s.time_s;
  ++rows_;
}

void TrialStreamWriter::flush() {
  if (finished_) return;
  file_.write(buffer_);
  buffer_.clear();
}

void TrialStreamWriter::finish() {
  if (finished_) throw std::logic_error("TrialStreamWriter::finish called twice");
  flush();
  file_.sync();
  file_.close();
  base::renameDurably(partialPath(), out_);
  finished_ = true;
}

void TrialStreamWriter::finishAborted(std::string_view reason) {
  if (finished_) throw std::logic_error("TrialStreamWriter::finishAborted after finish");
  flush();
  file_.close();
  // A reason is free text (often an exception message): fold it onto one line rather than fail
  // while saving an aborted run.
  std::string one_line(reason);
  std::replace_if(
      one_line.begin(), one_line.end(), [](char c) { return c == '\n' || c == '\r'; }, ' ');
  if (one_line.empty()) one_line = "unspecified";
  const std::string old_header = headerText(metadata_);
  TrialMetadata aborted_metadata = metadata_;
  aborted_metadata.set("aborted", one_line);
  // The rows as written, under the new header; replaced in one atomic write.
  std::string bytes = base::readFile(partialPath());
  bytes.replace(0, old_header.size(), headerText(aborted_metadata));
  base::writeFileAtomically(out_, bytes);
  std::error_code ignored;  // the trial is saved; a stale .partial beside it is harmless
  std::filesystem::remove(partialPath(), ignored);
  finished_ = true;
}

}  // namespace rapid::daq
