#pragma once
// The token encoder's inner loops on eight rows at once in AVX-512 registers (issue 15, twelfth
// session; internal to daq/trial_tokens.cpp, which picks them at run time and keeps its scalar
// loops for the first rows of each column, the last rows that do not fill a block of eight, and
// every machine without these extensions). Each function computes exactly what the scalar loop
// it replaces computes for the same rows, so the layout's bytes do not depend on the kernel
// (tests/daq/trial_tokens_test.cpp runs both on the same tokens).

#include <array>
#include <cstddef>
#include <cstdint>

namespace rapid::daq::detail {

/// Whether this CPU runs the functions below: the extensions of the vector row kernel
/// (vectorRowsSupported: AVX-512 F, BW, CD, DQ, VL, VBMI, VBMI2, BMI1/2, POPCNT). False on every
/// other architecture.
bool vectorTokensSupported();

/// scaleColumn's rows [0, rows) (rows a multiple of 8): each mantissa × 10^(scale − decimals)
/// into `scaled`, each field's extra byte (its printed mantissa's trailing zeros, at most its
/// decimals, shifted left by one, or'ed with the sign of a zero) into `extra`, and the or of the
/// extra bytes into `extras`. False as soon as a block holds a mantissa whose scaled value would
/// not fit an int64 (the column is then stored raw). Precondition: every decimals <= scale <= 18.
bool scaleRowsVector(const std::int64_t* mantissa, const std::uint8_t* fraction,
                     const std::uint8_t* form, std::size_t rows, int scale, std::int64_t* scaled,
                     std::uint8_t* extra, unsigned& extras);

/// putColumn's rows [from, to) (to − from a multiple of 8, from >= order): each row's residual of
/// the prediction of `order` (brought to the row's decimals unless `uniform`), zigzagged, its
/// `low` low bytes appended at `tail` (advanced) and the varint of the rest at `p`; returns the
/// end of the varints.
char* putResidualsVector(char* p, char*& tail, const std::int64_t* value, const int* power,
                         std::size_t from, std::size_t to, unsigned order, bool uniform,
                         unsigned low);

/// chooseOrderAndLowBytes' sampled rows r = first, first + stride, ... in blocks of eight while
/// a whole block is below `rows` (first >= 2): the bit widths of each sampled row's residuals of
/// orders 0, 1 and 2 counted into `width0`..`width2`. Returns the first row not sampled.
std::size_t sampleWidthsVector(const std::int64_t* value, const int* power, std::size_t rows,
                               std::size_t stride, std::size_t first, bool uniform,
                               std::array<std::size_t, 65>& width0,
                               std::array<std::size_t, 65>& width1,
                               std::array<std::size_t, 65>& width2);

}  // namespace rapid::daq::detail
