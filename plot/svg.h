#pragma once
// Inline SVG charts for HTML reports: axes with ticks, labels with units, legends, lines, points,
// bars, shaded x-ranges and reference lines. Plain text out; every label is HTML-escaped.
//
// Big series are decimated for drawing by min/max per pixel column (decimateMinMax): each
// column of the plot keeps its extremes, so spikes survive and a 600,000-row trial draws with
// at most two points per column.

#include <cstddef>
#include <span>
#include <string>
#include <vector>

namespace rapid::plot {

enum class SeriesStyle { kLine, kPoints, kBars };

struct Series {
  std::string name;  ///< legend text (escaped when drawn)
  std::vector<double> x, y;
  std::string colour = "#1f77b4";
  SeriesStyle style = SeriesStyle::kLine;
  double radius_px = 2.0;  ///< kPoints
  /// Points marked individually (drawn larger, outlined, with their label): outliers.
  std::vector<std::size_t> marked;
  std::vector<std::string> marked_labels;
};

/// A shaded x-range (e.g. samples excluded from a fit).
struct Shade {
  double x0 = 0.0, x1 = 0.0;
};

/// A horizontal reference line (a specification, zero).
struct RefLine {
  double y = 0.0;
  std::string label;
  std::string colour = "#d62728";
};

struct Axis {
  std::string label;  ///< quantity with its unit, e.g. "current i [A]"
  /// Category names instead of numeric ticks (x = 0, 1, ... n-1); only some are printed when
  /// they would not fit.
  std::vector<std::string> categories;
};

struct Chart {
  std::string id;     ///< the <svg> element's id (for tests and links)
  std::string title;  ///< drawn above the plot
  Axis x, y;
  std::vector<Series> series;
  std::vector<Shade> shades;
  std::string shade_label;  ///< legend text of the shading (empty: no legend entry)
  std::vector<RefLine> ref_lines;
  int width_px = 760, height_px = 280;
};

/// Plot-area width in pixels for a chart of `width_px` (the decimation's column count).
int plotColumns(int width_px);

/// The points of (x, y) to draw in `columns` pixel columns over [x.front(), x.back()] (x
/// ascending): per column the first, minimum, maximum and last sample in index order, without
/// repeats (so lines between columns join where the data does). Non-finite y are skipped. A
/// series of at most 4·columns points is returned whole.
struct Decimated {
  std::vector<double> x, y;
};
Decimated decimateMinMax(std::span<const double> x, std::span<const double> y, int columns);

/// Round tick values covering [lo, hi]: steps of 1, 2 or 5 × 10^n, about `count` of them.
std::vector<double> niceTicks(double lo, double hi, int count);

/// The chart as an <svg> element. Series are drawn in order: lines as one <polyline
/// class="series" data-name=… data-points=N>, points as <circle>s in a <g class="series">,
/// bars as <rect>s. Series with more points than the plot has columns must be decimated by the
/// caller (the report says so). Non-finite values are skipped. Empty data draws empty axes.
std::string svgChart(const Chart& chart);

/// Equal-width histogram of the finite values: bin centres and counts (`bins` >= 1).
Series histogram(std::span<const double> values, int bins, std::string name);

}  // namespace rapid::plot
