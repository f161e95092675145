#pragma once
// Text into HTML, safely, and the one page shell of every HTML file rapid writes (reports and
// `rapid sim --animate`): self-contained, no network, no external scripts or fonts.

#include <string>
#include <string_view>
#include <vector>

namespace rapid::plot {

/// `text` as HTML character data or a quoted attribute value: & < > " ' become entities, so a
/// motor named "</script><b>x" shows as those characters and never as markup.
std::string escapeHtml(std::string_view text);

/// JSON text safe inside a <script> element: "</" (as in "</script>") becomes "<\/", which
/// JavaScript reads as the same string; U+2028/2029 are already escaped by JSON writers.
std::string scriptSafe(std::string json_text);

/// A number in the C locale, whatever the process locale: `significant` digits, shortest form
/// ("0.00123", "1.5e+06"); "NaN", "inf" for the non-finite.
std::string number(double value, int significant = 6);

/// <!DOCTYPE html> page: <title> and <h1> from `title` (escaped), the shared style sheet plus
/// `extra_css`, then `body_html` (already HTML) as the page body.
std::string htmlPage(std::string_view title, std::string_view body_html,
                     std::string_view extra_css = {});

/// A <table> with a header row; every cell is text (escaped). `id` may be empty.
std::string htmlTable(std::string_view id, const std::vector<std::string>& header,
                      const std::vector<std::vector<std::string>>& rows);

}  // namespace rapid::plot
