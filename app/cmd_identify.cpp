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
    "            every signal in a balance, electrical and current-sensor lags modelled,\n"
    "            supply sag modelled, torque balance integrated over each held duty step,\n"
    "            reversals guarded, balances weighted by their residual scale.\n"
    "            See docs/identification.md for the evidence.\n"
    "  paper     the seed's plain pipeline (eq. 4.2 speeds, Gaussian-smoothed acceleration,\n"
    "            unweighted least squares), kept for comparison; biased on realistic data.\n\n"
    "Smoothing: a centred Gaussian (no phase delay), window --smoothing-window (default 0.21 s)\n"
    "and standard deviation --smoothing-sigma (default 0.035 s); either may be given in\n"
    "samples ('21') or seconds ('0.21s'). Defaults are in seconds, so they mean the same at any\n"
    "sample rate. Rows whose stencils leave the trial or touch a stop or a reversal are\n"
    "excluded and counted.\n\n"
    "The trial's metadata completes the options: current_filter_hz, motor_inductance_h (the\n"
    "electrical time constant L/r is modelled; without it r is biased low by about the\n"
    "printed amount per 0.1 ms of L/r), drive: current (torque-only), and axis: linear with\n"
    "scale_m_per_count (a linear axis in SI units: m, m/s, J_S in kg, b in N*s/m, c_S in N,\n"
    "k in N per unit of the current column, 1 when it logs the force in N).\n\n"
    "Torque-only (--torque-only, or metadata drive: current): for current-controlled drives\n"
    "whose logs hold current and position but no voltage. J_S, b, c_S (and --offset) from the\n"
    "torque balance with k given (--k-nm-per-a, required); r is reported as not identified.\n\n"
    "Validation (--validate B.csv): the identified model is simulated free-running on a second\n"
    "trial of the same motor (from its average voltage, or its current for torque-only fits)\n"
    "and compared with the measured speed and current (fit % = 100*(1 - |y - y^|/|y - mean y|),\n"
    "as MATLAB's compare), plus the one-step-ahead RMS of each balance. A speed fit below 90 %,\n"
    "or far below the estimation trial's own, is flagged POOR (exit code stays 0).\n"
    "--json prints one object (schema rapid-identify, docs/cli-json.md).\n";

/// A smoothing length as given: samples ("21") or seconds ("0.21s").
struct SmoothingLength {
  double value = 0.0;
  bool seconds = false;
};

struct IdentifyOptions {
  std::string trial_path;
  std::string rig_path;       ///< empty: no J_E, c_M
  std::string validate_path;  ///< empty: no validation
  bool json = false;
  /// As given; the trial's metadata completes it (fitOptionsForTrial): the current-filter
  /// cut-off is the trial's `current_filter_hz` unless filter_hz_given.
  ident::FitOptions fit;
  bool filter_hz_given = false;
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
      "smoothing-window", "Gaussian window, samples (odd) or seconds (default 0.21s)", "N|Ss");
  const QCommandLineOption sigma_opt("smoothing-sigma",
                                     "Gaussian sigma, samples or seconds (default 0.035s)", "N|Ss");
  const QCommandLineOption speed_opt(
      "min-speed", "not-moving threshold in encoder counts per sample (default 1)", "COUNTS", "1");
  const QCommandLineOption filter_opt(
      "current-filter-hz",
      "RC cut-off of the current sensor (default: trial metadata current_filter_hz, else 93)",
      "HZ");
  const QCommandLineOption inductance_opt(
      "inductance-h",
      "armature inductance in H (default: trial metadata motor_inductance_h, else 0 with a "
      "warning)",
      "H");
  const QCommandLineOption k_opt(
      "k-nm-per-a", "known torque constant: fit J_S, b, c_S (and r) with k given", "K");
  const QCommandLineOption offset_opt("offset", "also fit a constant torque offset (N*m)");
  const QCommandLineOption torque_only_opt(
      "torque-only",
      "current-controlled drive: the torque balance alone (needs --k-nm-per-a; r not identified)");
  const QCommandLineOption validate_opt(
      "validate", "check the identified model on a second trial of the same motor", "B.csv");
  const QCommandLineOption stride_opt(
      "row-stride", "regress every n-th smoothed sample (1-1000; default: one row per 0.04 s)",
      "N");
  parser.addOptions({rig_opt, method_opt, json_opt, window_opt, sigma_opt, speed_opt, filter_opt,
                     inductance_opt, k_opt, offset_opt, torque_only_opt, validate_opt, stride_opt});
  if (!parseOrHelp(parser, args, "identify")) return std::nullopt;
  if (parser.positionalArguments().size() != 1) {
    throw UsageError("expected exactly one trial file");
  }

  IdentifyOptions o;
  o.trial_path = parser.positionalArguments().constFirst().toStdString();
  o.rig_path = textValue(parser, rig_opt);
  o.validate_path = textValue(parser, validate_opt);
  o.json = parser.isSet(json_opt);
  static constexpr std::string_view kMethods[] = {"weighted", "paper"};
  o.fit.method = ident::fitMethodFromString(choiceValue(parser, method_opt, kMethods));
  o.fit.min_speed_counts_per_sample = numberValue(parser, speed_opt, base::Range::nonNegative());
  if (parser.isSet(filter_opt)) {
    o.fit.current_filter_hz = numberValue(parser, filter_opt, base::Range::positive());
    o.filter_hz_given = true;
  }
  if (parser.isSet(inductance_opt)) {
    o.fit.inductance_h = numberValue(parser, inductance_opt, base::Range::nonNegative());
  }
  if (parser.isSet(k_opt)) {
    o.fit.known_k_nm_per_a = numberValue(parser, k_opt, base::Range::positive());
  }
  o.fit.fit_offset = parser.isSet(offset_opt);
  o.fit.torque_only = parser.isSet(torque_only_opt);
  if (o.fit.torque_only && !o.fit.known_k_nm_per_a) {
    throw UsageError(
        "--torque-only needs --k-nm-per-a (the torque balance alone cannot fix the scale of k, "
        "J_S, b and c_S)");
  }
  if (parser.isSet(stride_opt)) {
    o.fit.row_stride =
        static_cast<int>(integerValue(parser, stride_opt, base::Range::closed(1, 1000).integer()));
  }
  if (parser.isSet(window_opt)) {
    const SmoothingLength w = smoothingLength(parser, window_opt);
    if (w.seconds) {
      o.fit.smoothing_window_s = w.value;
    } else if (w.value != std::floor(w.value) || std::fmod(w.value, 2.0) != 1.0) {
      throw UsageError(
          base::InvalidValue(optionName(window_opt),
                             "an odd number of samples (e.g. 21) or seconds (e.g. 0.21s)",
                             base::quote(textValue(parser, window_opt)))
              .what());
    } else {
      o.fit.smoothing_window_samples = static_cast<int>(w.value);
    }
  }
  if (parser.isSet(sigma_opt)) {
    const SmoothingLength sg = smoothingLength(parser, sigma_opt);
    if (sg.seconds) {
      o.fit.smoothing_sigma_s = sg.value;
    } else {
      o.fit.smoothing_sigma_samples = sg.value;
    }
  }
  try {
    o.fit.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  return o;
}

/// The options completed from the trial's metadata (fitOptionsForTrial).
/// @throws InvalidInput for unusable metadata (identifyMotor checks the values it adds).
ident::FitOptions fitOptionsFor(const IdentifyOptions& o, const daq::Trial& trial) {
  return readingInput([&] { return fitOptionsForTrial(trial, o.fit, o.filter_hz_given); },
                      o.trial_path);
}

void identify(const IdentifyOptions& o) {
  std::optional<ident::RigCalibration> rig;
  if (!o.rig_path.empty()) rig = readRigFile(o.rig_path);
  const daq::Trial trial = daq::readTrialFile(o.trial_path);
  std::optional<daq::Trial> validation;
  if (!o.validate_path.empty()) validation = daq::readTrialFile(o.validate_path);
  const ident::FitOptions fit = fitOptionsFor(o, trial);
  IdentifyResult result;
  std::string stage = o.trial_path;
  try {
    result = identifyTrial(trial, fit, rig ? &*rig : nullptr);
    if (validation) {
      stage = o.validate_path + " (validation)";
      validateOnTrial(result, fit, trial, *validation, o.validate_path);
    }
  } catch (const ident::IdentificationRefused& e) {
    throw Refused(stage + ": refused: " + e.what());
  } catch (const std::invalid_argument& e) {
    throw InvalidInput(stage + ": " + e.what());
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
