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
// permutation (vpermb), DQ for the 64-bit multiply, BMI2 for pext/pdep.
#define RAPID_VECTOR_ROWS_TARGET \
  "avx512f,avx512bw,avx512dq,avx512vl,avx512vbmi,avx512vbmi2,bmi,bmi2,popcnt"

bool vectorRowsSupported() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
         __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl") &&
         __builtin_cpu_supports("avx512vbmi") && __builtin_cpu_supports("avx512vbmi2") &&
         __builtin_cpu_supports("bmi") && __builtin_cpu_supports("bmi2") &&
         __builtin_cpu_supports("popcnt");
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
  // Two passes over blocks of rows: the digits of up to kBlockRows rows, then their values,
  // tokens and columns. A row's work is longer than the CPU's reorder window, so in one pass per
  // row the next row hardly starts before this one retires; the digit pass of a row is a third of
  // it, so there the rows' latencies overlap.
  constexpr unsigned kBlockRows = 16;
  struct alignas(64) ScannedRow {
    std::uint64_t mantissa[8];
    std::uint8_t fraction_digits[16];
    double value[4];    // the real fields' values where Clinger's fast path decides them
    unsigned fast;      // bit k: value[k] is field k's
    unsigned negative;  // bit k: field k is written with '-'
    unsigned bytes;     // with its '\n'
  };
  const __m512d powers_0_7 = _mm512_load_pd(kPowersOf10.power);
  const __m512d powers_8_15 = _mm512_load_pd(kPowersOf10.power + 8);
  const __m512d powers_16_23 = _mm512_load_pd(kPowersOf10.power + 16);
  const __m512d powers_24_31 = _mm512_load_pd(kPowersOf10.power + 24);
  ScannedRow block[kBlockRows];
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
      ScannedRow& scan = block[scanned];
      _mm512_store_si512(scan.mantissa, mantissas);
      _mm_store_si128(reinterpret_cast<__m128i*>(scan.fraction_digits),
                      _mm512_castsi512_si128(fraction));
      scan.negative = static_cast<unsigned>(_pext_u64(minus, field_start));
      // Clinger's fast path for the four real fields at once, as decimalToDouble's first branch
      // (daq/trial_decimal.h): a mantissa up to 2^53 over 10^fraction_digits, an exact power up
      // to 10^22, is one correctly rounded IEEE division per lane; a negative field's sign
      // flipped after it, as there. The other fields are left to decimalToDouble.
      const __m512i fraction_lanes = _mm512_cvtepu8_epi64(_mm512_castsi512_si128(fraction));
      const __mmask8 fast =
          _mm512_mask_cmple_epu64_mask(0x0F, mantissas, _mm512_set1_epi64(std::int64_t{1} << 53)) &
          _mm512_cmple_epu64_mask(fraction_lanes, _mm512_set1_epi64(22));
      const __m512d powers =
          _mm512_mask_blend_pd(_mm512_cmpge_epu64_mask(fraction_lanes, _mm512_set1_epi64(16)),
                               _mm512_permutex2var_pd(powers_0_7, fraction_lanes, powers_8_15),
                               _mm512_permutex2var_pd(powers_16_23, fraction_lanes, powers_24_31));
      const __m512d magnitude = _mm512_maskz_div_pd(fast, _mm512_cvtepu64_pd(mantissas), powers);
      const __m512d value = _mm512_mask_xor_pd(magnitude, static_cast<__mmask8>(scan.negative),
                                               magnitude, _mm512_set1_pd(-0.0));
      _mm256_storeu_pd(scan.value, _mm512_castpd512_pd256(value));
      scan.fast = fast;
      scan.bytes = row_end + 1;
      q += row_end + 1;
    }
    // A block cut short: the end of the file, or a row the kernel leaves (after those scanned).
    more = scanned == kBlockRows;

    for (unsigned r = 0; r < scanned; ++r) {
      const ScannedRow& scan = block[r];
      const std::uint64_t* const mantissa = scan.mantissa;
      const std::uint8_t* const fraction_digits = scan.fraction_digits;
      const unsigned negative = scan.negative;
      // The values, as the scalar reader converts them (daq/trial_decimal.h), and its row checks.
      std::array<double, 4> v{scan.value[0], scan.value[1], scan.value[2], scan.value[3]};
      bool converted = true;
      for (unsigned slow = ~scan.fast & 0x0FU; slow != 0; slow &= slow - 1) {
        const auto k = static_cast<unsigned>(std::countr_zero(slow));
        converted &= decimalToDouble(((negative >> k) & 1U) != 0, mantissa[k],
                                     -static_cast<int>(fraction_digits[k]), v[k]);
      }
      const std::size_t row_index = trial.time_s.size();
      if (!converted || (row_index > 0 && !(v[0] > previous_time_s)) || std::abs(v[1]) > 1.0) {
        more = false;  // the scalar reader's slow path, or its error message
        break;
      }
      if (tokens != nullptr) {
        tokens->resize(row_index + 1);
        for (unsigned k = 0; k < kFields; ++k) {
          const bool field_negative = ((negative >> k) & 1U) != 0;
          const auto magnitude = static_cast<std::int64_t>(mantissa[k]);
          FieldToken token;
          token.mantissa = field_negative ? -magnitude : magnitude;
          token.fraction_digits = fraction_digits[k];
          token.form = field_negative && magnitude == 0 ? FieldToken::kFormNegativeZero : 0;
          tokens->set(row_index, k, token);
        }
      }
      const auto counts = static_cast<std::int64_t>(mantissa[4]);
      appendCheckedRow(trial, row_index, loop.gap_limit_s, loop.first_data_line, previous_time_s, v,
                       (negative & 0x10U) != 0 ? -counts : counts);
      previous_time_s = v[0];
      p += scan.bytes;
    }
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
