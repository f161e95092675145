// Estimators of chapter 4 against independent truth: the complementary filter's frequency split
// (analytic crossover), encoder velocity on simulated quadrature signals with known speed, and
// the sensor models' statistics.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <random>
#include <string>
#include <vector>

#include "base/numeric.h"
#include "robots/control.h"
#include "robots/encoder_velocity.h"
#include "robots/estimation.h"
#include "robots/sensors.h"
#include "robots/switched_sim.h"

namespace rapid::robots {
namespace {

using base::kPi;

/// Amplitude of the steady-state response to a sinusoid (least squares on sin and cos).
double amplitude(const std::vector<double>& y, const std::vector<double>& t, double w) {
  Eigen::MatrixXd a(static_cast<Eigen::Index>(y.size()), 2);
  Eigen::VectorXd b(static_cast<Eigen::Index>(y.size()));
  for (std::size_t i = 0; i < y.size(); ++i) {
    a(static_cast<Eigen::Index>(i), 0) = std::sin(w * t[i]);
    a(static_cast<Eigen::Index>(i), 1) = std::cos(w * t[i]);
    b(static_cast<Eigen::Index>(i)) = y[i];
  }
  return a.colPivHouseholderQr().solve(b).norm();
}

/// Response of each path of the complementary filter to θ = sin ωt: the accelerometer path
/// (gyro reads 0) and the integrated-gyro path (accelerometer reads 0).
std::pair<double, double> pathAmplitudes(double w, double wc, double h) {
  ComplementaryFilter acc_only(wc, h), gyro_only(wc, h);
  acc_only.reset(0.0);
  gyro_only.reset(0.0);
  const double periods = 40.0;
  const auto n = static_cast<long>(periods * 2.0 * kPi / w / h) + 1000;
  const long skip = std::max<long>(n / 2, static_cast<long>(10.0 / (wc * h)));
  std::vector<double> ya, yg, t;
  for (long k = 0; k < n + skip; ++k) {
    const double tk = static_cast<double>(k) * h;
    const double a = acc_only.update(std::sin(w * tk), 0.0);
    const double g = gyro_only.update(0.0, w * std::cos(w * tk));
    if (k >= skip) {
      ya.push_back(a);
      yg.push_back(g);
      t.push_back(tk);
    }
  }
  return {amplitude(ya, t, w), amplitude(yg, t, w)};
}

TEST(ComplementaryFilter, PathsContributeEquallyAtTheCrossover) {
  // Discrete form of section 4.1: |H_acc| = μ_ALP/|1 − μ_GHP e^{−jωh}| and
  // |H_gyro| = μ_GHP·h·ω/|1 − μ_GHP e^{−jωh}|; their ratio is ω·μ_GHP·h/μ_ALP = ω/ω_c exactly,
  // so the paths contribute equally at ω = ω_c, the accelerometer below, the gyro above.
  const double h = 0.01;
  for (const double wc : {0.5, 2.0}) {
    const ComplementaryFilter f(wc, h);
    const double mu_a = f.accelLowPassConstant(), mu_g = f.gyroHighPassConstant();
    for (const double w : {wc / 10.0, wc, wc * 10.0}) {
      SCOPED_TRACE("wc " + std::to_string(wc) + ", w " + std::to_string(w));
      const double den = std::abs(1.0 - mu_g * std::exp(std::complex<double>(0.0, -w * h)));
      const auto [acc, gyro] = pathAmplitudes(w, wc, h);
      EXPECT_NEAR(acc, mu_a / den, 1e-3 * mu_a / den);
      EXPECT_NEAR(gyro, mu_g * h * w / den, 1e-3 * mu_g * h * w / den);
      EXPECT_NEAR(gyro / acc, w / wc, 2e-3 * w / wc);
    }
    // At the crossover each path passes about 1/√2 (the continuous first-order pair).
    const auto [acc, gyro] = pathAmplitudes(wc, wc, h);
    EXPECT_NEAR(acc, 1.0 / std::sqrt(2.0), 0.01);
    EXPECT_NEAR(gyro, 1.0 / std::sqrt(2.0), 0.01);
  }
}

QuadratureSignalModel imperfect(int cpr) {
  QuadratureSignalModel m;
  m.slots_per_rev = cpr;
  m.duty_a = 0.42;  // high time ≠ low time
  m.duty_b = 0.56;
  m.phase_b = 0.21;  // 75.6° instead of 90°
  m.clock_hz = 40e6;
  return m;
}

struct DriveResult {
  std::vector<double> estimate;
  std::vector<double> truth;
  long long count = 0;
};

/// Drives the simulator along `angle(t)` with `fine` points per sample and samples the estimator.
template <class Angle, class Speed>
DriveResult drive(const QuadratureSignalModel& model, EncoderVelocityOptions o, double duration,
                  const Angle& angle, const Speed& speed, int fine = 50) {
  QuadratureSimulator sim(model, 3, 0.0, angle(0.0));
  EncoderVelocityEstimator est(o, sim.levelA(), sim.levelB());
  DriveResult r;
  std::vector<QuadratureEdge> edges;
  const auto n = static_cast<long>(std::llround(duration / o.sample_time_s));
  for (long k = 1; k <= n; ++k) {
    edges.clear();
    for (int i = 1; i <= fine; ++i) {
      const double t =
          (static_cast<double>(k - 1) + static_cast<double>(i) / fine) * o.sample_time_s;
      sim.advance(t, angle(t), edges);
    }
    for (const auto& e : edges) est.edge(e);
    const double t = static_cast<double>(k) * o.sample_time_s;
    r.estimate.push_back(est.sample(t));
    r.truth.push_back(speed(t));
  }
  r.count = est.count();
  return r;
}

TEST(KalmanObserver, ErrorCovarianceOnASimulatedPlantIsTheFiltersOwn) {
  // Truth: a sampled double integrator driven by white duty noise through Γ (plus a known
  // input), its position read with white noise; seeded. The observer's error statistics must be
  // those dlqe predicts: zero mean, covariance (I − MC)P, the a-posteriori one.
  const double h = 0.01, noise_u = 2.0, noise_y = 0.01;
  const Eigen::Matrix2d a{{0.0, 1.0}, {0.0, -0.5}};
  const DiscreteSystem d = c2d(a, Eigen::Vector2d(0.0, 1.0), h);
  const Eigen::RowVector2d c(1.0, 0.0);
  const Eigen::Matrix2d w = d.gamma * d.gamma.transpose() * (noise_u * noise_u);
  const KalmanResult kf = dlqe(d.phi, c, w, Eigen::MatrixXd::Constant(1, 1, noise_y * noise_y));
  std::mt19937 rng(5);
  std::normal_distribution<double> unit(0.0, 1.0);
  const Eigen::Vector2d x_star(0.3, 0.0);  // an equilibrium away from 0: the form about x*
  const Eigen::VectorXd u_star = Eigen::VectorXd::Constant(1, 0.0);
  Eigen::Vector2d x = x_star;
  KalmanObserver obs;
  obs.reset(x_star);
  Eigen::Matrix2d sum_sq = Eigen::Matrix2d::Zero();
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  const int steps = 200000, settle = 1000;
  for (int k = 0; k < steps; ++k) {
    const Eigen::VectorXd y = Eigen::VectorXd::Constant(1, c * x + noise_y * unit(rng));
    const Eigen::Vector2d e = obs.update(d.phi, d.gamma, kf.m, c, x_star, u_star, y) - x;
    if (k >= settle) {
      sum += e;
      sum_sq += e * e.transpose();
    }
    const double u = 0.5 * std::sin(0.01 * k);  // known to the observer
    obs.applied(Eigen::VectorXd::Constant(1, u));
    x = x_star + d.phi * (x - x_star) + d.gamma * (u + noise_u * unit(rng));
  }
  const double n = steps - settle;
  const Eigen::Matrix2d cov = sum_sq / n;
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(sum(i) / n, 0.0, 0.05 * std::sqrt(kf.p_updated(i, i))) << i;
    EXPECT_NEAR(cov(i, i), kf.p_updated(i, i), 0.05 * kf.p_updated(i, i)) << i;
  }
  const Eigen::Matrix2d error = (Eigen::Matrix2d::Identity() - kf.m * c) * d.phi;
  EXPECT_LT(eigenvalues(error).cwiseAbs().maxCoeff(), 1.0);
  EXPECT_THROW(
      KalmanObserver().update(d.phi, d.gamma, kf.m, c, x_star, u_star, Eigen::VectorXd::Zero(1)),
      std::logic_error);
  EXPECT_THROW(obs.update(d.phi, d.gamma, kf.m, c, x_star, u_star, Eigen::VectorXd::Zero(2)),
               std::invalid_argument);
}

TEST(QuadratureSimulator, FourTicksPerCycleBothWays) {
  QuadratureSignalModel m = imperfect(100);
  m.edge_jitter = 0.01;
  EncoderVelocityOptions o{EncoderVelocityMethod::kTickCount, 100, 0.01};
  // Three revolutions forward, then one back.
  auto angle = [](double t) { return t < 1.0 ? 6.0 * kPi * t : 6.0 * kPi - 2.0 * kPi * (t - 1.0); };
  auto speed = [](double) { return 0.0; };
  const DriveResult r = drive(m, o, 2.0, angle, speed);
  EXPECT_EQ(r.count, 4 * 100 * 2);
}

TEST(EncoderVelocity, LikeEdgeTimingCancelsDutyAndPhaseErrors) {
  // 𝓜 = 1.5 ticks per sample on an encoder with 42/56 % duty and a 75.6° phase.
  const int cpr = 64;
  const double h = 0.01, m_ticks = 1.5;
  const double w = m_ticks * kPi / (2.0 * h * cpr);
  auto angle = [&](double t) { return 0.3 + w * t; };
  auto speed = [&](double) { return w; };
  double rms[3] = {};
  for (const auto method : {EncoderVelocityMethod::kTickCount, EncoderVelocityMethod::kAnyEdge,
                            EncoderVelocityMethod::kLikeEdge}) {
    const DriveResult r = drive(imperfect(cpr), {method, cpr, h}, 3.0, angle, speed, 1);
    double s2 = 0.0;
    int n = 0;
    for (std::size_t i = 50; i < r.estimate.size(); ++i, ++n) {
      s2 += std::pow((r.estimate[i] - r.truth[i]) / w, 2);
    }
    rms[static_cast<int>(method)] = std::sqrt(s2 / n);
  }
  EXPECT_LT(rms[2], 1e-5);  // only the 40 MHz clock's resolution
  EXPECT_GT(rms[1], 0.05);  // sub-periods are not quarter cycles
  EXPECT_GT(rms[0], 0.2);   // ±1 tick in 1.5
}

TEST(EncoderVelocity, IdealEncoderAnyEdgeIsExactToo) {
  QuadratureSignalModel ideal;
  ideal.slots_per_rev = 64;
  const double h = 0.01, w = 2.0;
  auto angle = [&](double t) { return 0.3 + w * t; };
  auto speed = [&](double) { return w; };
  const DriveResult r =
      drive(ideal, {EncoderVelocityMethod::kAnyEdge, 64, h}, 1.0, angle, speed, 1);
  for (std::size_t i = 10; i < r.estimate.size(); ++i) EXPECT_NEAR(r.estimate[i], w, 1e-9);
}

TEST(EncoderVelocity, ReversalGivesZero) {
  // θ = A(1 − cos ωt): the speed changes sign at t = π/ω; the sample holding the reversal edge
  // pair reads zero, and so does every like-edge sample until a full cycle has passed again.
  const int cpr = 32;
  const double h = 0.001, amp = 2.0, w = 2.0 * kPi;
  auto angle = [&](double t) { return 0.05 + amp * (1.0 - std::cos(w * t)); };
  auto speed = [&](double t) { return amp * w * std::sin(w * t); };
  for (const auto method : {EncoderVelocityMethod::kAnyEdge, EncoderVelocityMethod::kLikeEdge}) {
    const DriveResult r = drive(imperfect(cpr), {method, cpr, h}, 0.75, angle, speed, 20);
    const auto rev = static_cast<std::size_t>(0.5 / h);  // the reversal at t = 0.5 s
    bool zero_near_reversal = false;
    // The reversal shows at the first edge after the turn (within one tick of travel).
    for (std::size_t i = rev; i < rev + 60; ++i) {
      if (r.estimate[i] == 0.0 && r.estimate[i - 1] > 0.0) zero_near_reversal = true;
    }
    EXPECT_TRUE(zero_near_reversal) << methodName(method);
    // Before and well after it the sign is right.
    EXPECT_GT(r.estimate[rev - 100], 0.0);
    EXPECT_LT(r.estimate[rev + 150], 0.0);
  }
}

TEST(EncoderVelocity, LikeEdgeBoundUsesTheMeasuredGapBelowOneTickPerSample) {
  // 𝓜 = 0.3 at constant speed on an imperfect encoder: between edges the like-edge estimate is
  // bounded by the gap measured on the previous cycle, which the true speed respects, so it
  // holds the measured speed; the nominal quarter-cycle bound of any-edge timing cuts below.
  const int cpr = 64;
  const double h = 0.01, w = 0.3 * kPi / (2.0 * h * cpr);
  auto angle = [&](double t) { return 0.3 + w * t; };
  auto speed = [&](double) { return w; };
  const DriveResult like =
      drive(imperfect(cpr), {EncoderVelocityMethod::kLikeEdge, cpr, h}, 4.0, angle, speed, 1);
  for (std::size_t i = 100; i < like.estimate.size(); ++i) {
    EXPECT_NEAR(like.estimate[i], w, 1e-4 * w) << i;
  }
  const DriveResult any =
      drive(imperfect(cpr), {EncoderVelocityMethod::kAnyEdge, cpr, h}, 4.0, angle, speed, 1);
  double worst = 0.0;
  for (std::size_t i = 100; i < any.estimate.size(); ++i) {
    worst = std::max(worst, std::abs(any.estimate[i] / w - 1.0));
  }
  EXPECT_GT(worst, 0.1);
}

TEST(EncoderVelocity, AveragingWithinASampleSmoothsDiscImperfections) {
  // 𝓜 = 12 with random edge positions on the disc: averaging the like-edge periods of a sample
  // cuts the error against using the last period only.
  QuadratureSignalModel m = imperfect(100);
  m.edge_jitter = 0.01;
  const double h = 0.01, w = 12.0 * kPi / (2.0 * h * 100);
  auto angle = [&](double t) { return 0.3 + w * t; };
  auto speed = [&](double) { return w; };
  auto rms = [&](bool average) {
    EncoderVelocityOptions o{EncoderVelocityMethod::kLikeEdge, 100, h};
    o.average_within_sample = average;
    const DriveResult r = drive(m, o, 2.0, angle, speed, 1);
    double s2 = 0.0;
    for (std::size_t i = 20; i < r.estimate.size(); ++i) s2 += std::pow(r.estimate[i] / w - 1.0, 2);
    return std::sqrt(s2 / static_cast<double>(r.estimate.size() - 20));
  };
  const double last_only = rms(false), averaged = rms(true);
  EXPECT_LT(averaged, 0.5 * last_only);
  EXPECT_GT(last_only, 1e-3);
}

TEST(EncoderVelocity, DecayingBoundAfterTheShaftStops) {
  // Moving at ω, then stopped at t = 0.2 s: the estimate is the last speed until the bound
  // tick/(t − t_last) falls below it, then decays as 1/t.
  const int cpr = 50;
  const double h = 0.01, w = 3.0;
  auto angle = [&](double t) { return 0.3 + w * std::min(t, 0.2); };
  auto speed = [&](double t) { return t < 0.2 ? w : 0.0; };
  const DriveResult r =
      drive(imperfect(cpr), {EncoderVelocityMethod::kLikeEdge, cpr, h}, 2.0, angle, speed, 10);
  // The bound is the measured gap to the next edge (at most 0.35 cycle on this encoder) over
  // the time since the last edge, which came before the stop.
  const double largest_gap = 0.35 * 2.0 * kPi / cpr;
  for (std::size_t i = 30; i + 1 < r.estimate.size(); ++i) {
    const double t = static_cast<double>(i + 1) * h;
    EXPECT_LE(r.estimate[i + 1], r.estimate[i] + 1e-12);
    EXPECT_LE(r.estimate[i], largest_gap / (t - 0.2) + 1e-9);
    EXPECT_GT(r.estimate[i], 0.0);
  }
  EXPECT_LT(r.estimate.back(), 0.05 * w);
  // Without the bound the estimate would hold the last speed forever.
  EncoderVelocityOptions hold{EncoderVelocityMethod::kLikeEdge, cpr, h};
  hold.decaying_bound = false;
  EXPECT_NEAR(drive(imperfect(cpr), hold, 1.0, angle, speed, 10).estimate.back(), w, 1e-3 * w);
}

TEST(EncoderVelocity, StudyShowsLikeEdgeWinsAtLowTicksPerSample) {
  EncoderStudyOptions o;
  o.signal = imperfect(100);
  o.signal.edge_jitter = 0.005;
  // Not integers: at constant speed an integer 𝓜 makes tick counting exact by coincidence.
  o.ticks_per_sample = {0.5, 0.75, 1.5, 7.5, 31.5};
  o.duration_s = 2.0;
  const auto rows = encoderVelocityStudy(o);
  ASSERT_EQ(rows.size(), 5u);
  for (const auto& row : rows) {
    if (row.ticks_per_sample > 2.0) continue;
    EXPECT_LT(row.rms_error_pct[2], row.rms_error_pct[1]) << row.ticks_per_sample;
    EXPECT_LT(row.rms_error_pct[2], row.rms_error_pct[0]) << row.ticks_per_sample;
  }
  // Tick counting improves as 1/𝓜.
  EXPECT_GT(rows[1].rms_error_pct[0], 3.0 * rows[3].rms_error_pct[0]);
  EXPECT_THROW(encoderVelocityStudy([] {
                 EncoderStudyOptions bad;
                 bad.signal.slots_per_rev = 0;
                 return bad;
               }()),
               std::invalid_argument);
}

TEST(QuadratureSignalModel, RejectsEdgesOutOfOrder) {
  QuadratureSignalModel m = imperfect(10);
  m.phase_b = 0.5;  // B would rise after A falls
  EXPECT_THROW(m.validate(), std::invalid_argument);
  m = imperfect(10);
  m.edge_jitter = 0.1;
  EXPECT_THROW(m.validate(), std::invalid_argument);
}

TEST(Sensors, NoiseBiasAndQuantisationHaveTheirStatistics) {
  NoiseSource noise(42);
  const GyroModel gyro{0.01, 0.003};
  double sum = 0.0, sum2 = 0.0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    const double e = gyro.read(1.0, noise) - 1.0;
    sum += e;
    sum2 += e * e;
  }
  const double mean = sum / n;
  EXPECT_NEAR(mean, 0.003, 4.0 * 0.01 / std::sqrt(n));
  EXPECT_NEAR(std::sqrt(sum2 / n - mean * mean), 0.01, 0.0005);

  const QuantizedEncoder enc{400.0};
  const double step = 2.0 * kPi / 400.0;
  EXPECT_DOUBLE_EQ(enc.angleRad(2.5 * step), 2.0 * step);
  EXPECT_DOUBLE_EQ(enc.angleRad(-0.5 * step), -step);
  EXPECT_DOUBLE_EQ(QuantizedEncoder{0.0}.angleRad(0.123), 0.123);

  PotentiometerModel pot;
  pot.travel_rad = 300.0 * kPi / 180.0;
  pot.adc_bits = 10;
  pot.noise_lsb = 0.0;
  pot.validate();
  EXPECT_NEAR(pot.read(0.4, noise), 0.4, 0.5 * pot.lsbRad() + 1e-12);
  EXPECT_NEAR(pot.read(10.0, noise), 0.5 * pot.travel_rad, 1e-12);  // clips at the end
  pot.noise_lsb = 1.0;
  double s2 = 0.0;
  for (int i = 0; i < n; ++i) s2 += std::pow(pot.read(0.4, noise) - 0.4, 2);
  // Rounded N(0, 1 LSB): variance 1 + 1/12 LSB².
  EXPECT_NEAR(std::sqrt(s2 / n) / pot.lsbRad(), std::sqrt(1.0 + 1.0 / 12.0), 0.03);
  pot.adc_bits = 0;
  EXPECT_THROW(pot.validate(), std::invalid_argument);
}

TEST(Sensors, JointChainReadsEachJointRelativeToItsParentAfterTheImu) {
  // q = (x, φ, α, θ): IMU on θ, α − θ exact, φ − α on a 100-count encoder, x = −0.02 φ derived.
  JointChainSensing chain;
  chain.tilt_index = 3;
  chain.tilt = {0.002, 0.01};
  chain.gyro = {0.0, 0.0};
  chain.joints = {{2, 3, QuantizedEncoder{0.0}, {}, 0.0}, {1, 2, QuantizedEncoder{100.0}, {}, 0.0}};
  chain.derive = [](Measurement& m) { m.q(0) = -0.02 * m.q(1); };
  const Sensing sense = jointChainSensing(4, chain, 7);
  NoiseSource same(7);  // the chain draws the tilt first, then the gyro, each sample
  const double count = 2.0 * kPi / 100.0;
  SwitchedState truth;
  truth.q = Eigen::Vector4d(5.0, 0.0, 0.3, 0.1);
  truth.qd = Eigen::Vector4d(0.0, 2.0, 0.5, -0.2);
  Measurement m;
  double previous_reading = 0.0;
  for (int k = 0; k < 8; ++k) {
    truth.q(1) = 0.3 + 0.025 * k;  // φ − α grows by 0.025 rad per sample: 0.4 counts
    sense.read(0.01 * k, truth, Eigen::Vector4d::Zero(), m);
    const double theta_hat = 0.1 + 0.01 + 0.002 * same.unitNormal();
    const double gyro_hat = -0.2 + 0.0 * same.unitNormal();
    EXPECT_DOUBLE_EQ(m.q(3), theta_hat);
    EXPECT_DOUBLE_EQ(m.qd(3), gyro_hat);
    EXPECT_NEAR(m.q(2), theta_hat + 0.2, 1e-15);  // α − θ exact
    EXPECT_NEAR(m.qd(2), gyro_hat + 0.7, 1e-15);  // its rate exact
    const double reading = std::floor(0.025 * k / count) * count;
    EXPECT_NEAR(m.q(1) - m.q(2), reading, 1e-12);  // φ − α quantised
    // The rate by backward difference of the readings (0 on the first sample), not the truth.
    EXPECT_NEAR(m.qd(1) - m.qd(2), k == 0 ? 0.0 : (reading - previous_reading) / 0.01, 1e-9);
    EXPECT_NEAR(m.q(0), -0.02 * m.q(1), 1e-15);  // derived
    previous_reading = reading;
  }
  JointChainSensing bad = chain;
  bad.joints = {{1, 2, QuantizedEncoder{100.0}, {}, 0.0},
                {2, 3, QuantizedEncoder{0.0}, {}, 0.0}};  // child first
  EXPECT_THROW((void)jointChainSensing(4, bad, 1), std::invalid_argument);
  bad = chain;
  bad.tilt_index = 4;
  EXPECT_THROW((void)jointChainSensing(4, bad, 1), std::invalid_argument);
}

TEST(Sensors, ImuSpecificForceIsTheMountPointsAccelerationMinusGravityInTheBodyFrame) {
  // q = (φ, α, θ): a base rolling at x = −0.02 φ, a 0.3 m link on α, the IMU 0.05 m up θ.
  ImuMount mount;
  mount.base_x = {{0, -0.02}};
  mount.links = {{1, 0.3}, {2, 0.05}};
  auto position = [&](const Eigen::Vector3d& q) {
    Eigen::Vector2d p(-0.02 * q(0), 0.0);
    p += 0.3 * Eigen::Vector2d(-std::sin(q(1)), std::cos(q(1)));
    p += 0.05 * Eigen::Vector2d(-std::sin(q(2)), std::cos(q(2)));
    return p;
  };
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector3d q(u(rng), u(rng), u(rng)), qd(u(rng), u(rng), u(rng)),
        qdd(u(rng), u(rng), u(rng));
    // The independent truth: the second central difference of the position along
    // q(t) = q + q̇t + ½q̈t².
    const double dt = 1e-4;
    auto at = [&](double t) { return position(q + qd * t + 0.5 * qdd * t * t); };
    const Eigen::Vector2d a = (at(dt) - 2.0 * at(0.0) + at(-dt)) / (dt * dt);
    const Eigen::Vector2d f(a(0), a(1) + 9.81);
    const double th = q(2);
    const Eigen::Vector2d body(f(0) * std::cos(th) + f(1) * std::sin(th),
                               -f(0) * std::sin(th) + f(1) * std::cos(th));
    const Eigen::Vector2d got = imuSpecificForce(mount, th, 9.81, q, qd, qdd);
    EXPECT_NEAR(got(0), body(0), 1e-5);
    EXPECT_NEAR(got(1), body(1), 1e-5);
  }
  // At rest it is gravity's reaction, so atan2 of the axes is the tilt.
  const Eigen::Vector3d rest(0.4, -0.3, 0.7);
  const Eigen::Vector2d g =
      imuSpecificForce(mount, 0.7, 9.81, rest, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  EXPECT_NEAR(std::atan2(g(0), g(1)), 0.7, 1e-15);
  EXPECT_NEAR(g.norm(), 9.81, 1e-12);
}

TEST(Sensors, FusedImuFollowsTheChassisThroughHalfATurn) {
  // q = (θ): the body turning at 0.8 rad/s from −0.2 rad through π, the IMU on its axis (no
  // acceleration), noise-free. The complementary filter is exact at constant rate but for the
  // start: reset at the first accelerometer angle, its first update adds μ_GHP·h·ω, which then
  // decays by μ_GHP per sample (section 4.1). Across π, where atan2 wraps, nothing jumps.
  JointChainSensing chain;
  chain.tilt_index = 0;
  ImuFusion imu;
  imu.mount.links = {{0, 0.0}};
  chain.fusion = imu;
  const Sensing sense = jointChainSensing(1, chain, 1);
  const ComplementaryFilter same(imu.crossover_rad_s, 0.01);
  const double mu = same.gyroHighPassConstant(), w = 0.8, h = 0.01;
  SwitchedState truth;
  truth.q = Eigen::VectorXd::Constant(1, -0.2);
  truth.qd = Eigen::VectorXd::Constant(1, w);
  Measurement m;
  for (int k = 0; k <= 500; ++k) {
    truth.q(0) = -0.2 + w * h * k;  // to 3.8 rad
    sense.read(h * k, truth, Eigen::VectorXd::Zero(1), m);
    EXPECT_NEAR(m.q(0) - truth.q(0), mu * h * w * std::pow(mu, k), 1e-9) << k;
    EXPECT_NEAR(m.qd(0), w, 1e-12);  // the low-passed gyro of a constant rate
  }
  EXPECT_GT(truth.q(0), kPi + 0.5);
}

TEST(Sensors, LikeEdgeTimedJointReadsTheSpeedThatCountDifferencesCannot) {
  // q = (φ, θ): the IMU on θ (at rest), a 5000-count encoder on φ − θ turning at 0.3 rad/s
  // (2.39 counts per 10 ms sample): a count difference reads 2 or 3 counts per sample (0.251 or
  // 0.377 rad/s), like-edge timing the speed.
  for (const bool timed : {false, true}) {
    JointChainSensing chain;
    chain.tilt_index = 1;
    chain.joints = {{0, 1, QuantizedEncoder{5000.0}, {}, 0.0, timed, 40e6}};
    const Sensing sense = jointChainSensing(2, chain, 1);
    SwitchedState truth;
    truth.q = Eigen::Vector2d(0.1, 0.0);
    truth.qd = Eigen::Vector2d(0.3, 0.0);
    Measurement m;
    double worst = 0.0;
    for (int k = 0; k <= 100; ++k) {
      for (int i = 1; k > 0 && i <= 10; ++i) {  // the integrator's steps, 1 kHz
        const double t = 0.01 * (k - 1) + 0.001 * i;
        truth.q(0) = 0.1 + 0.3 * t;
        sense.track(t, truth);
      }
      sense.read(0.01 * k, truth, Eigen::Vector2d::Zero(), m);
      if (k >= 10) worst = std::max(worst, std::abs(m.qd(0) - 0.3));
    }
    if (timed) {
      EXPECT_LT(worst, 1e-4);
    } else {
      EXPECT_GT(worst, 0.045);
    }
  }
  JointChainSensing bad;
  bad.tilt_index = 1;
  bad.joints = {{0, 1, QuantizedEncoder{0.0}, {}, 0.0, true, 40e6}};  // nothing to time
  EXPECT_THROW((void)jointChainSensing(2, bad, 1), std::invalid_argument);
}

TEST(Sensors, PotentiometerJointReadsAroundItsMountedCentre) {
  // A knee pot centred at 1.6 rad of relative angle: 2.55 rad (beyond the ±150° travel about 0)
  // reads within half an LSB; the fused chain low-passes its rate with the gyro's cutoff.
  PotentiometerModel pot;
  pot.travel_rad = 300.0 * kPi / 180.0;
  pot.adc_bits = 12;
  JointChainSensing chain;
  chain.tilt_index = 1;
  chain.joints = {{0, 1, {}, pot, 1.6, false, 40e6}};
  const Sensing sense = jointChainSensing(2, chain, 1);
  SwitchedState truth;
  truth.q = Eigen::Vector2d(2.55, 0.0);
  truth.qd = Eigen::Vector2d::Zero();
  Measurement m;
  sense.read(0.0, truth, Eigen::Vector2d::Zero(), m);
  EXPECT_NEAR(m.q(0), 2.55, 0.5 * pot.lsbRad() + 1e-12);
  JointChainSensing bad = chain;
  bad.joints.front().pot->adc_bits = 0;
  EXPECT_THROW((void)jointChainSensing(2, bad, 1), std::invalid_argument);
}

}  // namespace
}  // namespace rapid::robots
