#include "plot/html.h"

#include <array>
#include <charconv>
#include <cmath>

namespace rapid::plot {

std::string escapeHtml(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string scriptSafe(std::string json_text) {
  for (std::size_t at = json_text.find("</"); at != std::string::npos;
       at = json_text.find("</", at + 3)) {
    json_text.replace(at, 2, "<\\/");
  }
  return json_text;
}

std::string number(double value, int significant) {
  if (std::isnan(value)) return "NaN";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  // std::to_chars never consults the locale (printf's %g would write "1,5" under de_DE, which
  // QCoreApplication installs from the environment).
  std::array<char, 64> buf{};
  const auto res = std::to_chars(buf.data(), buf.data() + buf.size(), value,
                                 std::chars_format::general, significant);
  return {buf.data(), res.ptr};
}

std::string htmlPage(std::string_view title, std::string_view body_html,
                     std::string_view extra_css) {
  std::string html = R"HTML(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>)HTML";
  html += escapeHtml(title);
  html += R"HTML(</title>
<style>
body{font-family:sans-serif;margin:1em 2em;color:#111;max-width:1100px}
h1{font-size:1.4em}h2{font-size:1.15em;margin-top:1.4em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px 8px;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}
.note{color:#444;font-size:.92em}.refused{background:#fde;border:1px solid #c66;padding:.5em 1em}
svg{display:block;margin:.3em 0}svg text{font-family:sans-serif}
)HTML";
  html += extra_css;
  html += "</style></head>\n<body>\n<h1>";
  html += escapeHtml(title);
  html += "</h1>\n";
  html += body_html;
  html += "\n</body></html>\n";
  return html;
}

std::string htmlTable(std::string_view id, const std::vector<std::string>& header,
                      const std::vector<std::vector<std::string>>& rows) {
  std::string t = "<table";
  if (!id.empty()) t += " id=\"" + escapeHtml(id) + "\"";
  t += "><tr>";
  for (const auto& h : header) t += "<th>" + escapeHtml(h) + "</th>";
  t += "</tr>\n";
  for (const auto& row : rows) {
    t += "<tr>";
    for (const auto& cell : row) t += "<td>" + escapeHtml(cell) + "</td>";
    t += "</tr>\n";
  }
  return t + "</table>\n";
}

}  // namespace rapid::plot
