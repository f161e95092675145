#include "robots/mip_sim.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <stdexcept>

#include <boost/numeric/odeint.hpp>

#include "base/check.h"
#include "base/numeric.h"
#include "robots/estimation.h"
#include "robots/switched_sim.h"

namespace rapid::robots {

namespace {

constexpr base::FieldsOf kMipSimOptionFields{"MipSimOptions"};

using base::kRadPerDeg;

using OdeState = std::array<double, 4>;

/// Push force at time t (N).
double pushAt(const MipSimOptions& o, double t) {
  if (o.scenario != MipScenario::kPush) return 0.0;
  return (t >= o.push_start_s && t < o.push_start_s + o.push_duration_s) ? o.push_force_n : 0.0;
}

double referencePhi(const MipSimOptions& o, double t, double wheel_radius_m) {
  if (o.scenario != MipScenario::kDrive) return 0.0;
  const double start = 0.5;
  const double s = std::clamp((t - start) / o.drive_ramp_s, 0.0, 1.0);
  return -(o.drive_distance_m * s) / wheel_radius_m;  // x = −rφ (no slip)
}

}  // namespace

MipScenario parseMipScenario(std::string_view name) {
  if (name == "tilt") return MipScenario::kTilt;
  if (name == "push") return MipScenario::kPush;
  if (name == "drive") return MipScenario::kDrive;
  throw std::invalid_argument("unknown scenario '" + std::string(name) +
                              "': expected tilt, push or drive");
}

Integrator parseIntegrator(std::string_view name) {
  if (name == "rk4") return Integrator::kRk4;
  if (name == "dopri5") return Integrator::kDopri5;
  throw std::invalid_argument("unknown integrator '" + std::string(name) +
                              "': expected rk4 or dopri5");
}

const char* scenarioName(MipScenario s) {
  switch (s) {
    case MipScenario::kTilt:
      return "tilt";
    case MipScenario::kPush:
      return "push";
    case MipScenario::kDrive:
      return "drive";
  }
  return "?";
}

void MipSimOptions::validate() const {
  kMipSimOptionFields.positive(duration_s, "duration_s");
  kMipSimOptionFields.positive(rk4_step_s, "rk4_step_s");
  kMipSimOptionFields.positive(dopri_abs_tol, "dopri_abs_tol");
  kMipSimOptionFields.positive(dopri_rel_tol, "dopri_rel_tol");
  kMipSimOptionFields.positive(crossover_rad_s, "crossover_rad_s");
  kMipSimOptionFields.positive(gyro_lowpass_rad_s, "gyro_lowpass_rad_s");
  kMipSimOptionFields.positive(fall_angle_rad, "fall_angle_rad");
  kMipSimOptionFields.positive(drive_ramp_s, "drive_ramp_s");
  if (push_duration_s < 0.0 || !std::isfinite(push_force_n)) {
    throw std::invalid_argument("MipSimOptions::push: expected a finite force and duration >= 0");
  }
  if (duration_s > 3600.0) {
    throw std::invalid_argument("MipSimOptions::duration_s: expected <= 3600, got " +
                                std::to_string(duration_s));
  }
}

MipSimResult simulateMip(const MipModel& plant, const MipController& controller,
                         const MipSimOptions& o) {
  o.validate();
  const double h = controller.sample_time_s;
  kMipSimOptionFields.positive(h, "controller.sample_time_s");
  const MipParameters& p = plant.parameters();
  const double r = p.wheel_radius_m;
  const auto steps = static_cast<long>(std::llround(o.duration_s / h));
  const int substeps = std::max(1, static_cast<int>(std::lround(h / o.rk4_step_s)));

  NoiseSource noise(o.seed);
  ComplementaryFilter comp(o.crossover_rad_s, h);
  LowPass gyro_lp(o.gyro_lowpass_rad_s, h);
  const QuantizedEncoder encoder{p.encoder_counts_per_rev};

  Eigen::Vector4d x = Eigen::Vector4d::Zero();
  if (o.scenario == MipScenario::kTilt) x(1) = o.initial_tilt_rad;

  MipSimResult res;
  res.wheel_radius_m = r;
  res.chassis_com_m = p.chassis_com_m;
  res.samples.reserve(static_cast<std::size_t>(steps + 1));
  double u = 0.0;
  double xi = 0.0;
  double enc_prev = 0.0;
  double sum_u2 = 0.0;

  ImuMount imu_mount;  // built before the loop: the mount's vectors are its only allocations
  imu_mount.base_x = {{0, -r}};
  imu_mount.links = {{1, o.sensors.accel_height_m}};
  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * h;
    const double ref = referencePhi(o, t, r);
    // --- sensors and estimator ---
    Eigen::Vector4d xe;
    if (o.ideal_sensors) {
      xe = x;
    } else {
      const double push = pushAt(o, t);
      const Eigen::Vector4d xd = plant.derivative(x, u, push);  // accelerations at the sample
      // The accelerometer accel_height_m up the chassis from the axle at x = −rφ.
      const Eigen::Vector2d acc = o.sensors.accel.read(
          imuSpecificForce(imu_mount, x(1), p.gravity_mps2, x.head<2>(), x.tail<2>(), xd.tail<2>()),
          noise);
      const double gyro = o.sensors.gyro.read(x(3), noise);
      const double acc_angle = std::atan2(acc(0), acc(1));
      const double enc = encoder.angleRad(x(0) - x(1));
      if (k == 0) {
        comp.reset(acc_angle);
        gyro_lp.reset(gyro);
        enc_prev = enc;
      }
      const double theta_hat = comp.update(acc_angle, gyro);
      const double thetad_hat = gyro_lp.update(gyro);
      xe << theta_hat + enc, theta_hat, thetad_hat + (enc - enc_prev) / h, thetad_hat;
      enc_prev = enc;
    }
    // --- control law (Appendix B sign: u = K x) ---
    Eigen::Vector4d err = xe;
    err(0) -= ref;
    if (o.integral_action) {
      u = saturateDuty(controller.ki.head<4>().dot(err) + controller.ki(4) * xi);
      xi += h * err(0);  // ξ̇ = φ − φ_ref, eq. 3.11 with C = [1 0 0 0]
    } else {
      u = saturateDuty(controller.k.dot(err));
    }
    MipSample s;
    s.t_s = t;
    s.x = x;
    s.x_est = xe;
    s.reference_phi_rad = ref;
    s.u = u;
    s.push_n = pushAt(o, t);
    res.samples.push_back(s);
    res.max_tilt_rad = std::max(res.max_tilt_rad, std::abs(x(1)));
    res.max_abs_duty = std::max(res.max_abs_duty, std::abs(u));
    sum_u2 += u * u;
    if (std::abs(x(1)) > 1.0 * kRadPerDeg) res.settling_time_s = t;
    if (std::abs(x(1)) > o.fall_angle_rad) {
      res.fell = true;
      break;
    }
    if (k == steps) break;
    // --- plant over [t, t + h) with u held ---
    // The push is held over the period like the duty, at its value at the period's midpoint:
    // exact for a push on the controller's grid (the scenario's 1 s and 0.1 s). Evaluated at the
    // stage times, RK4's last stage of the step before the push (at t + h, where the push has
    // begun) and of its last step (where it has ended) would count it on the wrong side of the
    // edge, a 1e-3 rad error the scipy peer found (docs/benchmarks.md).
    const double push = pushAt(o, t + 0.5 * h);
    auto rhs = [&](const Eigen::Vector4d& state, double /*tt*/) {
      return plant.derivative(state, u, push);
    };
    if (o.integrator == Integrator::kRk4) {
      const double dt = h / substeps;
      for (int i = 0; i < substeps; ++i) {
        const double ti = t + i * dt;
        const Eigen::Vector4d k1 = rhs(x, ti);
        const Eigen::Vector4d k2 = rhs(x + 0.5 * dt * k1, ti + 0.5 * dt);
        const Eigen::Vector4d k3 = rhs(x + 0.5 * dt * k2, ti + 0.5 * dt);
        const Eigen::Vector4d k4 = rhs(x + dt * k3, ti + dt);
        x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      }
      res.integrator_steps += substeps;
    } else {
      namespace odeint = boost::numeric::odeint;
      OdeState st{x(0), x(1), x(2), x(3)};
      auto sys = [&](const OdeState& state, OdeState& ds, double tt) {
        const Eigen::Vector4d d = rhs(Eigen::Vector4d(state[0], state[1], state[2], state[3]), tt);
        for (int i = 0; i < 4; ++i) ds[static_cast<std::size_t>(i)] = d(i);
      };
      auto stepper = odeint::make_controlled(o.dopri_abs_tol, o.dopri_rel_tol,
                                             odeint::runge_kutta_dopri5<OdeState>());
      res.integrator_steps +=
          static_cast<long>(odeint::integrate_adaptive(stepper, sys, st, t, t + h, h / 4.0));
      x = Eigen::Vector4d(st[0], st[1], st[2], st[3]);
    }
    if (!x.allFinite())
      throw std::runtime_error("simulateMip: the state diverged at t = " + std::to_string(t));
  }
  res.rms_duty = std::sqrt(sum_u2 / static_cast<double>(res.samples.size()));
  const MipSample& last = res.samples.back();
  res.final_position_m = -r * last.x(0);
  res.position_error_m =
      res.final_position_m - (o.scenario == MipScenario::kDrive ? o.drive_distance_m : 0.0);
  return res;
}

}  // namespace rapid::robots
