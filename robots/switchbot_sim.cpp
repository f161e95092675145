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

namespace rapid::robots {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

double ramp(double t, double t0, double duration) {
  const double s = std::clamp((t - t0) / duration, 0.0, 1.0);
  return 0.5 * (1.0 - std::cos(kPi * s));
}

/// The Switchbot's sensing (SwitchbotSimOptions::sensors): the IMU on the body θ, then hip and
/// knee potentiometers and the like-edge timed pulley encoder down each leg. `legs` lists each
/// leg's (φ, α, γ) indices; the IMU sits `kImuHeightM` up the body from the hip of the first leg,
/// whose pulley is at x = `base_x` (coordinate, coefficient). `knee_centre_rad` is the relative
/// knee angle α − γ at the middle of its travel, where the pot's mid-travel is mounted.
constexpr double kImuHeightM = 0.05;  // ASSUMED, as the MIP's
Sensing switchbotSensing(const SwitchbotParameters& p, int n, int theta,
                         const std::vector<std::array<int, 3>>& legs, std::pair<int, double> base_x,
                         double knee_centre_rad, const SwitchbotSimOptions& o,
                         std::function<void(Measurement&)> derive) {
  if (!o.sensors) return {};
  const QuantizedEncoder pulley{2400.0};
  PotentiometerModel pot;
  pot.travel_rad = 300.0 * kDeg;
  pot.adc_bits = 12;
  pot.noise_lsb = 1.0;
  JointChainSensing chain;
  chain.tilt_index = theta;
  chain.gyro.noise_rad_s = 0.005;
  chain.gyro.bias_rad_s = 0.002;
  ImuFusion imu;
  imu.accel.noise_mps2 = 0.05;
  imu.accel.bias_mps2 = Eigen::Vector2d(0.02, 0.0);
  imu.gravity_mps2 = p.g;
  imu.mount.base_x = {base_x};
  imu.mount.links = {{legs.front()[1], p.L_K}, {legs.front()[2], p.L_H}, {theta, kImuHeightM}};
  chain.fusion = imu;
  for (const auto& leg : legs) {
    const int phi = leg[0], alpha = leg[1], gamma = leg[2];
    chain.joints.push_back({gamma, theta, {}, pot, 0.0});
    chain.joints.push_back({alpha, gamma, {}, pot, knee_centre_rad});
    chain.joints.push_back({phi, alpha, pulley, {}, 0.0, true});
  }
  chain.derive = std::move(derive);
  return jointChainSensing(n, chain, o.seed);
}

ScenarioResult stand(const SwitchbotParameters& p, const SwitchbotSimOptions& o) {
  auto model = std::make_shared<Switchbot4Model>(p);
  const StandDesignOptions d;
  const ScheduledController c = designStand(*model, d);
  auto pose = [model, d](double s) {
    const double alpha = kPi / 2 + s * (d.alpha_end_rad - kPi / 2);
    const double theta = -kPi / 2 * (1.0 - s);
    return Eigen::Vector4d(0.0, alpha, model->gammaStar(alpha, theta), theta);
  };
  const SwitchedState s0 = model->plant().restState(model->fullPositions(pose(0.0)), true);
  const double t0 = 1.0, dur = o.stand_s;
  ControlLaw law = [c, model, pose, t0, dur](double t, const Measurement& m, Eigen::VectorXd& ref) {
    const double s = ramp(t, t0, dur);
    Eigen::VectorXd qr, u;
    Eigen::MatrixXd k;
    c.at(s, qr, u, k);
    const Eigen::Vector4d qr_star = pose(s);
    ref = model->fullPositions(qr_star);
    Eigen::VectorXd x(8);
    x << m.q.tail<4>() - qr_star, m.qd.tail<4>();
    return (k * x + u).eval();  // u = K_LUT(x − x*) + u* (section 3.2.4)
  };
  StopRule fall = [](double, const SwitchedState& s) -> std::optional<std::string> {
    if (std::abs(s.q(4)) > 100 * kDeg || std::abs(s.q(2)) > 100 * kDeg) {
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
      "standing: alpha, gamma, theta within 2 deg of the standing pose, rates "
      "< 0.05 rad/s";
  r.end.hold_s = 1.0;
  r.end.holds = [end](const ClosedLoopSample& s) {
    return (s.q.segment<3>(2) - end.tail<3>()).cwiseAbs().maxCoeff() < 2 * kDeg &&
           s.qd.segment<3>(2).cwiseAbs().maxCoeff() < 0.05;
  };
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
  return r;
}

ScenarioResult moonwalk(const SwitchbotParameters& p, const SwitchbotSimOptions& o) {
  auto model = std::make_shared<Switchbot7Model>(p);
  auto half = std::make_shared<Switchbot4Model>(p, true);
  const ScheduledController c = designMoonwalk(*half);
  const double amp = o.moonwalk_amplitude_rad, period = o.moonwalk_period_s, t0 = 1.0;
  const double t_end = t0 + period * o.moonwalk_cycles;
  auto alpha_r_star = [amp, period, t0, t_end](double t) {
    return (t < t0 || t > t_end) ? 0.0 : amp * std::sin(2 * kPi * (t - t0) / period);
  };
  const SwitchedState s0 = model->plant().restState(Eigen::VectorXd::Zero(7), false);
  ControlLaw law = [c, model, half, alpha_r_star](double t, const Measurement& m,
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
      Eigen::VectorXd x(8);
      x << m.q(phi) - ref(phi), m.q(alpha) - ref(alpha), m.q(gamma) - ref(gamma), m.q(6), m.qd(phi),
          m.qd(alpha), m.qd(gamma), m.qd(6);
      const Eigen::VectorXd uh = k * x + us;
      u(side) = uh(0);      // pulley
      u(2 + side) = uh(1);  // knee
      u(4 + side) = uh(2);  // hip
    }
    return u;
  };
  StopRule fall = [](double, const SwitchedState& s) -> std::optional<std::string> {
    if (std::abs(s.q(6)) > 60 * kDeg) return std::string("fell");
    return std::nullopt;
  };
  ClosedLoopOptions lo;
  lo.duration_s = o.duration_s > 0 ? o.duration_s : o.defaultDuration();
  ScenarioResult r;
  r.run =
      runClosedLoop(model->plant(), s0, law, lo,
                    switchbotSensing(p, 7, 6, {{0, 2, 4}, {1, 3, 5}}, {0, -p.r}, 0.0, o, {}), fall);
  r.end.description =
      "moonwalk done: every cycle run, then alpha_R, alpha_L, theta within 2 deg "
      "of 0 and rates < 0.05 rad/s, constraint drift < 1e-6 m";
  r.end.hold_s = 1.0;
  auto m7 = model;
  r.end.holds = [m7, t_end](const ClosedLoopSample& s) {
    return s.t_s > t_end && std::abs(s.q(2)) < 2 * kDeg && std::abs(s.q(3)) < 2 * kDeg &&
           std::abs(s.q(6)) < 2 * kDeg && s.qd.tail<5>().cwiseAbs().maxCoeff() < 0.05 &&
           m7->constraintResidual(s.q).cwiseAbs().maxCoeff() < 1e-6;
  };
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
  return r;
}

Eigen::Vector2d along(const Eigen::Vector2d& from, double length, double angle) {
  return from + length * Eigen::Vector2d(-std::sin(angle), std::cos(angle));
}

SkeletonFunction skeletonOf(SwitchbotScenario s, const SwitchbotParameters& p) {
  using Lines = std::vector<std::vector<Eigen::Vector2d>>;
  if (s == SwitchbotScenario::kStand) {
    return [p](const Eigen::VectorXd& q) {
      const Eigen::Vector2d pulley(q(0), p.r), knee = along(pulley, p.L_K, q(2)),
                                               hip = along(knee, p.L_H, q(3));
      return Lines{{pulley, knee, hip, along(hip, 2 * p.L_B, q(4))}};
    };
  }
  return [p](const Eigen::VectorXd& q) {
    const Eigen::Vector2d pr(-p.r * q(0), p.r), kr = along(pr, p.L_K, q(2)),
                                                hip = along(kr, p.L_H, q(4));
    const Eigen::Vector2d kl = along(hip, -p.L_H, q(5)), pl = along(kl, -p.L_K, q(3));
    return Lines{{pr, kr, hip}, {hip, kl, pl}, {hip, along(hip, 2 * p.L_B, q(6))}};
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
         "            alpha, gamma, theta within 2 deg of the standing pose, rates < 0.05 rad/s,\n"
         "            for 1 s\n"
         "  moonwalk  legs pivoting alternately (7-DOF, Udwadia-Kalaba, decentralized 5-point\n"
         "            schedule); ends after the cycles with alpha_R, alpha_L, theta within 2 deg\n"
         "            of 0, rates < 0.05 rad/s and constraint drift < 1e-6 m, for 1 s\n";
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
}

ScenarioResult simulateSwitchbot(const SwitchbotParameters& p, const SwitchbotSimOptions& o) {
  o.validate();
  ScenarioResult r = o.scenario == SwitchbotScenario::kStand ? stand(p, o) : moonwalk(p, o);
  r.platform = "switchbot";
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
