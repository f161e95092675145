#include "robots/backlash.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rapid::robots {

SwitchedConstraint backlashJoint(int dof, int motor_index, int load_index, double half_gap_rad,
                                 std::string name) {
  if (motor_index < 0 || motor_index >= dof || load_index < 0 || load_index >= dof ||
      motor_index == load_index) {
    throw std::invalid_argument("backlashJoint: indices " + std::to_string(motor_index) + ", " +
                                std::to_string(load_index) + " are not two coordinates of " +
                                std::to_string(dof));
  }
  if (!(half_gap_rad >= 0.0) || !std::isfinite(half_gap_rad)) {
    throw std::invalid_argument("backlashJoint: delta expected >= 0 rad, got " +
                                std::to_string(half_gap_rad));
  }
  SwitchedConstraint c;
  c.name = std::move(name);
  c.kind = SwitchKind::kBacklash;
  c.row = Eigen::RowVectorXd::Zero(dof);
  c.row(motor_index) = 1.0;
  c.row(load_index) = -1.0;
  c.limit = half_gap_rad;
  return c;
}

SwitchedSystem mipBacklashPlant(const MipModel& model, double half_gap_rad) {
  Eigen::MatrixXd no_slip(1, 4);
  no_slip << 0, 1, model.parameters().wheel_radius_m, 0;  // ẋ + rφ̇ = 0 (eq. 2.21, first row)
  return SwitchedSystem(model.system(), no_slip,
                        {backlashJoint(4, 0, 2, half_gap_rad, "gearbox backlash")});
}

MipBacklashResult simulateMipBacklash(const MipModel& plant, const MipController& controller,
                                      const MipBacklashOptions& o) {
  if (!(o.window_s > 0.0) || o.window_s > o.duration_s) {
    throw std::invalid_argument("MipBacklashOptions::window_s: expected in (0, duration], got " +
                                std::to_string(o.window_s));
  }
  const SwitchedSystem sys = mipBacklashPlant(plant, o.half_gap_rad);
  // Start tilted at rest, the motor shaft against the wheel (coupled).
  SwitchedState s =
      sys.restState(Eigen::Vector4d(o.half_gap_rad, 0.0, 0.0, o.initial_tilt_rad), true);
  const double h = controller.sample_time_s;
  double xi = 0.0;
  // Appendix B's sign, u = K x; the wheel is seen through the motor encoder: φ̂ = γ.
  ControlLaw law = [&](double, const Measurement& m, Eigen::VectorXd&) {
    const Eigen::Vector4d x(m.q(0), m.q(3), m.qd(0), m.qd(3));
    double u = 0.0;
    if (o.integral_action) {
      Eigen::VectorXd z(5);
      z << x, xi;
      u = controller.ki.dot(z);
      xi += h * x(0);
    } else {
      u = controller.k.dot(x);
    }
    return Eigen::VectorXd::Constant(1, u);
  };
  ClosedLoopOptions lo;
  lo.duration_s = o.duration_s;
  lo.control_period_s = h;
  StopRule fall = [](double, const SwitchedState& st) -> std::optional<std::string> {
    if (std::abs(st.q(3)) > 1.2) return std::string("fell (|theta| > 1.2 rad)");
    return std::nullopt;
  };
  MipBacklashResult res;
  res.run = runClosedLoop(sys, s, law, lo, {}, fall);
  res.fell = res.run.stopped.has_value();
  const double from = o.duration_s - o.window_s;
  auto theta = [](const ClosedLoopSample& x) { return x.q(3); };
  double lo_t = 1e9, hi_t = -1e9, lo_p = 1e9, hi_p = -1e9, mean = 0.0;
  long n = 0;
  for (const auto& x : res.run.samples) {
    if (x.t_s < from) continue;
    lo_t = std::min(lo_t, x.q(3));
    hi_t = std::max(hi_t, x.q(3));
    lo_p = std::min(lo_p, x.q(2));
    hi_p = std::max(hi_p, x.q(2));
    mean += x.q(3);
    ++n;
  }
  if (n > 0 && !res.fell) {
    mean /= static_cast<double>(n);
    res.theta_peak_to_peak_rad = hi_t - lo_t;
    res.phi_peak_to_peak_rad = hi_p - lo_p;
    res.theta_rms_rad = rmsOver(res.run, from, theta);
    int crossings = 0;
    double prev = 0.0;
    bool first = true;
    for (const auto& x : res.run.samples) {
      if (x.t_s < from) continue;
      const double d = x.q(3) - mean;
      if (!first && (d > 0.0) != (prev > 0.0)) ++crossings;
      prev = d;
      first = false;
    }
    res.frequency_hz = 0.5 * crossings / o.window_s;
  }
  const double t_end = res.run.samples.empty() ? 0.0 : res.run.samples.back().t_s;
  res.impacts_per_s = t_end > 0.0 ? static_cast<double>(res.run.impacts) / t_end : 0.0;
  return res;
}

}  // namespace rapid::robots
