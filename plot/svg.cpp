#include "plot/svg.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "plot/html.h"

namespace rapid::plot {

namespace {

constexpr int kLeft = 78, kRight = 16, kTop = 30, kBottom = 48;

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    if (std::isfinite(v)) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  /// A usable range: empty becomes [0, 1], a point gets a width, both get 4 % padding.
  void finish(bool pad) {
    if (!(lo <= hi)) {
      lo = 0.0;
      hi = 1.0;
    }
    if (hi - lo <= 1e-300 * std::max(1.0, std::abs(lo))) {
      const double w = lo == 0.0 ? 1.0 : 0.05 * std::abs(lo);
      lo -= w;
      hi += w;
    }
    if (pad) {
      const double p = 0.04 * (hi - lo);
      lo -= p;
      hi += p;
    }
  }
};

std::string px(double v) {
  return number(std::round(v * 10.0) / 10.0, 8);
}

/// Significant digits that tell neighbouring ticks apart (0.36101, 0.36102, ... not 0.361 five
/// times).
int tickDigits(const std::vector<double>& ticks) {
  if (ticks.size() < 2) return 4;
  const double step = ticks[1] - ticks[0];
  double biggest = 0.0;
  for (const double t : ticks) biggest = std::max(biggest, std::abs(t));
  if (!(step > 0.0) || !(biggest > 0.0)) return 4;
  return std::clamp(static_cast<int>(std::ceil(std::log10(biggest / step))) + 1, 4, 12);
}

}  // namespace

int plotColumns(int width_px) {
  return std::max(1, width_px - kLeft - kRight);
}

Decimated decimateMinMax(std::span<const double> x, std::span<const double> y, int columns) {
  Decimated out;
  const std::size_t n = std::min(x.size(), y.size());
  const auto keep = [&](std::size_t i) {
    out.x.push_back(x[i]);
    out.y.push_back(y[i]);
  };
  if (n <= 4 * static_cast<std::size_t>(std::max(columns, 1))) {
    for (std::size_t i = 0; i < n; ++i) {
      if (std::isfinite(y[i]) && std::isfinite(x[i])) keep(i);
    }
    return out;
  }
  const double x0 = x[0], x1 = x[n - 1];
  const double width = x1 > x0 ? (x1 - x0) / columns : 1.0;
  std::size_t i = 0;
  while (i < n) {
    const auto column = static_cast<long>(std::floor((x[i] - x0) / width));
    std::size_t first = n, last = n, lo = n, hi = n;
    for (; i < n && (i == 0 || static_cast<long>(std::floor((x[i] - x0) / width)) <= column); ++i) {
      if (!std::isfinite(y[i]) || !std::isfinite(x[i])) continue;
      if (first == n) first = i;
      last = i;
      if (lo == n || y[i] < y[lo]) lo = i;
      if (hi == n || y[i] > y[hi]) hi = i;
    }
    if (first == n) continue;
    // The column's extremes and ends in index order, each once.
    std::size_t picks[4] = {first, lo, hi, last};
    std::sort(std::begin(picks), std::end(picks));
    std::size_t previous = n;
    for (const std::size_t p : picks) {
      if (p != previous) keep(p);
      previous = p;
    }
  }
  return out;
}

std::vector<double> niceTicks(double lo, double hi, int count) {
  std::vector<double> ticks;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi) || count < 1) return ticks;
  const double raw = (hi - lo) / count;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  for (double t = std::ceil(lo / step) * step; t <= hi + 1e-9 * step; t += step) {
    ticks.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  }
  return ticks;
}

Series histogram(std::span<const double> values, int bins, std::string name) {
  Series s;
  s.name = std::move(name);
  s.style = SeriesStyle::kBars;
  Range r;
  for (const double v : values) r.add(v);
  if (!(r.lo <= r.hi) || bins < 1) return s;
  r.finish(false);
  const double w = (r.hi - r.lo) / bins;
  s.y.assign(static_cast<std::size_t>(bins), 0.0);
  for (int b = 0; b < bins; ++b) s.x.push_back(r.lo + (b + 0.5) * w);
  for (const double v : values) {
    if (!std::isfinite(v)) continue;
    const auto b = std::clamp(static_cast<int>((v - r.lo) / w), 0, bins - 1);
    s.y[static_cast<std::size_t>(b)] += 1.0;
  }
  return s;
}

std::string svgChart(const Chart& c) {
  const double w = c.width_px, h = c.height_px;
  const double pw = w - kLeft - kRight, ph = h - kTop - kBottom;
  const bool categorical = !c.x.categories.empty();
  Range xr, yr;
  bool bars = false;
  for (const auto& s : c.series) {
    for (const double v : s.x) xr.add(v);
    for (const double v : s.y) yr.add(v);
    if (s.style == SeriesStyle::kBars) {
      bars = true;
      yr.add(0.0);
    }
  }
  for (const auto& r : c.ref_lines) yr.add(r.y);
  if (categorical) {
    xr.lo = -0.5;
    xr.hi = static_cast<double>(c.x.categories.size()) - 0.5;
  } else {
    xr.finish(bars);
    if (bars && !c.series.empty() && c.series.front().x.size() > 1) {
      const auto& bx = c.series.front().x;
      const double half = 0.5 * (bx[1] - bx[0]);
      xr.lo = std::min(xr.lo, bx.front() - half);
      xr.hi = std::max(xr.hi, bx.back() + half);
    }
  }
  yr.finish(true);
  const auto X = [&](double v) { return kLeft + (v - xr.lo) / (xr.hi - xr.lo) * pw; };
  const auto Y = [&](double v) { return kTop + ph - (v - yr.lo) / (yr.hi - yr.lo) * ph; };

  std::string s = "<svg";
  if (!c.id.empty()) s += " id=\"" + escapeHtml(c.id) + "\"";
  s += " class=\"chart\" width=\"" + px(w) + "\" height=\"" + px(h) + "\" viewBox=\"0 0 " + px(w) +
       " " + px(h) + "\" role=\"img\" aria-label=\"" + escapeHtml(c.title) + "\">\n";
  s += "<rect x=\"0\" y=\"0\" width=\"" + px(w) + "\" height=\"" + px(h) + "\" fill=\"#fff\"/>\n";
  s += "<text x=\"" + px(kLeft) + "\" y=\"18\" font-size=\"14\" font-weight=\"bold\">" +
       escapeHtml(c.title) + "</text>\n";
  s += "<defs><clipPath id=\"clip-" + escapeHtml(c.id) + "\"><rect x=\"" + px(kLeft) + "\" y=\"" +
       px(kTop) + "\" width=\"" + px(pw) + "\" height=\"" + px(ph) + "\"/></clipPath></defs>\n";
  // Shading under everything.
  if (!c.shades.empty()) {
    s += "<g class=\"shades\" fill=\"#f4b6b6\" fill-opacity=\"0.45\" data-count=\"" +
         std::to_string(c.shades.size()) + "\">";
    for (const auto& sh : c.shades) {
      const double a = std::clamp(X(sh.x0), double{kLeft}, kLeft + pw);
      const double b = std::clamp(X(sh.x1), double{kLeft}, kLeft + pw);
      s += "<rect x=\"" + px(a) + "\" y=\"" + px(kTop) + "\" width=\"" + px(std::max(b - a, 0.5)) +
           "\" height=\"" + px(ph) + "\"/>";
    }
    s += "</g>\n";
  }
  // Axes, grid and ticks.
  s += "<g class=\"axes\" font-size=\"11\" stroke-width=\"1\">\n";
  const std::vector<double> yticks = niceTicks(yr.lo, yr.hi, 5);
  for (const double t : yticks) {
    s += "<line x1=\"" + px(kLeft) + "\" x2=\"" + px(kLeft + pw) + "\" y1=\"" + px(Y(t)) +
         "\" y2=\"" + px(Y(t)) + "\" stroke=\"#e4e4e4\"/>";
    s += "<text x=\"" + px(kLeft - 5) + "\" y=\"" + px(Y(t) + 4) + "\" text-anchor=\"end\">" +
         escapeHtml(number(t, tickDigits(yticks))) + "</text>\n";
  }
  if (categorical) {
    const std::size_t n = c.x.categories.size();
    const std::size_t every = std::max<std::size_t>(
        1, (n * 60 + static_cast<std::size_t>(pw) - 1) / static_cast<std::size_t>(pw));
    for (std::size_t i = 0; i < n; i += every) {
      const double xi = X(static_cast<double>(i));
      s += "<text x=\"" + px(xi) + "\" y=\"" + px(kTop + ph + 15) + "\" text-anchor=\"middle\">" +
           escapeHtml(c.x.categories[i]) + "</text>";
    }
    s += "\n";
  } else {
    const std::vector<double> xticks = niceTicks(xr.lo, xr.hi, 8);
    for (const double t : xticks) {
      s += "<line x1=\"" + px(X(t)) + "\" x2=\"" + px(X(t)) + "\" y1=\"" + px(kTop + ph) +
           "\" y2=\"" + px(kTop + ph + 4) + "\" stroke=\"#000\"/>";
      s += "<text x=\"" + px(X(t)) + "\" y=\"" + px(kTop + ph + 16) + "\" text-anchor=\"middle\">" +
           escapeHtml(number(t, 4)) + "</text>\n";
    }
  }
  s += "<rect x=\"" + px(kLeft) + "\" y=\"" + px(kTop) + "\" width=\"" + px(pw) + "\" height=\"" +
       px(ph) + "\" fill=\"none\" stroke=\"#000\"/>\n";
  s += "<text class=\"xlabel\" x=\"" + px(kLeft + pw / 2) + "\" y=\"" + px(h - 8) +
       "\" text-anchor=\"middle\" font-size=\"12\">" + escapeHtml(c.x.label) + "</text>\n";
  s += "<text class=\"ylabel\" transform=\"translate(14," + px(kTop + ph / 2) +
       ") rotate(-90)\" text-anchor=\"middle\" font-size=\"12\">" + escapeHtml(c.y.label) +
       "</text>\n</g>\n";
  // Data.
  s += "<g clip-path=\"url(#clip-" + escapeHtml(c.id) + ")\">\n";
  for (const auto& r : c.ref_lines) {
    s += "<line class=\"ref\" x1=\"" + px(kLeft) + "\" x2=\"" + px(kLeft + pw) + "\" y1=\"" +
         px(Y(r.y)) + "\" y2=\"" + px(Y(r.y)) + "\" stroke=\"" + escapeHtml(r.colour) +
         "\" stroke-dasharray=\"6 4\" stroke-width=\"1.5\"/>\n";
  }
  for (const auto& se : c.series) {
    const std::size_t n = std::min(se.x.size(), se.y.size());
    const std::string attrs = " data-name=\"" + escapeHtml(se.name) + "\"";
    if (se.style == SeriesStyle::kLine) {
      std::string pts;
      std::size_t count = 0;
      for (std::size_t i = 0; i < n; ++i) {
        if (!std::isfinite(se.x[i]) || !std::isfinite(se.y[i])) continue;
        if (count++ > 0) pts += ' ';
        pts += px(X(se.x[i])) + "," + px(Y(se.y[i]));
      }
      s += "<polyline class=\"series\"" + attrs + " data-points=\"" + std::to_string(count) +
           "\" fill=\"none\" stroke=\"" + escapeHtml(se.colour) +
           "\" stroke-width=\"1.2\" points=\"" + pts + "\"/>\n";
    } else if (se.style == SeriesStyle::kPoints) {
      s += "<g class=\"series\"" + attrs + " data-points=\"" + std::to_string(n) + "\" fill=\"" +
           escapeHtml(se.colour) + "\" fill-opacity=\"0.7\">";
      for (std::size_t i = 0; i < n; ++i) {
        if (!std::isfinite(se.x[i]) || !std::isfinite(se.y[i])) continue;
        s += "<circle cx=\"" + px(X(se.x[i])) + "\" cy=\"" + px(Y(se.y[i])) + "\" r=\"" +
             px(se.radius_px) + "\"/>";
      }
      s += "</g>\n";
    } else {
      const double bw = n > 1 ? std::abs(X(se.x[1]) - X(se.x[0])) : pw / 10;
      s += "<g class=\"series\"" + attrs + " data-points=\"" + std::to_string(n) + "\" fill=\"" +
           escapeHtml(se.colour) + "\">";
      for (std::size_t i = 0; i < n; ++i) {
        if (!std::isfinite(se.y[i])) continue;
        const double top = Y(std::max(se.y[i], 0.0)), base = Y(std::min(se.y[i], 0.0));
        s += "<rect x=\"" + px(X(se.x[i]) - bw / 2 + 0.5) + "\" y=\"" + px(top) + "\" width=\"" +
             px(std::max(bw - 1.0, 0.5)) + "\" height=\"" + px(base - top) + "\"/>";
      }
      s += "</g>\n";
    }
    if (!se.marked.empty()) {
      s += "<g class=\"marked\" fill=\"none\" stroke=\"#d62728\" stroke-width=\"1.5\" "
           "font-size=\"10\">";
      for (std::size_t m = 0; m < se.marked.size(); ++m) {
        const std::size_t i = se.marked[m];
        if (i >= n || !std::isfinite(se.y[i])) continue;
        s += "<circle cx=\"" + px(X(se.x[i])) + "\" cy=\"" + px(Y(se.y[i])) + "\" r=\"5\"/>";
        if (m < se.marked_labels.size() && !se.marked_labels[m].empty()) {
          // Right of the point, or left of it in the plot's right quarter (not clipped there).
          // Below it near the top (not clipped there either).
          const bool left = X(se.x[i]) > kLeft + 0.75 * pw;
          const bool below = Y(se.y[i]) < kTop + 14;
          s += "<text x=\"" + px(X(se.x[i]) + (left ? -7 : 7)) + "\" y=\"" +
               px(Y(se.y[i]) + (below ? 15 : -5)) + "\" fill=\"#d62728\" stroke=\"none\"" +
               (left ? " text-anchor=\"end\"" : "") + ">" + escapeHtml(se.marked_labels[m]) +
               "</text>";
        }
      }
      s += "</g>\n";
    }
  }
  s += "</g>\n";
  // Legend: series, shading and reference lines, top right inside the plot.
  std::vector<std::pair<std::string, std::string>> entries;  // (label, swatch svg)
  for (const auto& se : c.series) {
    if (!se.name.empty()) entries.emplace_back(se.name, escapeHtml(se.colour));
  }
  if (!c.shade_label.empty()) entries.emplace_back(c.shade_label, "#f4b6b6");
  for (const auto& r : c.ref_lines) {
    if (!r.label.empty()) entries.emplace_back(r.label, escapeHtml(r.colour));
  }
  if (!entries.empty()) {
    s += "<g class=\"legend\" font-size=\"11\">";
    double ly = kTop + 6;
    for (const auto& [label, colour] : entries) {
      const double lx =
          kLeft + pw - 8 - 7.0 * static_cast<double>(std::min<std::size_t>(label.size(), 40)) - 16;
      s += "<rect x=\"" + px(lx) + "\" y=\"" + px(ly) + "\" width=\"12\" height=\"8\" fill=\"" +
           colour + "\"/><text x=\"" + px(lx + 16) + "\" y=\"" + px(ly + 8) + "\">" +
           escapeHtml(label) + "</text>";
      ly += 14;
    }
    s += "</g>\n";
  }
  return s + "</svg>\n";
}

}  // namespace rapid::plot
