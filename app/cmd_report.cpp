// rapid report: one self-contained HTML page (inline SVG, no network) or a compact text summary
// of a sweep trial and its identification (Figs. 5.5, 5.6), a spin-down calibration (Fig. 2.1)
// or a lot. Drawn with rapid_plot (plot/svg.h), the one SVG writer.

#include <QCommandLineParser>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include "app/bench_store.h"
#include "app/cli.h"
#include "app/cli_json.h"
#include "app/identify_report.h"
#include "app/lot_summary.h"
#include "app/rig_file.h"
#include "app/store_open.h"
#include "base/file.h"
#include "daq/trial_file.h"
#include "ident/signal.h"
#include "plot/html.h"
#include "plot/svg.h"
#include "store/store.h"

namespace rapid::app {
namespace {

using plot::escapeHtml;
using plot::number;
constexpr double kNoValue = std::numeric_limits<double>::quiet_NaN();

constexpr const char* kReportDescription =
    "Write a report a person would rather look at: one self-contained HTML file (inline SVG\n"
    "plots with axes, units and legends; no network, scripts or fonts), or with --format text\n"
    "a compact summary on stdout.\n\n"
    "  rapid report TRIAL.csv --out r.html         a sweep trial, identified as 'rapid identify'\n"
    "  rapid report --trial ID --out r.html        a stored trial (its newest identification)\n"
    "  rapid report --result ID --out r.html       one stored identification\n"
    "  rapid report --rig-calibration ID --out r.html   a spin-down calibration (Fig. 2.1)\n"
    "  rapid report --lot NAME [--spec M.json] --out r.html   a lot: strip plots per parameter\n\n"
    "A sweep report shows the input (duty, average voltage), current, w and dw/dt; measured vs\n"
    "estimated voltage (Fig. 5.5) and both sides of the torque balance (Fig. 5.6) with the\n"
    "identified parameters on the Gaussian-smoothed signals; residuals over time and their\n"
    "histograms; the parameter table with standard errors and 95 % intervals; the excluded\n"
    "samples shaded, with their counts. When identification is refused, or the trial was\n"
    "aborted, the report shows the raw signals, the reason and what to change, and rapid exits\n"
    "4 with the report written. Long trials are drawn decimated, min/max per pixel column (the\n"
    "report says so). Numbers use the C locale.";

enum class Source { kFile, kTrial, kResult, kLot, kRig };

struct ReportOptions {
  Source source = Source::kFile;
  std::string trial_path;
  std::int64_t id = 0;
  std::string lot;
  std::string out;
  bool text = false;
  std::string db_path;
  std::string spec_path;
  std::string rig_path;
};

std::optional<ReportOptions> parseReport(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(kReportDescription);
  parser.addHelpOption();
  parser.addPositionalArgument("trial", "sweep trial file (or one of the options below)",
                               "[TRIAL.csv]");
  const QCommandLineOption trial_opt("trial", "stored trial ID", "ID");
  const QCommandLineOption result_opt("result", "stored identification ID", "ID");
  const QCommandLineOption lot_opt("lot", "stored lot NAME", "NAME");
  const QCommandLineOption rig_cal_opt("rig-calibration", "stored rig calibration ID", "ID");
  const QCommandLineOption out_opt("out", "HTML file to write (required for html)", "FILE");
  const QCommandLineOption format_opt("format", "html (default) or text", "FORMAT", "html");
  const QCommandLineOption db_opt("db", "database file (default: the rapid store)", "PATH");
  const QCommandLineOption spec_opt("spec", "lot: motor parameter file drawn as the spec line",
                                    "M.json");
  const QCommandLineOption rig_opt("rig", "TRIAL.csv: rig calibration for J_E and c_M", "RIG.json");
  parser.addOptions({trial_opt, result_opt, lot_opt, rig_cal_opt, out_opt, format_opt, db_opt,
                     spec_opt, rig_opt});
  if (!parseOrHelp(parser, args, "report")) return std::nullopt;
  ReportOptions o;
  int sources = parser.positionalArguments().size();
  for (const auto* opt : {&trial_opt, &result_opt, &lot_opt, &rig_cal_opt}) {
    if (parser.isSet(*opt)) ++sources;
  }
  if (sources != 1) {
    throw UsageError(
        "expected exactly one of TRIAL.csv, --trial ID, --result ID, --lot NAME, "
        "--rig-calibration ID");
  }
  if (parser.positionalArguments().size() > 1) throw UsageError("expected one trial file");
  if (!parser.positionalArguments().isEmpty()) {
    o.trial_path = parser.positionalArguments().constFirst().toStdString();
  } else if (parser.isSet(trial_opt)) {
    o.source = Source::kTrial;
    o.id = idValue("--trial", textValue(parser, trial_opt));
  } else if (parser.isSet(result_opt)) {
    o.source = Source::kResult;
    o.id = idValue("--result", textValue(parser, result_opt));
  } else if (parser.isSet(lot_opt)) {
    o.source = Source::kLot;
    o.lot = textValue(parser, lot_opt);
  } else {
    o.source = Source::kRig;
    o.id = idValue("--rig-calibration", textValue(parser, rig_cal_opt));
  }
  static constexpr std::string_view kFormats[] = {"html", "text"};
  o.text = choiceValue(parser, format_opt, kFormats) == "text";
  o.out = textValue(parser, out_opt);
  if (!o.text && o.out.empty()) throw UsageError("--out FILE is required for --format html");
  o.db_path = textValue(parser, db_opt);
  o.spec_path = textValue(parser, spec_opt);
  if (!o.spec_path.empty() && o.source != Source::kLot) {
    throw UsageError("--spec applies to --lot reports");
  }
  o.rig_path = textValue(parser, rig_opt);
  if (!o.rig_path.empty() && o.source != Source::kFile) {
    throw UsageError("--rig applies to a TRIAL.csv report (stored results keep their own)");
  }
  return o;
}

// ---------------------------------------------------------------- drawing helpers

const char* const kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd",
                                "#8c564b", "#e377c2", "#17becf", "#bcbd22"};

/// A time-series chart, every series decimated min/max per pixel column.
struct TimeChart {
  plot::Chart chart;
  std::size_t rows = 0;  ///< samples before decimation (largest series)
  bool decimated = false;

  TimeChart(std::string id, std::string title, std::string y_label) {
    chart.id = std::move(id);
    chart.title = std::move(title);
    chart.x.label = "time t [s]";
    chart.y.label = std::move(y_label);
  }
  void add(std::string name, const std::vector<double>& t, const std::vector<double>& y,
           std::size_t colour) {
    plot::Decimated d = plot::decimateMinMax(t, y, plot::plotColumns(chart.width_px));
    std::size_t finite = 0;
    for (const double v : y) finite += std::isfinite(v) ? 1 : 0;
    rows = std::max(rows, finite);
    decimated = decimated || d.x.size() < finite;
    plot::Series s;
    s.name = std::move(name);
    s.x = std::move(d.x);
    s.y = std::move(d.y);
    s.colour = kPalette[colour % std::size(kPalette)];
    chart.series.push_back(std::move(s));
  }
  /// The SVG and a caption naming the points drawn (min/max decimation when it applied).
  [[nodiscard]] std::string html() const {
    std::string caption = "<p class=\"note\" data-chart=\"" + escapeHtml(chart.id) + "\">";
    for (const auto& s : chart.series) {
      caption += escapeHtml(s.name) + ": <span class=\"drawn\">" + std::to_string(s.x.size()) +
                 "</span> points drawn; ";
    }
    caption += std::to_string(rows) + " finite samples";
    caption += decimated ? ", decimated min/max per pixel column (every column keeps its extremes)"
                         : ", all drawn";
    return plot::svgChart(chart) + caption + "</p>\n";
  }
};

std::string section(const std::string& title) {
  return "<h2>" + escapeHtml(title) + "</h2>\n";
}

std::string paragraph(const std::string& text, const char* cls = nullptr) {
  return std::string("<p") + (cls ? std::string(" class=\"") + cls + "\"" : "") + ">" +
         escapeHtml(text) + "</p>\n";
}

void writeReport(const ReportOptions& o, const std::string& title, const std::string& body) {
  base::writeFileAtomically(o.out, plot::htmlPage(title, body));
}

// ---------------------------------------------------------------- sweep trials

/// What a sweep report shows of an identification, from a fresh fit or a stored result.
struct FitView {
  std::string method;
  ident::ParameterEstimate r, k, js, b, cs;
  std::optional<ident::ParameterEstimate> je, cm;
  double mse_v2 = 0, rmse_v = 0, mse_nm2 = 0, rmse_nm = 0, r2 = 0, condition = 0;
  std::size_t n_used = 0, n_total = 0;
  std::optional<std::size_t> n_still, n_edge;
  bool torque_only = false;
  std::vector<std::string> warnings;
  std::optional<std::int64_t> result_id;
};

FitView viewOf(const IdentifyResult& r) {
  FitView v;
  const ident::FitReport& f = r.fit;
  v.method = std::string(ident::toString(f.method));
  v.r = f.r_ohm;
  v.k = f.k_nm_per_a;
  v.js = f.js_kgm2;
  v.b = f.b_nm_s;
  v.cs = f.cs_nm;
  if (r.own) {
    v.je = r.own->je_kgm2;
    v.cm = r.own->cm_nm;
  }
  v.mse_v2 = f.mse_v2;
  v.rmse_v = f.rmse_v;
  v.mse_nm2 = f.mse_nm2;
  v.rmse_nm = f.rmse_nm;
  v.r2 = f.r2;
  v.condition = f.condition_number;
  v.n_used = f.n_used;
  v.n_total = f.n_total;
  v.n_still = f.n_still;
  v.n_edge = f.n_edge;
  v.torque_only = f.torque_only;
  v.warnings = f.warnings;
  return v;
}

FitView viewOf(const store::ResultRow& r) {
  FitView v;
  v.method = r.method;
  v.r = r.r_ohm;
  v.k = r.k_nm_per_a;
  v.js = r.js_kgm2;
  v.b = r.b_nm_s;
  v.cs = r.cs_nm;
  v.je = r.je_kgm2;
  v.cm = r.cm_nm;
  v.mse_v2 = r.mse_v2;
  v.rmse_v = r.rmse_v;
  v.mse_nm2 = r.mse_nm2;
  v.rmse_nm = r.rmse_nm;
  v.r2 = r.r2;
  v.condition = r.condition_number;
  v.n_used = static_cast<std::size_t>(r.n_used);
  v.torque_only = !std::isfinite(r.r_ohm.value);
  v.result_id = r.id;
  const Json j = Json::parse(r.report_json, nullptr, false);
  if (j.is_object()) {
    const auto count = [&](const char* key) -> std::optional<std::size_t> {
      if (j.contains(key) && j[key].is_number_unsigned()) return j[key].get<std::size_t>();
      return std::nullopt;
    };
    v.n_still = count("n_still");
    v.n_edge = count("n_edge");
    v.n_total = count("n_total").value_or(0);
  }
  return v;
}

/// The trial's signals as the report draws them: eq. 4.2 speed, the fit's Gaussian smoothing.
struct TrialSignals {
  std::vector<double> t, duty, vbar, current, omega, alpha;  ///< raw (ω by eq. 4.2)
  std::vector<double> vbar_s, current_s, omega_s;            ///< smoothed
  std::vector<char> still, edge;                             ///< exclusion per sample
  std::size_t n_still = 0, n_edge = 0;
  std::string speed_unit = "rad/s", accel_unit = "rad/s^2";
};

TrialSignals signalsOf(const daq::Trial& trial, const ident::FitOptions& options) {
  TrialSignals s;
  const ident::FitInput in = fitInputOf(trial);
  const std::size_t n = trial.size();
  const double h = 1.0 / in.sample_rate_hz;
  const double per_count =
      in.units_per_count > 0 ? in.units_per_count : 2.0 * M_PI / (4.0 * in.encoder_cpr);
  if (in.units_per_count > 0) {
    s.speed_unit = "m/s";
    s.accel_unit = "m/s^2";
  }
  s.t = trial.time_s;
  s.duty = trial.duty;
  s.current = trial.current_a;
  s.vbar.resize(n);
  std::vector<double> theta(n);
  for (std::size_t i = 0; i < n; ++i) {
    s.vbar[i] = trial.duty[i] * trial.supply_v[i];
    theta[i] = static_cast<double>(trial.encoder_counts[i]) * per_count;
  }
  s.omega.assign(n, kNoValue);
  s.omega_s.assign(n, kNoValue);
  s.alpha.assign(n, kNoValue);
  s.vbar_s.assign(n, kNoValue);
  s.current_s.assign(n, kNoValue);
  if (n >= 5) ident::fivePointDerivative(theta, h, s.omega);
  const ident::FitOptions::Sampled sampled = options.sampledAt(in.sample_rate_hz);
  const std::vector<double> kernel = ident::gaussianKernel(sampled.window, sampled.sigma);
  if (n >= kernel.size()) {
    ident::smoothCentered(s.omega, kernel, s.omega_s);
    ident::smoothCentered(s.vbar, kernel, s.vbar_s);
    ident::smoothCentered(s.current, kernel, s.current_s);
  }
  if (n >= 5) ident::fivePointDerivative(s.omega_s, h, s.alpha);
  // Not moving: below the fit's speed threshold; edges: a stencil leaves the trial or spans a
  // reversal (the sign of ω changes within the smoothing window).
  const double still_below = options.min_speed_counts_per_sample * per_count / h;
  const std::size_t half = kernel.size() / 2;
  s.still.assign(n, 0);
  s.edge.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (std::isfinite(s.omega[i]) && std::abs(s.omega[i]) < still_below) {
      s.still[i] = 1;
      ++s.n_still;
      continue;
    }
    bool edge = !std::isfinite(s.omega_s[i]) || !std::isfinite(s.alpha[i]) ||
                !std::isfinite(s.vbar_s[i]) || !std::isfinite(s.current_s[i]);
    if (!edge) {
      const std::size_t lo = i >= half ? i - half : 0, hi = std::min(n - 1, i + half);
      for (std::size_t j = lo; j < hi && !edge; ++j) {
        edge = std::isfinite(s.omega[j]) && std::isfinite(s.omega[j + 1]) &&
               (s.omega[j] > 0) != (s.omega[j + 1] > 0);
      }
    }
    if (edge) {
      s.edge[i] = 1;
      ++s.n_edge;
    }
  }
  return s;
}

/// Runs of excluded samples as shaded x-ranges, runs closer than a pixel merged.
std::vector<plot::Shade> shadesOf(const TrialSignals& s, int columns) {
  std::vector<plot::Shade> out;
  const std::size_t n = s.t.size();
  if (n < 2) return out;
  const double px = (s.t.back() - s.t.front()) / columns;
  for (std::size_t i = 0; i < n;) {
    if (!s.still[i] && !s.edge[i]) {
      ++i;
      continue;
    }
    const std::size_t start = i;
    while (i < n && (s.still[i] || s.edge[i])) ++i;
    const double x0 = s.t[start], x1 = s.t[std::min(i, n - 1)];
    if (!out.empty() && x0 - out.back().x1 < px) {
      out.back().x1 = x1;
    } else {
      out.push_back({x0, x1});
    }
  }
  return out;
}

std::string rawSignalsHtml(const TrialSignals& s, const std::vector<plot::Shade>& shades) {
  std::string body = section("Input, current and speed");
  TimeChart duty("input-duty", "Input: duty", "duty d [-]");
  duty.add("duty", s.t, s.duty, 0);
  TimeChart volt("input-voltage", "Input: average motor voltage V = d * supply", "voltage [V]");
  volt.add("average voltage", s.t, s.vbar, 1);
  TimeChart cur("current", "Current", "current i [A]");
  cur.add("current", s.t, s.current, 2);
  TimeChart om("speed", "Speed (eq. 4.2)", "speed w [" + s.speed_unit + "]");
  om.add("w", s.t, s.omega, 3);
  TimeChart al("acceleration", "Acceleration of the smoothed speed",
               "dw/dt [" + s.accel_unit + "]");
  al.add("dw/dt", s.t, s.alpha, 4);
  for (TimeChart* c : {&duty, &volt, &cur, &om, &al}) {
    c->chart.shades = shades;
    c->chart.shade_label = shades.empty() ? "" : "excluded";
    c->chart.height_px = 200;
    body += c->html();
  }
  return body;
}

/// A balance's residual over time (zero line) and its histogram over the samples used.
/// One balance of a FitSeries as chart lines: a point per fitted row (torque rows at their hold
/// interval's middle), a break (NaN) and a shade wherever the fit skipped more than its row
/// stride, and at both ends of the trial.
struct BalanceLines {
  std::vector<double> t, measured, estimated, residual, residual_used;
  std::vector<plot::Shade> excluded;
};

BalanceLines balanceLines(const std::vector<double>& time_s, const ident::FitSeries::Balance& b,
                          bool interval, int columns) {
  BalanceLines out;
  const std::size_t m = b.sample.size();
  if (m == 0 || time_s.empty()) return out;
  std::size_t stride = std::numeric_limits<std::size_t>::max();
  for (std::size_t i = 1; i < m; ++i) stride = std::min(stride, b.sample[i] - b.sample[i - 1]);
  if (m == 1) stride = 1;
  const double px = (time_s.back() - time_s.front()) / columns;
  const auto shade = [&](double x0, double x1) {
    if (!(x1 > x0)) return;
    if (!out.excluded.empty() && x0 - out.excluded.back().x1 < px) {
      out.excluded.back().x1 = x1;
    } else {
      out.excluded.push_back({x0, x1});
    }
  };
  const auto at = [&](std::size_t k) {
    return interval && k + 1 < time_s.size() ? 0.5 * (time_s[k] + time_s[k + 1]) : time_s[k];
  };
  shade(time_s.front(), at(b.sample.front()));
  for (std::size_t i = 0; i < m; ++i) {
    if (i > 0 && b.sample[i] - b.sample[i - 1] > stride) {
      shade(at(b.sample[i - 1]), at(b.sample[i]));
      for (auto* v : {&out.t, &out.measured, &out.estimated, &out.residual}) v->push_back(kNoValue);
      out.t.back() = 0.5 * (at(b.sample[i - 1]) + at(b.sample[i]));
    }
    const double e = b.measured[i] - b.estimated[i];
    out.t.push_back(at(b.sample[i]));
    out.measured.push_back(b.measured[i]);
    out.estimated.push_back(b.estimated[i]);
    out.residual.push_back(e);
    out.residual_used.push_back(e);
  }
  shade(at(b.sample.back()), time_s.back());
  return out;
}

std::string residualHtml(const std::string& key, const std::string& balance,
                         const std::string& unit, const std::string& name,
                         const std::vector<double>& t, const std::vector<double>& residual,
                         const std::vector<double>& used) {
  TimeChart over_time("residual-" + key, balance + " residual", "residual [" + unit + "]");
  over_time.add(name, t, residual, 2);
  over_time.chart.ref_lines.push_back({0.0, "", "#000"});
  over_time.chart.height_px = 200;
  plot::Chart hist;
  hist.id = "histogram-" + key;
  hist.title = balance + " residual histogram";
  hist.x.label = "residual [" + unit + "]";
  hist.y.label = "samples [-]";
  hist.series.push_back(plot::histogram(used, 40, "samples used"));
  hist.height_px = 200;
  return over_time.html() + plot::svgChart(hist);
}

std::string estimateCell(const ident::ParameterEstimate& e) {
  return number(e.value, 8);
}

/// A voltage-balance figure, or why there is none (a torque-only fit).
std::string notApplicableOr(bool torque_only, double value) {
  return torque_only ? std::string("- (torque-only fit)") : number(value);
}

std::vector<std::string> parameterRow(const std::string& name, const ident::ParameterEstimate& e,
                                      const std::string& unit) {
  return {name, estimateCell(e), number(e.se, 3), number(e.ci95Low(), 6), number(e.ci95High(), 6),
          unit};
}

/// What to change, from the reason a trial could not be identified.
std::vector<std::string> adviceFor(const std::string& reason, bool aborted) {
  std::vector<std::string> out;
  if (aborted) {
    out.push_back(
        "The run was stopped before the sweep ended: check the cause above (a safety limit, a "
        "signal, a device fault), then run the whole sweep again; an aborted trial is not "
        "identified.");
    out.push_back(
        "If a safety limit stopped it, lower --max-voltage or raise --max-current / --max-speed "
        "within what the motor tolerates.");
  }
  if (reason.find("moving") != std::string::npos || reason.find("few") != std::string::npos) {
    out.push_back(
        "Too few moving samples: run a longer sweep (--duration) or a stronger one "
        "(--max-voltage), check the encoder counts change, or lower --min-speed.");
  }
  if (reason.find("excitation") != std::string::npos ||
      reason.find("condition") != std::string::npos) {
    out.push_back(
        "The input does not excite the parameters apart: use the standard sweep of 'rapid run' "
        "(section 4.5), not a constant or slow square-wave input.");
  }
  if (reason.find("polarity") != std::string::npos || reason.find("revers") != std::string::npos) {
    out.push_back("Check the motor and encoder wiring: speed and voltage must share their sign.");
  }
  if (out.empty()) {
    out.push_back(
        "Look at the signals below: the current, speed and input must all vary through the "
        "sweep; rerun the trial if one of them is flat, clipped or noisy.");
  }
  return out;
}

struct TrialReportInput {
  std::string label;  ///< file name or "trial N (file)"
  const daq::Trial* trial = nullptr;
  ident::FitOptions options;
  std::optional<FitView> fit;
  /// The balances as the fit used them (ident::FitSeries); without them (a stored result this
  /// rapid's fit does not reproduce) `series_note` says why the balance figures are missing.
  std::optional<ident::FitSeries> series;
  std::string series_note;
  std::string refused;  ///< why there is no fit (empty when there is one)
  std::optional<std::string> aborted;
  std::optional<std::int64_t> trial_id;
};

std::string trialHtml(const TrialReportInput& in) {
  const daq::Trial& trial = *in.trial;
  const TrialSignals s = signalsOf(trial, in.options);
  const int columns = plot::plotColumns(760);
  const std::vector<plot::Shade> shades = shadesOf(s, columns);
  std::string body;
  const auto& md = trial.metadata;
  body += paragraph("Motor " + md.motor() + ", serial " + md.motorSerial() + "; " +
                    std::to_string(trial.size()) + " rows at " + number(md.sampleRateHz()) +
                    " Hz; disc " + std::to_string(md.discBolts()) + " bolts, " +
                    std::to_string(md.discNuts()) + " nuts" +
                    (in.trial_id ? "; stored trial " + std::to_string(*in.trial_id) : ""));
  if (!in.fit) {
    std::string box = "<div class=\"refused\" id=\"refused\"><p><strong>";
    box += in.aborted ? "Trial aborted" : "Identification refused";
    box += "</strong>: <span id=\"reason\">" +
           escapeHtml(in.aborted ? *in.aborted + (in.refused.empty() ? "" : "; " + in.refused)
                                 : in.refused) +
           "</span></p><p>What to change:</p><ul>";
    for (const auto& a : adviceFor(in.refused, in.aborted.has_value())) {
      box += "<li>" + escapeHtml(a) + "</li>";
    }
    body += box + "</ul></div>\n";
    body += rawSignalsHtml(s, {});
    return body;
  }
  const FitView& f = *in.fit;
  body += section("Parameters (output shaft)");
  std::vector<std::vector<std::string>> rows;
  if (!f.torque_only) rows.push_back(parameterRow("r", f.r, "ohm"));
  rows.push_back(parameterRow("k", f.k, "N*m/A"));
  rows.push_back(parameterRow("J_S", f.js, "kg*m^2"));
  rows.push_back(parameterRow("b", f.b, "N*m*s"));
  rows.push_back(parameterRow("c_S", f.cs, "N*m"));
  if (f.je) rows.push_back(parameterRow("J_E", *f.je, "kg*m^2"));
  if (f.cm) rows.push_back(parameterRow("c_M", *f.cm, "N*m"));
  body += plot::htmlTable(
      "parameters", {"parameter", "value", "std. error", "95 % low", "95 % high", "unit"}, rows);
  if (!f.je) {
    body += paragraph(
        "J_E and c_M need a rig calibration: 'rapid identify --trial ID --rig-calibration ID'.",
        "note");
  }
  body += section("Fit metrics");
  const auto count = [](const std::optional<std::size_t>& v) {
    return v ? std::to_string(*v) : std::string("-");
  };
  body +=
      plot::htmlTable("metrics", {"metric", "value"},
                      {{"method", f.method},
                       {"voltage balance MSE [V^2]", notApplicableOr(f.torque_only, f.mse_v2)},
                       {"voltage balance RMSE [V]", notApplicableOr(f.torque_only, f.rmse_v)},
                       {"torque balance MSE [(N*m)^2]", number(f.mse_nm2)},
                       {"torque balance RMSE [N*m]", number(f.rmse_nm)},
                       {"R^2 [-]", number(f.r2, 8)},
                       {"condition number [-]", number(f.condition, 4)},
                       {"samples used [-]", std::to_string(f.n_used)},
                       {"samples in the trial [-]", std::to_string(trial.size())},
                       {"excluded by the fit: not moving [-]", count(f.n_still)},
                       {"excluded by the fit: stencil edges, reversals [-]", count(f.n_edge)},
                       {"shaded below: not moving [-]", std::to_string(s.n_still)},
                       {"shaded below: stencil edges, reversals [-]", std::to_string(s.n_edge)}});
  for (const auto& w : f.warnings) body += paragraph("warning: " + w, "note");

  // The balances exactly as fitted: the fit's own rows (ident::FitSeries), not a re-derivation.
  body += section("Balances as fitted");
  if (!in.series) {
    body += paragraph(in.series_note, "note");
  } else {
    const ident::FitSeries& fs = *in.series;
    body += paragraph(
        "Drawn from the identification's own regression rows: each balance's smoothed "
        "components at the samples the fit used, with the identified parameters and the "
        "corrections of its last pass (sensor and electrical lags, duty-step kinks, the "
        "interval-mean current), so the mean square of each residual below is the MSE in the "
        "table. Breaks and shading: samples the fit did not use (not moving, stencil edges, "
        "reversals, time gaps). Weights in the stacked solve: voltage " +
            number(fs.weight_v, 4) + ", torque " + number(fs.weight_t, 4) + ".",
        "note");
    if (!f.torque_only) {
      const BalanceLines v = balanceLines(trial.time_s, fs.voltage, false, columns);
      TimeChart fig55("fig-5-5", "Measured vs estimated voltage (Fig. 5.5), as fitted",
                      "voltage [V]");
      fig55.add("measured V (held, through the lags)", v.t, v.measured, 0);
      fig55.add("estimated r*i + k*w", v.t, v.estimated, 1);
      fig55.chart.shades = v.excluded;
      fig55.chart.shade_label = "not fitted";
      body += fig55.html();
    }
    const BalanceLines tq = balanceLines(trial.time_s, fs.torque, fs.interval_torque, columns);
    TimeChart fig56("fig-5-6", "Torque balance, both sides (Fig. 5.6), as fitted", "torque [N*m]");
    fig56.add(fs.interval_torque ? "k*i (interval mean)" : "k*i", tq.t, tq.measured, 0);
    fig56.add("J_S*dw/dt + b*w + c_S*sgn(w)", tq.t, tq.estimated, 1);
    fig56.chart.shades = tq.excluded;
    fig56.chart.shade_label = "not fitted";
    body += fig56.html();
    body += section("Residuals");
    if (!f.torque_only) {
      const BalanceLines v = balanceLines(trial.time_s, fs.voltage, false, columns);
      body += residualHtml("voltage", "Voltage balance", "V", "V - (r*i + k*w)", v.t, v.residual,
                           v.residual_used);
    }
    body += residualHtml("torque", "Torque balance", "N*m", "k*i - (J_S*dw/dt + b*w + c_S*sgn(w))",
                         tq.t, tq.residual, tq.residual_used);
  }
  body += rawSignalsHtml(s, shades);
  return body;
}

std::string trialText(const TrialReportInput& in, const IdentifyResult* fresh) {
  std::string out;
  if (!in.fit) {
    out += in.label + ": " + (in.aborted ? "trial ABORTED: " + *in.aborted : "") +
           (in.aborted && !in.refused.empty() ? "; " : "") +
           (in.refused.empty() ? "" : "identification refused: " + in.refused) + "\n";
    for (const auto& a : adviceFor(in.refused, in.aborted.has_value())) out += "  - " + a + "\n";
    return out;
  }
  if (fresh != nullptr) return identifyReportText(*fresh, in.label);
  const FitView& f = *in.fit;
  out += in.label + "  (stored result " + std::to_string(f.result_id.value_or(0)) + ", method " +
         f.method + ", " + std::to_string(f.n_used) + " samples used)\n";
  const auto line = [&](const char* name, const ident::ParameterEstimate& e, const char* unit) {
    out += std::string("  ") + name + " = " + number(e.value, 8) + " +- " + number(e.se, 3) + " " +
           unit + "\n";
  };
  if (!f.torque_only) line("r  ", f.r, "ohm");
  line("k  ", f.k, "N*m/A");
  line("J_S", f.js, "kg*m^2");
  line("b  ", f.b, "N*m*s");
  line("c_S", f.cs, "N*m");
  if (f.je) line("J_E", *f.je, "kg*m^2");
  if (f.cm) line("c_M", *f.cm, "N*m");
  out += "  RMSE " + (f.torque_only ? std::string() : number(f.rmse_v, 4) + " V, ") +
         number(f.rmse_nm, 4) + " N*m; R^2 " + number(f.r2, 6) + "\n";
  if (f.torque_only) out += "  r not identified (a torque-only fit: no voltage balance)\n";
  return out;
}

/// Identifies `trial` as `rapid identify` does; a refusal is kept as the reason.
std::optional<IdentifyResult> identifyForReport(const daq::Trial& trial,
                                                const ident::FitOptions& options,
                                                const ident::RigCalibration* rig,
                                                std::string& refused,
                                                std::optional<ident::FitSeries>& series) {
  try {
    ident::FitSeries fitted;
    IdentifyResult r = identifyTrial(trial, options, rig, &fitted);
    series = std::move(fitted);
    return r;
  } catch (const ident::IdentificationRefused& e) {
    refused = e.what();
  } catch (const std::invalid_argument& e) {
    refused = e.what();
  }
  return std::nullopt;
}

void reportTrial(const ReportOptions& o, TrialReportInput in,
                 const std::optional<IdentifyResult>& fresh) {
  if (o.text) {
    std::fputs(trialText(in, fresh ? &*fresh : nullptr).c_str(), stdout);
  } else {
    writeReport(o, "rapid report: " + in.label, trialHtml(in));
    std::fprintf(stderr, "rapid report: wrote %s\n", o.out.c_str());
  }
  if (!in.fit) {
    throw Refused(in.label + ": " +
                  (in.aborted ? "the trial was aborted (" + *in.aborted + ")"
                              : "identification refused: " + in.refused) +
                  (o.text ? "" : "; report written to " + o.out));
  }
}

/// The balances of a stored result: its fit run again on its trial with the stored method (and,
/// torque-only, its given k). Drawn only when that fit reproduces the stored parameters (1e-9
/// relative), else the note says why not: what is drawn must be what was fitted.
void storedSeries(const daq::Trial& trial, const store::ResultRow& stored, TrialReportInput& in) {
  ident::FitOptions options = in.options;
  options.method = ident::fitMethodFromString(stored.method);
  if (!std::isfinite(stored.r_ohm.value)) {
    options.torque_only = true;
    options.known_k_nm_per_a = stored.k_nm_per_a.value;
  }
  std::string refused;
  std::optional<ident::FitSeries> series;
  const std::optional<IdentifyResult> again =
      identifyForReport(trial, options, nullptr, refused, series);
  const auto same = [](const ident::ParameterEstimate& a, const ident::ParameterEstimate& b) {
    return (std::isnan(a.value) && std::isnan(b.value)) ||
           std::abs(a.value - b.value) <= 1e-9 * std::abs(b.value);
  };
  if (again && same(again->fit.r_ohm, stored.r_ohm) &&
      same(again->fit.k_nm_per_a, stored.k_nm_per_a) && same(again->fit.js_kgm2, stored.js_kgm2) &&
      same(again->fit.b_nm_s, stored.b_nm_s) && same(again->fit.cs_nm, stored.cs_nm)) {
    in.series = std::move(series);
    return;
  }
  in.series_note =
      "The balance figures are not drawn: fitting this trial again with the stored method (" +
      stored.method + ") does not reproduce stored result " + std::to_string(stored.id) +
      (again ? " (it was made with other options, or by another rapid version)"
             : " (" + refused + ")") +
      ", and a figure must show what was fitted. 'rapid identify --trial " +
      std::to_string(stored.trial_id) + "' adds an identification this report can draw.";
}

/// A trial (file or stored) with a fresh identification or a stored one.
void sweepReport(const ReportOptions& o, const std::string& label, const daq::Trial& trial,
                 std::optional<store::ResultRow> stored, std::optional<std::int64_t> trial_id,
                 const ident::RigCalibration* rig) {
  TrialReportInput in;
  in.label = label;
  in.trial = &trial;
  in.trial_id = trial_id;
  in.aborted = trial.metadata.aborted();
  in.options = readingInput([&] { return fitOptionsForTrial(trial, {}, false); }, label);
  std::optional<IdentifyResult> fresh;
  if (in.aborted) {
    in.refused = "an aborted trial is not identified";
  } else if (stored) {
    in.fit = viewOf(*stored);
    storedSeries(trial, *stored, in);
  } else {
    fresh = identifyForReport(trial, in.options, rig, in.refused, in.series);
    if (fresh) in.fit = viewOf(*fresh);
  }
  reportTrial(o, std::move(in), fresh);
}

// ---------------------------------------------------------------- spin-down

void rigReport(const ReportOptions& o, store::Store& st) {
  const auto row = st.rig(o.id);
  if (!row)
    throw InvalidInput("--rig-calibration " + std::to_string(o.id) + ": no such calibration");
  const std::string bytes = st.rigSourceBytes(o.id);
  const RigFile rf = parseRigFile(bytes, "rig calibration " + std::to_string(o.id));
  const Json prov = Json::parse(rf.provenance.dump());
  const std::string label = "rig calibration " + std::to_string(o.id) + " (" + row->source_name +
                            ", " + row->calibrated_at + ")";
  const auto unc = prov.value("uncertainty", Json::object());
  const auto se = [&](const char* key) { return unc.value(key, kNoValue); };
  const ident::RigCalibration& c = row->calibration;
  if (o.text) {
    std::printf(
        "%s\n  J_B   = %s +- %s kg*m^2\n  alpha = %s +- %s N*m\n  beta  = %s +- %s "
        "N*m/(kg*m^2)\n",
        label.c_str(), number(c.jb_kgm2).c_str(), number(se("jb_kgm2_se"), 3).c_str(),
        number(c.alpha_nm).c_str(), number(se("alpha_nm_se"), 3).c_str(),
        number(c.beta_per_s2).c_str(), number(se("beta_per_s2_se"), 3).c_str());
    for (const auto& cfg : prov.value("configurations", Json::array())) {
      std::printf("  %d bolts, %d nuts: %d trial(s), mean slope %s rad/s^2\n",
                  cfg.value("bolts", 0), cfg.value("nuts", 0), cfg.value("trials", 0),
                  number(cfg.value("mean_slope_rad_s2", kNoValue), 5).c_str());
    }
    return;
  }
  std::string body;
  body += section("Calibration (eq. 2.2: c = alpha + beta*J)");
  body += plot::htmlTable(
      "rig", {"quantity", "value", "std. error", "unit"},
      {{"J_B", number(c.jb_kgm2), number(se("jb_kgm2_se"), 3), "kg*m^2"},
       {"alpha", number(c.alpha_nm), number(se("alpha_nm_se"), 3), "N*m"},
       {"beta", number(c.beta_per_s2), number(se("beta_per_s2_se"), 3), "N*m/(kg*m^2)"},
       {"J_Bolt", number(c.jbolt_kgm2), "-", "kg*m^2"},
       {"J_Nut", number(c.jnut_kgm2), "-", "kg*m^2"}});
  // Colours by configuration.
  std::map<std::pair<int, int>, std::size_t> config_colour;
  for (const auto& cfg : prov.value("configurations", Json::array())) {
    config_colour.emplace(std::pair{cfg.value("bolts", 0), cfg.value("nuts", 0)},
                          config_colour.size());
  }
  TimeChart coast("fig-2-1", "Coast-downs |w|(t) with their fitted lines (Fig. 2.1)",
                  "speed |w| [rad/s]");
  std::size_t drawn = 0, missing = 0, missing_by_sha256 = 0;
  for (const auto& t : prov.value("trials", Json::array())) {
    const std::pair cfg{t.value("bolts", 0), t.value("nuts", 0)};
    const std::size_t colour = config_colour.emplace(cfg, config_colour.size()).first->second;
    std::optional<std::int64_t> id;
    if (t.contains("trial_id") && t["trial_id"].is_number_integer()) {
      id = t["trial_id"].get<std::int64_t>();
    } else if (t.contains("xxh128") && t["xxh128"].is_string()) {
      id = st.trialIdByXxh128(t["xxh128"].get<std::string>());
    } else if (t.contains("sha256") && t["sha256"].is_string()) {
      // Only the trials stored before schema v9 have a SHA-256 in the store.
      id = st.trialIdBySha256(t["sha256"].get<std::string>());
      if (!id) ++missing_by_sha256;
    }
    const std::string name = std::to_string(cfg.first) + " bolts, " + std::to_string(cfg.second) +
                             " nuts: " + t.value("file", "");
    if (!id || !st.trial(*id)) {
      ++missing;
      continue;
    }
    const daq::Trial trial = daq::parseTrial(st.trialSourceBytes(*id), name);
    const std::size_t n = trial.size();
    std::vector<double> theta(n), omega(n, kNoValue);
    const double per_count = 2.0 * M_PI / (4.0 * trial.metadata.encoderCpr());
    for (std::size_t i = 0; i < n; ++i) {
      theta[i] = static_cast<double>(trial.encoder_counts[i]) * per_count;
    }
    if (n >= 5) ident::fivePointDerivative(theta, 1.0 / trial.metadata.sampleRateHz(), omega);
    for (double& w : omega) w = std::abs(w);
    coast.add(name, trial.time_s, omega, colour);
    plot::Series fit;
    fit.x = {t.value("time_from_s", kNoValue), t.value("time_to_s", kNoValue)};
    fit.y = {t.value("speed_from_rad_s", kNoValue), t.value("speed_to_rad_s", kNoValue)};
    fit.colour = "#000";
    coast.chart.series.push_back(std::move(fit));
    ++drawn;
  }
  coast.chart.height_px = 320;
  body += section("Coast-downs");
  body += coast.html();
  body += paragraph(
      "Each coast-down in the colour of its disc configuration; the black segment is "
      "its fitted line |w| = |w0| + s*t (eq. 2.1). " +
          std::to_string(drawn) + " trial(s) drawn" +
          (missing ? ", " + std::to_string(missing) + " not in this store" : "") +
          (missing_by_sha256
               ? " (" + std::to_string(missing_by_sha256) +
                     " named by SHA-256 only, which trials stored since schema v9 do not have: "
                     "name them by \"xxh128\" or \"trial_id\")"
               : "") +
          ".",
      "note");
  // Friction per configuration against inertia: c = -J*s with J = J_B + added (eq. 2.1), and the
  // fitted line c = alpha + beta*J (eq. 2.2).
  plot::Chart cj;
  cj.id = "slope-vs-inertia";
  cj.title = "Friction torque per configuration against inertia (eq. 2.2)";
  cj.x.label = "inertia J = J_B + added [kg*m^2]";
  cj.y.label = "friction c = -J*slope [N*m]";
  plot::Series pts;
  pts.name = "configurations";
  pts.style = plot::SeriesStyle::kPoints;
  pts.radius_px = 4;
  std::vector<std::vector<std::string>> cfg_rows;
  double jmin = c.jb_kgm2, jmax = c.jb_kgm2;
  for (const auto& cfg : prov.value("configurations", Json::array())) {
    const double j = c.jb_kgm2 + cfg.value("added_kgm2", 0.0);
    const double slope = cfg.value("mean_slope_rad_s2", kNoValue);
    pts.x.push_back(j);
    pts.y.push_back(-j * slope);
    jmin = std::min(jmin, j);
    jmax = std::max(jmax, j);
    cfg_rows.push_back({std::to_string(cfg.value("bolts", 0)) + " bolts, " +
                            std::to_string(cfg.value("nuts", 0)) + " nuts",
                        number(cfg.value("added_kgm2", kNoValue)),
                        std::to_string(cfg.value("trials", 0)), number(slope, 5),
                        number(cfg.value("se_rad_s2", kNoValue), 3),
                        number(cfg.value("predicted_slope_rad_s2", kNoValue), 5),
                        number(cfg.value("min_r2", kNoValue), 5)});
  }
  plot::Series line;
  line.name = "c = alpha + beta*J";
  line.colour = "#d62728";
  line.x = {jmin, jmax};
  line.y = {c.alpha_nm + c.beta_per_s2 * jmin, c.alpha_nm + c.beta_per_s2 * jmax};
  cj.series = {pts, line};
  body += section("Slope against inertia");
  body += plot::svgChart(cj);
  body +=
      plot::htmlTable("configurations",
                      {"configuration", "added J [kg*m^2]", "trials [-]", "mean slope [rad/s^2]",
                       "se [rad/s^2]", "model slope [rad/s^2]", "min R^2 [-]"},
                      cfg_rows);
  writeReport(o, "rapid report: " + label, body);
  std::fprintf(stderr, "rapid report: wrote %s\n", o.out.c_str());
}

// ---------------------------------------------------------------- lots

/// The most motors a lot chart shows one column each (a label every few columns still reads).
constexpr std::size_t kStripPlotMotors = 60;
/// The most outliers named on one distribution chart (the most extreme; the table has all).
constexpr std::size_t kNamedOutliers = 8;

/// A quantity's motor means sorted by value, x = rank, the quartiles as lines (added to `lines`),
/// outliers circled and the kNamedOutliers most extreme named.
plot::Series distributionOf(const LotSummary& s, std::size_t qi, LotQuantity q,
                            std::vector<plot::RefLine>& lines) {
  std::vector<std::size_t> order(s.motors.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  const auto mean = [&](std::size_t m) { return s.motors[m].stats[qi].mean; };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return mean(a) < mean(b); });
  plot::Series means;
  means.name = "motor means, sorted";
  means.style = plot::SeriesStyle::kPoints;
  means.radius_px = 1.8;
  std::map<std::string, std::size_t> rank;
  for (std::size_t i = 0; i < order.size(); ++i) {
    means.x.push_back(static_cast<double>(i));
    means.y.push_back(mean(order[i]));
    rank.emplace(s.motors[order[i]].serial, i);
  }
  const auto quantile = [&](double p) {
    const double at = p * static_cast<double>(means.y.size() - 1);
    const auto lo = static_cast<std::size_t>(std::floor(at));
    const std::size_t hi = std::min(lo + 1, means.y.size() - 1);
    return means.y[lo] + (at - static_cast<double>(lo)) * (means.y[hi] - means.y[lo]);
  };
  // Unlabelled (the title names them): a legend entry each would crowd the top outliers' names.
  lines.push_back({quantile(0.25), "", "#7f7f7f"});
  lines.push_back({quantile(0.5), "", "#2ca02c"});
  lines.push_back({quantile(0.75), "", "#7f7f7f"});
  std::vector<const Outlier*> outliers;
  for (const auto& out : s.outliers) {
    if (out.quantity == q) outliers.push_back(&out);
  }
  std::stable_sort(outliers.begin(), outliers.end(), [](const Outlier* a, const Outlier* b) {
    return std::abs(a->z) > std::abs(b->z);
  });
  for (std::size_t i = 0; i < outliers.size(); ++i) {
    means.marked.push_back(rank[outliers[i]->serial]);
    means.marked_labels.push_back(i < kNamedOutliers ? outliers[i]->serial : "");
  }
  return means;
}

void lotReport(const ReportOptions& o, store::Store& st) {
  const auto results = lotResults(st, o.lot);
  if (results.empty()) {
    throw InvalidInput("--lot " + o.lot + ": no identified trial in this lot (rapid db lots)");
  }
  std::optional<robots::MotorParameters> spec;
  if (!o.spec_path.empty()) spec = robots::readMotorFile(o.spec_path);
  const LotSummary s = summarizeLot(o.lot, results, spec ? &*spec : nullptr, o.spec_path);
  if (o.text) {
    std::fputs(formatLotSummaryText(s).c_str(), stdout);
    return;
  }
  // Up to kStripPlotMotors motors: a strip plot by motor, every trial and each motor's mean.
  // More, and per-motor columns (and their labels) no longer fit: each quantity becomes a
  // distribution view, the motor means sorted by value (an empirical quantile plot) with the
  // quartiles and the spec as lines, and only the most extreme outliers named on the chart
  // (all of them in the outlier table).
  const bool distribution = s.motors.size() > kStripPlotMotors;
  std::map<std::string, std::size_t> index;  // serial -> x
  plot::Axis motors;
  for (const auto& m : s.motors) {
    index.emplace(m.serial, index.size());
    if (!distribution) motors.categories.push_back(m.serial);
  }
  motors.label = distribution ? "motors sorted by their mean (rank; " +
                                    std::to_string(s.motors.size()) + " motors)"
                              : "motor (by serial; " + std::to_string(s.motors.size()) + " motors)";
  std::string body;
  body += paragraph("Lot " + s.name + ": " + std::to_string(s.motors.size()) + " motors, " +
                    std::to_string(s.trials) +
                    " identified trials (the newest identification of "
                    "each). J and c are " +
                    (s.motor_own ? "the motors' own J_E and c_M" : "the system's J_S and c_S") +
                    ". Outliers: modified z-score above 3.5, circled and named" +
                    (distribution ? " (the " + std::to_string(kNamedOutliers) +
                                        " most extreme per chart; all in the table below). With "
                                        "more than " +
                                        std::to_string(kStripPlotMotors) +
                                        " motors each chart shows the distribution of the motor "
                                        "means: sorted by value, with the quartiles Q1, median, "
                                        "Q3 as lines."
                                  : "."));
  std::vector<std::vector<std::string>> summary_rows;
  for (std::size_t qi = 0; qi < static_cast<std::size_t>(LotQuantity::kMseV); ++qi) {
    const auto q = static_cast<LotQuantity>(qi);
    const QuantityInfo info = quantityInfo(q, s.motor_own);
    plot::Chart c;
    c.id = "lot-" + std::string(info.key);
    c.title = std::string(info.name) + " by motor";
    c.x = motors;
    c.y.label = std::string(info.name) + " [" + std::string(info.unit) + "]";
    c.height_px = 240;
    plot::Series trials, means;
    trials.name = "trials";
    trials.style = plot::SeriesStyle::kPoints;
    trials.radius_px = 1.6;
    trials.colour = "#7f7f7f";
    for (const auto& r : results) {
      trials.x.push_back(static_cast<double>(index[r.motor_serial]));
      trials.y.push_back(lotQuantityValue(r, q, s.motor_own));
    }
    means.name = "motor mean";
    means.style = plot::SeriesStyle::kPoints;
    means.radius_px = 2.6;
    for (std::size_t m = 0; m < s.motors.size(); ++m) {
      means.x.push_back(static_cast<double>(m));
      means.y.push_back(s.motors[m].stats[qi].mean);
    }
    std::size_t outliers = 0;
    for (const auto& out : s.outliers) {
      if (out.quantity != q) continue;
      means.marked.push_back(index[out.serial]);
      means.marked_labels.push_back(out.serial);
      ++outliers;
    }
    c.series = {trials, means};
    if (distribution) {
      c.title = std::string(info.name) + " of the motors: their means sorted (dashed: Q1, " +
                "median, Q3)";
      c.series = {distributionOf(s, qi, q, c.ref_lines)};
    }
    // The spec value, from any motor's deviation from it (100*(mean - spec)/spec).
    for (const auto& m : s.motors) {
      if (const auto dev = m.spec_deviation_pct[qi]) {
        c.ref_lines.push_back({m.stats[qi].mean / (1.0 + *dev / 100.0), "spec", "#d62728"});
        break;
      }
    }
    body += plot::svgChart(c);
    const LotStats& a = s.across[qi];
    summary_rows.push_back(
        {std::string(info.name) + " [" + std::string(info.unit) + "]", number(a.mean),
         number(a.std, 3), number(a.mean != 0 ? 100.0 * a.std / std::abs(a.mean) : kNoValue, 3),
         number(a.min), number(a.max), number(a.median), std::to_string(outliers)});
  }
  body += section("Summary over the motor means");
  body += plot::htmlTable(
      "lot-summary", {"quantity", "mean", "std", "CV [%]", "min", "max", "median", "outliers [-]"},
      summary_rows);
  std::vector<std::vector<std::string>> outlier_rows;
  for (const auto& out : s.outliers) {
    const QuantityInfo info = quantityInfo(out.quantity, s.motor_own);
    outlier_rows.push_back({out.serial,
                            std::string(info.name) + " [" + std::string(info.unit) + "]",
                            number(out.value), number(out.z, 3)});
  }
  body += section("Outliers");
  body +=
      outlier_rows.empty()
          ? paragraph("none")
          : plot::htmlTable("outliers", {"motor", "quantity", "motor mean", "z [-]"}, outlier_rows);
  body += "<details><summary>The summary as 'rapid batch' prints it</summary><pre>" +
          escapeHtml(formatLotSummaryText(s)) + "</pre></details>\n";
  writeReport(o, "rapid report: lot " + s.name, body);
  std::fprintf(stderr, "rapid report: wrote %s\n", o.out.c_str());
}

// ---------------------------------------------------------------- dispatch

void report(const ReportOptions& o) {
  if (o.source == Source::kFile) {
    const daq::Trial trial = daq::readTrialFile(o.trial_path);
    if (trial.metadata.trialKind() == daq::TrialKind::kSpindown) {
      throw UsageError(o.trial_path +
                       " is a spin-down trial: report its calibration with --rig-calibration ID "
                       "(rapid spindown stores it)");
    }
    std::optional<ident::RigCalibration> rig;
    if (!o.rig_path.empty()) rig = readRigFile(o.rig_path);
    sweepReport(o, std::filesystem::path(o.trial_path).filename().string(), trial, std::nullopt,
                std::nullopt, rig ? &*rig : nullptr);
    return;
  }
  const std::filesystem::path db = existingDatabase(o.db_path);
  const std::unique_ptr<store::Store> st = openStoreForCommand(db);
  switch (o.source) {
    case Source::kLot:
      return lotReport(o, *st);
    case Source::kRig:
      return rigReport(o, *st);
    case Source::kTrial:
    case Source::kResult: {
      std::optional<store::ResultRow> result;
      std::int64_t trial_id = o.id;
      if (o.source == Source::kResult) {
        result = st->result(o.id);
        if (!result) throw InvalidInput("--result " + std::to_string(o.id) + ": no such result");
        trial_id = result->trial_id;
      }
      const auto row = st->trial(trial_id);
      if (!row) throw InvalidInput("--trial " + std::to_string(trial_id) + ": no such trial");
      if (row->kind == "spindown") {
        throw UsageError("trial " + std::to_string(trial_id) +
                         " is a spin-down trial: report its calibration with --rig-calibration");
      }
      if (!result) {
        std::optional<std::int64_t> newest;  // the list is in id order: the newest last
        for (const auto& r : st->results({.motor_serial = row->motor_serial})) {
          if (r.trial_id == trial_id) newest = r.id;
        }
        if (newest) result = st->result(*newest);  // with its report (the list has none)
      }
      const std::string label = "trial " + std::to_string(trial_id) + " (" + row->source_name + ")";
      const daq::Trial trial = daq::parseTrial(st->trialSourceBytes(trial_id), label);
      sweepReport(o, label, trial, result, trial_id, nullptr);
      return;
    }
    case Source::kFile:
      break;
  }
}

}  // namespace

void runReport(const QStringList& args) {
  if (const auto options = parseReport(args)) report(*options);
}

}  // namespace rapid::app
