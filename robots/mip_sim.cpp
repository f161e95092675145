#include "robots/mip_sim.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <random>
#include <sstream>
#include <stdexcept>

#include <boost/numeric/odeint.hpp>
#include <nlohmann/json.hpp>

#include "base/check.h"
#include "robots/estimation.h"

namespace rapid::robots {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

void requirePositive(double v, const char* field) {
  base::require(std::string("MipSimOptions.") + field, v, base::Range::positive());
}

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
  requirePositive(duration_s, "duration_s");
  requirePositive(rk4_step_s, "rk4_step_s");
  requirePositive(dopri_abs_tol, "dopri_abs_tol");
  requirePositive(dopri_rel_tol, "dopri_rel_tol");
  requirePositive(crossover_rad_s, "crossover_rad_s");
  requirePositive(gyro_lowpass_rad_s, "gyro_lowpass_rad_s");
  requirePositive(fall_angle_rad, "fall_angle_rad");
  requirePositive(drive_ramp_s, "drive_ramp_s");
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
  requirePositive(h, "controller.sample_time_s");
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
      const double th = x(1), thd = x(3), thdd = xd(3);
      const double xdd = -r * xd(2);
      const double d = o.sensors.accel_height_m;
      const double ax = xdd - d * (thdd * std::cos(th) - thd * thd * std::sin(th));
      const double ay = -d * (thdd * std::sin(th) + thd * thd * std::cos(th));
      const double fx = ax, fy = ay + p.gravity_mps2;  // specific force = a − g_vec
      const Eigen::Vector2d acc = o.sensors.accel.read(
          {fx * std::cos(th) + fy * std::sin(th), -fx * std::sin(th) + fy * std::cos(th)}, noise);
      const double gyro = o.sensors.gyro.read(thd, noise);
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
    if (std::abs(x(1)) > 1.0 * kDeg) res.settling_time_s = t;
    if (std::abs(x(1)) > o.fall_angle_rad) {
      res.fell = true;
      break;
    }
    if (k == steps) break;
    // --- plant over [t, t + h) with u held ---
    auto rhs = [&](const Eigen::Vector4d& state, double tt) {
      return plant.derivative(state, u, pushAt(o, tt));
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

std::string mipTrajectoryCsv(const MipSimResult& result) {
  std::ostringstream out;
  out << std::setprecision(9);
  out << "t_s,phi_rad,theta_rad,phid_rad_s,thetad_rad_s,x_m,phi_est_rad,theta_est_rad,"
         "phid_est_rad_s,thetad_est_rad_s,phi_ref_rad,u,push_n\n";
  for (const MipSample& s : result.samples) {
    out << s.t_s << ',' << s.x(0) << ',' << s.x(1) << ',' << s.x(2) << ',' << s.x(3) << ','
        << -result.wheel_radius_m * s.x(0) << ',' << s.x_est(0) << ',' << s.x_est(1) << ','
        << s.x_est(2) << ',' << s.x_est(3) << ',' << s.reference_phi_rad << ',' << s.u << ','
        << s.push_n << '\n';
  }
  return out.str();
}

std::string mipAnimationHtml(const MipSimResult& result, const MipParameters& parameters) {
  nlohmann::json data;
  data["r"] = parameters.wheel_radius_m;
  data["lc"] = parameters.chassis_com_m;
  data["mc"] = parameters.chassis_mass_kg;
  data["mw"] = parameters.wheel_mass_kg;
  data["name"] = parameters.name;
  auto& frames = data["frames"] = nlohmann::json::array();
  // 25 frames per second from 100 Hz data, as Appendix C (fpl = 4).
  const std::size_t stride = std::max<std::size_t>(
      1, result.samples.size() > 1 ? static_cast<std::size_t>(std::lround(
                                         0.04 / (result.samples[1].t_s - result.samples[0].t_s)))
                                   : 1);
  for (std::size_t i = 0; i < result.samples.size(); i += stride) {
    const MipSample& s = result.samples[i];
    frames.push_back({s.t_s, s.x(0), s.x(1), s.u, s.push_n});
  }
  std::string html = R"HTML(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>rapid sim mip</title>
<style>body{font-family:sans-serif;margin:1em}canvas{border:1px solid #ccc}</style></head>
<body><h3 id="title"></h3><canvas id="c" width="720" height="480"></canvas><br>
<button id="play">pause</button> <input id="seek" type="range" min="0" value="0" style="width:600px">
<p>Green: chassis (axle to centre of mass and beyond), green dot: chassis centre of mass, black
dot: total centre of mass, blue: wheel with a red marker, orange ring: control effort |u|
(radius grows with |u|, as Appendix C), red arrow: push.</p>
<script>
const D = )HTML";
  html += data.dump();
  html += R"HTML(;
const c = document.getElementById('c'), g = c.getContext('2d');
const seek = document.getElementById('seek'), play = document.getElementById('play');
document.getElementById('title').textContent = D.name;
seek.max = D.frames.length - 1;
const xs = D.frames.map(f => -D.r * f[1]);
const xmin = Math.min(...xs) - 2 * D.lc - D.r, xmax = Math.max(...xs) + 2 * D.lc + D.r;
const span = Math.max(xmax - xmin, 4 * (D.r + D.lc));
const scale = Math.min(c.width / span, c.height / (2.5 * (2 * D.r + 2 * D.lc)));
const X = x => (x - xmin) * scale + (c.width - (xmax - xmin) * scale) / 2;
const Y = y => c.height - 40 - y * scale;
let i = 0, running = true;
function draw() {
  const [t, phi, th, u, push] = D.frames[i];
  const x = -D.r * phi, yw = D.r;
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = '#000'; g.beginPath(); g.moveTo(0, Y(0)); g.lineTo(c.width, Y(0)); g.stroke();
  g.strokeStyle = '#00f'; g.lineWidth = 2; g.beginPath();
  g.arc(X(x), Y(yw), D.r * scale, 0, 2 * Math.PI); g.stroke();
  g.fillStyle = '#f00'; g.beginPath();
  g.arc(X(x - D.r * Math.sin(phi)), Y(yw + D.r * Math.cos(phi)), 4, 0, 2 * Math.PI); g.fill();
  const xc = x - D.lc * Math.sin(th), yc = yw + D.lc * Math.cos(th);
  g.strokeStyle = '#080'; g.lineWidth = 4; g.beginPath(); g.moveTo(X(x), Y(yw));
  g.lineTo(X(x - 2 * D.lc * Math.sin(th)), Y(yw + 2 * D.lc * Math.cos(th))); g.stroke();
  g.fillStyle = '#080'; g.beginPath(); g.arc(X(xc), Y(yc), 7, 0, 2 * Math.PI); g.fill();
  const m = D.mc + D.mw, xcm = (D.mw * x + D.mc * xc) / m, ycm = (D.mw * yw + D.mc * yc) / m;
  g.fillStyle = '#000'; g.beginPath(); g.arc(X(xcm), Y(ycm), 5, 0, 2 * Math.PI); g.fill();
  g.strokeStyle = '#f80'; g.lineWidth = 2; g.beginPath();
  g.arc(X(x), Y(yw), 3 + 30 * Math.abs(u), 0, 2 * Math.PI); g.stroke();
  if (push !== 0) {
    g.strokeStyle = '#f00'; g.lineWidth = 3; g.beginPath();
    g.moveTo(X(xc) - 60 * Math.sign(push), Y(yc)); g.lineTo(X(xc), Y(yc)); g.stroke();
  }
  g.fillStyle = '#000'; g.font = '16px sans-serif';
  g.fillText('t: ' + t.toFixed(2) + ' s   theta: ' + (th * 180 / Math.PI).toFixed(1) +
             ' deg   x: ' + x.toFixed(3) + ' m   u: ' + u.toFixed(2), 10, 20);
  seek.value = i;
}
play.onclick = () => { running = !running; play.textContent = running ? 'pause' : 'play'; };
seek.oninput = () => { i = +seek.value; draw(); };
setInterval(() => { if (running) { draw(); i = (i + 1) % D.frames.length; } }, 40);
draw();
</script></body></html>
)HTML";
  return html;
}

}  // namespace rapid::robots
