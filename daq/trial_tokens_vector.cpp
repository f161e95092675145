#include "daq/trial_tokens_vector.h"

#include <bit>
#include <cstdint>
#include <cstring>
#include <limits>

#include "daq/trial_rows_vector.h"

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

// Compiled for these extensions only, and only called when the CPU has them: VBMI2 for the byte
// compressions (vpcompressb), VBMI for the varints' 7-bit groups (vpmultishiftqb), DQ for the
// 64-bit multiply and the conversions to and from double, CD for the leading zeros (vplzcntq).
#define RAPID_VECTOR_TOKENS_TARGET \
  "avx512f,avx512bw,avx512cd,avx512dq,avx512vl,avx512vbmi,avx512vbmi2,bmi,bmi2,popcnt"
#define RAPID_VECTOR_TOKENS_INLINE [[gnu::target(RAPID_VECTOR_TOKENS_TARGET), gnu::always_inline]]

bool vectorTokensSupported() {
  return vectorRowsSupported();
}

namespace {

constexpr int kVectorMaxScale = 18;
constexpr std::size_t kLaneTable = 24;  // three vectors of eight; entries 19-23 unused

// The tables the lanes look up, by a power of ten's exponent 0..18 (trial_tokens.cpp's kPow10
// and kScaleLimit, and the reciprocals the division's estimate multiplies by). Held in three
// registers and read with permutes: a gather of eight lanes costs about 20 cycles before the
// compare that needs it (perf annotate of the first version: a fifth of scaleRowsVector).
alignas(64) constexpr std::array<std::int64_t, kLaneTable> kLanePow10 = [] {
  std::array<std::int64_t, kLaneTable> p{};
  p[0] = 1;
  for (std::size_t i = 1; i <= kVectorMaxScale; ++i) p[i] = p[i - 1] * 10;
  return p;
}();
alignas(64) constexpr std::array<std::int64_t, kLaneTable> kLaneScaleLimit = [] {
  std::array<std::int64_t, kLaneTable> l{};
  for (std::size_t d = 0; d <= kVectorMaxScale; ++d)
    l[d] = std::numeric_limits<std::int64_t>::max() / kLanePow10[d];
  return l;
}();
alignas(64) constexpr std::array<double, kLaneTable> kLaneInversePow10 = [] {
  std::array<double, kLaneTable> l{};
  for (std::size_t d = 0; d <= kVectorMaxScale; ++d)
    l[d] = 1.0 / static_cast<double>(kLanePow10[d]);
  return l;
}();

/// The 64-bit mask of the low `low` bytes of each of the eight lanes.
constexpr std::array<std::uint64_t, 8> kLowBytesOfLanes = [] {
  std::array<std::uint64_t, 8> m{};
  for (unsigned low = 0; low < m.size(); ++low) {
    const std::uint64_t lane = (std::uint64_t{1} << low) - 1;
    for (unsigned k = 0; k < 8; ++k) m[low] |= lane << (8 * k);
  }
  return m;
}();

/// A varint, as trial_tokens.cpp's putVarint writes it (the blocks the lanes cannot take).
char* putVarintScalar(char* p, std::uint64_t v) {
  while (v >= 0x80U) {
    *p++ = static_cast<char>((v & 0x7FU) | 0x80U);
    v >>= 7U;
  }
  *p++ = static_cast<char>(v);
  return p;
}

/// table[index] for each lane, index 0..23.
RAPID_VECTOR_TOKENS_INLINE inline __m512i lookupLanes(
    const std::array<std::int64_t, kLaneTable>& table, __m512i index) {
  const __m512i low = _mm512_permutex2var_epi64(_mm512_load_si512(table.data()), index,
                                                _mm512_load_si512(table.data() + 8));
  const __m512i high = _mm512_permutexvar_epi64(index, _mm512_load_si512(table.data() + 16));
  return _mm512_mask_mov_epi64(low, _mm512_cmpge_epu64_mask(index, _mm512_set1_epi64(16)), high);
}
RAPID_VECTOR_TOKENS_INLINE inline __m512d lookupLanes(const std::array<double, kLaneTable>& table,
                                                      __m512i index) {
  const __m512d low =
      _mm512_permutex2var_pd(_mm512_load_pd(table.data()), index, _mm512_load_pd(table.data() + 8));
  const __m512d high = _mm512_permutexvar_pd(index, _mm512_load_pd(table.data() + 16));
  return _mm512_mask_mov_pd(low, _mm512_cmpge_epu64_mask(index, _mm512_set1_epi64(16)), high);
}

RAPID_VECTOR_TOKENS_INLINE inline __m512i zigzagLanes(__m512i v) {
  return _mm512_xor_si512(_mm512_slli_epi64(v, 1), _mm512_srai_epi64(v, 63));
}

/// trial_tokens.cpp's aligned(m, from, to) on eight lanes: m × 10^(from − to) where that fits
/// an int64 (0 where not), m / 10^(to − from) truncated toward zero (0 past 10^18), m itself
/// where from == to.
RAPID_VECTOR_TOKENS_INLINE inline __m512i alignedLanes(__m512i m, __m512i from, __m512i to) {
  const __m512i zero = _mm512_setzero_si512();
  const __m512i d = _mm512_sub_epi64(from, to);
  const __mmask8 up = _mm512_cmpgt_epi64_mask(d, zero);
  const __mmask8 down = _mm512_cmplt_epi64_mask(d, zero);
  if ((up | down) == 0) return m;
  const __m512i max_scale = _mm512_set1_epi64(kVectorMaxScale);
  __m512i result = m;
  if (up != 0) {
    const __mmask8 in_range = _mm512_mask_cmple_epi64_mask(up, d, max_scale);
    const __m512i index = _mm512_min_epu64(d, max_scale);  // lanes past 18 are not in range
    const __m512i power = lookupLanes(kLanePow10, index);
    const __m512i limit = lookupLanes(kLaneScaleLimit, index);
    const __mmask8 fits = _mm512_mask_cmple_epi64_mask(in_range, _mm512_abs_epi64(m), limit);
    result = _mm512_mask_mov_epi64(result, up, _mm512_maskz_mullo_epi64(fits, m, power));
  }
  if (down != 0) {
    // |m| / 10^e exactly from a double estimate: |m| < 10^18, so the estimate's relative error
    // (three roundings, about 3·2^-53) is at most about 33 units of the quotient for e = 1 and
    // below one for e >= 3; one more estimate from the remainder (|remainder| < 34 · 10^e, its
    // quotient off by at most one) and a last ±1 from the sign and size of the final remainder
    // make it the integer quotient.
    const __m512i e = _mm512_sub_epi64(zero, d);
    const __mmask8 in_range = _mm512_mask_cmple_epi64_mask(down, e, max_scale);
    // Lanes not down read 10^0 (a quotient that is then not used); lanes past 18 read 10^18.
    const __m512i index = _mm512_maskz_mov_epi64(down, _mm512_min_epu64(e, max_scale));
    const __m512i power = lookupLanes(kLanePow10, index);
    const __m512d inverse = lookupLanes(kLaneInversePow10, index);
    const __m512i a = _mm512_abs_epi64(m);
    __m512i q = _mm512_cvttpd_epu64(_mm512_mul_pd(_mm512_cvtepu64_pd(a), inverse));
    __m512i remainder = _mm512_sub_epi64(a, _mm512_mullo_epi64(q, power));
    q = _mm512_add_epi64(
        q, _mm512_cvt_roundpd_epi64(_mm512_mul_pd(_mm512_cvtepi64_pd(remainder), inverse),
                                    _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC));
    remainder = _mm512_sub_epi64(a, _mm512_mullo_epi64(q, power));
    const __m512i one = _mm512_set1_epi64(1);
    q = _mm512_mask_sub_epi64(q, _mm512_cmplt_epi64_mask(remainder, zero), q, one);
    q = _mm512_mask_add_epi64(q, _mm512_cmpge_epi64_mask(remainder, power), q, one);
    q = _mm512_mask_sub_epi64(q, _mm512_cmplt_epi64_mask(m, zero), zero, q);
    result = _mm512_mask_mov_epi64(result, down, _mm512_maskz_mov_epi64(in_range, q));
  }
  return result;
}

/// The zigzagged residuals of the prediction of `Order` (trial_tokens.cpp's residualAt for rows
/// >= Order) from each lane's value, the two before it and their powers.
template <unsigned Order, bool Uniform>
RAPID_VECTOR_TOKENS_INLINE inline __m512i residualLanes(__m512i value, __m512i previous,
                                                        __m512i before, __m512i power,
                                                        __m512i power_previous,
                                                        __m512i power_before) {
  if constexpr (Order == 0) {
    return zigzagLanes(value);
  } else {
    if constexpr (!Uniform) previous = alignedLanes(previous, power_previous, power);
    if constexpr (Order == 1) {
      return zigzagLanes(_mm512_sub_epi64(value, previous));
    } else {
      if constexpr (!Uniform) before = alignedLanes(before, power_before, power);
      const __m512i predicted = _mm512_sub_epi64(_mm512_add_epi64(previous, previous), before);
      return zigzagLanes(_mm512_sub_epi64(value, predicted));
    }
  }
}

RAPID_VECTOR_TOKENS_INLINE inline __m512i powerLanes(const int* power) {
  return _mm512_cvtepi32_epi64(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(power)));
}

/// Eight residuals: their `low` low bytes appended at `tail`, the varints of the rest at `p`.
RAPID_VECTOR_TOKENS_INLINE inline char* putLanes(char* p, char*& tail, __m512i u, unsigned low) {
  if (low != 0) {
    const __m512i packed = _mm512_maskz_compress_epi8(_cvtu64_mask64(kLowBytesOfLanes[low]), u);
    _mm512_mask_storeu_epi8(tail, _cvtu64_mask64(_bzhi_u64(~std::uint64_t{0}, 8 * low)), packed);
    tail += 8 * low;
    u = _mm512_srl_epi64(u, _mm_cvtsi32_si128(static_cast<int>(8 * low)));
  }
  // The commonest case: every varint is one byte.
  if (_mm512_cmpge_epu64_mask(u, _mm512_set1_epi64(0x80)) == 0) {
    _mm_storeu_si64(p, _mm512_cvtepi64_epi8(u));
    return p + 8;
  }
  const __m512i width = _mm512_sub_epi64(_mm512_set1_epi64(64), _mm512_lzcnt_epi64(u));
  if (_mm512_cmpgt_epi64_mask(width, _mm512_set1_epi64(56)) != 0) {
    alignas(64) std::uint64_t lanes[8];
    _mm512_store_si512(lanes, u);
    for (const std::uint64_t v : lanes) p = putVarintScalar(p, v);
    return p;
  }
  // Up to eight 7-bit groups a lane: group k of each lane to its byte k, the continuation bit on
  // every byte but a varint's last, then the varints' bytes packed together. A varint's length is
  // max(1, ceil(width / 7)) = max(1, ((width + 6) · 37) >> 8) for width <= 56.
  const __m512i length = _mm512_max_epu64(
      _mm512_set1_epi64(1),
      _mm512_srli_epi64(
          _mm512_mullo_epi32(_mm512_add_epi64(width, _mm512_set1_epi64(6)), _mm512_set1_epi64(37)),
          8));
  const __m512i groups =
      _mm512_and_si512(_mm512_multishift_epi64_epi8(_mm512_set1_epi64(0x312A231C150E0700), u),
                       _mm512_set1_epi8(0x7F));
  const __m512i one = _mm512_set1_epi64(1);
  const __m512i keep_lanes = _mm512_sub_epi64(_mm512_sllv_epi64(one, length), one);
  const __m512i more_lanes =
      _mm512_sub_epi64(_mm512_sllv_epi64(one, _mm512_sub_epi64(length, one)), one);
  const auto keep = static_cast<std::uint64_t>(_mm_cvtsi128_si64(_mm512_cvtepi64_epi8(keep_lanes)));
  const auto more = static_cast<std::uint64_t>(_mm_cvtsi128_si64(_mm512_cvtepi64_epi8(more_lanes)));
  const __m512i marked =
      _mm512_mask_mov_epi8(groups, _cvtu64_mask64(more),
                           _mm512_or_si512(groups, _mm512_set1_epi8(static_cast<char>(0x80))));
  const __m512i packed = _mm512_maskz_compress_epi8(_cvtu64_mask64(keep), marked);
  const auto n = static_cast<unsigned>(std::popcount(keep));
  _mm512_mask_storeu_epi8(p, _cvtu64_mask64(_bzhi_u64(~std::uint64_t{0}, n)), packed);
  return p + n;
}

template <unsigned Order, bool Uniform>
[[gnu::target(RAPID_VECTOR_TOKENS_TARGET)]] char* putResidualsLanes(char* p, char*& tail,
                                                                    const std::int64_t* value,
                                                                    const int* power,
                                                                    std::size_t from,
                                                                    std::size_t to, unsigned low) {
  const __m512i none = _mm512_setzero_si512();
  for (std::size_t r = from; r < to; r += 8) {
    const __m512i v = _mm512_loadu_si512(value + r);
    __m512i previous = none, before = none, pw = none, pw_previous = none, pw_before = none;
    if constexpr (Order >= 1) previous = _mm512_loadu_si512(value + r - 1);
    if constexpr (Order >= 2) before = _mm512_loadu_si512(value + r - 2);
    if constexpr (Order >= 1 && !Uniform) {
      pw = powerLanes(power + r);
      pw_previous = powerLanes(power + r - 1);
      if constexpr (Order >= 2) pw_before = powerLanes(power + r - 2);
    }
    const __m512i u =
        residualLanes<Order, Uniform>(v, previous, before, pw, pw_previous, pw_before);
    p = putLanes(p, tail, u, low);
  }
  return p;
}

template <bool Uniform>
[[gnu::target(RAPID_VECTOR_TOKENS_TARGET)]] std::size_t sampleWidthsLanes(
    const std::int64_t* value, const int* power, std::size_t rows, std::size_t stride,
    std::size_t first, std::array<std::size_t, 65>& width0, std::array<std::size_t, 65>& width1,
    std::array<std::size_t, 65>& width2) {
  const __m512i steps = _mm512_mullo_epi64(_mm512_set_epi64(7, 6, 5, 4, 3, 2, 1, 0),
                                           _mm512_set1_epi64(static_cast<long long>(stride)));
  const __m512i one = _mm512_set1_epi64(1), two = _mm512_set1_epi64(2);
  const __m512i sixty_four = _mm512_set1_epi64(64);
  std::size_t r = first;
  for (; r + 7 * stride < rows; r += 8 * stride) {
    const __m512i at = _mm512_add_epi64(_mm512_set1_epi64(static_cast<long long>(r)), steps);
    const __m512i v = _mm512_i64gather_epi64(at, value, 8);
    const __m512i previous = _mm512_i64gather_epi64(_mm512_sub_epi64(at, one), value, 8);
    const __m512i before = _mm512_i64gather_epi64(_mm512_sub_epi64(at, two), value, 8);
    __m512i pw = previous, pw_previous = previous, pw_before = previous;  // unused if Uniform
    if constexpr (!Uniform) {
      pw = _mm512_cvtepi32_epi64(_mm512_i64gather_epi32(at, power, 4));
      pw_previous =
          _mm512_cvtepi32_epi64(_mm512_i64gather_epi32(_mm512_sub_epi64(at, one), power, 4));
      pw_before =
          _mm512_cvtepi32_epi64(_mm512_i64gather_epi32(_mm512_sub_epi64(at, two), power, 4));
    }
    // The values before brought to the row's decimals once, for both orders.
    const __m512i aligned_previous = Uniform ? previous : alignedLanes(previous, pw_previous, pw);
    const __m512i aligned_before = Uniform ? before : alignedLanes(before, pw_before, pw);
    const __m512i u0 = zigzagLanes(v);
    const __m512i u1 = residualLanes<1, true>(v, aligned_previous, aligned_before, pw, pw, pw);
    const __m512i u2 = residualLanes<2, true>(v, aligned_previous, aligned_before, pw, pw, pw);
    alignas(16) std::uint8_t w[3][16];
    _mm_store_si128(reinterpret_cast<__m128i*>(w[0]),
                    _mm512_cvtepi64_epi8(_mm512_sub_epi64(sixty_four, _mm512_lzcnt_epi64(u0))));
    _mm_store_si128(reinterpret_cast<__m128i*>(w[1]),
                    _mm512_cvtepi64_epi8(_mm512_sub_epi64(sixty_four, _mm512_lzcnt_epi64(u1))));
    _mm_store_si128(reinterpret_cast<__m128i*>(w[2]),
                    _mm512_cvtepi64_epi8(_mm512_sub_epi64(sixty_four, _mm512_lzcnt_epi64(u2))));
    for (unsigned k = 0; k < 8; ++k) {
      ++width0[w[0][k]];
      ++width1[w[1][k]];
      ++width2[w[2][k]];
    }
  }
  return r;
}

}  // namespace

[[gnu::target(RAPID_VECTOR_TOKENS_TARGET)]] bool scaleRowsVector(
    const std::int64_t* mantissa, const std::uint8_t* fraction, const std::uint8_t* form,
    std::size_t rows, int scale, std::int64_t* scaled, std::uint8_t* extra, unsigned& extras) {
  const __m512i scale_lanes = _mm512_set1_epi64(scale);
  const __m512i zero = _mm512_setzero_si512();
  // n divisible by 5 <=> n · 5^-1 (mod 2^64) <= (2^64 − 1) / 5, for n >= 0.
  const __m512i inverse5 = _mm512_set1_epi64(static_cast<long long>(0xCCCCCCCCCCCCCCCDULL));
  const __m512i fifth = _mm512_set1_epi64(0x3333333333333333LL);
  const __m512i one = _mm512_set1_epi64(1);
  __m512i any = zero;
  for (std::size_t r = 0; r < rows; r += 8) {
    const __m512i m = _mm512_loadu_si512(mantissa + r);
    const __m512i digits = _mm512_cvtepu8_epi64(_mm_loadu_si64(fraction + r));
    const __m512i shift = _mm512_sub_epi64(scale_lanes, digits);
    const __m512i limit = lookupLanes(kLaneScaleLimit, shift);
    const __m512i a = _mm512_abs_epi64(m);
    if (_mm512_cmpgt_epi64_mask(a, limit) != 0) return false;
    const __m512i power = lookupLanes(kLanePow10, shift);
    _mm512_storeu_si512(scaled + r, _mm512_mullo_epi64(m, power));
    // The printed mantissa's trailing zeros (at most its decimals): none where it is not a
    // multiple of 10 (nearly every field of a shortest-form writer), all its decimals where it is
    // 0, else counted on the lanes that still divide, each step an exact division by 10
    // ((n / 2) · 5^-1 mod 2^64 for n a multiple of 10).
    const __mmask8 is_zero = _mm512_cmpeq_epi64_mask(a, zero);
    const __mmask8 even = _mm512_testn_epi64_mask(a, one);
    const __mmask8 tens =
        _mm512_mask_cmple_epu64_mask(even, _mm512_mullo_epi64(a, inverse5), fifth);
    __m512i zeros = _mm512_maskz_mov_epi64(is_zero, digits);
    __mmask8 counting = _mm512_mask_cmpgt_epi64_mask(tens & ~is_zero, digits, zero);
    __m512i n = a;
    while (counting != 0) {
      zeros = _mm512_mask_add_epi64(zeros, counting, zeros, one);
      n = _mm512_mask_mullo_epi64(n, counting, _mm512_srli_epi64(n, 1), inverse5);
      const __mmask8 still_even = _mm512_mask_testn_epi64_mask(counting, n, one);
      counting = _mm512_mask_cmple_epu64_mask(still_even, _mm512_mullo_epi64(n, inverse5), fifth) &
                 _mm512_cmplt_epi64_mask(zeros, digits);
    }
    const __m512i sign =
        _mm512_and_si512(_mm512_cvtepu8_epi64(_mm_loadu_si64(form + r)), _mm512_set1_epi64(1));
    const __m512i e = _mm512_or_si512(_mm512_slli_epi64(zeros, 1), sign);
    _mm_storeu_si64(extra + r, _mm512_cvtepi64_epi8(e));
    any = _mm512_or_si512(any, e);
  }
  extras |= static_cast<unsigned>(_mm512_reduce_or_epi64(any));
  return true;
}

char* putResidualsVector(char* p, char*& tail, const std::int64_t* value, const int* power,
                         std::size_t from, std::size_t to, unsigned order, bool uniform,
                         unsigned low) {
  if (order == 0) return putResidualsLanes<0, true>(p, tail, value, power, from, to, low);
  if (order == 1) {
    return uniform ? putResidualsLanes<1, true>(p, tail, value, power, from, to, low)
                   : putResidualsLanes<1, false>(p, tail, value, power, from, to, low);
  }
  return uniform ? putResidualsLanes<2, true>(p, tail, value, power, from, to, low)
                 : putResidualsLanes<2, false>(p, tail, value, power, from, to, low);
}

std::size_t sampleWidthsVector(const std::int64_t* value, const int* power, std::size_t rows,
                               std::size_t stride, std::size_t first, bool uniform,
                               std::array<std::size_t, 65>& width0,
                               std::array<std::size_t, 65>& width1,
                               std::array<std::size_t, 65>& width2) {
  return uniform
             ? sampleWidthsLanes<true>(value, power, rows, stride, first, width0, width1, width2)
             : sampleWidthsLanes<false>(value, power, rows, stride, first, width0, width1, width2);
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#else  // not x86-64: never called (vectorTokensSupported() is false)

bool vectorTokensSupported() {
  return false;
}
bool scaleRowsVector(const std::int64_t*, const std::uint8_t*, const std::uint8_t*, std::size_t,
                     int, std::int64_t*, std::uint8_t*, unsigned&) {
  return false;
}
char* putResidualsVector(char* p, char*&, const std::int64_t*, const int*, std::size_t, std::size_t,
                         unsigned, bool, unsigned) {
  return p;
}
std::size_t sampleWidthsVector(const std::int64_t*, const int*, std::size_t, std::size_t,
                               std::size_t first, bool, std::array<std::size_t, 65>&,
                               std::array<std::size_t, 65>&, std::array<std::size_t, 65>&) {
  return first;
}

#endif

}  // namespace rapid::daq::detail
