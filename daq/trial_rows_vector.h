#pragma once
// The trial reader's data rows with the digits of all five fields converted at once in AVX-512
// registers (issue 15, ninth session; internal to daq/trial_file.cpp, which picks it at run time
// and keeps its scalar scan for every row this kernel leaves).
//
// The kernel takes a row only when it is, with its '\n', within one 64-byte load and of the
// commonest form the writer prints: five fields ['-'] ("0" | [1-9][0-9]*) ['.' [0-9]+] (the last
// one without a point), at most 24 digits and 18 significant digits each, no exponent, no '\r',
// no byte outside that, its time above the previous row's and |duty| <= 1. It stops at the first
// row that is not (or that needs fast_float's slow path): the caller reads that row its own way,
// which also decides whether and how it is malformed, so every error message stays the scalar
// reader's.

#include <cstddef>
#include <cstdint>

#include "daq/trial.h"
#include "daq/trial_tokens.h"

namespace rapid::daq::detail {

/// What the row kernel shares with the reader's row loop.
struct RowLoop {
  Trial& trial;
  TrialTokens* tokens;           ///< nullptr: no tokens wanted
  double gap_limit_s;            ///< a time step above it is a TimeGap
  std::size_t first_data_line;   ///< the line of row 0
  double previous_time_s = 0.0;  ///< the last row's time (in and out; unused before row 0)
};

/// Whether this CPU runs parseRowsVector: x86-64 with AVX-512 F, BW, CD, DQ, VL, VBMI and VBMI2,
/// and BMI1/BMI2/POPCNT. False on every other architecture.
bool vectorRowsSupported();

/// Parses the rows from `p` (a row start, p <= end) into loop.trial (and loop.tokens, which must
/// then be `valid` so far) while the kernel takes them (file comment): the same values, tokens,
/// gaps and row checks as the scalar loop. Returns the start of the first row it did not take
/// (`end` after the last row). Precondition: vectorRowsSupported(); the file's rows so far end
/// in "\n" or there are none.
const char* parseRowsVector(const char* p, const char* end, RowLoop& loop);

}  // namespace rapid::daq::detail
