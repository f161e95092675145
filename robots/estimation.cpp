#include "robots/estimation.h"

#include <stdexcept>
#include <string>

#include "base/check.h"

namespace rapid::robots {

namespace {
constexpr base::FieldsOf kComplementaryFilterFields{"ComplementaryFilter"};
constexpr base::FieldsOf kLowPassFields{"LowPass"};
}  // namespace

ComplementaryFilter::ComplementaryFilter(double crossover_rad_s, double h_s) : h_s_(h_s) {
  kComplementaryFilterFields.positive(crossover_rad_s, "crossover_rad_s");
  kComplementaryFilterFields.positive(h_s, "h_s");
  const double tau = 1.0 / crossover_rad_s;
  mu_ghp_ = tau / (tau + h_s);
  mu_alp_ = h_s / (tau + h_s);
}

void ComplementaryFilter::reset(double accel_angle_rad) {
  acc_lp_ = accel_angle_rad;
  gyro_int_hp_ = 0.0;
}

double ComplementaryFilter::update(double accel_angle_rad, double gyro_rad_s) {
  acc_lp_ += mu_alp_ * (accel_angle_rad - acc_lp_);
  gyro_int_hp_ = mu_ghp_ * (gyro_int_hp_ + h_s_ * gyro_rad_s);
  return estimate();
}

LowPass::LowPass(double cutoff_rad_s, double h_s) {
  kLowPassFields.positive(cutoff_rad_s, "cutoff_rad_s");
  kLowPassFields.positive(h_s, "h_s");
  mu_ = h_s / (1.0 / cutoff_rad_s + h_s);
}

double LowPass::update(double x) {
  y_ += mu_ * (x - y_);
  return y_;
}

void KalmanObserver::reset(const Eigen::VectorXd& x0) {
  x_ = x0;
  u_.resize(0);
  started_ = true;
}

const Eigen::VectorXd& KalmanObserver::update(const Eigen::MatrixXd& phi,
                                              const Eigen::MatrixXd& gamma,
                                              const Eigen::MatrixXd& m, const Eigen::MatrixXd& c,
                                              const Eigen::VectorXd& x_star,
                                              const Eigen::VectorXd& u_star,
                                              const Eigen::VectorXd& y) {
  if (!started_) throw std::logic_error("KalmanObserver: update before reset");
  const Eigen::Index n = x_.size();
  if (phi.rows() != n || phi.cols() != n || gamma.rows() != n || x_star.size() != n ||
      c.cols() != n || m.rows() != n || m.cols() != c.rows() || y.size() != c.rows() ||
      u_star.size() != gamma.cols() || (u_.size() != 0 && u_.size() != gamma.cols())) {
    throw std::invalid_argument("KalmanObserver::update: sizes do not match a state of " +
                                std::to_string(n) + " entries and " + std::to_string(gamma.cols()) +
                                " inputs");
  }
  if (u_.size() != 0) {
    const Eigen::VectorXd dx = x_ - x_star, du = u_ - u_star;
    x_ = x_star;
    x_.noalias() += phi * dx;
    x_.noalias() += gamma * du;
  }
  Eigen::VectorXd innovation = y;
  innovation.noalias() -= c * x_;
  x_.noalias() += m * innovation;
  return x_;
}

}  // namespace rapid::robots
