#include "app/robot_output.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "app/data_dir.h"
#include "plot/html.h"

namespace rapid::app {

nlohmann::json matrixJson(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < m.cols(); ++j) row.push_back(m(i, j));
    rows.push_back(row);
  }
  return rows;
}

nlohmann::json vectorJson(const Eigen::VectorXd& v) {
  nlohmann::json a = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

std::string defaultParamsDir() {
  return (dataDir() / "robots").string();
}

std::string scenarioCsv(const robots::ScenarioResult& r) {
  std::ostringstream out;
  out << std::setprecision(9) << "t_s";
  for (const auto& n : r.q_names) out << ',' << n;
  for (const auto& n : r.q_names) out << ',' << n << "_d";
  for (const auto& n : r.u_names) out << ',' << n;
  for (const auto& n : r.q_names) out << ',' << n << "_ref";
  out << ",modes\n";
  const auto nq = static_cast<Eigen::Index>(r.q_names.size());
  for (const auto& s : r.run.samples) {
    out << s.t_s;
    for (Eigen::Index i = 0; i < nq; ++i) out << ',' << s.q(i);
    for (Eigen::Index i = 0; i < nq; ++i) out << ',' << s.qd(i);
    for (Eigen::Index i = 0; i < s.u.size(); ++i) out << ',' << s.u(i);
    for (Eigen::Index i = 0; i < nq; ++i) {
      out << ',';
      if (s.reference.size() == nq) out << s.reference(i);
    }
    out << ',' << s.modes << '\n';
  }
  return out.str();
}

nlohmann::ordered_json scenarioSummary(const robots::ScenarioResult& r) {
  nlohmann::ordered_json j;
  j["system"] = r.platform;
  j["scenario"] = r.scenario;
  j["end_condition"] = r.end.description;
  j["end_condition_hold_s"] = r.end.hold_s;
  j["reached"] = r.verdict.reached;
  // Both keys always (docs/cli-json.md): the one that does not apply is null.
  j["reached_at_s"] = r.verdict.reached ? nlohmann::ordered_json(r.verdict.reached_at_s)
                                        : nlohmann::ordered_json(nullptr);
  j["reason"] = r.verdict.reached ? nlohmann::ordered_json(nullptr)
                                  : nlohmann::ordered_json(r.verdict.reason);
  // The largest rate RMS over the final stretch, beside its bound (null: no such part).
  j["settling_rms"] = r.end.settling ? nlohmann::ordered_json(r.verdict.settling_rms)
                                     : nlohmann::ordered_json(nullptr);
  j["settling_rms_below"] = r.end.settling ? nlohmann::ordered_json(r.end.settling_rms_below)
                                           : nlohmann::ordered_json(nullptr);
  j["duration_s"] = r.run.samples.empty() ? 0.0 : r.run.samples.back().t_s;
  auto& m = j["metrics"] = nlohmann::ordered_json::object();
  for (const auto& [k, v] : r.metrics) m[k] = v;
  j["integrator_steps"] = r.run.integrator_steps;
  j["mode_changes"] = r.run.mode_changes;
  j["impacts"] = r.run.impacts;
  j["ideal_sensors"] = r.ideal_sensors;
  j["seed"] = r.seed;
  j["samples"] = r.run.samples.size();
  return j;
}

std::string scenarioAnimationHtml(const robots::ScenarioResult& r) {
  nlohmann::json data;
  auto& frames = data["frames"] = nlohmann::json::array();
  const std::size_t stride = 4;  // 100 Hz samples -> 25 frames per second (Appendix C: fpl = 4)
  for (std::size_t i = 0; i < r.run.samples.size(); i += stride) {
    const auto& s = r.run.samples[i];
    nlohmann::json lines = nlohmann::json::array();
    if (r.skeleton) {
      for (const auto& line : r.skeleton(s.q)) {
        nlohmann::json pts = nlohmann::json::array();
        for (const auto& p : line)
          pts.push_back({std::round(p.x() * 1e5) / 1e5, std::round(p.y() * 1e5) / 1e5});
        lines.push_back(pts);
      }
    }
    nlohmann::json u = nlohmann::json::array();
    for (Eigen::Index k = 0; k < s.u.size(); ++k) u.push_back(std::round(s.u(k) * 1e3) / 1e3);
    frames.push_back({{"t", s.t_s}, {"l", lines}, {"u", u}, {"m", s.modes}});
  }
  return animationPage(r.platform + " " + r.scenario,
                       "Black line: ground (y = 0). Coloured polylines: the bodies (first: treads "
                       "or legs, last: chassis or body). Text: time, duties u and the "
                       "engaged-constraint bits (contact, stiction, backlash).",
                       data, R"JS(
let xmin = 1e9, xmax = -1e9, ymin = 0, ymax = -1e9;
for (const f of D.frames) for (const l of f.l) for (const p of l) {
  xmin = Math.min(xmin, p[0]); xmax = Math.max(xmax, p[0]);
  ymin = Math.min(ymin, p[1]); ymax = Math.max(ymax, p[1]);
}
const span = Math.max(xmax - xmin, ymax - ymin, 0.1) * 1.2;
const scale = Math.min(c.width, c.height) / span;
const X = x => (x - (xmin + xmax) / 2) * scale + c.width / 2;
const Y = y => c.height - 30 - (y - ymin) * scale;
const colours = ['#00f', '#080', '#c60', '#a0a'];
function draw() {
  const f = D.frames[i];
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = '#000'; g.lineWidth = 1; g.beginPath(); g.moveTo(0, Y(0)); g.lineTo(c.width, Y(0)); g.stroke();
  f.l.forEach((l, k) => {
    g.strokeStyle = colours[k % colours.length]; g.lineWidth = 5; g.beginPath();
    l.forEach((p, j) => j ? g.lineTo(X(p[0]), Y(p[1])) : g.moveTo(X(p[0]), Y(p[1])));
    g.stroke();
  });
  g.fillStyle = '#000'; g.font = '16px sans-serif';
  g.fillText('t: ' + f.t.toFixed(2) + ' s   u: ' + f.u.join(', ') + '   modes: ' + f.m, 10, 20);
  seek.value = i;
}
)JS");
}

std::string animationPage(std::string_view title, std::string_view legend,
                          const nlohmann::json& data, std::string_view draw_script) {
  // The shell, the escaping of the title and the script-safe data are rapid_plot's, shared with
  // every `rapid report` page.
  std::string body = R"HTML(<canvas id="c" width="720" height="480"></canvas><br>
<button id="play">pause</button> <input id="seek" type="range" min="0" value="0" style="width:600px">
<p>)HTML";
  body += legend;
  body += "</p>\n<script>\nconst D = ";
  body += plot::scriptSafe(data.dump());
  body += R"HTML(;
const c = document.getElementById('c'), g = c.getContext('2d');
const seek = document.getElementById('seek'), play = document.getElementById('play');
seek.max = D.frames.length - 1;
let i = 0, running = true;)HTML";
  body += draw_script;
  body +=
      R"HTML(play.onclick = () => { running = !running; play.textContent = running ? 'pause' : 'play'; };
seek.oninput = () => { i = +seek.value; draw(); };
setInterval(() => { if (running) { draw(); i = (i + 1) % D.frames.length; } }, 40);
draw();
</script>)HTML";
  return plot::htmlPage("rapid sim: " + std::string(title), body,
                        "canvas{border:1px solid #ccc}h1{font-size:1.2em}");
}

}  // namespace rapid::app
