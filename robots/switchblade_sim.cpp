#include "robots/switchblade_sim.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "base/numeric.h"

namespace rapid::robots {

namespace {

using base::kPi;
using base::kRadPerDeg;

/// The balancing IMU (ASSUMED, the seed gives no figures for Switchblade's): the MIP's
/// accelerometer and gyro (robots/mip_sim.h: 0.05 m/s² and 0.005 rad/s white noise per sample,
/// 0.02 m/s² bias on the forward axis, 0.002 rad/s gyro bias) 5 cm up the chassis from the
/// axle, fused by the complementary filter at ω_c = 0.5 rad/s and the 60 rad/s gyro low-pass.
constexpr double kBalanceGyroBiasRadS = 0.002;
ImuFusion balanceImu(const SwitchbladeBalanceModel& model) {
  ImuFusion f;
  f.accel.noise_mps2 = 0.05;
  f.accel.bias_mps2 = Eigen::Vector2d(0.02, 0.0);
  f.gravity_mps2 = model.parameters().g;
  f.mount.base_x = {{0, 1.0}};  // the rolling sprocket at x
  if (model.mode() == BalanceMode::kC) f.mount.links.emplace_back(2, model.parameters().L_0);
  f.mount.links.emplace_back(3, 0.05);  // up the chassis from the main axle
  return f;
}

/// Balancing laws: u = K(x − x*) + u* on x = (q_r, q̇_r) with q_r = (φ, α, θ).
Eigen::VectorXd balanceLaw(const Eigen::MatrixXd& k, const Eigen::VectorXd& u_star,
                           const Eigen::Vector3d& qr_star, const Measurement& m) {
  Eigen::VectorXd x(6);
  x << m.q.tail<3>() - qr_star, m.qd.tail<3>();
  return k * x + u_star;
}

/// Section 5.5.3's sensing (section 4.4's models): θ and θ̇ from the IMU, α − θ from the
/// tread-rotation motor encoder (behind a 192:1 reduction: taken as exact), φ − α from the
/// 5000 CPR tread encoder (quantised, velocity by backward difference). The first coordinate
/// follows from the constraints: x = −rφ balancing (2.25), w = −r(φ − α) − ρ(π/2 − α) perching.
/// Perching's IMU is the white-noise tilt and gyro its Table 5.3 figures were measured with.
Sensing switchbladeSensing(const SwitchbladeSimOptions& o, std::optional<ImuFusion> imu,
                           std::function<void(Measurement&)> derive) {
  if (o.ideal_sensors) return {};
  JointChainSensing chain;
  chain.tilt_index = 3;
  chain.tilt.noise_rad = 0.002;
  chain.gyro.noise_rad_s = 0.005;
  if (imu) chain.gyro.bias_rad_s = kBalanceGyroBiasRadS;
  const bool timed = imu.has_value();
  chain.fusion = std::move(imu);
  chain.joints = {{2, 3, QuantizedEncoder{0.0}, {}, 0.0},
                  {1, 2, QuantizedEncoder{5000.0}, {}, 0.0, timed}};
  chain.derive = std::move(derive);
  return jointChainSensing(4, chain, o.seed);
}

Sensing balanceSensing(const SwitchbladeBalanceModel& model, const SwitchbladeSimOptions& o) {
  const double r = model.parameters().r;
  return switchbladeSensing(o, balanceImu(model), [r](Measurement& m) {
    m.q(0) = -r * m.q(1);
    m.qd(0) = -r * m.qd(1);
  });
}

Sensing perchSensing(const SwitchbladePerchModel& model, const SwitchbladeSimOptions& o) {
  const double rho = model.parameters().rho, r = model.parameters().r;
  return switchbladeSensing(o, std::nullopt, [rho, r](Measurement& m) {
    const double tread = m.q(1) - m.q(2), tread_rate = m.qd(1) - m.qd(2);
    m.q(0) = -r * tread - rho * (kPi / 2 - m.q(2));
    m.qd(0) = -r * tread_rate + rho * m.qd(2);
  });
}

ScenarioResult upright(const SwitchbladeParameters& p, const SwitchbladeSimOptions& o) {
  auto model = std::make_shared<SwitchbladeBalanceModel>(p, BalanceMode::kV);
  const ScheduledController c = designVBalance(*model);
  const GainPoint& g = c.points.front();
  const Eigen::Vector4d q0 =
      model->fullPositions(Eigen::Vector3d(0.0, kPi / 2, -15.0 * kRadPerDeg));
  const SwitchedState s0 = model->plant().restState(q0, true);  // the tread lies on the ground
  ControlLaw law = [g](double, const Measurement& m, Eigen::VectorXd& ref) {
    ref = Eigen::Vector4d::Zero();
    return balanceLaw(g.k, g.u, Eigen::Vector3d(g.qr), m);
  };
  StopRule fall = [](double, const SwitchedState& s) -> std::optional<std::string> {
    if (std::abs(s.q(3)) > 85.0 * kRadPerDeg)
      return std::string("fell: the chassis reached the ground");
    return std::nullopt;
  };
  ClosedLoopOptions lo;
  lo.duration_s = o.duration_s > 0 ? o.duration_s : o.defaultDuration();
  ScenarioResult r;
  r.run = runClosedLoop(model->plant(), s0, law, lo, balanceSensing(*model, o), fall);
  r.end.description = "V-balanced: |alpha|, |theta| < 2 deg and alphad, thetad < 0.05 rad/s RMS";
  r.end.hold_s = 1.0;
  r.end.holds = [](const ClosedLoopSample& s) {
    return std::abs(s.q(2)) < 2 * kRadPerDeg && std::abs(s.q(3)) < 2 * kRadPerDeg;
  };
  r.end.settling = [](const ClosedLoopSample& s) -> Eigen::VectorXd { return s.qd.segment<2>(2); };
  r.end.settling_rms_below = kAtRestRateRmsRadS;
  r.metrics.emplace_back("max_abs_u_S", maxAbsOver(r.run, 0, [](const auto& s) { return s.u(0); }));
  r.metrics.emplace_back("max_abs_u_T", maxAbsOver(r.run, 0, [](const auto& s) { return s.u(1); }));
  double lift_off = -1.0;
  for (const auto& s : r.run.samples) {
    if (!(s.modes & 1u)) {
      lift_off = s.t_s;
      break;
    }
  }
  r.metrics.emplace_back("tread_lift_off_s", lift_off);
  r.metrics.emplace_back("final_x_m", r.run.samples.back().q(0));
  return r;
}

ScenarioResult cRotate(const SwitchbladeParameters& p, const SwitchbladeSimOptions& o) {
  auto model = std::make_shared<SwitchbladeBalanceModel>(p, BalanceMode::kC);
  const ScheduledController c = designCBalance(*model);
  const double target = o.c_target_rad, t0 = 1.0, dur = o.c_rotation_s;
  const SwitchedState s0 = model->plant().restState(Eigen::Vector4d::Zero(), false);
  ControlLaw law = [c, model, target, t0, dur](double t, const Measurement& m,
                                               Eigen::VectorXd& ref) {
    const double theta_star = target * cosineRamp(t, t0, dur);
    Eigen::VectorXd qr, u;
    Eigen::MatrixXd k;
    c.at(std::abs(theta_star), qr, u, k);  // section 3.2.2: interpolated by |θ*|
    if (theta_star < 0) u = -u;            // mirror image of the tabulated posture
    const Eigen::Vector3d qr_star(0.0, model->cAlphaStar(theta_star), theta_star);
    ref = model->fullPositions(qr_star);
    return balanceLaw(k, u, qr_star, m);
  };
  StopRule fall = [](double, const SwitchedState& s) -> std::optional<std::string> {
    if (std::abs(s.q(2)) > 60.0 * kRadPerDeg) return std::string("fell: the treads tipped over");
    return std::nullopt;
  };
  ClosedLoopOptions lo;
  lo.duration_s = o.duration_s > 0 ? o.duration_s : o.defaultDuration();
  ScenarioResult r;
  r.run = runClosedLoop(model->plant(), s0, law, lo, balanceSensing(*model, o), fall);
  const double alpha_end = model->cAlphaStar(target);
  // The balanced posture, as upright's: the sprocket rate is left out, because balancing on
  // sensors moves the base (φ̇ 0.06 rad/s RMS, 2.6 mm/s, at rest on the fused IMU: the estimate's
  // noise is corrected by rolling; robots/README.md, Maneuvers). Its RMS is reported.
  r.end.description =
      "chassis at the target: |theta - target|, |alpha - alpha*| < 2 deg, alphad, thetad "
      "< 0.05 rad/s RMS";
  r.end.hold_s = 1.0;
  r.end.holds = [target, alpha_end](const ClosedLoopSample& s) {
    return std::abs(s.q(3) - target) < 2 * kRadPerDeg &&
           std::abs(s.q(2) - alpha_end) < 2 * kRadPerDeg;
  };
  r.end.settling = [](const ClosedLoopSample& s) -> Eigen::VectorXd { return s.qd.segment<2>(2); };
  r.end.settling_rms_below = kAtRestRateRmsRadS;
  r.metrics.emplace_back("target_theta_rad", target);
  r.metrics.emplace_back("alpha_star_at_target_rad", alpha_end);
  r.metrics.emplace_back("max_tracking_error_theta_rad", maxAbsOver(r.run, 0, [](const auto& s) {
                           return s.q(3) - s.reference(3);
                         }));
  r.metrics.emplace_back("max_abs_u_T", maxAbsOver(r.run, 0, [](const auto& s) { return s.u(1); }));
  r.metrics.emplace_back(
      "rms_sprocket_rate_last_1s_rad_s",
      rmsOver(r.run, lo.duration_s - 1.0, [](const auto& s) { return s.qd(1); }));
  return r;
}

ScenarioResult perch(const SwitchbladeParameters& p, const SwitchbladeSimOptions& o) {
  auto model = std::make_shared<SwitchbladePerchModel>(p);
  const bool hold = o.scenario == SwitchbladeScenario::kPerchHold;
  const double alpha_star = hold ? kPi / 2 : o.climb_alpha_rad;
  std::vector<double> phis;
  double w_end = 0.0;
  if (hold) {
    // Centre of mass over the edge horizontally: m w* = m_C L_C + m_T L_T (eq. 3.7, θ* = π/2).
    w_end = (p.m_C * p.L_C + p.m_T * p.L_T) / p.totalMass();
    phis.push_back(model->phiForContact(w_end, alpha_star));
  } else {
    w_end = o.climb_w_end_m;
    const double phi_s = model->phiForContact(o.climb_w_start_m, alpha_star);
    const double phi_f = model->phiForContact(o.climb_w_end_m, alpha_star);
    for (int i = 0; i < 5; ++i) phis.push_back(phi_s + (phi_f - phi_s) * i / 4.0);
  }
  const ScheduledController c = designPerch(*model, alpha_star, phis);
  const double phi_start = phis.front(), phi_end = phis.back();
  const double t0 = 1.0, climb = o.climb_s, h = c.sample_time_s;
  Eigen::Vector3d qr0(phi_start, alpha_star, model->thetaStar(phi_start, alpha_star));
  if (hold) qr0(0) -= 0.01 / p.r;  // start 1 cm off the balance point, stuck (TC)
  const SwitchedState s0 = model->plant().restState(model->fullPositions(qr0), true);
  auto xi = std::make_shared<Eigen::Vector2d>(Eigen::Vector2d::Zero());
  const SwitchbladeSimOptions opt = o;
  ControlLaw law = [c, model, hold, alpha_star, phi_start, phi_end, t0, climb, h, xi, opt](
                       double t, const Measurement& m, Eigen::VectorXd& ref) {
    const double phi_star =
        hold ? phi_start : phi_start + (phi_end - phi_start) * cosineRamp(t, t0, climb);
    Eigen::VectorXd qr, u_star;
    Eigen::MatrixXd k;
    c.at(phi_star, qr, u_star, k);
    if (hold) k.col(3) *= opt.phid_gain_scale;  // section 5.5.3: φ̇ gain decreased 40 %
    const Eigen::Vector3d qr_star(phi_star, alpha_star, model->thetaStar(phi_star, alpha_star));
    ref = model->fullPositions(qr_star);
    Eigen::VectorXd xbar(8);
    xbar << m.q.tail<3>() - qr_star, m.qd.tail<3>(), *xi;
    const Eigen::VectorXd u_tilde = k * xbar;
    // Eq. 3.10: saturated steep line in ũ, the tread part divided by sin α.
    const double uf1 =
        frictionCompensation(u_tilde(0), opt.a_s, opt.b_s) / std::max(std::sin(m.q(2)), 0.05);
    const double uf2 = frictionCompensation(u_tilde(1), opt.a_t, opt.b_t);
    // ξ̇ of eq. 3.11: (φ − α) − (φ* − α*), (α − θ) − (α* − θ*).
    (*xi)(0) += h * ((m.q(1) - m.q(2)) - (qr_star(0) - qr_star(1)));
    (*xi)(1) += h * ((m.q(2) - m.q(3)) - (qr_star(1) - qr_star(2)));
    return (u_tilde + u_star + Eigen::Vector2d(uf1, uf2)).eval();
  };
  const double tread = o.tread_length_m;
  StopRule fall = [alpha_star, tread](double,
                                      const SwitchedState& s) -> std::optional<std::string> {
    if (s.q(0) < 0.0 || s.q(0) > tread) return std::string("the edge left the tread");
    if (std::abs(s.q(2) - alpha_star) > 0.7) return std::string("fell off the edge");
    return std::nullopt;
  };
  ClosedLoopOptions lo;
  lo.duration_s = o.duration_s > 0 ? o.duration_s : o.defaultDuration();
  ScenarioResult r;
  r.run = runClosedLoop(model->plant(), s0, law, lo, perchSensing(*model, o), fall);
  const double theta_end = model->thetaStar(phi_end, alpha_star);
  auto tread_error = [](const ClosedLoopSample& s) {
    return (s.q(1) - s.q(2)) - (s.reference(1) - s.reference(2));
  };
  if (hold) {
    r.end.description =
        "stayed perched: |(phi - alpha) - (phi* - alpha*)| < 0.25 rad and "
        "|theta - theta*| < 10 deg from t = 1 s to the end";
    r.end.hold_s = lo.duration_s - 1.0;
    r.end.holds = [tread_error, theta_end](const ClosedLoopSample& s) {
      return std::abs(tread_error(s)) < 0.25 && std::abs(s.q(3) - theta_end) < 10 * kRadPerDeg;
    };
    const double from = 2.0;  // Table 5.3 statistics after the start-up transient
    r.metrics.emplace_back("a_S", o.a_s);
    r.metrics.emplace_back("rms_tread_error_rad", rmsOver(r.run, from, tread_error));
    r.metrics.emplace_back("rms_tread_speed_rad_s",
                           rmsOver(r.run, from, [](const auto& s) { return s.qd(1) - s.qd(2); }));
    r.metrics.emplace_back("rms_u1", rmsOver(r.run, from, [](const auto& s) { return s.u(0); }));
    r.metrics.emplace_back("max_abs_tread_speed_rad_s", maxAbsOver(r.run, from, [](const auto& s) {
                             return s.qd(1) - s.qd(2);
                           }));
  } else {
    // Stick-slip hunting goes on at the top (as in Fig. 5.13), so no bound on the rates.
    r.end.description = "at the top of the climb: |w - w_end| < 1 cm and |theta - theta*| < 5 deg";
    r.end.hold_s = 2.0;
    r.end.holds = [w_end, theta_end](const ClosedLoopSample& s) {
      return std::abs(s.q(0) - w_end) < 0.01 && std::abs(s.q(3) - theta_end) < 5 * kRadPerDeg;
    };
    r.metrics.emplace_back("w_end_m", w_end);
    r.metrics.emplace_back("rms_tread_error_rad", rmsOver(r.run, 0.0, tread_error));
    r.metrics.emplace_back("max_abs_u1",
                           maxAbsOver(r.run, 0, [](const auto& s) { return s.u(0); }));
  }
  long stuck = 0;
  for (const auto& s : r.run.samples) stuck += (s.modes & 1u) ? 1 : 0;
  r.metrics.emplace_back("tread_stiction_fraction",
                         static_cast<double>(stuck) / static_cast<double>(r.run.samples.size()));
  r.metrics.emplace_back("mode_changes", static_cast<double>(r.run.mode_changes));
  return r;
}

SkeletonFunction skeletonOf(SwitchbladeScenario s, const SwitchbladeParameters& p,
                            double tread_length) {
  using Lines = std::vector<std::vector<Eigen::Vector2d>>;
  if (s == SwitchbladeScenario::kUpright) {
    return [p](const Eigen::VectorXd& q) {
      const Eigen::Vector2d axle(q(0), p.r);
      return Lines{{alongLink(axle, 2 * p.L_T, q(2)), axle, alongLink(axle, 2 * p.L_C, q(3))}};
    };
  }
  if (s == SwitchbladeScenario::kCRotate) {
    return [p](const Eigen::VectorXd& q) {
      const Eigen::Vector2d foot(q(0), p.r), axle = alongLink(foot, p.L_0, q(2));
      return Lines{{foot, axle, alongLink(axle, 2 * p.L_C, q(3))}};
    };
  }
  return [p, tread_length](const Eigen::VectorXd& q) {
    const double w = q(0), a = q(2), rr = p.r + p.rho;
    const Eigen::Vector2d axle(w * std::sin(a) + rr * std::cos(a),
                               rr * std::sin(a) - w * std::cos(a));
    const Eigen::Vector2d step_top(0.0, p.rho);
    return Lines{{Eigen::Vector2d(-p.rho, -0.3), Eigen::Vector2d(-p.rho, 0.0), step_top,
                  Eigen::Vector2d(0.4, p.rho)},
                 {axle, alongLink(axle, tread_length, a)},
                 {axle, alongLink(axle, 2 * p.L_C, q(3))}};
  };
}

}  // namespace

SwitchbladeScenario parseSwitchbladeScenario(std::string_view name) {
  if (name == "upright") return SwitchbladeScenario::kUpright;
  if (name == "c-rotate") return SwitchbladeScenario::kCRotate;
  if (name == "perch-hold") return SwitchbladeScenario::kPerchHold;
  if (name == "perch-climb") return SwitchbladeScenario::kPerchClimb;
  throw std::invalid_argument("unknown scenario '" + std::string(name) +
                              "': expected upright, c-rotate, perch-hold or perch-climb");
}

const char* scenarioName(SwitchbladeScenario s) {
  switch (s) {
    case SwitchbladeScenario::kUpright:
      return "upright";
    case SwitchbladeScenario::kCRotate:
      return "c-rotate";
    case SwitchbladeScenario::kPerchHold:
      return "perch-hold";
    case SwitchbladeScenario::kPerchClimb:
      return "perch-climb";
  }
  return "?";
}

std::string switchbladeScenarioHelp() {
  return "  upright      lying (alpha = 90 deg, theta = -15 deg) to V-balanced (Fig. 3.1); ends\n"
         "               when |alpha|, |theta| < 2 deg for 1 s, their rates < 0.05 rad/s RMS\n"
         "  c-rotate     C-balancing, chassis rotated 0 -> --c-target-deg (default 180); ends\n"
         "               within 2 deg of the target for 1 s, alpha and theta rates < 0.05 rad/s "
         "RMS\n"
         "  perch-hold   horizontal on a narrow beam with stiction (Table 5.3); ends perched\n"
         "               (tread error < 0.25 rad, |theta - theta*| < 10 deg) from 1 s to the end\n"
         "  perch-climb  climb a step edge, w 0.02 -> 0.12 m at alpha* = 120 deg in 10 s; ends\n"
         "               within 1 cm of w_end and 5 deg of theta* for 2 s\n";
}

double SwitchbladeSimOptions::defaultDuration() const {
  switch (scenario) {
    case SwitchbladeScenario::kUpright:
      return 8.0;
    case SwitchbladeScenario::kCRotate:
      return 1.0 + c_rotation_s + 4.0;
    case SwitchbladeScenario::kPerchHold:
      return 20.0;
    case SwitchbladeScenario::kPerchClimb:
      return 1.0 + climb_s + 5.0;
  }
  return 10.0;
}

void SwitchbladeSimOptions::validate() const {
  auto check = [](bool ok, const char* field, double v) {
    if (!ok) {
      throw std::invalid_argument(std::string("SwitchbladeSimOptions::") + field +
                                  ": out of range, got " + std::to_string(v));
    }
  };
  check(duration_s >= 0.0 && duration_s <= 600.0, "duration_s", duration_s);
  check(std::abs(c_target_rad) <= kPi, "c_target_rad", c_target_rad);
  check(c_rotation_s > 0.0, "c_rotation_s", c_rotation_s);
  check(a_s >= 0.0 && a_s <= 1.0, "a_s", a_s);
  check(a_t >= 0.0 && a_t <= 1.0, "a_t", a_t);
  check(b_s > 0.0, "b_s", b_s);
  check(b_t > 0.0, "b_t", b_t);
  check(phid_gain_scale >= 0.0 && phid_gain_scale <= 2.0, "phid_gain_scale", phid_gain_scale);
  check(climb_s > 0.0, "climb_s", climb_s);
  check(climb_w_start_m > 0.0 && climb_w_end_m > climb_w_start_m && climb_w_end_m < tread_length_m,
        "climb_w_end_m", climb_w_end_m);
}

ScenarioResult simulateSwitchblade(const SwitchbladeParameters& v, const SwitchbladeParameters& c,
                                   const SwitchbladeParameters& perch_p,
                                   const SwitchbladeSimOptions& o) {
  o.validate();
  ScenarioResult r;
  switch (o.scenario) {
    case SwitchbladeScenario::kUpright:
      r = upright(v, o);
      break;
    case SwitchbladeScenario::kCRotate:
      r = cRotate(c, o);
      break;
    case SwitchbladeScenario::kPerchHold:
    case SwitchbladeScenario::kPerchClimb:
      r = perch(perch_p, o);
      break;
  }
  r.platform = "switchblade";
  r.ideal_sensors = o.ideal_sensors;
  r.seed = o.seed;
  r.scenario = scenarioName(o.scenario);
  const bool perching = o.scenario == SwitchbladeScenario::kPerchHold ||
                        o.scenario == SwitchbladeScenario::kPerchClimb;
  r.q_names = perching ? std::vector<std::string>{"w", "phi", "alpha", "theta"}
                       : std::vector<std::string>{"x", "phi", "alpha", "theta"};
  r.u_names = {"u_S", "u_T"};
  r.verdict = evaluateEndCondition(r.end, r.run);
  const SwitchbladeParameters& drawn =
      perching ? perch_p : (o.scenario == SwitchbladeScenario::kCRotate ? c : v);
  r.skeleton = skeletonOf(o.scenario, drawn, o.tread_length_m);
  return r;
}

}  // namespace rapid::robots
