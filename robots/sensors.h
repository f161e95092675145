#pragma once
// Sensor models for closed-loop simulation (section 4.4): "for the encoders, we simply quantize
// the simulation state given the resolution of the encoder; for the MEMS gyroscope and
// accelerometer, we calculate what the sensor output would be given the current position,
// velocity and accelerations, add white noise". Plus the potentiometer of section 4.3 read
// through an ADC (SkySweeper's joint sensors, section 5.6.2). Every platform's simulation reads
// its sensors through these by default (MIP, SkySweeper, Switchblade and Switchbot, the last two
// through robots/switched_sim.h's jointChainSensing), and each has the option to feed back the
// truth.
//
// Noise is drawn from one seeded source per simulation, in a fixed order, so a run is
// reproducible from its seed.

#include <cstdint>
#include <random>

#include <Eigen/Dense>

namespace rapid::robots {

/// One seeded stream of unit normal deviates shared by a simulation's sensors.
class NoiseSource {
 public:
  explicit NoiseSource(std::uint32_t seed) : rng_(seed) {}
  double unitNormal() { return unit_(rng_); }

 private:
  std::mt19937 rng_;
  std::normal_distribution<double> unit_{0.0, 1.0};
};

/// A quadrature encoder read as a count: floor(angle · counts_per_rev / 2π), i.e. 4 counts per
/// slot (section 4.2). counts_per_rev = 0 means an ideal (unquantised) angle.
struct QuantizedEncoder {
  double counts_per_rev = 0.0;

  /// The angle the count stands for (rad).
  [[nodiscard]] double angleRad(double true_rad) const;
};

/// MEMS rate gyro: rate + constant bias + white noise (standard deviation per sample).
struct GyroModel {
  double noise_rad_s = 0.0;
  double bias_rad_s = 0.0;

  double read(double rate_rad_s, NoiseSource& noise) const {
    return rate_rad_s + bias_rad_s + noise_rad_s * noise.unitNormal();
  }
};

/// The IMU's tilt as the controller sees it (the complementary filter's output, section 4.1),
/// for platforms whose simulation does not run the filter: angle + constant bias + white noise.
struct TiltEstimateModel {
  double noise_rad = 0.0;
  double bias_rad = 0.0;
  double read(double angle_rad, NoiseSource& noise) const {
    return angle_rad + bias_rad + noise_rad * noise.unitNormal();
  }
};

/// Two-axis MEMS accelerometer: the specific force (acceleration minus gravity) on its two axes,
/// plus a per-axis bias and white noise. Axis 0 is drawn first.
struct AccelerometerModel {
  double noise_mps2 = 0.0;                              ///< per axis, standard deviation
  Eigen::Vector2d bias_mps2 = Eigen::Vector2d::Zero();  ///< per axis

  Eigen::Vector2d read(const Eigen::Vector2d& specific_force_mps2, NoiseSource& noise) const {
    Eigen::Vector2d r;
    r(0) = specific_force_mps2(0) + bias_mps2(0) + noise_mps2 * noise.unitNormal();
    r(1) = specific_force_mps2(1) + bias_mps2(1) + noise_mps2 * noise.unitNormal();
    return r;
  }
};

/// Rotary potentiometer as a voltage divider read by an ADC (section 4.3): the angle maps
/// linearly onto the ADC range over the electrical travel (centred on zero), ADC noise is added
/// in LSB before the conversion rounds, and readings clip at the ends of the travel.
struct PotentiometerModel {
  double travel_rad = 0.0;  ///< electrical travel; readings span ±travel/2
  int adc_bits = 10;
  double noise_lsb = 0.0;   ///< ADC noise, standard deviation in LSB
  double offset_rad = 0.0;  ///< mounting/calibration error added to the angle

  /// @throws std::invalid_argument for travel <= 0, bits outside [1, 24] or negative noise.
  void validate() const;
  [[nodiscard]] double lsbRad() const;
  double read(double angle_rad, NoiseSource& noise) const;
};

}  // namespace rapid::robots
