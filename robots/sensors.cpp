#include "robots/sensors.h"

#include <algorithm>
#include <cmath>

#include "base/check.h"

namespace rapid::robots {

namespace {
constexpr double kTwoPi = 2.0 * 3.14159265358979323846;
}

double QuantizedEncoder::angleRad(double true_rad) const {
  if (!(counts_per_rev > 0.0)) return true_rad;
  return std::floor(true_rad * counts_per_rev / kTwoPi) * kTwoPi / counts_per_rev;
}

void PotentiometerModel::validate() const {
  using base::Range;
  base::require("PotentiometerModel.travel_rad", travel_rad, Range::positive());
  base::require("PotentiometerModel.adc_bits", adc_bits, Range::closed(1, 24).integer());
  base::require("PotentiometerModel.noise_lsb", noise_lsb, Range::nonNegative());
  base::require("PotentiometerModel.offset_rad", offset_rad, Range::finite());
}

double PotentiometerModel::lsbRad() const {
  return travel_rad / (std::ldexp(1.0, adc_bits) - 1.0);
}

double PotentiometerModel::read(double angle_rad, NoiseSource& noise) const {
  const double full_scale = std::ldexp(1.0, adc_bits) - 1.0;
  const double code =
      (angle_rad + offset_rad + 0.5 * travel_rad) / lsbRad() + noise_lsb * noise.unitNormal();
  const double rounded = std::clamp(std::round(code), 0.0, full_scale);
  return rounded * lsbRad() - 0.5 * travel_rad;
}

}  // namespace rapid::robots
