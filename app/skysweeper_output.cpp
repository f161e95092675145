#include "app/skysweeper_output.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <sstream>

#include "app/robot_output.h"

namespace rapid::app {

namespace {

/// Section 3.3: "the maximum dynamic load on the clamp during swinging, from (2.68), is 6.75 N".
constexpr double kSeedPeakSwingForceN = 6.75;

void field(std::ostringstream& out, double v) {
  out << ',';
  if (!std::isnan(v)) out << v;
}

}  // namespace

std::string skyTrajectoryCsv(const robots::SkySimResult& r) {
  std::ostringstream out;
  out << std::setprecision(9);
  out << "t_s,x_m,y_m,theta_rad,gamma_rad,alpha_rad,xd_mps,yd_mps,thetad_rad_s,gammad_rad_s,"
         "alphad_rad_s,config,commanded,state,duty,coast,motor_torque_nm,lambda1_n,lambda2_n,"
         "lambda3_n,lambda4_n,clamp1_force_n,clamp2_force_n,eq268_reaction_n,link_force_n,"
         "energy_j,electrical_energy_j,sensed_separation_rad,sensed_deflection_rad,grasp1,"
         "grasp2\n";
  for (const robots::SkySample& s : r.samples) {
    out << s.t_s;
    for (int i = 0; i < 5; ++i) out << ',' << s.q(i);
    for (int i = 0; i < 5; ++i) out << ',' << s.qd(i);
    out << ',' << robots::clampConfigName(s.config) << ',' << robots::clampConfigName(s.commanded)
        << ',' << r.state_names[static_cast<std::size_t>(s.state)] << ',' << s.motor.duty << ','
        << (s.motor.coast ? 1 : 0) << ',' << s.motor_torque_nm;
    for (const double l : s.lambda_n) field(out, l);
    out << ',' << s.clamp_force_n[0] << ',' << s.clamp_force_n[1];
    field(out, s.printed_reaction_n);
    field(out, s.link_force_n);
    out << ',' << s.energy_j << ',' << s.electrical_energy_j << ',' << s.sensed.separation_rad
        << ',' << s.sensed.deflection_rad << ',' << (s.sensed.cable_in_grasp[0] ? 1 : 0) << ','
        << (s.sensed.cable_in_grasp[1] ? 1 : 0) << '\n';
  }
  return out.str();
}

nlohmann::ordered_json skySummaryJson(const robots::SkySimResult& r,
                                      const robots::SkySimOptions& o) {
  nlohmann::ordered_json j;
  j["maneuver"] = robots::maneuverName(o.maneuver);
  j["cycles_requested"] = o.cycles;
  j["reached"] = r.reached;
  j["reason"] = r.reached ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(r.reason);
  j["cycles_completed"] = r.cycles_completed;
  j["duration_s"] = r.duration_s;
  j["direction"] = r.direction;
  j["travel_m"] = r.travel_m;
  j["travel_per_cycle_m"] = r.travel_per_cycle_m;
  j["electrical_energy_j"] = r.electrical_energy_j;
  j["motor_work_j"] = r.motor_work_j;
  j["peak_swing_clamp_force_n"] = r.peak_swing_clamp_force_n;
  j["peak_swing_eq268_reaction_n"] = r.peak_swing_printed_reaction_n;
  j["seed_peak_swing_clamp_force_n"] = kSeedPeakSwingForceN;
  j["max_eq268_difference_n"] = r.max_reaction_difference_n;
  j["peak_clamp_force_n"] = r.peak_clamp_force_n;
  j["peak_friction_ratio"] = r.peak_friction_ratio;
  j["max_position_residual_m"] = r.max_position_residual_m;
  j["max_velocity_residual_mps"] = r.max_velocity_residual_mps;
  j["switches"] = r.switches;
  j["max_seat_offset_m"] = r.max_seat_offset_m;
  j["ideal_sensors"] = o.ideal_sensors;
  j["seed"] = o.seed;
  j["samples"] = r.samples.size();
  return j;
}

std::string skySummaryText(const robots::SkySimResult& r, const robots::SkySimOptions& o) {
  char buf[1024];
  std::string s;
  std::snprintf(buf, sizeof buf, "skysweeper %s, %d cycle(s) requested: %s\n",
                robots::maneuverName(o.maneuver), o.cycles,
                r.reached ? "end condition reached" : ("NOT reached: " + r.reason).c_str());
  s += buf;
  std::snprintf(buf, sizeof buf,
                "  %d cycle(s) in %.2f s; travel %.3f m (%.3f m per cycle)%s\n"
                "  battery energy %.3f J (regeneration not credited), motor work %.3f J\n",
                r.cycles_completed, r.duration_s, r.travel_m, r.travel_per_cycle_m,
                r.direction == 0 ? ", not a travelling maneuver" : "", r.electrical_energy_j,
                r.motor_work_j);
  s += buf;
  if (r.peak_swing_clamp_force_n > 0.0) {
    std::snprintf(buf, sizeof buf,
                  "  while swinging from one clamp: peak clamp force %.2f N (multipliers), %.2f N "
                  "by eq. 2.68 (the seed: %.2f N);\n  eq. 2.68 differs from the exact force "
                  "along the link by up to %.2f N\n",
                  r.peak_swing_clamp_force_n, r.peak_swing_printed_reaction_n, kSeedPeakSwingForceN,
                  r.max_reaction_difference_n);
    s += buf;
  }
  std::snprintf(buf, sizeof buf,
                "  peak clamp force %.2f N; friction coefficient a pivoting clamp needs: %.2f\n"
                "  %d clamp switches (largest seating %.1f mm); constraint residuals before each "
                "projection %.1e m, %.1e m/s\n",
                r.peak_clamp_force_n, r.peak_friction_ratio, r.switches,
                1000.0 * r.max_seat_offset_m, r.max_position_residual_m,
                r.max_velocity_residual_mps);
  s += buf;
  return s;
}

std::string skyAnimationHtml(const robots::SkySimResult& r, const robots::SkySweeperParameters& p) {
  nlohmann::json data;
  data["L"] = p.half_length_m;
  data["name"] = p.name + ": " + r.machine;
  data["states"] = r.state_names;
  auto& frames = data["frames"] = nlohmann::json::array();
  // 25 frames per second from the 100 Hz samples, as Appendix C.
  const std::size_t stride =
      r.samples.size() > 1
          ? std::max<std::size_t>(1, static_cast<std::size_t>(
                                         std::lround(0.04 / (r.samples[1].t_s - r.samples[0].t_s))))
          : 1;
  for (std::size_t i = 0; i < r.samples.size(); i += stride) {
    const robots::SkySample& s = r.samples[i];
    frames.push_back({s.t_s, s.q(0), s.q(1), s.q(2), s.q(4), s.q(4) - s.q(3),
                      robots::clampConfigName(s.config), s.state, s.clamp_force_n[0],
                      s.clamp_force_n[1], s.motor.coast ? 0.0 : s.motor.duty});
  }
  return animationPage(
      p.name + ": " + r.machine + " (" + (r.reached ? "end condition reached" : r.reason) + ")",
      "Black line: the cable. Green: link 1 (clamp 1 to the elbow), blue: link 2. Clamps: hollow "
      "= open, blue = rolling, red = pivoting; the grey bar above each is its force on the cable "
      "(1 cm per newton). The arc at the elbow is the spring deflection; the orange ring is the "
      "motor duty.",
      data, R"JS(
const L = D.L;
function points(f) {
  const [t, x, y, th, al] = f;
  const e = [x + 2 * L * Math.sin(th), y - 2 * L * Math.cos(th)];
  const c2 = [e[0] + 2 * L * Math.sin(al), e[1] - 2 * L * Math.cos(al)];
  return [[x, y], e, c2];
}
let xmin = 1e9, xmax = -1e9;
for (const f of D.frames) for (const p of points(f)) { xmin = Math.min(xmin, p[0]); xmax = Math.max(xmax, p[0]); }
xmin -= L; xmax += L;
const scale = Math.min(c.width / (xmax - xmin), c.height / (5 * L));
const X = x => (x - xmin) * scale, Y = y => 60 - y * scale;
function clamp(p, state, force) {
  g.lineWidth = 2;
  g.strokeStyle = '#000';
  g.fillStyle = state === 'R' ? '#06f' : state === 'P' ? '#e00' : '#fff';
  g.beginPath(); g.arc(X(p[0]), Y(p[1]), 7, 0, 2 * Math.PI); g.fill(); g.stroke();
  if (force > 0) { g.fillStyle = '#888'; g.fillRect(X(p[0]) - 3, Y(p[1]) - 10 - force * 0.01 * scale, 6, force * 0.01 * scale); }
}
function draw() {
  const f = D.frames[i];
  const [t, x, y, th, al, defl, config, state, f1, f2, u] = f;
  const [c1, e, c2] = points(f);
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = '#000'; g.lineWidth = 2; g.beginPath(); g.moveTo(0, Y(0)); g.lineTo(c.width, Y(0)); g.stroke();
  g.lineWidth = 5;
  g.strokeStyle = '#080'; g.beginPath(); g.moveTo(X(c1[0]), Y(c1[1])); g.lineTo(X(e[0]), Y(e[1])); g.stroke();
  g.strokeStyle = '#00a'; g.beginPath(); g.moveTo(X(e[0]), Y(e[1])); g.lineTo(X(c2[0]), Y(c2[1])); g.stroke();
  g.strokeStyle = '#a0a'; g.lineWidth = 3; g.beginPath();
  g.arc(X(e[0]), Y(e[1]), 14, 0, Math.max(-2 * Math.PI, Math.min(2 * Math.PI, defl)), defl < 0); g.stroke();
  g.strokeStyle = '#f80'; g.lineWidth = 2; g.beginPath();
  g.arc(X(e[0]), Y(e[1]), 4 + 20 * Math.abs(u), 0, 2 * Math.PI); g.stroke();
  clamp(c1, config[0], f1);
  clamp(c2, config[1], f2);
  g.fillStyle = '#000'; g.font = '14px sans-serif';
  g.fillText('t: ' + t.toFixed(2) + ' s   state: ' + D.states[state] + '   clamps: ' + config +
             '   forces: ' + f1.toFixed(2) + ' / ' + f2.toFixed(2) + ' N   u: ' + u.toFixed(2), 10, c.height - 12);
  seek.value = i;
}
)JS");
}

}  // namespace rapid::app
