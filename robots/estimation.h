#pragma once
// Estimators of chapter 4: the complementary filter of section 4.1 (accelerometer tilt low-passed
// plus integrated gyro high-passed, constants summing to one), a first-order low-pass, and the
// model-based estimator section 4.4.1 discusses (a Kalman filter on the design model), for the
// joints whose only sensor is a potentiometer (Switchbot's knees and hips, section 4.3).

#include <Eigen/Dense>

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

/// A discrete Kalman filter in the current-estimator form (the estimate at k uses y_k), about an
/// equilibrium (x*, u*) that may move between samples, as a gain schedule's does: predict
/// x̄_k = x*_k + Φ(x̂_{k−1} − x*_k) + Γ(u_{k−1} − u*_k) with the duty applied after the last
/// estimate, then correct x̂_k = x̄_k + M(y_k − C x̄_k). Φ, Γ, M come from the design point
/// (robots/control.h dlqe; ScheduledController::observerAt along a schedule). The error
/// e = x̂ − x of the linear model then follows e_k = (I − MC)Φ e_{k−1} + noise terms.
class KalmanObserver {
 public:
  /// Starts the estimate at x0 (e.g. the first readings with the rates of a robot at rest).
  void reset(const Eigen::VectorXd& x0);
  [[nodiscard]] bool started() const { return started_; }
  /// One sample. @throws std::logic_error before reset, std::invalid_argument on sizes.
  const Eigen::VectorXd& update(const Eigen::MatrixXd& phi, const Eigen::MatrixXd& gamma,
                                const Eigen::MatrixXd& m, const Eigen::MatrixXd& c,
                                const Eigen::VectorXd& x_star, const Eigen::VectorXd& u_star,
                                const Eigen::VectorXd& y);
  /// The duty the plant got after this estimate (saturated), for the next prediction.
  void applied(const Eigen::VectorXd& u) { u_ = u; }
  [[nodiscard]] const Eigen::VectorXd& estimate() const { return x_; }

 private:
  Eigen::VectorXd x_;
  Eigen::VectorXd u_;  // empty until the first duty: the first update only corrects
  bool started_ = false;
};

}  // namespace rapid::robots
