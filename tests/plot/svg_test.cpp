// rapid_plot: escaping, C-locale numbers, ticks, min/max decimation and the SVG it draws.

#include <gtest/gtest.h>

#include <clocale>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "plot/html.h"
#include "plot/svg.h"

namespace rapid::plot {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

TEST(Html, EscapesEveryMarkupCharacter) {
  EXPECT_EQ(escapeHtml(R"(</script><b a="1" c='2'>&)"),
            "&lt;/script&gt;&lt;b a=&quot;1&quot; c=&#39;2&#39;&gt;&amp;");
  EXPECT_EQ(scriptSafe(R"({"m":"</script>"})"), R"({"m":"<\/script>"})");
  const std::string page = htmlPage("motor </script><b>", "<p>body</p>");
  EXPECT_NE(page.find("<title>motor &lt;/script&gt;&lt;b&gt;</title>"), std::string::npos);
  EXPECT_EQ(page.find("<b>"), std::string::npos);
  EXPECT_EQ(page.find("http"), std::string::npos);  // nothing fetched
  const std::string table = htmlTable("t", {"name [unit]"}, {{"<i>"}});
  EXPECT_NE(table.find("<td>&lt;i&gt;</td>"), std::string::npos);
}

TEST(Html, NumbersUseTheCLocaleWhateverTheProcessLocale) {
  // A locale with a decimal comma, when the machine has one; the result must not change.
  const char* old = std::setlocale(LC_NUMERIC, nullptr);
  const std::string saved = old != nullptr ? old : "C";
  std::setlocale(LC_NUMERIC, "de_DE.UTF-8");
  EXPECT_EQ(number(1.5), "1.5");
  EXPECT_EQ(number(0.00123456789, 4), "0.001235");
  EXPECT_EQ(number(1.5e6, 3), "1.5e+06");
  EXPECT_EQ(number(std::nan("")), "NaN");
  std::setlocale(LC_NUMERIC, saved.c_str());
}

TEST(Svg, TicksAreRoundAndCoverTheRange) {
  const auto t = niceTicks(0.013, 0.987, 5);
  ASSERT_FALSE(t.empty());
  EXPECT_NEAR(t.front(), 0.2, 1e-12);
  EXPECT_NEAR(t.back(), 0.8, 1e-12);
  for (std::size_t i = 1; i < t.size(); ++i) EXPECT_NEAR(t[i] - t[i - 1], 0.2, 1e-12);
  EXPECT_EQ(niceTicks(-3.0, 3.0, 6), (std::vector<double>{-3, -2, -1, 0, 1, 2, 3}));
  EXPECT_TRUE(niceTicks(1.0, 1.0, 5).empty());
}

TEST(Svg, MinMaxDecimationKeepsEveryColumnsExtremes) {
  // 600,000 samples of a sine with noise and one spike: each column's min and max survive.
  const std::size_t n = 600000;
  const int columns = 666;
  std::vector<double> x(n), y(n);
  std::mt19937 gen(7);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = static_cast<double>(i) * 1e-3;
    y[i] = std::sin(2 * std::numbers::pi * x[i] / 60.0) + noise(gen);
  }
  y[123457] = 5.0;
  y[400001] = -4.0;
  const Decimated d = decimateMinMax(x, y, columns);
  EXPECT_LE(d.x.size(), 4u * columns);
  EXPECT_GE(d.x.size(), 2u * columns);
  EXPECT_DOUBLE_EQ(*std::max_element(d.y.begin(), d.y.end()), 5.0);
  EXPECT_DOUBLE_EQ(*std::min_element(d.y.begin(), d.y.end()), -4.0);
  EXPECT_TRUE(std::is_sorted(d.x.begin(), d.x.end()));
  // Brute force per column: the decimated points of a column hold its true min and max.
  const double width = (x.back() - x.front()) / columns;
  std::vector<double> lo(columns + 1, 1e9), hi(columns + 1, -1e9), dlo = lo, dhi = hi;
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<std::size_t>(std::floor(x[i] / width));
    lo[c] = std::min(lo[c], y[i]);
    hi[c] = std::max(hi[c], y[i]);
  }
  for (std::size_t i = 0; i < d.x.size(); ++i) {
    const auto c = static_cast<std::size_t>(std::floor(d.x[i] / width));
    dlo[c] = std::min(dlo[c], d.y[i]);
    dhi[c] = std::max(dhi[c], d.y[i]);
  }
  EXPECT_EQ(lo, dlo);
  EXPECT_EQ(hi, dhi);
  // Short series come back whole, non-finite values dropped.
  const std::vector<double> sx{0, 1, 2}, sy{1, kNaN, 3};
  EXPECT_EQ(decimateMinMax(sx, sy, 100).y, (std::vector<double>{1, 3}));
}

TEST(Svg, ChartDrawsSeriesAxesLegendAndEscapedLabels) {
  Chart c;
  c.id = "fig";
  c.title = "Voltage <b>";
  c.x.label = "time t [s]";
  c.y.label = "voltage [V]";
  Series measured, estimated;
  measured.name = "measured";
  measured.x = {0, 1, 2, 3};
  measured.y = {0, 1, 4, 9};
  estimated.name = "estimated </script>";
  estimated.x = {0, 1, 2};
  estimated.y = {0, 1.1, kNaN};
  estimated.colour = "#ff7f0e";
  c.series = {measured, estimated};
  c.shades.push_back({1.5, 2.5});
  c.shade_label = "excluded";
  c.ref_lines.push_back({5.0, "spec", "#d62728"});
  const std::string svg = svgChart(c);
  EXPECT_EQ(svg.rfind("<svg id=\"fig\"", 0), 0u);
  const std::regex polyline(
      R"re(<polyline class="series" data-name="([^"]*)" data-points="(\d+)")re");
  std::vector<std::pair<std::string, std::string>> found;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), polyline);
       it != std::sregex_iterator(); ++it) {
    found.emplace_back((*it)[1], (*it)[2]);
  }
  ASSERT_EQ(found.size(), 2u);
  EXPECT_EQ(found[0], (std::pair<std::string, std::string>{"measured", "4"}));
  EXPECT_EQ(found[1], (std::pair<std::string, std::string>{"estimated &lt;/script&gt;", "2"}));
  EXPECT_NE(svg.find(">time t [s]</text>"), std::string::npos);
  EXPECT_NE(svg.find(">voltage [V]</text>"), std::string::npos);
  EXPECT_NE(svg.find("Voltage &lt;b&gt;"), std::string::npos);
  EXPECT_EQ(svg.find("<b>"), std::string::npos);
  EXPECT_NE(svg.find("class=\"shades\""), std::string::npos);
  EXPECT_NE(svg.find("class=\"ref\""), std::string::npos);
  EXPECT_NE(svg.find("class=\"legend\""), std::string::npos);
  EXPECT_EQ(svg.find("NaN"), std::string::npos);  // non-finite points skipped, not drawn
}

TEST(Svg, TickLabelsTellNeighbouringTicksApart) {
  Chart c;
  c.id = "k";
  Series s;
  s.x = {0, 1};
  s.y = {0.36100, 0.36104};
  c.series = {s};
  const std::string svg = svgChart(c);
  // Ticks 0.36100 ... 0.36104 step 1e-5: five digits are not enough, each label differs.
  std::set<std::string> labels;
  const std::regex label(R"re(text-anchor="end">([^<]*)<)re");
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), label); it != std::sregex_iterator();
       ++it) {
    labels.insert((*it)[1]);
  }
  EXPECT_GE(labels.size(), 3u);
  EXPECT_TRUE(labels.count("0.36102")) << svg;
}

TEST(Svg, HistogramCountsEveryFiniteValueOnce) {
  const std::vector<double> v{0.0, 0.1, 0.2, 0.9, 1.0, kNaN};
  const Series h = histogram(v, 5, "residual");
  ASSERT_EQ(h.y.size(), 5u);
  double total = 0;
  for (const double c : h.y) total += c;
  EXPECT_EQ(total, 5.0);
  EXPECT_EQ(h.y.front(), 2.0);  // 0.0 and 0.1 in [0, 0.2)
  EXPECT_EQ(h.y.back(), 2.0);   // 0.9 and 1.0 (the top edge belongs to the last bin)
}

}  // namespace
}  // namespace rapid::plot
