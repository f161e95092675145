#include "base/check.h"

#include <cmath>

namespace rapid::base {

Range Range::integer() const {
  Range r = *this;
  r.integer_ = true;
  return r;
}

bool Range::contains(double v) const {
  if (!std::isfinite(v)) return false;
  if (integer_ && std::trunc(v) != v) return false;
  const bool above_lo = lo_open_ ? v > lo_ : v >= lo_;
  const bool below_hi = hi_open_ ? v < hi_ : v <= hi_;
  return above_lo && below_hi;
}

std::string Range::describe() const {
  const bool has_lo = std::isfinite(lo_);
  const bool has_hi = std::isfinite(hi_);
  std::string s = integer_ ? "an integer" : (has_lo && has_hi ? "a number" : "a finite number");
  if (has_lo && has_hi) {
    s += " in ";
    s += lo_open_ ? '(' : '[';
    s += shortestDecimal(lo_) + ", " + shortestDecimal(hi_);
    s += hi_open_ ? ')' : ']';
  } else if (has_lo) {
    s += (lo_open_ ? " > " : " >= ") + shortestDecimal(lo_);
  } else if (has_hi) {
    s += (hi_open_ ? " < " : " <= ") + shortestDecimal(hi_);
  }
  return s;
}

double require(std::string_view field, double value, const Range& range) {
  if (!range.contains(value)) {
    throw InvalidValue(std::string(field), range.describe(), shortestDecimal(value));
  }
  return value;
}

double FieldsOf::require(std::string_view field, double value, const Range& range) const {
  std::string name(owner_);
  name += '.';
  name += field;
  return base::require(name, value, range);
}

void requireThat(bool ok, std::string_view field, double value, std::string_view constraint) {
  if (!ok) throw InvalidValue(std::string(field), std::string(constraint), shortestDecimal(value));
}

}  // namespace rapid::base
