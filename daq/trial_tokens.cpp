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

/// The order of chooseOrder from the byte counts of the residuals of orders 1 and 2.
unsigned orderOf(std::size_t rows, std::size_t bytes1, std::size_t bytes2) {
  return 8 * rows < std::min(bytes1, bytes2) ? 0U : bytes2 < bytes1 ? 2U : 1U;
}

/// The order whose residuals take the fewest bytes: varints of the zigzagged residuals for
/// orders 1 and 2, 8 plain bytes a value for order 0 (the ~17 random digits of a double's
/// shortest form, whose differences would need 9 varint bytes). Only the byte counts are
/// computed here (a subtraction costs less than storing and reloading both series); the
/// encoder asks it about a column's first rows, to guess which residuals to write while it
/// counts them all (countAndGuessResiduals).
unsigned chooseOrder(const std::int64_t* value, const int* power, std::size_t rows, bool uniform) {
  std::size_t bytes1 = 0, bytes2 = 0;
  forEachPrediction(
      value, power, rows, uniform, [&](std::size_t r, std::int64_t previous, std::int64_t before) {
        bytes1 += varintLength(zigzag(wrappingDifference(value[r], previous)));
        bytes2 +=
            varintLength(zigzag(wrappingDifference(value[r], extrapolated(previous, before))));
      });
  return orderOf(rows, bytes1, bytes2);
}

/// Rows whose byte counts guess a column's order before the pass that counts all of them.
constexpr std::size_t kGuessRows = 256;

/// A column's residuals counted for orders 1 and 2 (what chooseOrder counts) and, when `guess`
/// is 1 or 2, those of that order written at `out` in the same pass: the chosen order into
/// `order`, the end of the guess's residuals into `end`. When the counts choose the guess (the
/// order chooseOrder gives on the first kGuessRows rows: nearly always), the column is walked
/// once instead of twice (chooseOrder, then putResiduals); otherwise the caller writes them
/// again. The bytes are the same either way.
void countAndGuessResiduals(const std::int64_t* value, const int* power, std::size_t rows,
                            bool uniform, unsigned guess, char* out, char*& end, unsigned& order) {
  std::size_t bytes1 = 0, bytes2 = 0;
  char* q = out;
  forEachPrediction(value, power, rows, uniform,
                    [&](std::size_t r, std::int64_t previous, std::int64_t before) {
                      const std::uint64_t first = zigzag(wrappingDifference(value[r], previous));
                      const std::uint64_t second =
                          zigzag(wrappingDifference(value[r], extrapolated(previous, before)));
                      bytes1 += varintLength(first);
                      bytes2 += varintLength(second);
                      if (guess != 0) q = putVarint(q, guess == 2 ? second : first);
                    });
  order = orderOf(rows, bytes1, bytes2);
  end = q;
}

/// A plain fixed-point column brought to `scale` decimals, in one pass with
/// countAndGuessResiduals' (all powers are then the same): the scaled values into `scaled`,
/// into `extra` each field's decimals beyond the shortest form (a writer's trailing zeros) and
/// the sign of a zero. False, leaving them unfinished, when a scaled value would not fit an
/// int64 (the column is then stored raw).
bool scaleColumn(const std::int64_t* mantissa, const std::uint8_t* fraction,
                 const std::uint8_t* form, std::size_t rows, int scale, std::int64_t* scaled,
                 std::uint8_t* extra, unsigned guess, char* out, char*& end, unsigned& order) {
  std::size_t bytes1 = 0, bytes2 = 0;
  char* q = out;
  // The values of the two rows before, as forEachPrediction gives them (0 before the first
  // row, and before = previous at the second).
  std::int64_t previous = 0, before = 0;
  for (std::size_t r = 0; r < rows; ++r) {
    const std::int64_t m = mantissa[r];
    const auto shift = static_cast<std::size_t>(scale - fraction[r]);
    const std::int64_t limit = kScaleLimit[shift];
    if (m > limit || m < -limit) return false;
    // The decimals minus (scale − trailing zeros of the scaled value), i.e. the printed
    // mantissa's own trailing zeros, at most its decimals: the decoder's
    // trailingZeros(value, scale) gives the same, and for a shortest-form writer the first
    // test already answers.
    const int zeros = m % 10 != 0 ? 0 : trailingZeros(m, fraction[r]);
    extra[r] = static_cast<std::uint8_t>((zeros << 1U) | (form[r] & FieldToken::kFormNegativeZero));
    const std::int64_t v = m * kPow10[shift];
    scaled[r] = v;
    const std::uint64_t first = zigzag(wrappingDifference(v, previous));
    const std::uint64_t second = zigzag(wrappingDifference(v, extrapolated(previous, before)));
    bytes1 += varintLength(first);
    bytes2 += varintLength(second);
    if (guess != 0) q = putVarint(q, guess == 2 ? second : first);
    before = r == 0 ? v : previous;
    previous = v;
  }
  order = orderOf(rows, bytes1, bytes2);
  end = q;
  return true;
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

TrialTokens::TrialTokens(const TrialTokens& other)
    : valid(other.valid), head(other.head), crlf(other.crlf), final_line_end(other.final_line_end) {
  reallocate(other.rows_, 0);
  rows_ = other.rows_;
  for (std::size_t c = 0; c < kTokenColumns; ++c) {
    std::copy_n(other.mantissa(c), rows_, mantissa_ + c * capacity_);
    std::copy_n(other.exponent(c), rows_, exponent_ + c * capacity_);
    std::copy_n(other.fractionDigits(c), rows_, fraction_digits_ + c * capacity_);
    std::copy_n(other.form(c), rows_, form_ + c * capacity_);
  }
  max_fraction_digits_ = other.max_fraction_digits_;
  forms_ = other.forms_;
}

TrialTokens& TrialTokens::operator=(const TrialTokens& other) {
  if (this != &other) *this = TrialTokens(other);
  return *this;
}

void TrialTokens::clear() {
  valid = false;
  head.clear();
  crlf = false;
  final_line_end = true;
  rows_ = 0;
  max_fraction_digits_ = {};
  forms_ = {};
}

void TrialTokens::grow(std::size_t rows) {
  // Doubled at least, so that a reader growing the tokens row by row moves them a few times.
  reallocate(std::max(rows, 2 * capacity_), rows_);
}

void TrialTokens::reallocate(std::size_t capacity, std::size_t keep) {
  // One block, the widest arrays first so that each stays aligned; new std::byte[] leaves it
  // uninitialised (no zero-fill: only the rows written are ever touched).
  const std::size_t cells = kTokenColumns * capacity;
  auto block = std::make_unique_for_overwrite<std::byte[]>(cells * (8 + 2 + 1 + 1));
  auto* const mantissa = reinterpret_cast<std::int64_t*>(block.get());
  auto* const exponent = reinterpret_cast<std::int16_t*>(mantissa + cells);
  auto* const fraction_digits = reinterpret_cast<std::uint8_t*>(exponent + cells);
  std::uint8_t* const form = fraction_digits + cells;
  for (std::size_t c = 0; c < kTokenColumns && keep > 0; ++c) {
    std::copy_n(mantissa_ + c * capacity_, keep, mantissa + c * capacity);
    std::copy_n(exponent_ + c * capacity_, keep, exponent + c * capacity);
    std::copy_n(fraction_digits_ + c * capacity_, keep, fraction_digits + c * capacity);
    std::copy_n(form_ + c * capacity_, keep, form + c * capacity);
  }
  block_ = std::move(block);
  capacity_ = capacity;
  mantissa_ = mantissa;
  exponent_ = exponent;
  fraction_digits_ = fraction_digits;
  form_ = form;
}

std::string formatTrialTokens(const TrialTokens& tokens) {
  std::string out;
  // A field is at most '-', 18 digits, "0.", 60 decimals, 'e', a sign and 4 digits (86 bytes).
  constexpr std::size_t kMaxField = 1 + 18 + 2 + kMaxFractionDigits + 2 + kMaxExponentWidth;
  out.resize(tokens.head.size() + tokens.size() * (kTokenColumns * (kMaxField + 1) + 1));
  char* p = out.data();
  std::memcpy(p, tokens.head.data(), tokens.head.size());
  p += tokens.head.size();
  const std::size_t rows = tokens.size();
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t c = 0; c < kTokenColumns; ++c) {
      if (c > 0) *p++ = ',';
      p = formatField(p, tokens.field(r, c));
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
  const std::size_t rows = tokens.size();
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
  // The reader's columns are read in place; only a scaled column's values and a raw column's
  // decimal exponents need arrays of their own, one column at a time.
  // Per-thread, grown and never shrunk, so that encoding one trial after another does not
  // allocate (and page-fault in) them anew.
  struct Scratch {
    std::vector<std::int64_t> scaled;
    std::vector<int> power;
  };
  thread_local Scratch scratch;
  if (scratch.scaled.size() < rows) {
    const std::size_t capacity = std::bit_ceil(rows);
    scratch.scaled.resize(capacity);
    scratch.power.resize(capacity);
  }
  for (std::size_t c = 0; c < kTokenColumns; ++c) {
    const std::int64_t* const mantissa = tokens.mantissa(c);
    const std::uint8_t* const fraction = tokens.fractionDigits(c);
    const std::uint8_t* const form = tokens.form(c);
    const std::int16_t* const exponent = tokens.exponent(c);
    const int scale = tokens.maxFractionDigits(c);
    const unsigned forms = tokens.forms(c);
    const std::size_t prefix = std::min(rows, kGuessRows);
    char* const mode_at = p;
    // The residuals start after the mode, the scale and the extra bytes (scaled), or after the
    // mode, the decimals, the forms and the exponents (raw).
    char* residuals = p + 2 + rows;
    char* end = nullptr;
    unsigned guess = 0, order = 0;
    const std::int64_t* value = scratch.scaled.data();
    int* const power = scratch.power.data();
    bool uniform = true;
    // A common scale when every field is plain fixed-point that still fits an int64 scaled.
    // The order is guessed from the first rows (no residuals written), then chosen on all.
    auto* const extra = reinterpret_cast<std::uint8_t*>(p + 2);
    const bool scaled = forms == 0 && scale <= kMaxScale &&
                        scaleColumn(mantissa, fraction, form, prefix, scale, scratch.scaled.data(),
                                    extra, 0, residuals, end, guess) &&
                        scaleColumn(mantissa, fraction, form, rows, scale, scratch.scaled.data(),
                                    extra, guess, residuals, end, order);
    if (scaled) {
      p[1] = static_cast<char>(scale);
    } else {
      value = mantissa;
      p = mode_at + 1;
      std::memcpy(p, fraction, rows);
      p += rows;
      std::memcpy(p, form, rows);
      p += rows;
      if (forms != 0) {
        for (std::size_t r = 0; r < rows; ++r) {
          if ((form[r] & FieldToken::kFormExponent) != 0) p = putVarint(p, zigzag(exponent[r]));
        }
      }
      residuals = p;
      for (std::size_t r = 0; r < rows; ++r) power[r] = exponent[r] - fraction[r];
      for (std::size_t r = 1; r < rows && uniform; ++r) uniform = power[r] == power[0];
      guess = chooseOrder(value, power, prefix, uniform);
      countAndGuessResiduals(value, power, rows, uniform, guess, residuals, end, order);
    }
    *mode_at = static_cast<char>((scaled ? kModeScaled : kModeRaw) | (order << 4U));
    p = guess != 0 && order == guess ? end
                                     : putResiduals(residuals, value, power, rows, uniform, order);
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
  t.resize(rows);
  std::vector<std::int64_t> value(rows);
  std::vector<int> power(rows);
  std::vector<std::uint8_t> fraction(rows), form(rows);
  std::vector<std::int16_t> exponent(rows);
  for (std::size_t c = 0; c < kTokenColumns; ++c) {
    std::uint8_t mode = 0;
    if (!in.byte(mode)) return std::nullopt;
    const unsigned order = mode >> 4U;
    mode &= 0x0FU;
    if (order > 2) return std::nullopt;
    std::fill(exponent.begin(), exponent.end(), std::int16_t{0});
    if (mode == kModeScaled) {
      std::uint8_t scale = 0;
      if (!in.byte(scale) || scale > kMaxScale) return std::nullopt;
      std::fill(power.begin(), power.end(), -int{scale});
      for (std::size_t r = 0; r < rows; ++r) {
        // For now: the decimals beyond the shortest form, and the sign bit.
        if (!in.byte(form[r])) return std::nullopt;
      }
      if (!getResiduals(in, value, power, order)) return std::nullopt;
      for (std::size_t r = 0; r < rows; ++r) {
        const std::int64_t n = value[r];
        const int digits = scale - trailingZeros(n, scale) + (form[r] >> 1U);
        if (digits > scale) return std::nullopt;
        const std::int64_t unit = kPow10[static_cast<std::size_t>(scale - digits)];
        if (n % unit != 0) return std::nullopt;
        value[r] = n / unit;
        fraction[r] = static_cast<std::uint8_t>(digits);
        form[r] &= FieldToken::kFormNegativeZero;
      }
    } else if (mode == kModeRaw) {
      for (std::size_t r = 0; r < rows; ++r) {
        if (!in.byte(fraction[r])) return std::nullopt;
      }
      for (std::size_t r = 0; r < rows; ++r) {
        if (!in.byte(form[r])) return std::nullopt;
      }
      for (std::size_t r = 0; r < rows; ++r) {
        if ((form[r] & FieldToken::kFormExponent) == 0) continue;
        std::uint64_t u = 0;
        if (!in.varint(u)) return std::nullopt;
        const std::int64_t e = unzigzag(u);
        if (e > 9999 || e < -9999) return std::nullopt;
        exponent[r] = static_cast<std::int16_t>(e);
      }
      for (std::size_t r = 0; r < rows; ++r) power[r] = exponent[r] - fraction[r];
      if (!getResiduals(in, value, power, order)) return std::nullopt;
    } else {
      return std::nullopt;
    }
    for (std::size_t r = 0; r < rows; ++r) {
      const FieldToken f{value[r], exponent[r], fraction[r], form[r]};
      if (!wellFormed(f)) return std::nullopt;
      t.set(r, c, f);
    }
  }
  if (!in.atEnd()) return std::nullopt;
  t.valid = true;
  return t;
}

}  // namespace rapid::daq
