#include "daq/trial_tokens.h"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cstring>
#include <limits>
#include <vector>

namespace rapid::daq {

namespace {

constexpr std::uint8_t kLayoutVersion = 1;
constexpr std::uint8_t kModeScaled = 0;  // mantissas at the column's common number of decimals
constexpr std::uint8_t kModeRaw = 1;     // mantissas as printed, decimals and forms per field
// The mode byte's high nibble: how the column's integers are predicted (order 0, 1 or 2).
constexpr int kMaxScale = 18;  // 10^18 is the largest power of ten in an int64
constexpr int kMaxFractionDigits = 60;
constexpr int kMaxExponentWidth = 4;

constexpr std::array<std::int64_t, kMaxScale + 1> kPow10 = [] {
  std::array<std::int64_t, kMaxScale + 1> p{};
  p[0] = 1;
  for (std::size_t i = 1; i < p.size(); ++i) p[i] = p[i - 1] * 10;
  return p;
}();

/// The largest |m| with m × 10^d still an int64 (a division per field would cost more than
/// the rest of the encoding).
constexpr std::array<std::int64_t, kMaxScale + 1> kScaleLimit = [] {
  std::array<std::int64_t, kMaxScale + 1> l{};
  for (std::size_t d = 0; d < l.size(); ++d)
    l[d] = std::numeric_limits<std::int64_t>::max() / kPow10[d];
  return l;
}();

std::uint64_t zigzag(std::int64_t v) {
  return (static_cast<std::uint64_t>(v) << 1U) ^ static_cast<std::uint64_t>(v >> 63);
}
std::int64_t unzigzag(std::uint64_t u) {
  return static_cast<std::int64_t>(u >> 1U) ^ -static_cast<std::int64_t>(u & 1U);
}
/// a − b with two's-complement wrap-around (no signed overflow whatever the mantissas).
std::int64_t wrappingDifference(std::int64_t a, std::int64_t b) {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) - static_cast<std::uint64_t>(b));
}
std::int64_t wrappingSum(std::int64_t a, std::int64_t b) {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + static_cast<std::uint64_t>(b));
}

/// Bytes of putVarint(v): 7 bits a byte, from a table by the bit width (no division per value).
constexpr std::array<std::uint8_t, 65> kVarintBytesByWidth = [] {
  std::array<std::uint8_t, 65> t{};
  for (std::size_t w = 0; w < t.size(); ++w)
    t[w] = static_cast<std::uint8_t>(w <= 7 ? 1 : (w + 6) / 7);
  return t;
}();
std::size_t varintLength(std::uint64_t v) {
  return kVarintBytesByWidth[static_cast<std::size_t>(std::bit_width(v))];
}

char* putFixed64(char* p, std::uint64_t v) {
  for (unsigned i = 0; i < 8; ++i) *p++ = static_cast<char>((v >> (8 * i)) & 0xFFU);
  return p;
}

char* putVarint(char* p, std::uint64_t v) {
  while (v >= 0x80U) {
    *p++ = static_cast<char>((v & 0x7FU) | 0x80U);
    v >>= 7U;
  }
  *p++ = static_cast<char>(v);
  return p;
}

/// Digits of `n` after which a shortest-form writer stops: its trailing decimal zeros, at most
/// `scale` (all of them for 0).
int trailingZeros(std::int64_t n, int scale) {
  if (n == 0) return scale;
  int z = 0;
  while (z < scale && n % 10 == 0) {
    n /= 10;
    ++z;
  }
  return z;
}

/// Reads what putVarint and the byte streams wrote; every read is bounds-checked.
class Reader {
 public:
  explicit Reader(std::string_view bytes) : p_(bytes.data()), end_(bytes.data() + bytes.size()) {}
  bool varint(std::uint64_t& v) {
    v = 0;
    for (unsigned shift = 0; shift < 64; shift += 7) {
      if (p_ == end_) return false;
      const auto b = static_cast<unsigned char>(*p_++);
      v |= std::uint64_t{b & 0x7FU} << shift;
      if ((b & 0x80U) == 0) return true;
    }
    return false;
  }
  bool fixed64(std::uint64_t& v) {
    if (end_ - p_ < 8) return false;
    v = 0;
    for (unsigned i = 0; i < 8; ++i)
      v |= std::uint64_t{static_cast<unsigned char>(*p_++)} << (8 * i);
    return true;
  }
  bool byte(std::uint8_t& b) {
    if (p_ == end_) return false;
    b = static_cast<std::uint8_t>(*p_++);
    return true;
  }
  bool bytes(std::size_t n, std::string_view& out) {
    if (static_cast<std::size_t>(end_ - p_) < n) return false;
    out = {p_, n};
    p_ += n;
    return true;
  }
  [[nodiscard]] bool atEnd() const { return p_ == end_; }

 private:
  const char* p_;
  const char* end_;
};

/// What a decoded field must satisfy so that it formats to text inside the grammar.
bool wellFormed(const FieldToken& f) {
  constexpr std::int64_t kMaxMantissa = 999'999'999'999'999'999;
  if (f.mantissa > kMaxMantissa || f.mantissa < -kMaxMantissa) return false;
  if (f.fraction_digits > kMaxFractionDigits) return false;
  if ((f.form & FieldToken::kFormNegativeZero) != 0 && f.mantissa != 0) return false;
  if ((f.form & FieldToken::kFormExponent) == 0) {
    return (f.form & ~FieldToken::kFormNegativeZero) == 0 && f.exponent == 0;
  }
  const bool plus = (f.form & FieldToken::kFormExponentPlus) != 0;
  const bool minus = (f.form & FieldToken::kFormExponentMinus) != 0;
  const int width = f.form >> FieldToken::kFormWidthShift;
  const int magnitude = f.exponent < 0 ? -f.exponent : f.exponent;
  const int digits = magnitude >= 1000 ? 4 : magnitude >= 100 ? 3 : magnitude >= 10 ? 2 : 1;
  return !(plus && minus) && (f.exponent >= 0 || minus) && !(minus && f.exponent > 0) &&
         width >= digits && width <= kMaxExponentWidth;
}

char* formatField(char* p, const FieldToken& f) {
  if (f.mantissa < 0 || (f.form & FieldToken::kFormNegativeZero) != 0) *p++ = '-';
  const std::uint64_t magnitude = f.mantissa < 0 ? 0 - static_cast<std::uint64_t>(f.mantissa)
                                                 : static_cast<std::uint64_t>(f.mantissa);
  char digits[24];
  const auto r = std::to_chars(digits, digits + sizeof digits, magnitude);
  const auto length = static_cast<std::size_t>(r.ptr - digits);
  const std::size_t fraction = f.fraction_digits;
  if (fraction == 0) {
    std::memcpy(p, digits, length);
    p += length;
  } else if (length <= fraction) {  // "0." then the zeros the mantissa does not show
    *p++ = '0';
    *p++ = '.';
    std::memset(p, '0', fraction - length);
    p += fraction - length;
    std::memcpy(p, digits, length);
    p += length;
  } else {
    std::memcpy(p, digits, length - fraction);
    p += length - fraction;
    *p++ = '.';
    std::memcpy(p, digits + (length - fraction), fraction);
    p += fraction;
  }
  if ((f.form & FieldToken::kFormExponent) != 0) {
    *p++ = (f.form & FieldToken::kFormUpperE) != 0 ? 'E' : 'e';
    if ((f.form & FieldToken::kFormExponentPlus) != 0) *p++ = '+';
    if ((f.form & FieldToken::kFormExponentMinus) != 0) *p++ = '-';
    const int width = f.form >> FieldToken::kFormWidthShift;
    char e[8];
    const auto er = std::to_chars(e, e + sizeof e, f.exponent < 0 ? -f.exponent : f.exponent);
    const auto elength = static_cast<int>(er.ptr - e);
    for (int i = elength; i < width; ++i) *p++ = '0';
    std::memcpy(p, e, static_cast<std::size_t>(elength));
    p += elength;
  }
  return p;
}

/// `m` × 10^from as a multiple of 10^to, truncated: the previous values of a column brought to
/// the current field's decimals, to predict it. 0 where it does not fit (a worse prediction,
/// never a wrong one: encoder and decoder compute the same).
std::int64_t aligned(std::int64_t m, int from, int to) {
  if (from == to) return m;
  if (from > to) {
    const int d = from - to;
    if (d > kMaxScale) return 0;
    const std::int64_t limit = kScaleLimit[static_cast<std::size_t>(d)];
    return m > limit || m < -limit ? 0 : m * kPow10[static_cast<std::size_t>(d)];
  }
  const int d = to - from;
  return d > kMaxScale ? 0 : m / kPow10[static_cast<std::size_t>(d)];
}

/// The second-order prediction from the previous two values (already aligned): 2·previous − before.
std::int64_t extrapolated(std::int64_t previous, std::int64_t before) {
  return wrappingDifference(wrappingSum(previous, previous), before);
}

/// The prediction of value[r] from the values before it: none (order 0), the previous one
/// (order 1: a column that wanders) or its linear extrapolation (order 2: time, whose
/// differences are all but constant).
std::int64_t predicted(const std::vector<std::int64_t>& value, const std::vector<int>& power,
                       std::size_t r, unsigned order) {
  if (order == 0 || r == 0) return 0;
  const std::int64_t previous = aligned(value[r - 1], power[r - 1], power[r]);
  if (order == 1 || r == 1) return previous;
  return extrapolated(previous, aligned(value[r - 2], power[r - 2], power[r]));
}

/// Calls `visit(r, previous, before)` for every row of a column with the values `predicted`
/// uses (value[r − 1] and value[r − 2] aligned to row r's decimals; 0 before the first row, and
/// before = previous at row 1), so that a prediction of order 1 is `previous` and of order 2
/// extrapolated(previous, before). `uniform`: every power is the same (nothing to align).
template <typename Visit>
[[gnu::always_inline]] inline void forEachPrediction(const std::int64_t* value, const int* power,
                                                     std::size_t rows, bool uniform,
                                                     Visit&& visit) {
  if (rows > 0) visit(std::size_t{0}, std::int64_t{0}, std::int64_t{0});
  if (rows > 1) {
    const std::int64_t previous = uniform ? value[0] : aligned(value[0], power[0], power[1]);
    visit(std::size_t{1}, previous, previous);
  }
  if (uniform) {
    for (std::size_t r = 2; r < rows; ++r) visit(r, value[r - 1], value[r - 2]);
  } else {
    for (std::size_t r = 2; r < rows; ++r) {
      visit(r, aligned(value[r - 1], power[r - 1], power[r]),
            aligned(value[r - 2], power[r - 2], power[r]));
    }
  }
}

/// The order whose residuals take the fewest bytes: varints of the zigzagged residuals for
/// orders 1 and 2, 8 plain bytes a value for order 0 (the ~17 random digits of a double's
/// shortest form, whose differences would need 9 varint bytes). Only the byte counts are
/// computed here; putResiduals computes the chosen residuals again (a subtraction costs less
/// than storing and reloading both series).
unsigned chooseOrder(const std::int64_t* value, const int* power, std::size_t rows, bool uniform) {
  std::size_t bytes1 = 0, bytes2 = 0;
  forEachPrediction(
      value, power, rows, uniform, [&](std::size_t r, std::int64_t previous, std::int64_t before) {
        bytes1 += varintLength(zigzag(wrappingDifference(value[r], previous)));
        bytes2 +=
            varintLength(zigzag(wrappingDifference(value[r], extrapolated(previous, before))));
      });
  return 8 * rows < std::min(bytes1, bytes2) ? 0U : bytes2 < bytes1 ? 2U : 1U;
}

char* putResiduals(char* p, const std::int64_t* value, const int* power, std::size_t rows,
                   bool uniform, unsigned order) {
  if (order == 0) {
    for (std::size_t r = 0; r < rows; ++r) p = putFixed64(p, static_cast<std::uint64_t>(value[r]));
    return p;
  }
  forEachPrediction(
      value, power, rows, uniform, [&](std::size_t r, std::int64_t previous, std::int64_t before) {
        const std::int64_t prediction = order == 2 ? extrapolated(previous, before) : previous;
        p = putVarint(p, zigzag(wrappingDifference(value[r], prediction)));
      });
  return p;
}

/// Reads what putResiduals wrote, given the powers (decoded before the values).
bool getResiduals(Reader& in, std::vector<std::int64_t>& value, const std::vector<int>& power,
                  unsigned order) {
  std::uint64_t u = 0;
  for (std::size_t r = 0; r < value.size(); ++r) {
    if (order == 0) {
      if (!in.fixed64(u)) return false;
      value[r] = static_cast<std::int64_t>(u);
    } else {
      if (!in.varint(u)) return false;
      value[r] = wrappingSum(predicted(value, power, r, order), unzigzag(u));
    }
  }
  return true;
}

}  // namespace

std::string formatTrialTokens(const TrialTokens& tokens) {
  std::string out;
  // A field is at most '-', 18 digits, "0.", 60 decimals, 'e', a sign and 4 digits (86 bytes).
  constexpr std::size_t kMaxField = 1 + 18 + 2 + kMaxFractionDigits + 2 + kMaxExponentWidth;
  out.resize(tokens.head.size() + tokens.rows.size() * (kTokenColumns * (kMaxField + 1) + 1));
  char* p = out.data();
  std::memcpy(p, tokens.head.data(), tokens.head.size());
  p += tokens.head.size();
  const std::size_t rows = tokens.rows.size();
  for (std::size_t r = 0; r < rows; ++r) {
    const TokenRow& row = tokens.rows[r];
    for (std::size_t c = 0; c < kTokenColumns; ++c) {
      if (c > 0) *p++ = ',';
      p = formatField(p, row[c]);
    }
    if (r + 1 < rows || tokens.final_line_end) {
      if (tokens.crlf) *p++ = '\r';
      *p++ = '\n';
    }
  }
  out.resize(static_cast<std::size_t>(p - out.data()));
  return out;
}

std::size_t encodeTrialTokens(const TrialTokens& tokens, std::string& out) {
  const std::size_t rows = tokens.rows.size();
  // Worst case: per field a 10-byte varint, three bytes and an exponent varint (raw mode).
  // Grown, never shrunk: a fresh resize would zero-fill the worst case every trial.
  const std::size_t worst = 1 + 10 + tokens.head.size() + 1 + 10 + kTokenColumns * (2 + rows * 16);
  if (out.size() < worst) out.resize(worst);
  char* p = out.data();
  *p++ = static_cast<char>(kLayoutVersion);
  p = putVarint(p, tokens.head.size());
  std::memcpy(p, tokens.head.data(), tokens.head.size());
  p += tokens.head.size();
  *p++ = static_cast<char>((tokens.crlf ? 1U : 0U) | (tokens.final_line_end ? 2U : 0U));
  p = putVarint(p, rows);
  // The rows gathered once, in one pass, into compact arrays per column (a row of tokens is 80
  // bytes: a pass per column, as before, read every row's cache lines five times over).
  // Per-thread, grown and never shrunk, so that encoding one trial after another does not
  // allocate (and page-fault in) them anew.
  struct Columns {
    std::vector<std::int64_t> value;  // the integers the residuals are of, column after column
    std::vector<int> power;           // their decimal exponents (raw mode)
    std::vector<std::uint8_t> fraction, form, extra;
    std::vector<std::int16_t> exponent;
  };
  thread_local Columns columns;
  const std::size_t cells = rows * kTokenColumns;
  if (columns.value.size() < cells) {
    columns.value.resize(cells);
    columns.fraction.resize(cells);
    columns.form.resize(cells);
    columns.exponent.resize(cells);
    columns.power.resize(rows);
    columns.extra.resize(rows);
  }
  std::array<int, kTokenColumns> max_fraction{};
  std::array<unsigned, kTokenColumns> forms{};  // every form bit but the sign of a zero
  {
    std::int64_t* const value = columns.value.data();
    std::uint8_t* const fraction = columns.fraction.data();
    std::uint8_t* const form = columns.form.data();
    std::int16_t* const exponent = columns.exponent.data();
    for (std::size_t r = 0; r < rows; ++r) {
      const TokenRow& row = tokens.rows[r];
      for (std::size_t c = 0; c < kTokenColumns; ++c) {
        const FieldToken& f = row[c];
        const std::size_t at = c * rows + r;
        value[at] = f.mantissa;
        fraction[at] = f.fraction_digits;
        form[at] = f.form;
        exponent[at] = f.exponent;
        max_fraction[c] = std::max<int>(max_fraction[c], f.fraction_digits);
        forms[c] |= f.form & ~unsigned{FieldToken::kFormNegativeZero};
      }
    }
  }
  for (std::size_t c = 0; c < kTokenColumns; ++c) {
    std::int64_t* const value = columns.value.data() + c * rows;
    const std::uint8_t* const fraction = columns.fraction.data() + c * rows;
    const std::uint8_t* const form = columns.form.data() + c * rows;
    const std::int16_t* const exponent = columns.exponent.data() + c * rows;
    const int scale = max_fraction[c];
    // A common scale when every field is plain fixed-point that still fits an int64 scaled.
    bool scaled = forms[c] == 0 && scale <= kMaxScale;
    for (std::size_t r = 0; scaled && r < rows; ++r) {
      const std::int64_t limit = kScaleLimit[static_cast<std::size_t>(scale - fraction[r])];
      scaled = value[r] <= limit && value[r] >= -limit;
    }
    int* const power = columns.power.data();
    bool uniform = true;
    if (scaled) {
      std::uint8_t* const extra = columns.extra.data();
      for (std::size_t r = 0; r < rows; ++r) {
        // Decimals beyond the shortest form (a writer's trailing zeros), and the sign of a zero.
        // That is the decimals minus (scale − trailing zeros of the scaled value), i.e. the
        // printed mantissa's own trailing zeros, at most its decimals: the decoder's
        // trailingZeros(value, scale) gives the same, and for a shortest-form writer the first
        // test below already answers.
        const std::int64_t m = value[r];
        const int zeros = m % 10 != 0 ? 0 : trailingZeros(m, fraction[r]);
        extra[r] =
            static_cast<std::uint8_t>((zeros << 1U) | (form[r] & FieldToken::kFormNegativeZero));
        value[r] = m * kPow10[static_cast<std::size_t>(scale - fraction[r])];
      }
    } else {
      for (std::size_t r = 0; r < rows; ++r) power[r] = exponent[r] - fraction[r];
      for (std::size_t r = 1; r < rows && uniform; ++r) uniform = power[r] == power[0];
    }
    const unsigned order = chooseOrder(value, power, rows, uniform);
    *p++ = static_cast<char>((scaled ? kModeScaled : kModeRaw) | (order << 4U));
    if (scaled) {
      *p++ = static_cast<char>(scale);
      std::memcpy(p, columns.extra.data(), rows);
      p += rows;
    } else {
      std::memcpy(p, fraction, rows);
      p += rows;
      std::memcpy(p, form, rows);
      p += rows;
      if (forms[c] != 0) {
        for (std::size_t r = 0; r < rows; ++r) {
          if ((form[r] & FieldToken::kFormExponent) != 0) p = putVarint(p, zigzag(exponent[r]));
        }
      }
    }
    p = putResiduals(p, value, power, rows, uniform, order);
  }
  return static_cast<std::size_t>(p - out.data());
}

std::optional<TrialTokens> decodeTrialTokens(std::string_view bytes) {
  Reader in(bytes);
  TrialTokens t;
  std::uint8_t version = 0, flags = 0;
  std::uint64_t head_size = 0, rows = 0;
  std::string_view head;
  if (!in.byte(version) || version != kLayoutVersion || !in.varint(head_size) ||
      !in.bytes(head_size, head) || !in.byte(flags) || flags > 3 || !in.varint(rows)) {
    return std::nullopt;
  }
  // Every row takes at least one byte per column: a larger count is a damaged blob, refused
  // before it sizes any memory.
  if (rows > bytes.size()) return std::nullopt;
  t.head = head;
  t.crlf = (flags & 1U) != 0;
  t.final_line_end = (flags & 2U) != 0;
  t.rows.resize(rows);
  std::vector<std::int64_t> value(rows);
  std::vector<int> power(rows);
  for (std::size_t c = 0; c < kTokenColumns; ++c) {
    std::uint8_t mode = 0;
    if (!in.byte(mode)) return std::nullopt;
    const unsigned order = mode >> 4U;
    mode &= 0x0FU;
    if (order > 2) return std::nullopt;
    std::uint64_t u = 0;
    std::uint8_t b = 0;
    if (mode == kModeScaled) {
      std::uint8_t scale = 0;
      if (!in.byte(scale) || scale > kMaxScale) return std::nullopt;
      std::fill(power.begin(), power.end(), -int{scale});
      for (TokenRow& row : t.rows) {
        if (!in.byte(b)) return std::nullopt;
        row[c].form = b;  // for now: the decimals beyond the shortest form, and the sign bit
      }
      if (!getResiduals(in, value, power, order)) return std::nullopt;
      for (std::size_t r = 0; r < rows; ++r) {
        FieldToken& f = t.rows[r][c];
        const std::int64_t n = value[r];
        const int fraction = scale - trailingZeros(n, scale) + (f.form >> 1U);
        if (fraction > scale) return std::nullopt;
        const std::int64_t unit = kPow10[static_cast<std::size_t>(scale - fraction)];
        if (n % unit != 0) return std::nullopt;
        f.mantissa = n / unit;
        f.fraction_digits = static_cast<std::uint8_t>(fraction);
        f.form &= FieldToken::kFormNegativeZero;
      }
    } else if (mode == kModeRaw) {
      for (TokenRow& row : t.rows) {
        if (!in.byte(row[c].fraction_digits)) return std::nullopt;
      }
      for (TokenRow& row : t.rows) {
        if (!in.byte(row[c].form)) return std::nullopt;
      }
      for (TokenRow& row : t.rows) {
        FieldToken& f = row[c];
        if ((f.form & FieldToken::kFormExponent) == 0) continue;
        if (!in.varint(u)) return std::nullopt;
        const std::int64_t e = unzigzag(u);
        if (e > 9999 || e < -9999) return std::nullopt;
        f.exponent = static_cast<std::int16_t>(e);
      }
      for (std::size_t r = 0; r < rows; ++r) {
        power[r] = t.rows[r][c].exponent - t.rows[r][c].fraction_digits;
      }
      if (!getResiduals(in, value, power, order)) return std::nullopt;
      for (std::size_t r = 0; r < rows; ++r) t.rows[r][c].mantissa = value[r];
    } else {
      return std::nullopt;
    }
    for (const TokenRow& row : t.rows) {
      if (!wellFormed(row[c])) return std::nullopt;
    }
  }
  if (!in.atEnd()) return std::nullopt;
  t.valid = true;
  return t;
}

}  // namespace rapid::daq
