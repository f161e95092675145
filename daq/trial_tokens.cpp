#include "daq/trial_tokens.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <charconv>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <vector>

#include "daq/trial_tokens_vector.h"

namespace rapid::daq {

namespace {

// Layout 1 ("columns1", issue 15, third pass) is only decoded now; layout 2 ("columns2",
// seventh pass) is what the encoder writes: the same columns and predictions, but each
// residual split into low bytes stored as they are (a tail after the rest) and a varint of
// its high bits, and the per-row bytes that are all zero in a column left out.
constexpr std::uint8_t kLayoutVersion1 = 1;
constexpr std::uint8_t kLayoutVersion2 = 2;
constexpr unsigned kMaxLowBytes = 7;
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

/// Bytes of putVarint(v) by the bit width of v: 7 bits a byte (no division per value).
constexpr std::array<std::uint8_t, 65> kVarintBytesByWidth = [] {
  std::array<std::uint8_t, 65> t{};
  for (std::size_t w = 0; w < t.size(); ++w)
    t[w] = static_cast<std::uint8_t>(w <= 7 ? 1 : (w + 6) / 7);
  return t;
}();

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

/// The length of a layout 2's tail (after its version byte, 8 bytes little-endian); nullopt
/// for anything else, or a length longer than the layout.
std::optional<std::size_t> lowTailSize(std::string_view layout) {
  Reader in(layout);
  std::uint8_t version = 0;
  std::uint64_t tail = 0;
  if (!in.byte(version) || version != kLayoutVersion2 || !in.fixed64(tail) ||
      tail > layout.size() - 9) {
    return std::nullopt;
  }
  return static_cast<std::size_t>(tail);
}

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
/// never a wrong one: encoder and decoder compute the same). Inlined: a call per residual of a
/// raw column cost the encoder 5-13 % (docs/benchmarks.md, "tenth session").
[[gnu::always_inline]] inline std::int64_t aligned(std::int64_t m, int from, int to) {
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

/// A column's order from the byte counts of its residuals' varints of orders 1 and 2: 0 (the
/// values themselves) where both would take more than 8 bytes a value (the ~17 random digits of
/// a double's shortest form), else the shorter one.
unsigned orderOf(std::size_t rows, std::size_t bytes1, std::size_t bytes2) {
  return 8 * rows < std::min(bytes1, bytes2) ? 0U : bytes2 < bytes1 ? 2U : 1U;
}

/// The encoder's per-column arrays, per thread, grown and never shrunk, so that encoding one
/// trial after another does not allocate (and page-fault in) them anew.
struct EncoderScratch {
  std::vector<std::int64_t> scaled;  // a scaled column's values
  std::vector<int> power;            // a raw column's decimal exponents
  std::string low;                   // every column's low residual bytes (the layout's tail)
};

/// Row r's residual, zigzagged, of the prediction of `Order` (predicted(), with the values
/// before it brought to row r's decimals unless `Uniform`: every power is the same).
template <unsigned Order, bool Uniform>
[[gnu::always_inline]] inline std::uint64_t residualAt(const std::int64_t* value, const int* power,
                                                       std::size_t r) {
  if constexpr (Order == 0) {
    return zigzag(value[r]);
  } else {
    if (r == 0) return zigzag(value[0]);
    const std::int64_t previous =
        Uniform ? value[r - 1] : aligned(value[r - 1], power[r - 1], power[r]);
    if constexpr (Order == 1) {
      return zigzag(wrappingDifference(value[r], previous));
    } else {
      const std::int64_t before = r == 1    ? previous
                                  : Uniform ? value[r - 2]
                                            : aligned(value[r - 2], power[r - 2], power[r]);
      return zigzag(wrappingDifference(value[r], extrapolated(previous, before)));
    }
  }
}

/// A plain fixed-point column brought to `scale` decimals: the values into `scaled`, into
/// `extra` each field's decimals beyond the shortest form (a writer's trailing zeros) and the
/// sign of a zero; returns whether any of those is not 0 in `any_extra`. False, leaving them
/// unfinished, when a scaled value would not fit an int64 (the column is then stored raw).
/// With `vector`, the whole blocks of eight rows go through detail::scaleRowsVector (the same
/// results), the rest through the loop below.
bool scaleColumn(const std::int64_t* mantissa, const std::uint8_t* fraction,
                 const std::uint8_t* form, std::size_t rows, int scale, std::int64_t* scaled,
                 std::uint8_t* extra, bool& any_extra, bool vector) {
  unsigned extras = 0;
  std::size_t r = 0;
  if (vector) {
    const std::size_t blocks = rows & ~std::size_t{7};
    if (!detail::scaleRowsVector(mantissa, fraction, form, blocks, scale, scaled, extra, extras))
      return false;
    r = blocks;
  }
  for (; r < rows; ++r) {
    const std::int64_t m = mantissa[r];
    const auto shift = static_cast<std::size_t>(scale - fraction[r]);
    const std::int64_t limit = kScaleLimit[shift];
    if (m > limit || m < -limit) return false;
    // The decimals minus (scale − trailing zeros of the scaled value), i.e. the printed
    // mantissa's own trailing zeros, at most its decimals: the decoder's
    // trailingZeros(value, scale) gives the same, and for a shortest-form writer the first
    // test already answers.
    const int zeros = m % 10 != 0 ? 0 : trailingZeros(m, fraction[r]);
    const auto e =
        static_cast<std::uint8_t>((zeros << 1U) | (form[r] & FieldToken::kFormNegativeZero));
    extra[r] = e;
    extras |= e;
    scaled[r] = m * kPow10[shift];
  }
  any_extra = extras != 0;
  return true;
}

/// Rows sampled for a column's choices below: every row of a short column, about 1,024 spread
/// over a long one (both choices only weigh the sizes; any choice decodes the same).
constexpr std::size_t kSampleRows = 1024;

/// How many low bytes of each residual go to the layout's tail, stored as they are: the whole
/// bytes below the width that nine residuals in ten reach, less one bit. Those bits are close
/// to uniform (the noise of a measurement, the last digits of a double), so an entropy coder
/// cannot shrink them and only spends time on them; the rest of each residual, a varint of a
/// few bits, stays in the part that is entropy-coded (docs/benchmarks.md, "seventh pass B").
unsigned lowBytesOf(const std::array<std::size_t, 65>& count, std::size_t sampled) {
  std::size_t seen = 0;
  int width = 0;
  for (; width < 64; ++width) {
    seen += count[static_cast<std::size_t>(width)];
    if (seen > sampled / 10) break;
  }
  return std::min(kMaxLowBytes, static_cast<unsigned>(std::max(0, width - 1)) / 8U);
}

/// A column's order (orderOf on the residuals' varint lengths of orders 1 and 2) and its low
/// bytes (lowBytesOf the chosen order's residual widths), from the sampled rows' bit widths
/// (with `vector`, those from row 2 on in blocks of eight through detail::sampleWidthsVector).
template <bool Uniform>
void chooseOrderAndLowBytes(const std::int64_t* value, const int* power, std::size_t rows,
                            unsigned& order, unsigned& low, bool vector) {
  const std::size_t stride = std::max<std::size_t>(1, rows / kSampleRows);
  std::size_t sampled = 0;
  std::array<std::size_t, 65> width0{}, width1{}, width2{};
  const auto sample = [&](std::size_t r) {
    ++width0[static_cast<std::size_t>(std::bit_width(zigzag(value[r])))];
    ++width1[static_cast<std::size_t>(std::bit_width(residualAt<1, Uniform>(value, power, r)))];
    ++width2[static_cast<std::size_t>(std::bit_width(residualAt<2, Uniform>(value, power, r)))];
    ++sampled;
  };
  std::size_t r = 0;
  for (; r < rows && (!vector || r < 2); r += stride) sample(r);
  if (vector && r < rows) {
    const std::size_t next =
        detail::sampleWidthsVector(value, power, rows, stride, r, Uniform, width0, width1, width2);
    sampled += (next - r) / stride;
    r = next;
  }
  for (; r < rows; r += stride) sample(r);
  // The varints' bytes from their widths (varintLength).
  std::size_t bytes1 = 0, bytes2 = 0;
  for (std::size_t w = 0; w < width1.size(); ++w) {
    bytes1 += width1[w] * kVarintBytesByWidth[w];
    bytes2 += width2[w] * kVarintBytesByWidth[w];
  }
  order = orderOf(sampled, bytes1, bytes2);
  low = lowBytesOf(order == 0 ? width0 : order == 1 ? width1 : width2, sampled);
}

/// Rows [from, to)'s residuals: each one's `low` low bytes (little-endian) at `tail`, the rest
/// as a varint at `p`.
template <unsigned Order, bool Uniform>
char* putRows(char* p, char*& tail, const std::int64_t* value, const int* power, std::size_t from,
              std::size_t to, unsigned low) {
  if (low == 0) {
    for (std::size_t r = from; r < to; ++r)
      p = putVarint(p, residualAt<Order, Uniform>(value, power, r));
    return p;
  }
  const unsigned shift = 8 * low;
  char* t = tail;
  for (std::size_t r = from; r < to; ++r) {
    const std::uint64_t u = residualAt<Order, Uniform>(value, power, r);
    if constexpr (std::endian::native == std::endian::little) {
      std::memcpy(t, &u, 8);  // the tail has 8 bytes of room beyond its end
    } else {
      for (unsigned i = 0; i < 8; ++i) t[i] = static_cast<char>((u >> (8 * i)) & 0xFFU);
    }
    t += low;
    p = putVarint(p, u >> shift);
  }
  tail = t;
  return p;
}

/// Every row's residual written (putRows); with `vector`, the whole blocks of eight rows after
/// the first `Order` through detail::putResidualsVector (the same bytes).
template <unsigned Order, bool Uniform>
char* putColumn(char* p, char*& tail, const std::int64_t* value, const int* power, std::size_t rows,
                unsigned low, bool vector) {
  if (!vector) return putRows<Order, Uniform>(p, tail, value, power, 0, rows, low);
  const std::size_t first = std::min<std::size_t>(Order, rows);
  p = putRows<Order, Uniform>(p, tail, value, power, 0, first, low);
  const std::size_t blocks_end = first + ((rows - first) & ~std::size_t{7});
  p = detail::putResidualsVector(p, tail, value, power, first, blocks_end, Order, Uniform, low);
  return putRows<Order, Uniform>(p, tail, value, power, blocks_end, rows, low);
}

/// The column's choices made and its residuals written (putColumn).
template <bool Uniform>
char* encodeColumnValues(char* p, char*& tail, const std::int64_t* value, const int* power,
                         std::size_t rows, unsigned& order, bool vector) {
  unsigned low = 0;
  chooseOrderAndLowBytes<Uniform>(value, power, rows, order, low, vector);
  *p++ = static_cast<char>(low);
  if (order == 0) return putColumn<0, Uniform>(p, tail, value, power, rows, low, vector);
  if (order == 1) return putColumn<1, Uniform>(p, tail, value, power, rows, low, vector);
  return putColumn<2, Uniform>(p, tail, value, power, rows, low, vector);
}

/// Reads what putColumn wrote in layout 2 (`low` bytes of each from `tail`), and undoes the
/// prediction of `order` given the powers (decoded before the values).
bool getSplitResiduals(Reader& in, Reader& tail, std::vector<std::int64_t>& value,
                       const std::vector<int>& power, unsigned order, unsigned low) {
  std::string_view low_bytes;
  if (!tail.bytes(value.size() * low, low_bytes)) return false;
  const unsigned shift = 8 * low;
  for (std::size_t r = 0; r < value.size(); ++r) {
    std::uint64_t high = 0;
    if (!in.varint(high)) return false;
    std::uint64_t u = low == 0 ? high : high << shift;
    for (unsigned i = 0; i < low; ++i)
      u |= std::uint64_t{static_cast<unsigned char>(low_bytes[r * low + i])} << (8 * i);
    value[r] =
        order == 0 ? unzigzag(u) : wrappingSum(predicted(value, power, r, order), unzigzag(u));
  }
  return true;
}

/// Reads layout 1's residuals (written by rapid up to f152817), given the powers (decoded
/// before the values).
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

/// The encoder kernel of every encodeTrialTokens(tokens, buffer) from now on (tokenEncoderKernel,
/// setTokenEncoderKernel): the vector loops where the CPU has them, unless the environment
/// variable RAPID_TRIAL_ENCODER is "portable" when the first trial is encoded.
std::atomic<TokenEncoderKernel>& tokenEncoderSetting() {
  static std::atomic<TokenEncoderKernel> kernel = [] {
    const char* forced = std::getenv("RAPID_TRIAL_ENCODER");
    const bool portable = forced != nullptr && std::string_view(forced) == "portable";
    return detail::vectorTokensSupported() && !portable ? TokenEncoderKernel::kVector
                                                        : TokenEncoderKernel::kPortable;
  }();
  return kernel;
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

TokenEncoderKernel tokenEncoderKernel() {
  return tokenEncoderSetting().load();
}

bool setTokenEncoderKernel(TokenEncoderKernel kernel) {
  if (kernel == TokenEncoderKernel::kVector && !detail::vectorTokensSupported()) return false;
  tokenEncoderSetting().store(kernel);
  return true;
}

std::size_t encodeTrialTokens(const TrialTokens& tokens, std::string& out) {
  return encodeTrialTokens(tokens, out, tokenEncoderKernel());
}

std::size_t encodeTrialTokens(const TrialTokens& tokens, std::string& out,
                              TokenEncoderKernel kernel) {
  const bool vector = kernel == TokenEncoderKernel::kVector && detail::vectorTokensSupported();
  const std::size_t rows = tokens.size();
  // Worst case: per field a 10-byte varint, three bytes and an exponent varint (raw mode), and
  // up to 7 low bytes in the tail. Grown, never shrunk: a fresh resize would zero-fill the worst
  // case every trial.
  const std::size_t worst =
      1 + 8 + 10 + tokens.head.size() + 1 + 10 + kTokenColumns * (4 + rows * 23);
  if (out.size() < worst) out.resize(worst);
  thread_local EncoderScratch scratch;
  if (scratch.scaled.size() < rows) {
    const std::size_t capacity = std::bit_ceil(rows);
    scratch.scaled.resize(capacity);
    scratch.power.resize(capacity);
  }
  // 8 bytes of room beyond the last low byte: each value's are written as one 8-byte store.
  if (scratch.low.size() < kTokenColumns * kMaxLowBytes * rows + 8) {
    scratch.low.resize(std::bit_ceil(kTokenColumns * kMaxLowBytes * rows + 8));
  }
  char* p = out.data();
  *p++ = static_cast<char>(kLayoutVersion2);
  char* const tail_size_at = p;  // the tail's length, 8 bytes little-endian, known at the end
  p += 8;
  p = putVarint(p, tokens.head.size());
  std::memcpy(p, tokens.head.data(), tokens.head.size());
  p += tokens.head.size();
  *p++ = static_cast<char>((tokens.crlf ? 1U : 0U) | (tokens.final_line_end ? 2U : 0U));
  p = putVarint(p, rows);
  char* tail = scratch.low.data();
  for (std::size_t c = 0; c < kTokenColumns; ++c) {
    // The reader's columns are read in place; only a scaled column's values and a raw column's
    // decimal exponents need arrays of their own, one column at a time.
    const std::int64_t* const mantissa = tokens.mantissa(c);
    const std::uint8_t* const fraction = tokens.fractionDigits(c);
    const std::uint8_t* const form = tokens.form(c);
    const std::int16_t* const exponent = tokens.exponent(c);
    const int scale = tokens.maxFractionDigits(c);
    const unsigned forms = tokens.forms(c);
    char* const mode_at = p;
    unsigned order = 0;
    int* const power = scratch.power.data();
    // A common scale when every field is plain fixed-point that still fits an int64 scaled:
    // the mode, the scale, whether the extra bytes follow, then those bytes (written in place
    // while scaling, left out when all are zero).
    bool any_extra = false;
    auto* const extra = reinterpret_cast<std::uint8_t*>(p + 3);
    const bool scaled = forms == 0 && scale <= kMaxScale &&
                        scaleColumn(mantissa, fraction, form, rows, scale, scratch.scaled.data(),
                                    extra, any_extra, vector);
    if (scaled) {
      p[1] = static_cast<char>(scale);
      p[2] = static_cast<char>(any_extra ? 1 : 0);
      p += 3 + (any_extra ? rows : 0);
      p = encodeColumnValues<true>(p, tail, scratch.scaled.data(), power, rows, order, vector);
    } else {
      // Raw: the mode, the decimals, whether the forms follow (not when all are 0), the forms,
      // the exponents of the fields that have one.
      p = mode_at + 1;
      std::memcpy(p, fraction, rows);
      p += rows;
      const bool any_form =
          forms != 0 || std::any_of(form, form + rows, [](std::uint8_t f) { return f != 0; });
      *p++ = static_cast<char>(any_form ? 1 : 0);
      if (any_form) {
        std::memcpy(p, form, rows);
        p += rows;
      }
      if (forms != 0) {
        for (std::size_t r = 0; r < rows; ++r) {
          if ((form[r] & FieldToken::kFormExponent) != 0) p = putVarint(p, zigzag(exponent[r]));
        }
      }
      for (std::size_t r = 0; r < rows; ++r) power[r] = exponent[r] - fraction[r];
      bool uniform = true;
      for (std::size_t r = 1; r < rows && uniform; ++r) uniform = power[r] == power[0];
      p = uniform ? encodeColumnValues<true>(p, tail, mantissa, power, rows, order, vector)
                  : encodeColumnValues<false>(p, tail, mantissa, power, rows, order, vector);
    }
    *mode_at = static_cast<char>((scaled ? kModeScaled : kModeRaw) | (order << 4U));
  }
  const auto tail_size = static_cast<std::size_t>(tail - scratch.low.data());
  for (unsigned i = 0; i < 8; ++i) {
    tail_size_at[i] = static_cast<char>((static_cast<std::uint64_t>(tail_size) >> (8 * i)) & 0xFFU);
  }
  std::memcpy(p, scratch.low.data(), tail_size);
  p += tail_size;
  return static_cast<std::size_t>(p - out.data());
}

std::size_t trialTokensLowTail(std::string_view layout) {
  return lowTailSize(layout).value_or(0);
}

std::optional<TrialTokens> decodeTrialTokens(std::string_view bytes) {
  const std::uint8_t version = bytes.empty() ? 0 : static_cast<std::uint8_t>(bytes[0]);
  if (version != kLayoutVersion1 && version != kLayoutVersion2) return std::nullopt;
  const bool split = version == kLayoutVersion2;
  // Layout 2: the low bytes' tail at the end, its length after the version.
  std::string_view tail_bytes;
  if (split) {
    const auto tail_size = lowTailSize(bytes);
    if (!tail_size) return std::nullopt;
    tail_bytes = bytes.substr(bytes.size() - *tail_size);
    bytes.remove_suffix(*tail_size);
  }
  Reader in(bytes.substr(split ? 9 : 1));
  Reader tail(tail_bytes);
  std::uint8_t flags = 0;
  TrialTokens t;
  std::uint64_t head_size = 0, rows = 0;
  std::string_view head;
  if (!in.varint(head_size) || !in.bytes(head_size, head) || !in.byte(flags) || flags > 3 ||
      !in.varint(rows)) {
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
  // Layout 2 leaves a column's per-row bytes out when all are zero: a flag byte says which.
  const auto readRowBytes = [&](std::vector<std::uint8_t>& out) {
    std::uint8_t present = 1;
    if (split && (!in.byte(present) || present > 1)) return false;
    if (present == 0) {
      std::fill(out.begin(), out.end(), std::uint8_t{0});
      return true;
    }
    for (std::size_t r = 0; r < rows; ++r) {
      if (!in.byte(out[r])) return false;
    }
    return true;
  };
  const auto readValues = [&](unsigned order) {
    if (!split) return getResiduals(in, value, power, order);
    std::uint8_t low = 0;
    return in.byte(low) && low <= kMaxLowBytes &&
           getSplitResiduals(in, tail, value, power, order, low);
  };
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
      // For now: the decimals beyond the shortest form, and the sign bit.
      if (!readRowBytes(form) || !readValues(order)) return std::nullopt;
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
      if (!readRowBytes(form)) return std::nullopt;
      for (std::size_t r = 0; r < rows; ++r) {
        if ((form[r] & FieldToken::kFormExponent) == 0) continue;
        std::uint64_t u = 0;
        if (!in.varint(u)) return std::nullopt;
        const std::int64_t e = unzigzag(u);
        if (e > 9999 || e < -9999) return std::nullopt;
        exponent[r] = static_cast<std::int16_t>(e);
      }
      for (std::size_t r = 0; r < rows; ++r) power[r] = exponent[r] - fraction[r];
      if (!readValues(order)) return std::nullopt;
    } else {
      return std::nullopt;
    }
    for (std::size_t r = 0; r < rows; ++r) {
      const FieldToken f{value[r], exponent[r], fraction[r], form[r]};
      if (!wellFormed(f)) return std::nullopt;
      t.set(r, c, f);
    }
  }
  if (!in.atEnd() || !tail.atEnd()) return std::nullopt;
  t.valid = true;
  return t;
}

}  // namespace rapid::daq
