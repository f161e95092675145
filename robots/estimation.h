#pragma once
// Estimators of chapter 4: the complementary filter of section 4.1 (accelerometer tilt low-passed
// plus integrated gyro high-passed, constants summing to one) and a first-order low-pass.

namespace rapid::robots {

/// Section 4.1 with its pseudocode's update order: μ_GHP = (1/ω_c)/(1/ω_c + h),
/// μ_ALP = h/(1/ω_c + h); accLP += μ_ALP(acc − accLP); gyroIntHP = μ_GHP(gyroIntHP + h·gyro);
/// θ = accLP + gyroIntHP.
class ComplementaryFilter {
 public:
  /// @throws std::invalid_argument unless crossover_rad_s > 0 and h_s > 0.
  ComplementaryFilter(double crossover_rad_s, double h_s);
  /// Starts the low-pass at an accelerometer angle (the seed's code starts at 0, which costs a
  /// 1/ω_c = 2 s transient after power-up).
  void reset(double accel_angle_rad);
  /// One sample: accelerometer angle atan2(accX, accY) and gyro rate; returns θ̂.
  double update(double accel_angle_rad, double gyro_rad_s);
  [[nodiscard]] double estimate() const { return acc_lp_ + gyro_int_hp_; }
  [[nodiscard]] double gyroHighPassConstant() const { return mu_ghp_; }
  [[nodiscard]] double accelLowPassConstant() const { return mu_alp_; }

 private:
  double h_s_;
  double mu_ghp_;
  double mu_alp_;
  double acc_lp_ = 0.0;
  double gyro_int_hp_ = 0.0;
};

/// y += μ(x − y), μ = h/(1/ω + h): the discrete first-order low-pass of section 4.1.
class LowPass {
 public:
  LowPass(double cutoff_rad_s, double h_s);
  void reset(double value) { y_ = value; }
  double update(double x);

 private:
  double mu_;
  double y_ = 0.0;
};

}  // namespace rapid::robots
