#include "app/mip_sim_output.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include <nlohmann/json.hpp>

#include "app/robot_output.h"

namespace rapid::app {

using robots::MipParameters;
using robots::MipSample;
using robots::MipSimResult;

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
  return animationPage(
      parameters.name,
      "Green: chassis (axle to centre of mass and beyond), green dot: chassis centre of mass, "
      "black dot: total centre of mass, blue: wheel with a red marker, orange ring: control effort "
      "|u| (radius grows with |u|, as Appendix C), red arrow: push.",
      data, R"JS(
const xs = D.frames.map(f => -D.r * f[1]);
const xmin = Math.min(...xs) - 2 * D.lc - D.r, xmax = Math.max(...xs) + 2 * D.lc + D.r;
const span = Math.max(xmax - xmin, 4 * (D.r + D.lc));
const scale = Math.min(c.width / span, c.height / (2.5 * (2 * D.r + 2 * D.lc)));
const X = x => (x - xmin) * scale + (c.width - (xmax - xmin) * scale) / 2;
const Y = y => c.height - 40 - y * scale;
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
)JS");
}

}  // namespace rapid::app
