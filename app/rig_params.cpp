#include "app/rig_params.h"

#include <charconv>
#include <cmath>
#include <system_error>

#include "app/data_dir.h"
#include "base/error.h"
#include "base/file.h"
#include "base/format.h"

namespace rapid::app {
namespace {

// Hand-rolled on purpose: the format is a deliberately tiny subset of OpenSCAD, and no Debian
// library parses OpenSCAD; a strict line scanner gives exact line:column errors.
class LineScanner {
 public:
  LineScanner(std::string_view line, std::string_view source, std::size_t line_no)
      : line_(line), source_(source), line_no_(line_no) {}

  void skipBlanks() {
    while (pos_ < line_.size() && (line_[pos_] == ' ' || line_[pos_] == '\t')) ++pos_;
  }
  [[nodiscard]] bool atEnd() const { return pos_ >= line_.size(); }
  [[nodiscard]] bool startsWith(std::string_view s) const {
    return line_.substr(pos_).substr(0, s.size()) == s;
  }
  [[nodiscard]] std::size_t pos() const { return pos_; }
  void advance(std::size_t n) { pos_ += n; }
  [[nodiscard]] char peek() const { return atEnd() ? '\0' : line_[pos_]; }
  [[nodiscard]] std::string_view rest() const { return line_.substr(pos_); }

  [[noreturn]] void fail(const std::string& expected) const {
    failAt(pos_,
           "expected " + expected + ", got " + (atEnd() ? "end of line" : base::quote(rest())));
  }
  [[noreturn]] void failAt(std::size_t pos, const std::string& message) const {
    throw base::InputError(std::string(source_), line_no_, base::textPosition(line_, pos).column,
                           message);
  }

 private:
  std::string_view line_;
  std::string_view source_;
  std::size_t line_no_;
  std::size_t pos_ = 0;
};

bool isNameStart(char c) {
  return c >= 'a' && c <= 'z';
}
bool isNameChar(char c) {
  return isNameStart(c) || (c >= '0' && c <= '9') || c == '_';
}
bool isDigit(char c) {
  return c >= '0' && c <= '9';
}

std::string trim(std::string_view s) {
  std::size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t')) --e;
  return std::string(s.substr(b, e - b));
}

/// Scans [+-]?digits[.digits][(e|E)[+-]?digits]; returns its length or 0.
std::size_t numberLength(std::string_view s) {
  std::size_t i = 0;
  if (i < s.size() && (s[i] == '+' || s[i] == '-')) ++i;
  const std::size_t int_start = i;
  while (i < s.size() && isDigit(s[i])) ++i;
  if (i == int_start) return 0;
  if (i < s.size() && s[i] == '.') {
    const std::size_t frac_start = ++i;
    while (i < s.size() && isDigit(s[i])) ++i;
    if (i == frac_start) return 0;
  }
  if (i < s.size() && (s[i] == 'e' || s[i] == 'E')) {
    std::size_t j = i + 1;
    if (j < s.size() && (s[j] == '+' || s[j] == '-')) ++j;
    const std::size_t exp_start = j;
    while (j < s.size() && isDigit(s[j])) ++j;
    if (j == exp_start) return 0;
    i = j;
  }
  return i;
}

}  // namespace

const RigParam* RigParams::find(std::string_view name) const {
  for (const RigParam& p : params_) {
    if (p.name == name) return &p;
  }
  return nullptr;
}

double RigParams::get(std::string_view name) const {
  const RigParam* p = find(name);
  if (p == nullptr) {
    throw base::InputError(source_, 0, 0, "missing parameter '" + std::string(name) + "'");
  }
  return p->value;
}

int RigParams::getInt(std::string_view name) const {
  const double v = get(name);
  if (v != std::floor(v) || std::abs(v) > 1e6) {
    const RigParam* p = find(name);
    throw base::InputError(source_, p->line, 0,
                           std::string(name) + " = " + base::shortestDecimal(v) +
                               ": expected a whole number of at most 1e6");
  }
  return static_cast<int>(v);
}

RigParams parseRigParams(std::string_view text, std::string_view source) {
  std::vector<RigParam> params;
  std::size_t line_no = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    ++line_no;
    const bool last = end == text.size();
    start = end + 1;

    LineScanner sc(line, source, line_no);
    sc.skipBlanks();
    if (sc.atEnd() || sc.startsWith("//")) {
      if (last) break;
      continue;
    }
    if (!isNameStart(sc.peek())) sc.fail("a parameter name [a-z][a-z0-9_]* or a // comment");
    const std::size_t name_start = sc.pos();
    while (isNameChar(sc.peek())) sc.advance(1);
    std::string name(line.substr(name_start, sc.pos() - name_start));
    sc.skipBlanks();
    if (sc.peek() != '=') sc.fail("'=' after '" + name + "'");
    sc.advance(1);
    sc.skipBlanks();
    const std::size_t num_start = sc.pos();
    const std::size_t len = numberLength(sc.rest());
    if (len == 0) sc.fail("a plain decimal number (no expressions)");
    std::string_view token = line.substr(num_start, len);
    if (token.front() == '+') token.remove_prefix(1);
    double value = 0.0;
    const auto [ptr, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (ec != std::errc() || ptr != token.data() + token.size() || !std::isfinite(value)) {
      sc.fail("a finite number");
    }
    sc.advance(len);
    sc.skipBlanks();
    if (sc.peek() != ';') sc.fail("';' after the number");
    sc.advance(1);
    sc.skipBlanks();
    if (!sc.startsWith("//")) sc.fail("a trailing '// unit, meaning' comment");
    sc.advance(2);
    std::string comment = trim(sc.rest());
    if (comment.empty()) sc.fail("a unit in the trailing comment");
    for (const RigParam& p : params) {
      if (p.name == name) {
        sc.failAt(name_start,
                  "'" + name + "' repeats the parameter of line " + std::to_string(p.line));
      }
    }
    params.push_back({std::move(name), value, std::move(comment), line_no});
    if (last) break;
  }
  return RigParams(std::string(source), std::move(params));
}

RigParams readRigParams(const std::filesystem::path& path) {
  return parseRigParams(base::readFile(path), path.string());
}

std::filesystem::path defaultRigParamsPath() {
  return dataDir() / "rapid_params.scad";
}

ident::BoltNutGeometry boltNutGeometry(const RigParams& p) {
  constexpr double kMm = 1e-3;
  ident::BoltNutGeometry g;
  g.hole_count = p.getInt("hole_count");
  g.max_nuts_per_bolt = p.getInt("nuts_per_bolt_max");
  g.disc_radius_m = p.get("disc_radius_mm") * kMm;
  g.hole_depth_m = p.get("hole_depth_mm") * kMm;
  g.bolt_length_m = p.get("bolt_length_mm") * kMm;
  g.bolt_pitch_diameter_m = p.get("bolt_pitch_diameter_mm") * kMm;
  g.bolt_head_af_m = p.get("bolt_head_af_mm") * kMm;
  g.bolt_head_height_m = p.get("bolt_head_height_mm") * kMm;
  g.nut_af_m = p.get("nut_af_mm") * kMm;
  g.nut_height_m = p.get("nut_height_mm") * kMm;
  g.steel_density_kg_m3 = p.get("steel_density_kg_m3");
  if (p.find("bolt_mass_kg") != nullptr) g.bolt_mass_kg = p.get("bolt_mass_kg");
  if (p.find("nut_mass_kg") != nullptr) g.nut_mass_kg = p.get("nut_mass_kg");
  try {
    g.validate();
  } catch (const std::invalid_argument& e) {
    throw base::InputError(p.source(), 0, 0, e.what());
  }
  return g;
}

}  // namespace rapid::app
