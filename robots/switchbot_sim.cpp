#include "robots/switchbot_sim.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "base/numeric.h"
#include "robots/estimation.h"
#include "robots/motor_model.h"

namespace rapid::robots {

namespace {

using base::kPi;
using base::kRadPerDeg;

/// The Switchbot's sensors (SwitchbotSimOptions, section 5.5.5): the like-edge timed pulley
/// encoder, the knee and hip potentiometers and the IMU's figures, shared by the sensing and the
/// observer's measurement noise.
struct SwitchbotSensors {
  QuantizedEncoder pulley{2400.0};
  PotentiometerModel pot;
  GyroModel gyro{0.005, 0.002};
  AccelerometerModel accel{0.05, Eigen::Vector2d(0.02, 0.0)};
  SwitchbotSensors() {
    pot.travel_rad = 300.0 * kRadPerDeg;
    pot.adc_bits = 12;
    pot.noise_lsb = 1.0;
  }
};

/// The Switchbot's sensing: the IMU on the body θ, then hip and knee potentiometers and the
/// like-edge timed pulley encoder down each leg. `legs` lists each leg's (φ, α, γ) indices; the
/// IMU sits `kImuHeightM` up the body from the hip of the first leg, whose pulley is at
/// x = `base_x` (coordinate, coefficient). `knee_centre_rad` is the relative knee angle α − γ at
/// the middle of its travel, where the pot's mid-travel is mounted. Empty with ideal sensors.
constexpr double kImuHeightM = 0.05;  // ASSUMED, as the MIP's
Sensing switchbotSensing(const SwitchbotParameters& p, int n, int theta,
                         const std::vector<std::array<int, 3>>& legs, std::pair<int, double> base_x,
                         double knee_centre_rad, const SwitchbotSimOptions& o,
                         std::function<void(Measurement&)> derive) {
  if (o.ideal_sensors) return {};
  const SwitchbotSensors sensors;
  JointChainSensing chain;
  chain.tilt_index = theta;
  chain.gyro = sensors.gyro;
  ImuFusion imu;
  imu.accel = sensors.accel;
  imu.gravity_mps2 = p.g;
  imu.mount.base_x = {base_x};
  imu.mount.links = {{legs.front()[1], p.L_K}, {legs.front()[2], p.L_H}, {theta, kImuHeightM}};
  chain.fusion = imu;
  for (const auto& leg : legs) {
    const int phi = leg[0], alpha = leg[1], gamma = leg[2];
    chain.joints.push_back({gamma, theta, {}, sensors.pot, 0.0});
    chain.joints.push_back({alpha, gamma, {}, sensors.pot, knee_centre_rad});
    chain.joints.push_back({phi, alpha, sensors.pulley, {}, 0.0, true});
  }
  chain.derive = std::move(derive);
  return jointChainSensing(n, chain, o.seed);
}

/// The observer's measurement of a (half) model's state (φ, α, γ, θ, rates): what the sensors
/// read, each relative to the body its stator sits on — θ (the IMU's complementary filter), the
/// hip γ − θ and knee α − γ potentiometers, the pulley encoder φ − α. The rates are left to the
/// model: the potentiometers' differences are what the loop cannot use (docs/estimation.md).
Eigen::MatrixXd observerOutput() {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(4, 8);
  c(0, 3) = 1.0;
  c(1, 2) = 1.0;
  c(1, 3) = -1.0;
  c(2, 1) = 1.0;
  c(2, 2) = -1.0;
  c(3, 0) = 1.0;
  c(3, 1) = -1.0;
  return c;
}

/// Adds the steady-state Kalman filter to a Switchbot schedule: measurement noise from the
/// sensor models (a rounded N(0, 1 LSB) potentiometer reading has variance (1 + 1/12) LSB², a
/// floored count 1/12 count²; the fused tilt's error `tilt_sd_rad`), process noise as white duty
/// noise of `duty_sd` on every motor (standing for what the linear design model leaves out:
/// Coulomb friction, the moving reference, the other half's coupling).
void addObserver(ScheduledController& c, const SwitchbotSimOptions& o) {
  const SwitchbotSensors sensors;
  const double pot_var = (sensors.pot.noise_lsb * sensors.pot.noise_lsb + 1.0 / 12.0) *
                         sensors.pot.lsbRad() * sensors.pot.lsbRad();
  const double count_rad = 2.0 * kPi / sensors.pulley.counts_per_rev;
  ObserverDesign d;
  d.output = observerOutput();
  d.input_noise = Eigen::Matrix3d::Identity() * (o.observer_duty_sd * o.observer_duty_sd);
  const double tilt_var = o.observer_tilt_sd_rad * o.observer_tilt_sd_rad;
  d.measurement_noise =
      Eigen::Vector4d(tilt_var, pot_var, pot_var, count_rad * count_rad / 12.0).asDiagonal();
  c.addKalmanObserver(d);
}

/// The largest |z| of the observer's error dynamics over the schedule's points.
double maxObserverEigenvalue(const ScheduledController& c) {
  double z = 0.0;
  for (const GainPoint& g : c.points) z = std::max(z, g.max_observer_eigenvalue);
  return z;
}

/// The controller-side estimate of one (half) model's state along a schedule, and its log for
/// the estimation-error metrics: x̂ at every sample.
struct ScheduledEstimate {
  KalmanObserver observer;
  std::vector<Eigen::VectorXd> log;

  /// x̂ at schedule parameter p from the readings of the four coordinates (φ, α, γ, θ), about
  /// the reference x* = (q_r*, 0) with u*.
  Eigen::VectorXd update(const ScheduledController& c, double p, const Eigen::Vector4d& q,
                         const Eigen::Vector4d& qr_star, const Eigen::VectorXd& u_star) {
    Eigen::VectorXd x_star = Eigen::VectorXd::Zero(8);
    x_star.head<4>() = qr_star;
    if (!observer.started()) {
      Eigen::VectorXd x0 = Eigen::VectorXd::Zero(8);  // at rest when the loop starts
      x0.head<4>() = q;
      observer.reset(x0);
    }
    Eigen::MatrixXd phi, gamma, m;
    c.observerAt(p, phi, gamma, m);
    const Eigen::VectorXd y = c.observer_output.leftCols(4) * q;  // the angles (rates: 0 in C)
    const Eigen::VectorXd& x = observer.update(phi, gamma, m, c.observer_output, x_star, u_star, y);
    log.push_back(x);
    return x;
  }
  void applied(const Eigen::Vector3d& u) {
    observer.applied(Eigen::Vector3d(saturateDuty(u(0)), saturateDuty(u(1)), saturateDuty(u(2))));
  }
};

/// Estimation-error metrics of one (half) model's log against the true coordinates `idx`
/// (φ, α, γ, θ) of the samples, from t >= from_s: the largest angle error and the RMS rate error.
void estimateMetrics(const ClosedLoopResult& run, const std::vector<Eigen::VectorXd>& log,
                     const std::array<int, 4>& idx, double from_s, const std::string& suffix,
                     std::vector<std::pair<std::string, double>>& metrics) {
  double max_angle = 0.0, rate_sq = 0.0;
  long n = 0;
  for (std::size_t i = 0; i < run.samples.size() && i < log.size(); ++i) {
    const ClosedLoopSample& s = run.samples[i];
    if (s.t_s + 1e-12 < from_s) continue;
    for (int j = 0; j < 4; ++j) {
      max_angle = std::max(max_angle, std::abs(log[i](j) - s.q(idx[static_cast<std::size_t>(j)])));
      const double e = log[i](4 + j) - s.qd(idx[static_cast<std::size_t>(j)]);
      rate_sq += e * e;
    }
    ++n;
  }
  metrics.emplace_back("max_angle_estimate_error" + suffix + "_rad", max_angle);
  metrics.emplace_back("rms_rate_estimate_error" + suffix + "_rad_s",
                       n > 0 ? std::sqrt(rate_sq / (4.0 * static_cast<double>(n))) : 0.0);
}

ScenarioResult stand(const SwitchbotParameters& p, const SwitchbotSimOptions& o) {
  auto model = std::make_shared<Switchbot4Model>(p);
  const StandDesignOptions d;
  ScheduledController c = designStand(*model, d);
  std::shared_ptr<ScheduledEstimate> est;
  if (!o.ideal_sensors) {
    addObserver(c, o);
    est = std::make_shared<ScheduledEstimate>();
  }
  auto pose = [model, d](double s) {
    const double alpha = kPi / 2 + s * (d.alpha_end_rad - kPi / 2);
    const double theta = -kPi / 2 * (1.0 - s);
    return Eigen::Vector4d(0.0, alpha, model->gammaStar(alpha, theta), theta);
  };
  const SwitchedState s0 = model->plant().restState(model->fullPositions(pose(0.0)), true);
  const double t0 = 1.0, dur = o.stand_s;
  ControlLaw law = [c, model, pose, t0, dur, est](double t, const Measurement& m,
                                                  Eigen::VectorXd& ref) {
    const double s = cosineRamp(t, t0, dur);
    Eigen::VectorXd qr, u;
    Eigen::MatrixXd k;
    c.at(s, qr, u, k);
    const Eigen::Vector4d qr_star = pose(s);
    ref = model->fullPositions(qr_star);
    Eigen::VectorXd x(8);
    if (est) {
      x = est->update(c, s, m.q.tail<4>(), qr_star, u);
      x.head<4>() -= qr_star;
    } else {
      x << m.q.tail<4>() - qr_star, m.qd.tail<4>();
    }
    const Eigen::Vector3d duty = k * x + u;  // u = K_LUT(x − x*) + u* (section 3.2.4)
    if (est) est->applied(duty);
    return Eigen::VectorXd(duty);
  };
  StopRule fall = [](double, const SwitchedState& s) -> std::optional<std::string> {
    if (std::abs(s.q(4)) > 100 * kRadPerDeg || std::abs(s.q(2)) > 100 * kRadPerDeg) {
      return std::string("fell");
    }
    return std::nullopt;
  };
  ClosedLoopOptions lo;
  lo.duration_s = o.duration_s > 0 ? o.duration_s : o.defaultDuration();
  ScenarioResult r;
  const double radius = p.r;
  // The knee's pot centred between kneeling and standing.
  const Eigen::Vector4d kneel = pose(0.0), standing = pose(1.0);
  const double knee_centre = 0.5 * ((kneel(1) - kneel(2)) + (standing(1) - standing(2)));
  const Sensing sensing =
      switchbotSensing(p, 5, 4, {{1, 2, 3}}, {0, 1.0}, knee_centre, o, [radius](Measurement& m) {
        m.q(0) = -radius * m.q(1);  // no slip x + rφ = 0
        m.qd(0) = -radius * m.qd(1);
      });
  r.run = runClosedLoop(model->plant(), s0, law, lo, sensing, fall);
  const Eigen::Vector4d end = pose(1.0);
  r.end.description =
      "standing: alpha, gamma, theta within 2 deg of the standing pose, their rates "
      "< 0.05 rad/s RMS";
  r.end.hold_s = 1.0;
  r.end.holds = [end](const ClosedLoopSample& s) {
    return (s.q.segment<3>(2) - end.tail<3>()).cwiseAbs().maxCoeff() < 2 * kRadPerDeg;
  };
  r.end.settling = [](const ClosedLoopSample& s) -> Eigen::VectorXd { return s.qd.segment<3>(2); };
  r.end.settling_rms_below = kAtRestRateRmsRadS;
  double lift_off = -1.0;
  for (const auto& s : r.run.samples) {
    if (!(s.modes & 1u)) {
      lift_off = s.t_s;
      break;
    }
  }
  r.metrics.emplace_back("lower_legs_lift_off_s", lift_off);
  r.metrics.emplace_back("gamma_end_rad", end(2));
  for (int i = 0; i < 3; ++i) {
    r.metrics.emplace_back(std::string("max_abs_u") + std::to_string(i + 1),
                           maxAbsOver(r.run, 0, [i](const auto& s) { return s.u(i); }));
  }
  r.metrics.emplace_back("max_tracking_error_rad", maxAbsOver(r.run, 0, [](const auto& s) {
                           return (s.q.template segment<3>(2) - s.reference.template segment<3>(2))
                               .cwiseAbs()
                               .maxCoeff();
                         }));
  r.metrics.emplace_back("rms_rates_after_stand_rad_s",
                         rmsOver(r.run, t0 + dur + 1.0, [](const auto& s) {
                           return s.qd.template segment<3>(2).norm() / std::sqrt(3.0);
                         }));
  if (est) {
    estimateMetrics(r.run, est->log, {1, 2, 3, 4}, 0.0, "", r.metrics);
    r.metrics.emplace_back("max_observer_error_eigenvalue", maxObserverEigenvalue(c));
  }
  return r;
}

ScenarioResult moonwalk(const SwitchbotParameters& p, const SwitchbotSimOptions& o) {
  auto model = std::make_shared<Switchbot7Model>(p);
  auto half = std::make_shared<Switchbot4Model>(p, true);
  ScheduledController c = designMoonwalk(*half);
  std::shared_ptr<std::array<ScheduledEstimate, 2>> est;  // one per side, decentralized
  if (!o.ideal_sensors) {
    addObserver(c, o);
    est = std::make_shared<std::array<ScheduledEstimate, 2>>();
  }
  const double amp = o.moonwalk_amplitude_rad, period = o.moonwalk_period_s, t0 = 1.0;
  const double t_end = t0 + period * o.moonwalk_cycles;
  auto alpha_r_star = [amp, period, t0, t_end](double t) {
    return (t < t0 || t > t_end) ? 0.0 : amp * std::sin(2 * kPi * (t - t0) / period);
  };
  const SwitchedState s0 = model->plant().restState(Eigen::VectorXd::Zero(7), false);
  ControlLaw law = [c, model, half, alpha_r_star, est](double t, const Measurement& m,
                                                       Eigen::VectorXd& ref) {
    const double ar = alpha_r_star(t), gr = half->gammaStar(ar, 0.0);
    ref.resize(7);
    ref << 0.0, model->phiLeftStar(0.0, ar, gr), ar, -ar, gr, -gr, 0.0;
    Eigen::VectorXd u(6);
    // Decentralized (section 3.2.4): each side from its own (φ, α, γ, θ) and the shared gains.
    for (int side = 0; side < 2; ++side) {
      const int phi = side, alpha = 2 + side, gamma = 4 + side;
      Eigen::VectorXd qr, us;
      Eigen::MatrixXd k;
      c.at(ref(alpha), qr, us, k);
      const Eigen::Vector4d q_star(ref(phi), ref(alpha), ref(gamma), 0.0);
      Eigen::VectorXd x(8);
      if (est) {
        auto& side_est = (*est)[static_cast<std::size_t>(side)];
        x = side_est.update(c, ref(alpha),
                            Eigen::Vector4d(m.q(phi), m.q(alpha), m.q(gamma), m.q(6)), q_star, us);
        x.head<4>() -= q_star;
      } else {
        x << m.q(phi) - ref(phi), m.q(alpha) - ref(alpha), m.q(gamma) - ref(gamma), m.q(6),
            m.qd(phi), m.qd(alpha), m.qd(gamma), m.qd(6);
      }
      const Eigen::Vector3d uh = k * x + us;
      if (est) (*est)[static_cast<std::size_t>(side)].applied(uh);
      u(side) = uh(0);      // pulley
      u(2 + side) = uh(1);  // knee
      u(4 + side) = uh(2);  // hip
    }
    return u;
  };
  StopRule fall = [](double, const SwitchedState& s) -> std::optional<std::string> {
    if (std::abs(s.q(6)) > 60 * kRadPerDeg) return std::string("fell");
    return std::nullopt;
  };
  ClosedLoopOptions lo;
  lo.duration_s = o.duration_s > 0 ? o.duration_s : o.defaultDuration();
  // RK4 at 4 kHz (kMoonwalkRk4Substeps: why). The sensed run does not depend on the step's
  // edge timing: the controller's Kalman filters take the encoders' counts at the samples, not
  // their like-edge rates (docs/benchmarks.md, "fifth step").
  lo.substeps = kMoonwalkRk4Substeps;
  ScenarioResult r;
  r.run =
      runClosedLoop(model->plant(), s0, law, lo,
                    switchbotSensing(p, 7, 6, {{0, 2, 4}, {1, 3, 5}}, {0, -p.r}, 0.0, o, {}), fall);
  r.end.description =
      "moonwalk done: every cycle run, then alpha_R, alpha_L, theta within 2 deg "
      "of 0, constraint drift < 1e-6 m, joint and body rates < 0.05 rad/s RMS";
  r.end.hold_s = 1.0;
  auto m7 = model;
  r.end.holds = [m7, t_end](const ClosedLoopSample& s) {
    return s.t_s > t_end && std::abs(s.q(2)) < 2 * kRadPerDeg &&
           std::abs(s.q(3)) < 2 * kRadPerDeg && std::abs(s.q(6)) < 2 * kRadPerDeg &&
           m7->constraintResidual(s.q).cwiseAbs().maxCoeff() < 1e-6;
  };
  r.end.settling = [](const ClosedLoopSample& s) -> Eigen::VectorXd { return s.qd.tail<5>(); };
  r.end.settling_rms_below = kAtRestRateRmsRadS;
  r.metrics.emplace_back("max_tracking_error_alpha_R_rad", maxAbsOver(r.run, 0, [](const auto& s) {
                           return s.q(2) - s.reference(2);
                         }));
  r.metrics.emplace_back("max_abs_theta_rad",
                         maxAbsOver(r.run, 0, [](const auto& s) { return s.q(6); }));
  double drift = 0.0;
  for (const auto& s : r.run.samples) {
    drift = std::max(drift, m7->constraintResidual(s.q).cwiseAbs().maxCoeff());
  }
  r.metrics.emplace_back("max_constraint_drift_m", drift);
  r.metrics.emplace_back("final_phi_L_minus_phi_R_rad",
                         r.run.samples.back().q(1) - r.run.samples.back().q(0));
  r.metrics.emplace_back("rms_rates_after_cycles_rad_s",
                         rmsOver(r.run, t_end + 1.0, [](const auto& s) {
                           return s.qd.template tail<5>().norm() / std::sqrt(5.0);
                         }));
  if (est) {
    estimateMetrics(r.run, (*est)[0].log, {0, 2, 4, 6}, 0.0, "_R", r.metrics);
    estimateMetrics(r.run, (*est)[1].log, {1, 3, 5, 6}, 0.0, "_L", r.metrics);
    r.metrics.emplace_back("max_observer_error_eigenvalue", maxObserverEigenvalue(c));
  }
  return r;
}

SkeletonFunction skeletonOf(SwitchbotScenario s, const SwitchbotParameters& p) {
  using Lines = std::vector<std::vector<Eigen::Vector2d>>;
  if (s == SwitchbotScenario::kStand) {
    return [p](const Eigen::VectorXd& q) {
      const Eigen::Vector2d pulley(q(0), p.r), knee = alongLink(pulley, p.L_K, q(2)),
                                               hip = alongLink(knee, p.L_H, q(3));
      return Lines{{pulley, knee, hip, alongLink(hip, 2 * p.L_B, q(4))}};
    };
  }
  return [p](const Eigen::VectorXd& q) {
    const Eigen::Vector2d pr(-p.r * q(0), p.r), kr = alongLink(pr, p.L_K, q(2)),
                                                hip = alongLink(kr, p.L_H, q(4));
    const Eigen::Vector2d kl = alongLink(hip, -p.L_H, q(5)), pl = alongLink(kl, -p.L_K, q(3));
    return Lines{{pr, kr, hip}, {hip, kl, pl}, {hip, alongLink(hip, 2 * p.L_B, q(6))}};
  };
}

}  // namespace

SwitchbotScenario parseSwitchbotScenario(std::string_view name) {
  if (name == "stand") return SwitchbotScenario::kStand;
  if (name == "moonwalk") return SwitchbotScenario::kMoonwalk;
  throw std::invalid_argument("unknown scenario '" + std::string(name) +
                              "': expected stand or moonwalk");
}

const char* scenarioName(SwitchbotScenario s) {
  return s == SwitchbotScenario::kStand ? "stand" : "moonwalk";
}

std::string switchbotScenarioHelp() {
  return "  stand     kneeling to standing (4-DOF, 6-point schedule along eq. 3.12); ends with\n"
         "            alpha, gamma, theta within 2 deg of the standing pose for 1 s, their rates\n"
         "            < 0.05 rad/s RMS\n"
         "  moonwalk  legs pivoting alternately (7-DOF, Udwadia-Kalaba, decentralized 5-point\n"
         "            schedule); ends after the cycles with alpha_R, alpha_L, theta within 2 deg\n"
         "            of 0 and constraint drift < 1e-6 m for 1 s, the rates < 0.05 rad/s RMS\n";
}

double SwitchbotSimOptions::defaultDuration() const {
  return scenario == SwitchbotScenario::kStand ? 1.0 + stand_s + 4.0
                                               : 1.0 + moonwalk_period_s * moonwalk_cycles + 4.0;
}

void SwitchbotSimOptions::validate() const {
  if (!(duration_s >= 0.0 && duration_s <= 600.0)) {
    throw std::invalid_argument("SwitchbotSimOptions::duration_s: expected in [0, 600] s, got " +
                                std::to_string(duration_s));
  }
  if (!(stand_s > 0.0) || !(moonwalk_period_s > 0.0) || moonwalk_cycles < 1 ||
      !(std::abs(moonwalk_amplitude_rad) <= 0.25)) {
    throw std::invalid_argument(
        "SwitchbotSimOptions: expected stand_s > 0, period > 0, cycles >= 1, |amplitude| <= "
        "0.25 rad (the schedule's range)");
  }
  if (!(observer_duty_sd > 0.0) || !(observer_tilt_sd_rad > 0.0)) {
    throw std::invalid_argument(
        "SwitchbotSimOptions: expected observer_duty_sd > 0 and observer_tilt_sd_rad > 0, got " +
        std::to_string(observer_duty_sd) + ", " + std::to_string(observer_tilt_sd_rad));
  }
}

ScenarioResult simulateSwitchbot(const SwitchbotParameters& p, const SwitchbotSimOptions& o) {
  o.validate();
  ScenarioResult r = o.scenario == SwitchbotScenario::kStand ? stand(p, o) : moonwalk(p, o);
  r.platform = "switchbot";
  r.ideal_sensors = o.ideal_sensors;
  r.seed = o.seed;
  r.scenario = scenarioName(o.scenario);
  if (o.scenario == SwitchbotScenario::kStand) {
    r.q_names = {"x", "phi", "alpha", "gamma", "theta"};
    r.u_names = {"u_P", "u_K", "u_H"};
  } else {
    r.q_names = {"phi_R", "phi_L", "alpha_R", "alpha_L", "gamma_R", "gamma_L", "theta"};
    r.u_names = {"u_P_R", "u_P_L", "u_K_R", "u_K_L", "u_H_R", "u_H_L"};
  }
  r.verdict = evaluateEndCondition(r.end, r.run);
  r.skeleton = skeletonOf(o.scenario, p);
  return r;
}

}  // namespace rapid::robots
