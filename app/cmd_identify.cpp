// rapid identify: motor parameters from a recorded sweep trial (sections 2.1, 4.2.2, 4.5).

#include <QCommandLineParser>

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/identify_report.h"
#include "app/rig_file.h"
#include "base/check.h"
#include "base/error.h"
#include "base/format.h"
#include "daq/trial_file.h"
#include "ident/motor_fit.h"

namespace rapid::app {
namespace {

constexpr const char* kDescription =
    "Identify r, k, J_S, b and c_S of the motor in a sweep trial: voltage balance\n"
    "V = r*i + k*w (eq. 2.7) and torque balance J_S*dw/dt = k*i - b*w - c_S*sgn(w) (eq. 2.10),\n"
    "stacked and solved by least squares (eq. 4.3). With --rig, also the motor's own inertia\n"
    "J_E (eq. 2.9) and Coulomb friction c_M (eq. 2.11), using the trial's disc_bolts/disc_nuts.\n\n"
    "Methods:\n"
    "  weighted  (default) bias-corrected: duty/sensor timing aligned, identical smoothing of\n"
    "            every signal in a balance, current-filter lag compensated, torque balance\n"
    "            integrated over each held duty step, reversals guarded, balances weighted by\n"
    "            their residual scale. See docs/identification.md for the evidence.\n"
    "  paper     the seed's plain pipeline (eq. 4.2 speeds, Gaussian-smoothed acceleration,\n"
    "            unweighted least squares), kept for comparison; biased on realistic data.\n\n"
    "Smoothing: a centred Gaussian (no phase delay) of --smoothing-window taps (default 21)\n"
    "and standard deviation --smoothing-sigma (default 3.5 samples); either may be given in\n"
    "samples ('21') or seconds ('0.21s'). Rows whose stencils leave the trial or touch a stop\n"
    "or a reversal are excluded and counted.\n"
    "--json prints one object (schema rapid-identify, docs/cli-json.md).\n";

/// A smoothing length as given: samples ("21") or seconds ("0.21s"), converted once the trial's
/// sample rate is known.
struct SmoothingLength {
  double value = 0.0;
  bool seconds = false;
  [[nodiscard]] double samples(double rate_hz) const { return seconds ? value * rate_hz : value; }
};

struct IdentifyOptions {
  std::string trial_path;
  std::string rig_path;  ///< empty: no J_E, c_M
  bool json = false;
  /// Everything but the smoothing, which needs the trial's rate; the current-filter cut-off is
  /// the trial's `current_filter_hz` unless filter_hz_given.
  ident::FitOptions fit;
  bool filter_hz_given = false;
  SmoothingLength window{21.0, false};
  SmoothingLength sigma{3.5, false};
};

/// "21" → samples; "0.21s" → seconds. @throws UsageError.
SmoothingLength smoothingLength(const QCommandLineParser& parser,
                                const QCommandLineOption& option) {
  const std::string text = textValue(parser, option);
  SmoothingLength out;
  out.seconds = !text.empty() && text.back() == 's';
  const QString number =
      QString::fromStdString(out.seconds ? text.substr(0, text.size() - 1) : text);
  bool ok = false;
  out.value = number.toDouble(&ok);
  if (!ok || !base::Range::positive().contains(out.value)) {
    throw UsageError(base::InvalidValue(optionName(option),
                                        "a number of samples > 0, or of seconds with an 's' "
                                        "suffix (e.g. 21 or 0.21s)",
                                        base::quote(text))
                         .what());
  }
  return out;
}

/// nullopt after --help. @throws UsageError.
std::optional<IdentifyOptions> parseIdentify(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(kDescription);
  parser.addHelpOption();
  parser.addPositionalArgument("trial", "sweep trial file (rapid-trial CSV)", "TRIAL.csv");
  const QCommandLineOption rig_opt("rig", "rig calibration from 'rapid spindown' (JSON)",
                                   "RIG.json");
  const QCommandLineOption method_opt("method", "weighted (default) or paper", "METHOD",
                                      "weighted");
  const QCommandLineOption json_opt("json", "print one JSON object instead of a table");
  const QCommandLineOption window_opt(
      "smoothing-window", "Gaussian window, samples or seconds (odd; default 21)", "N|Ss", "21");
  const QCommandLineOption sigma_opt(
      "smoothing-sigma", "Gaussian sigma, samples or seconds (default 3.5)", "N|Ss", "3.5");
  const QCommandLineOption speed_opt(
      "min-speed", "not-moving threshold in encoder counts per sample (default 1)", "COUNTS", "1");
  const QCommandLineOption filter_opt(
      "current-filter-hz",
      "RC cut-off of the current sensor (default: trial metadata current_filter_hz, else 93)",
      "HZ");
  const QCommandLineOption k_opt(
      "k-nm-per-a", "known torque constant: fit J_S, b, c_S (and r) with k given", "K");
  const QCommandLineOption offset_opt("offset", "also fit a constant torque offset (N*m)");
  const QCommandLineOption stride_opt(
      "row-stride", "regress every n-th smoothed sample (1-8, default 4; same accuracy, faster)",
      "N", "4");
  parser.addOptions({rig_opt, method_opt, json_opt, window_opt, sigma_opt, speed_opt, filter_opt,
                     k_opt, offset_opt, stride_opt});
  if (!parseOrHelp(parser, args, "identify")) return std::nullopt;
  if (parser.positionalArguments().size() != 1) {
    throw UsageError("expected exactly one trial file");
  }

  IdentifyOptions o;
  o.trial_path = parser.positionalArguments().constFirst().toStdString();
  o.rig_path = textValue(parser, rig_opt);
  o.json = parser.isSet(json_opt);
  static constexpr std::string_view kMethods[] = {"weighted", "paper"};
  o.fit.method = ident::fitMethodFromString(choiceValue(parser, method_opt, kMethods));
  o.fit.min_speed_counts_per_sample = numberValue(parser, speed_opt, base::Range::nonNegative());
  if (parser.isSet(filter_opt)) {
    o.fit.current_filter_hz = numberValue(parser, filter_opt, base::Range::positive());
    o.filter_hz_given = true;
  }
  if (parser.isSet(k_opt)) {
    o.fit.known_k_nm_per_a = numberValue(parser, k_opt, base::Range::positive());
  }
  o.fit.fit_offset = parser.isSet(offset_opt);
  o.fit.row_stride =
      static_cast<int>(integerValue(parser, stride_opt, base::Range::closed(1, 8).integer()));
  o.window = smoothingLength(parser, window_opt);
  if (!o.window.seconds &&
      (o.window.value != std::floor(o.window.value) || std::fmod(o.window.value, 2.0) == 0.0)) {
    throw UsageError(
        base::InvalidValue(optionName(window_opt),
                           "an odd number of samples (e.g. 21) or seconds (e.g. 0.21s)",
                           base::quote(textValue(parser, window_opt)))
            .what());
  }
  o.sigma = smoothingLength(parser, sigma_opt);
  return o;
}

/// The options' fit settings for this trial: smoothing in samples at its rate (a width in
/// seconds becomes the nearest odd number of taps), its current-filter cut-off.
/// @throws InvalidInput for unusable metadata, UsageError when the settings are out of range.
ident::FitOptions fitOptionsFor(const IdentifyOptions& o, const daq::Trial& trial) {
  ident::FitOptions fit = o.fit;
  const double rate_hz = readingInput([&] { return trial.metadata.sampleRateHz(); }, o.trial_path);
  const double window = o.window.samples(rate_hz);
  fit.smoothing_window_samples = o.window.seconds
                                     ? 2 * static_cast<int>(std::lround((window - 1.0) / 2.0)) + 1
                                     : static_cast<int>(window);
  fit.smoothing_sigma_samples = o.sigma.samples(rate_hz);
  fit =
      readingInput([&] { return fitOptionsForTrial(trial, fit, o.filter_hz_given); }, o.trial_path);
  try {
    fit.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return fit;
}

void identify(const IdentifyOptions& o) {
  std::optional<ident::RigCalibration> rig;
  if (!o.rig_path.empty()) rig = readRigFile(o.rig_path);
  const daq::Trial trial = daq::readTrialFile(o.trial_path);
  const ident::FitOptions fit = fitOptionsFor(o, trial);
  IdentifyResult result;
  try {
    result = identifyTrial(trial, fit, rig ? &*rig : nullptr);
  } catch (const ident::IdentificationRefused& e) {
    throw Refused(o.trial_path + ": refused: " + e.what());
  } catch (const std::invalid_argument& e) {
    throw InvalidInput(o.trial_path + ": " + e.what());
  }
  if (o.json) {
    Json doc = jsonDocument("identify");
    doc.update(identifyReportJson(result, o.trial_path));
    printJson(doc);
  } else {
    std::fputs(identifyReportText(result, o.trial_path).c_str(), stdout);
  }
}

}  // namespace

void runIdentify(const QStringList& args) {
  if (const auto options = parseIdentify(args)) identify(*options);
}

}  // namespace rapid::app
