#pragma once
// Validation of numbers: one message form for every option struct, parameter and file field,
// "field: expected constraint, got value", the value in shortest round-trip form (1e-09, not
// 0.000000). NaN and infinities fail every check.
//
//   base::require("SweepOptions.duration_s", duration_s, base::Range::positive());
//   base::require("FitOptions.row_stride", row_stride, base::Range::closed(1, 8).integer());
//   base::requireThat(peak <= rate / 10, "SweepOptions.freq_peak_hz", peak,
//                     "<= sample_rate_hz / 10");

#include <concepts>
#include <limits>
#include <string>
#include <string_view>

#include "base/error.h"
#include "base/format.h"

namespace rapid::base {

/// The finite numbers a value may take: an interval (each end open or closed, possibly
/// unbounded), optionally whole numbers only.
class Range {
 public:
  /// Any finite number.
  static Range finite() { return {}; }
  /// > 0.
  static Range positive() { return above(0.0); }
  /// >= 0.
  static Range nonNegative() { return atLeast(0.0); }
  static Range above(double lo) { return {lo, kInf, true, true}; }
  static Range atLeast(double lo) { return {lo, kInf, false, true}; }
  static Range below(double hi) { return {-kInf, hi, true, true}; }
  static Range atMost(double hi) { return {-kInf, hi, true, false}; }
  /// [lo, hi].
  static Range closed(double lo, double hi) { return {lo, hi, false, false}; }
  /// (lo, hi].
  static Range leftOpen(double lo, double hi) { return {lo, hi, true, false}; }
  /// [lo, hi).
  static Range rightOpen(double lo, double hi) { return {lo, hi, false, true}; }

  /// The same range, whole numbers only.
  [[nodiscard]] Range integer() const;
  [[nodiscard]] bool contains(double v) const;
  /// As messages say it: "a finite number > 0", "a number in (0, 1]", "an integer in [1, 8]".
  [[nodiscard]] std::string describe() const;

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  Range() = default;
  Range(double lo, double hi, bool lo_open, bool hi_open)
      : lo_(lo), hi_(hi), lo_open_(lo_open), hi_open_(hi_open) {}
  double lo_ = -kInf;
  double hi_ = kInf;
  bool lo_open_ = true;
  bool hi_open_ = true;
  bool integer_ = false;
};

/// `value` if `range` contains it. @throws InvalidValue "field: expected <range>, got value".
double require(std::string_view field, double value, const Range& range);

/// The same for an integer field (the value printed exactly).
template <std::integral T>
T require(std::string_view field, T value, const Range& range) {
  if (!range.contains(static_cast<double>(value))) {
    throw InvalidValue(std::string(field), range.describe(), std::to_string(value));
  }
  return value;
}

/// For a constraint no Range says (one field against another): @throws InvalidValue
/// "field: expected constraint, got value" unless `ok`.
void requireThat(bool ok, std::string_view field, double value, std::string_view constraint);

/// `require` for the fields of one options or parameters struct: errors name each field
/// "<owner>.<field>" (e.g. "MipParameters.m_w: expected > 0, got -1").
class FieldsOf {
 public:
  explicit constexpr FieldsOf(std::string_view owner) : owner_(owner) {}
  double require(std::string_view field, double value, const Range& range) const;
  double positive(double value, std::string_view field) const {
    return require(field, value, Range::positive());
  }
  double nonNegative(double value, std::string_view field) const {
    return require(field, value, Range::nonNegative());
  }

 private:
  std::string_view owner_;
};

}  // namespace rapid::base
