#include "daq/trial_rows_vector.h"

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>

#include "daq/trial_decimal.h"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace rapid::daq::detail {

#if defined(__x86_64__)

// GCC 12 reports its own intrinsics' deliberately undefined source vectors (the _mm512_undefined_*
// of the zero-masking forms) as maybe uninitialized once they are inlined; only in this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

// Compiled for these extensions only, and only called when the CPU has them (a Debian package
// runs on any x86-64): AVX-512 VBMI2 for the byte compressions (vpcompressb), VBMI for the byte
// permutation (vpermb), DQ for the 64-bit multiply, CD for the leading zeros (vplzcntq), BMI2
// for pext/pdep.
#define RAPID_VECTOR_ROWS_TARGET \
  "avx512f,avx512bw,avx512cd,avx512dq,avx512vl,avx512vbmi,avx512vbmi2,bmi,bmi2,popcnt"

bool vectorRowsSupported() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512dq") &&
         __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512vbmi") &&
         __builtin_cpu_supports("avx512vbmi2") && __builtin_cpu_supports("bmi") &&
         __builtin_cpu_supports("bmi2") && __builtin_cpu_supports("popcnt");
}

namespace {

/// 64 bytes from `make(byte index)`, for the kernel's constant vectors.
template <class Make>
struct alignas(64) ByteTable {
  std::uint8_t bytes[64];
  constexpr explicit ByteTable(Make make) : bytes{} {
    for (unsigned b = 0; b < 64; ++b) bytes[b] = static_cast<std::uint8_t>(make(b));
  }
};

// The digits of field k (0..4) go to the 64-bit lane k of three vectors, r = 0 (the last eight
// digits), 1 (the eight before) and 2 (the eight before those), each right-aligned with the most
// significant digit in the lane's lowest byte, as the multiply-adds below want them. Byte j of a
// lane holds the digit 8r + 7 − j places before the field's last one.
constexpr ByteTable kIota([](unsigned b) { return b; });
constexpr ByteTable kLaneOfByte([](unsigned b) { return b / 8; });  // byte k of a vector → lane k
/// Where byte j of lane k of vector r reads in the row's digit string: (end of field k's digits)
/// + kDigitOffset_r[j], i.e. end − 1 − (8r + 7 − j).
constexpr ByteTable kDigitOffset0([](unsigned b) { return (b % 8) - 8; });
constexpr ByteTable kDigitOffset1([](unsigned b) { return (b % 8) - 16; });
constexpr ByteTable kDigitOffset2([](unsigned b) { return (b % 8) - 24; });
/// Places before the field's last digit: a byte holds a digit iff that is below the field's count.
constexpr ByteTable kPlacesBefore0([](unsigned b) { return 7 - (b % 8); });
constexpr ByteTable kPlacesBefore1([](unsigned b) { return 15 - (b % 8); });
constexpr ByteTable kPlacesBefore2([](unsigned b) { return 23 - (b % 8); });

/// The fraction digits of a block's rows (8 bytes a row, byte k field k's) by column, for
/// vpermt2b: byte j of the first vector is field j / 16's of row j % 16, byte j of the second
/// field 4's of row j % 16.
constexpr ByteTable kFractionColumns03([](unsigned b) { return (b % 16) * 8 + b / 16; });
constexpr ByteTable kFractionColumn4([](unsigned b) { return (b % 16) * 8 + 4; });

/// kExactPowersOf10 (daq/trial_decimal.h) in four vectors of eight, for vpermt2pd (the last nine
/// entries unused).
struct alignas(64) PowersOf10Table {
  double power[32];
  constexpr PowersOf10Table() : power{} {
    for (std::size_t i = 0; i < 32; ++i)
      power[i] = i < kExactPowersOf10.size() ? kExactPowersOf10[i] : 1.0;
  }
};
constexpr PowersOf10Table kPowersOf10;

constexpr unsigned kFields = 5;
constexpr std::uint64_t kFieldLanes = 0x1F;                 // lanes (or bytes) 0..4
constexpr std::uint64_t kFieldLaneBytes = 0xFFFFFFFFFFULL;  // the bytes of lanes 0..4
constexpr unsigned kMaxFieldDigits = 24;                    // three lanes of eight

template <class T>
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline __m512i loadTable(
    const T& table) {
  return _mm512_load_si512(table.bytes);
}

/// Eight digits per 64-bit lane (values 0..9, the most significant in the lowest byte) → the
/// lane's number: pairs ×10 (vpmaddubsw), then pairs of those ×100 (vpmaddwd), then the two
/// four-digit halves × 10^4 in 64 bits.
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline __m512i eightDigitLanes(
    __m512i digits) {
  const __m512i pairs = _mm512_maddubs_epi16(digits, _mm512_set1_epi16(0x010A));
  const __m512i quads = _mm512_madd_epi16(pairs, _mm512_set1_epi32(0x00010064));
  return _mm512_add_epi64(_mm512_mul_epu32(quads, _mm512_set1_epi64(10000)),
                          _mm512_srli_epi64(quads, 32));
}

/// One of the three vectors of the row's digits: byte j of lane k reads the digit string at
/// field k's end + offset[j] when places_before[j] is below the field's count, else is 0.
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline __m512i gatherLanes(
    __m512i digit_string, __m512i end_in_lane, __m512i count_in_lane, __m512i offset,
    __m512i places_before) {
  const std::uint64_t present =
      _mm512_mask_cmplt_epu8_mask(kFieldLaneBytes, places_before, count_in_lane);
  return eightDigitLanes(
      _mm512_maskz_permutexvar_epi8(present, _mm512_add_epi8(end_in_lane, offset), digit_string));
}

/// Eight doubles (or int64s) `index` entries apart from `first`: a column of a block's rows.
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline __m512d gatherColumn(
    __m256i index, const double* first) {
  return _mm512_i32gather_pd(index, first, 8);
}
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline __m512i gatherColumn(
    __m256i index, const std::int64_t* first) {
  return _mm512_i32gather_epi64(index, first, 8);
}

/// Rows per block of the kernel's two passes (parseRowsVector).
constexpr unsigned kBlockRows = 16;
/// What the first pass keeps of a block's rows for the second.
struct alignas(64) Block {
  std::int64_t mantissa[kBlockRows][8];       // row r's fields' mantissas, signed, in lanes 0..4
  double value[kBlockRows][4];                // the real fields' values (fast: Clinger's path's)
  std::uint64_t fraction_digits[kBlockRows];  // byte k: field k's digits after the point
  std::uint8_t negative_zero[kBlockRows];     // bit k: field k is "-0", "-0.0", ...
  std::uint8_t fast[kBlockRows];              // bit k: value[r][k] is field k's
  std::uint8_t negative[kBlockRows];          // bit k: field k is written with '-'
  const char* next[kBlockRows];               // the start of the row after row r
};

/// Sixteen rows of one token column: the mantissas, no exponent, the fraction digits, the form
/// from bit `column` of each row's negative_zero byte.
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline void storeTokenColumn(
    const TrialTokens::ColumnArrays& at, unsigned column, __m512i mantissa_0_7,
    __m512i mantissa_8_15, __m128i fraction_digits, __m128i negative_zero) {
  _mm512_storeu_si512(at.mantissa, mantissa_0_7);
  _mm512_storeu_si512(at.mantissa + 8, mantissa_8_15);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(at.exponent), _mm256_setzero_si256());
  _mm_storeu_si128(reinterpret_cast<__m128i*>(at.fraction_digits), fraction_digits);
  _mm_storeu_si128(
      reinterpret_cast<__m128i*>(at.form),
      _mm_maskz_set1_epi8(
          _mm_test_epi8_mask(negative_zero, _mm_set1_epi8(static_cast<char>(1U << column))),
          static_cast<char>(FieldToken::kFormNegativeZero)));
}

/// Eisel-Lemire on eight lanes: fast_float::compute_float's (fast_float/decimal_to_binary.h)
/// double of magnitude × 10^−fraction_digits with the sign of `negative`, as bits, for a
/// fraction_digits of 0..24. `unsure` gets each lane that this common case does not decide
/// alone: a zero magnitude, a first product whose low 9 bits of the high word are all ones
/// (compute_float then needs the second product), a low word <= 1 (where it may round to even),
/// a result that is not a normal number. The caller converts those with decimalToDouble.
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline __m512i eiselLemireLanes(
    __m512i magnitude, __m512i fraction_digits, __mmask8 negative, __mmask8& unsure) {
  const __m512i low_32 = _mm512_set1_epi64(0xFFFFFFFF);
  // w << lz, the most significant bit set.
  const __m512i lz = _mm512_lzcnt_epi64(magnitude);
  const __m512i w = _mm512_sllv_epi64(magnitude, lz);
  // power_of_five_128[2 (q − smallest_power_of_five)], q = −fraction_digits.
  const __m512i index =
      _mm512_sub_epi64(_mm512_set1_epi64(2 * -fast_float::powers::smallest_power_of_five),
                       _mm512_add_epi64(fraction_digits, fraction_digits));
  const __m512i t = _mm512_i64gather_epi64(
      index, reinterpret_cast<const long long*>(fast_float::powers::power_of_five_128), 8);
  // full_multiplication(w, t): the 128-bit product from four 32 × 32-bit ones.
  const __m512i w_high = _mm512_srli_epi64(w, 32);
  const __m512i t_high = _mm512_srli_epi64(t, 32);
  const __m512i ll = _mm512_mul_epu32(w, t);
  const __m512i lh = _mm512_mul_epu32(w, t_high);
  const __m512i hl = _mm512_mul_epu32(w_high, t);
  const __m512i hh = _mm512_mul_epu32(w_high, t_high);
  const __m512i middle = _mm512_add_epi64(
      _mm512_srli_epi64(ll, 32),
      _mm512_add_epi64(_mm512_and_si512(lh, low_32), _mm512_and_si512(hl, low_32)));
  const __m512i low = _mm512_or_si512(_mm512_slli_epi64(middle, 32), _mm512_and_si512(ll, low_32));
  const __m512i high =
      _mm512_add_epi64(_mm512_add_epi64(hh, _mm512_srli_epi64(middle, 32)),
                       _mm512_add_epi64(_mm512_srli_epi64(lh, 32), _mm512_srli_epi64(hl, 32)));
  // upperbit, the mantissa with its rounding bit, power2 = power(q) + upperbit − lz + 1023.
  const __m512i upperbit = _mm512_srli_epi64(high, 63);
  __m512i mantissa = _mm512_srlv_epi64(high, _mm512_add_epi64(upperbit, _mm512_set1_epi64(9)));
  const __m512i q = _mm512_sub_epi64(_mm512_setzero_si512(), fraction_digits);
  const __m512i power_q = _mm512_add_epi64(
      _mm512_srai_epi64(_mm512_mullo_epi64(q, _mm512_set1_epi64(152170 + 65536)), 16),
      _mm512_set1_epi64(63));
  __m512i power2 = _mm512_add_epi64(_mm512_sub_epi64(_mm512_add_epi64(power_q, upperbit), lz),
                                    _mm512_set1_epi64(1023));
  // Round up, the carry into the exponent, the implicit bit dropped.
  mantissa = _mm512_srli_epi64(
      _mm512_add_epi64(mantissa, _mm512_and_si512(mantissa, _mm512_set1_epi64(1))), 1);
  const __mmask8 carry =
      _mm512_cmpge_epu64_mask(mantissa, _mm512_set1_epi64(std::int64_t{2} << 52));
  mantissa = _mm512_mask_mov_epi64(mantissa, carry, _mm512_set1_epi64(std::int64_t{1} << 52));
  power2 = _mm512_mask_add_epi64(power2, carry, power2, _mm512_set1_epi64(1));
  mantissa = _mm512_andnot_si512(_mm512_set1_epi64(std::int64_t{1} << 52), mantissa);
  unsure = _mm512_cmpeq_epi64_mask(magnitude, _mm512_setzero_si512()) |
           _mm512_cmpeq_epi64_mask(_mm512_and_si512(high, _mm512_set1_epi64(0x1FF)),
                                   _mm512_set1_epi64(0x1FF)) |
           _mm512_cmple_epu64_mask(low, _mm512_set1_epi64(1)) |
           _mm512_cmple_epi64_mask(power2, _mm512_setzero_si512()) |
           _mm512_cmpge_epi64_mask(power2, _mm512_set1_epi64(0x7FF));
  const __m512i bits = _mm512_or_si512(mantissa, _mm512_slli_epi64(power2, 52));
  return _mm512_mask_or_epi64(bits, negative, bits, _mm512_set1_epi64(INT64_MIN));
}

/// The values of real field `k` of a block's rows into `out` (16 doubles): Clinger's from the
/// first pass, Eisel-Lemire on the vectors for the rest, decimalToDouble for the lanes that
/// leaves (daq/trial_decimal.h, as the scalar reader). A row none of them decides (it needs
/// fast_float's slow path, with the text) and every row after it are dropped from `taken`.
[[gnu::target(RAPID_VECTOR_ROWS_TARGET), gnu::always_inline]] inline void convertColumn(
    Block& block, unsigned k, __m128i fraction_digits, __m128i negative_rows, __m128i fast_rows,
    std::uint32_t scanned_rows, double* out, std::uint32_t& taken) {
  const __m256i value_rows = _mm256_setr_epi32(0, 4, 8, 12, 16, 20, 24, 28);
  const __m256i mantissa_rows = _mm256_setr_epi32(0, 8, 16, 24, 32, 40, 48, 56);
  const __m128i field = _mm_set1_epi8(static_cast<char>(1U << k));
  const std::uint32_t slow =
      ~static_cast<std::uint32_t>(_mm_test_epi8_mask(fast_rows, field)) & scanned_rows;
  const std::uint32_t negative = _mm_test_epi8_mask(negative_rows, field);
  std::uint32_t unsure = 0;
  for (unsigned half = 0; half < 2; ++half) {
    __m512d values = gatherColumn(value_rows, &block.value[8 * half][k]);
    const auto slow_lanes = static_cast<__mmask8>(slow >> (8 * half));
    if (slow_lanes != 0) {
      __mmask8 lanes_unsure = 0;
      const __m512i bits = eiselLemireLanes(
          _mm512_abs_epi64(gatherColumn(mantissa_rows, &block.mantissa[8 * half][k])),
          _mm512_cvtepu8_epi64(half == 0 ? fraction_digits : _mm_srli_si128(fraction_digits, 8)),
          static_cast<__mmask8>(negative >> (8 * half)), lanes_unsure);
      values = _mm512_mask_mov_pd(values, slow_lanes, _mm512_castsi512_pd(bits));
      unsure |= static_cast<std::uint32_t>(lanes_unsure & slow_lanes) << (8 * half);
    }
    _mm512_storeu_pd(out + 8 * half, values);
  }
  for (; unsure != 0; unsure &= unsure - 1) [[unlikely]] {
      const auto r = static_cast<unsigned>(std::countr_zero(unsure));
      const bool field_negative = ((negative >> r) & 1U) != 0;
      const auto token = static_cast<std::uint64_t>(block.mantissa[r][k]);
      if (!decimalToDouble(field_negative, field_negative ? 0 - token : token,
                           -static_cast<int>((block.fraction_digits[r] >> (8 * k)) & 0xFF),
                           out[r])) {
        taken &= (std::uint32_t{1} << r) - 1U;
      }
    }
}

}  // namespace

[[gnu::target(RAPID_VECTOR_ROWS_TARGET)]] const char* parseRowsVector(const char* p,
                                                                      const char* end,
                                                                      RowLoop& loop) {
  Trial& trial = loop.trial;
  TrialTokens* const tokens = loop.tokens;
  double previous_time_s = loop.previous_time_s;
  const __m512i iota = loadTable(kIota);
  const __m512i lane_of_byte = loadTable(kLaneOfByte);
  const __m512i digit_offset0 = loadTable(kDigitOffset0);
  const __m512i digit_offset1 = loadTable(kDigitOffset1);
  const __m512i digit_offset2 = loadTable(kDigitOffset2);
  const __m512i places_before0 = loadTable(kPlacesBefore0);
  const __m512i places_before1 = loadTable(kPlacesBefore1);
  const __m512i places_before2 = loadTable(kPlacesBefore2);
  const __m512i fraction_columns03 = loadTable(kFractionColumns03);
  const __m512i fraction_column4 = loadTable(kFractionColumn4);
  // Two passes over blocks of rows: the digits of up to kBlockRows rows, then their values,
  // tokens and columns. A row's work is longer than the CPU's reorder window, so in one pass per
  // row the next row hardly starts before this one retires; the digit pass of a row is a third of
  // it, so there the rows' latencies overlap. The second pass is by columns (eleventh session):
  // each column's 16 values, tokens and row checks at once, where five push_backs, five
  // TrialTokens::set and the checks per row were 200 of the row's 490 instructions.
  const __m512d powers_0_7 = _mm512_load_pd(kPowersOf10.power);
  const __m512d powers_8_15 = _mm512_load_pd(kPowersOf10.power + 8);
  const __m512d powers_16_23 = _mm512_load_pd(kPowersOf10.power + 16);
  const __m512d powers_24_31 = _mm512_load_pd(kPowersOf10.power + 24);
  // Gather indices: row r's entry of a column of mantissa[][] (8 a row), rows 0..7 (rows 8..15
  // from the block's row 8 on).
  const __m256i mantissa_rows = _mm256_setr_epi32(0, 8, 16, 24, 32, 40, 48, 56);
  // Bytes 0..4: the largest fraction digits of each column among the rows taken (the tokens'
  // summaries, folded into them once at the end).
  __m128i max_fraction_digits = _mm_setzero_si128();
  Block block;
  alignas(64) double column[4][kBlockRows];  // the trial's real columns of a block's rows
  bool more = true;
  while (more) {
    unsigned scanned = 0;
    const char* q = p;
    for (; scanned < kBlockRows; ++scanned) {
      if (q == end) break;
      // The row's bytes: one 64-byte load (masked at the end of the file: no read past it).
      const auto left = static_cast<std::uint64_t>(end - q);
      const __m512i bytes =
          left >= 64 ? _mm512_loadu_si512(q) : _mm512_maskz_loadu_epi8(_bzhi_u64(~0ULL, left), q);
      const std::uint64_t newlines = _mm512_cmpeq_epi8_mask(bytes, _mm512_set1_epi8('\n'));
      if (newlines == 0) break;  // a row longer than the load, or the last without its '\n'
      const auto row_end = static_cast<unsigned>(_tzcnt_u64(newlines));
      const std::uint64_t row = _bzhi_u64(~0ULL, row_end);
      // Masks of the row's bytes by kind (bit i = byte i).
      const __m512i values = _mm512_sub_epi8(bytes, _mm512_set1_epi8('0'));
      const std::uint64_t digit = _mm512_mask_cmplt_epu8_mask(row, values, _mm512_set1_epi8(10));
      const std::uint64_t comma = _mm512_mask_cmpeq_epi8_mask(row, bytes, _mm512_set1_epi8(','));
      const std::uint64_t point = _mm512_mask_cmpeq_epi8_mask(row, bytes, _mm512_set1_epi8('.'));
      const std::uint64_t minus = _mm512_mask_cmpeq_epi8_mask(row, bytes, _mm512_set1_epi8('-'));
      const std::uint64_t zero = _mm512_mask_cmpeq_epi8_mask(row, bytes, _mm512_set1_epi8('0'));
      // The form of the file comment, checked on the masks: only these bytes, four commas; a '-'
      // only first in a field and a digit after it (or first); no leading zero; a digit either
      // side of each point; at most one point between two field ends, none in the last field.
      const std::uint64_t field_start = (comma << 1U) | 1U;
      const std::uint64_t integer_start = (field_start & ~minus) | (minus << 1U);
      const std::uint64_t field_end = comma | (std::uint64_t{1} << row_end);  // row_end < 64
      const std::uint64_t events = field_end | point;
      const std::uint64_t points_in_order = _pext_u64(point, events);
      const auto last_comma = static_cast<unsigned>(std::bit_width(comma | 1U)) - 1U;
      const bool form_ok = (digit | comma | point | minus) == row && _mm_popcnt_u64(comma) == 4 &&
                           (minus & ~field_start) == 0 && (integer_start & ~digit) == 0 &&
                           (((integer_start & zero) << 1U) & digit) == 0 &&
                           (((point << 1U) | (point >> 1U)) & ~digit) == 0 &&
                           (points_in_order & (points_in_order >> 1U)) == 0 &&
                           (point >> last_comma) == 0;
      if (!form_ok) break;

      // Each field's count of digits, and where they end in the row's digit string (the digits
      // alone, in order, vpcompressb): in the sequence of the row's digits and field ends, the k-th
      // field end is at (digits before it) + k.
      const __m512i digit_string = _mm512_maskz_compress_epi8(digit, values);
      const std::uint64_t ends_in_sequence = _pext_u64(field_end, digit | field_end);
      const __m512i digits_end =
          _mm512_sub_epi8(_mm512_maskz_compress_epi8(ends_in_sequence, iota), iota);
      const __m512i digit_count = _mm512_sub_epi8(digits_end, _mm512_bslli_epi128(digits_end, 1));
      if (_mm512_mask_cmpgt_epu8_mask(kFieldLanes, digit_count,
                                      _mm512_set1_epi8(static_cast<char>(kMaxFieldDigits))) != 0) {
        break;
      }
      // Digits after the point: a field's end less its point's position less one; a field without
      // a point stands in its last digit for the point (so 0 digits after it).
      const std::uint64_t ends_after_no_point =
          _pdep_u64(~(points_in_order | (points_in_order << 1U)), events);
      const std::uint64_t fraction_start = point | (ends_after_no_point >> 1U);
      const __m512i fraction =
          _mm512_sub_epi8(_mm512_sub_epi8(_mm512_maskz_compress_epi8(field_end, iota),
                                          _mm512_maskz_compress_epi8(fraction_start, iota)),
                          _mm512_set1_epi8(1));

      // The digits gathered into three vectors (the file's layout above: one vpermb each, the
      // bytes before a field's first digit zero), then each lane's eight digits → its number.
      const __m512i end_in_lane = _mm512_permutexvar_epi8(lane_of_byte, digits_end);
      const __m512i count_in_lane = _mm512_permutexvar_epi8(lane_of_byte, digit_count);
      const __m512i low =
          gatherLanes(digit_string, end_in_lane, count_in_lane, digit_offset0, places_before0);
      const __m512i middle =
          gatherLanes(digit_string, end_in_lane, count_in_lane, digit_offset1, places_before1);
      const __m512i high =
          gatherLanes(digit_string, end_in_lane, count_in_lane, digit_offset2, places_before2);
      // At most 18 significant digits (the tokens' bound): the top lane below 100, so that the
      // mantissa high × 10^16 + middle × 10^8 + low < 10^18.
      if (_mm512_mask_cmpgt_epu64_mask(kFieldLanes, high, _mm512_set1_epi64(99)) != 0) break;
      const __m512i mantissas = _mm512_add_epi64(
          _mm512_add_epi64(_mm512_mullo_epi64(high, _mm512_set1_epi64(10000000000000000LL)),
                           _mm512_mul_epu32(middle, _mm512_set1_epi64(100000000))),
          low);
      const auto negative = static_cast<__mmask8>(_pext_u64(minus, field_start));
      // The tokens' signed mantissas (a token of a negative field is its negated digits).
      _mm512_store_si512(
          block.mantissa[scanned],
          _mm512_mask_sub_epi64(mantissas, negative, _mm512_setzero_si512(), mantissas));
      block.fraction_digits[scanned] =
          static_cast<std::uint64_t>(_mm_cvtsi128_si64(_mm512_castsi512_si128(fraction)));
      block.negative[scanned] = negative;
      block.negative_zero[scanned] =
          _mm512_mask_cmpeq_epu64_mask(negative, mantissas, _mm512_setzero_si512());
      // Clinger's fast path for the four real fields at once, as decimalToDouble's first branch
      // (daq/trial_decimal.h): a mantissa up to 2^53 over 10^fraction_digits, an exact power up
      // to 10^22, is one correctly rounded IEEE division per lane; a negative field's sign
      // flipped after it, as there. The other fields are left to the second pass
      // (convertColumn).
      const __m512i fraction_lanes = _mm512_cvtepu8_epi64(_mm512_castsi512_si128(fraction));
      const __mmask8 fast =
          _mm512_mask_cmple_epu64_mask(0x0F, mantissas, _mm512_set1_epi64(std::int64_t{1} << 53)) &
          _mm512_cmple_epu64_mask(fraction_lanes, _mm512_set1_epi64(22));
      const __m512d powers =
          _mm512_mask_blend_pd(_mm512_cmpge_epu64_mask(fraction_lanes, _mm512_set1_epi64(16)),
                               _mm512_permutex2var_pd(powers_0_7, fraction_lanes, powers_8_15),
                               _mm512_permutex2var_pd(powers_16_23, fraction_lanes, powers_24_31));
      const __m512d magnitude = _mm512_maskz_div_pd(fast, _mm512_cvtepu64_pd(mantissas), powers);
      const __m512d value =
          _mm512_mask_xor_pd(magnitude, negative, magnitude, _mm512_set1_pd(-0.0));
      _mm256_store_pd(block.value[scanned], _mm512_castpd512_pd256(value));
      block.fast[scanned] = fast;
      q += row_end + 1;
      block.next[scanned] = q;
    }
    // A block cut short: the end of the file, or a row the kernel leaves (after those scanned).
    more = scanned == kBlockRows;
    if (scanned == 0) break;

    // The fraction digits by column: byte j is field j / 16's of row j % 16 (fields 0..3), and
    // field 4's.
    const __m512i fraction_0_7 = _mm512_load_si512(&block.fraction_digits[0]);
    const __m512i fraction_8_15 = _mm512_load_si512(&block.fraction_digits[8]);
    const __m512i fraction_columns_0_3 =
        _mm512_permutex2var_epi8(fraction_0_7, fraction_columns03, fraction_8_15);
    const __m512i fraction_column_4 =
        _mm512_permutex2var_epi8(fraction_0_7, fraction_column4, fraction_8_15);
    // The trial's columns of the block's rows (rows past `scanned` hold whatever the stack had:
    // they are masked off below and never taken), the values Clinger's path left converted.
    const std::uint32_t scanned_rows = (std::uint32_t{1} << scanned) - 1U;
    std::uint32_t taken = scanned_rows;  // bit r: row r may be taken
    {
      const __m128i negative_rows =
          _mm_load_si128(reinterpret_cast<const __m128i*>(block.negative));
      const __m128i fast_rows = _mm_load_si128(reinterpret_cast<const __m128i*>(block.fast));
      convertColumn(block, 0, _mm512_extracti32x4_epi32(fraction_columns_0_3, 0), negative_rows,
                    fast_rows, scanned_rows, column[0], taken);
      convertColumn(block, 1, _mm512_extracti32x4_epi32(fraction_columns_0_3, 1), negative_rows,
                    fast_rows, scanned_rows, column[1], taken);
      convertColumn(block, 2, _mm512_extracti32x4_epi32(fraction_columns_0_3, 2), negative_rows,
                    fast_rows, scanned_rows, column[2], taken);
      convertColumn(block, 3, _mm512_extracti32x4_epi32(fraction_columns_0_3, 3), negative_rows,
                    fast_rows, scanned_rows, column[3], taken);
    }
    const __m512d time_0_7 = _mm512_load_pd(column[0]), time_8_15 = _mm512_load_pd(column[0] + 8);
    const __m512d duty_0_7 = _mm512_load_pd(column[1]), duty_8_15 = _mm512_load_pd(column[1] + 8);
    // The scalar reader's row checks (daq/trial_file.cpp) on all rows at once: each time above
    // the one before (row 0 of the trial has none before it), |duty| <= 1; the rows taken are
    // those before the first that fails (that one is the scalar reader's, with its message).
    const __m512d before_0_7 = _mm512_castsi512_pd(_mm512_alignr_epi64(
        _mm512_castpd_si512(time_0_7), _mm512_castpd_si512(_mm512_set1_pd(previous_time_s)), 7));
    const __m512d before_8_15 = _mm512_castsi512_pd(
        _mm512_alignr_epi64(_mm512_castpd_si512(time_8_15), _mm512_castpd_si512(time_0_7), 7));
    const std::size_t row_index = trial.time_s.size();
    const std::uint32_t first_row = row_index == 0 ? 1U : 0U;  // no time before it
    const std::uint32_t increasing =
        _mm512_cmp_pd_mask(time_0_7, before_0_7, _CMP_GT_OQ) |
        (static_cast<std::uint32_t>(_mm512_cmp_pd_mask(time_8_15, before_8_15, _CMP_GT_OQ)) << 8U) |
        first_row;
    const __m512d one = _mm512_set1_pd(1.0);
    const std::uint32_t duty_above_one =
        _mm512_cmp_pd_mask(_mm512_abs_pd(duty_0_7), one, _CMP_GT_OQ) |
        (static_cast<std::uint32_t>(_mm512_cmp_pd_mask(_mm512_abs_pd(duty_8_15), one, _CMP_GT_OQ))
         << 8U);
    taken &= increasing & ~duty_above_one;
    const auto rows = static_cast<unsigned>(std::countr_one(taken));
    if (rows < scanned) more = false;  // the scalar reader's slow path, or its error message
    if (rows == 0) break;
    const std::uint32_t taken_rows = (std::uint32_t{1} << rows) - 1U;
    // Time gaps, as the scalar rows' appendCheckedRow (daq/trial_file.cpp): a step above the
    // limit, the same subtraction.
    const __m512d gap_limit = _mm512_set1_pd(loop.gap_limit_s);
    const std::uint32_t gaps =
        (_mm512_cmp_pd_mask(_mm512_sub_pd(time_0_7, before_0_7), gap_limit, _CMP_GT_OQ) |
         (static_cast<std::uint32_t>(
              _mm512_cmp_pd_mask(_mm512_sub_pd(time_8_15, before_8_15), gap_limit, _CMP_GT_OQ))
          << 8U)) &
        ~first_row & taken_rows;
    for (std::uint32_t g = gaps; g != 0; g &= g - 1) [[unlikely]] {
        const auto r = static_cast<unsigned>(std::countr_zero(g));
        const double before_s = r == 0 ? previous_time_s : column[0][r - 1];
        trial.gaps.push_back(
            {row_index + r, loop.first_data_line + row_index + r, column[0][r] - before_s});
      }
    alignas(64) std::int64_t counts[kBlockRows];
    _mm512_store_si512(counts, gatherColumn(mantissa_rows, &block.mantissa[0][4]));
    _mm512_store_si512(counts + 8, gatherColumn(mantissa_rows, &block.mantissa[8][4]));
    trial.time_s.insert(trial.time_s.end(), column[0], column[0] + rows);
    trial.duty.insert(trial.duty.end(), column[1], column[1] + rows);
    trial.supply_v.insert(trial.supply_v.end(), column[2], column[2] + rows);
    trial.current_a.insert(trial.current_a.end(), column[3], column[3] + rows);
    trial.encoder_counts.insert(trial.encoder_counts.end(), counts, counts + rows);
    previous_time_s = column[0][rows - 1];
    p = block.next[rows - 1];

    if (tokens != nullptr) {
      // The tokens' columns, all 16 rows stored (the ones past `rows` are beyond the tokens'
      // size: unset, as resize() allows), then sized to the rows taken. A kernel row's
      // tokens have no exponent and no form but the sign of a zero.
      tokens->reserve(row_index + kBlockRows);
      const __m128i negative_zero =
          _mm_load_si128(reinterpret_cast<const __m128i*>(block.negative_zero));
      storeTokenColumn(tokens->columnArrays(row_index, 0), 0,
                       gatherColumn(mantissa_rows, &block.mantissa[0][0]),
                       gatherColumn(mantissa_rows, &block.mantissa[8][0]),
                       _mm512_extracti32x4_epi32(fraction_columns_0_3, 0), negative_zero);
      storeTokenColumn(tokens->columnArrays(row_index, 1), 1,
                       gatherColumn(mantissa_rows, &block.mantissa[0][1]),
                       gatherColumn(mantissa_rows, &block.mantissa[8][1]),
                       _mm512_extracti32x4_epi32(fraction_columns_0_3, 1), negative_zero);
      storeTokenColumn(tokens->columnArrays(row_index, 2), 2,
                       gatherColumn(mantissa_rows, &block.mantissa[0][2]),
                       gatherColumn(mantissa_rows, &block.mantissa[8][2]),
                       _mm512_extracti32x4_epi32(fraction_columns_0_3, 2), negative_zero);
      storeTokenColumn(tokens->columnArrays(row_index, 3), 3,
                       gatherColumn(mantissa_rows, &block.mantissa[0][3]),
                       gatherColumn(mantissa_rows, &block.mantissa[8][3]),
                       _mm512_extracti32x4_epi32(fraction_columns_0_3, 3), negative_zero);
      storeTokenColumn(tokens->columnArrays(row_index, 4), 4,
                       gatherColumn(mantissa_rows, &block.mantissa[0][4]),
                       gatherColumn(mantissa_rows, &block.mantissa[8][4]),
                       _mm512_castsi512_si128(fraction_column_4), negative_zero);
      tokens->resize(row_index + rows);
      // The summaries' largest fraction digits of each field, over the rows taken.
      __m512i most = _mm512_max_epu8(
          _mm512_maskz_mov_epi64(static_cast<__mmask8>(taken_rows), fraction_0_7),
          _mm512_maskz_mov_epi64(static_cast<__mmask8>(taken_rows >> 8U), fraction_8_15));
      most = _mm512_max_epu8(most, _mm512_shuffle_i64x2(most, most, _MM_SHUFFLE(1, 0, 3, 2)));
      most = _mm512_max_epu8(most, _mm512_shuffle_i64x2(most, most, _MM_SHUFFLE(2, 3, 0, 1)));
      const __m128i most_128 = _mm512_castsi512_si128(most);
      max_fraction_digits = _mm_max_epu8(
          max_fraction_digits, _mm_max_epu8(most_128, _mm_unpackhi_epi64(most_128, most_128)));
    }
  }
  if (tokens != nullptr) {
    alignas(16) std::uint8_t most[16];
    _mm_store_si128(reinterpret_cast<__m128i*>(most), max_fraction_digits);
    for (unsigned k = 0; k < kFields; ++k) tokens->foldSummaries(k, most[k], 0);
  }
  loop.previous_time_s = previous_time_s;
  return p;
}

#undef RAPID_VECTOR_ROWS_TARGET
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#else  // not x86-64: the scalar reader only

bool vectorRowsSupported() {
  return false;
}

const char* parseRowsVector(const char* p, const char* /*end*/, RowLoop& /*loop*/) {
  return p;
}

#endif

}  // namespace rapid::daq::detail
