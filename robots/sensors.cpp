#include "robots/sensors.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rapid::robots {

namespace {
constexpr double kTwoPi = 2.0 * 3.14159265358979323846;
}

double QuantizedEncoder::angleRad(double true_rad) const {
  if (!(counts_per_rev > 0.0)) return true_rad;
  return std::floor(true_rad * counts_per_rev / kTwoPi) * kTwoPi / counts_per_rev;
}

void PotentiometerModel::validate() const {
  if (!(travel_rad > 0.0) || !std::isfinite(travel_rad)) {
    throw std::invalid_argument("PotentiometerModel::travel_rad: expected > 0, got " +
                                std::to_string(travel_rad));
  }
  if (adc_bits < 1 || adc_bits > 24) {
    throw std::invalid_argument("PotentiometerModel::adc_bits: expected 1..24, got " +
                                std::to_string(adc_bits));
  }
  if (!(noise_lsb >= 0.0) || !std::isfinite(noise_lsb)) {
    throw std::invalid_argument("PotentiometerModel::noise_lsb: expected >= 0, got " +
                                std::to_string(noise_lsb));
  }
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
