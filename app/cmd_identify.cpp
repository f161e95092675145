// rapid identify: motor parameters from a recorded sweep trial (sections 2.1, 4.2.2, 4.5).

#include <QCommandLineParser>

#include <cmath>
#include <cstdio>
#include <exception>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/identify_report.h"
#include "app/rig_file.h"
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
    "or a reversal are excluded and counted.\n";

struct IdentifyOptions {
  std::string trial_path;
  std::string rig_path;
  bool json = false;
  ident::FitOptions fit;
  bool filter_hz_given = false;
  std::string window_text, sigma_text;
};

/// "21" → samples; "0.21s" → seconds at `rate_hz`. Throws std::invalid_argument.
double samplesFrom(const std::string& text, double rate_hz, const char* option) {
  if (text.empty()) throw std::invalid_argument(std::string(option) + ": empty value");
  const bool seconds = text.back() == 's';
  const std::string number = seconds ? text.substr(0, text.size() - 1) : text;
  std::size_t used = 0;
  double value = 0.0;
  try {
    value = std::stod(number, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != number.size() || !std::isfinite(value) || value <= 0.0) {
    throw std::invalid_argument(std::string(option) + " '" + text +
                                "': expected a positive number of samples, or seconds with "
                                "an 's' suffix (e.g. 21 or 0.21s)");
  }
  return seconds ? value * rate_hz : value;
}

int usage(QCommandLineParser& parser, const std::string& message) {
  std::fprintf(stderr, "rapid identify: %s\n\n%s\n%s", message.c_str(),
               qPrintable(helpText(parser, "identify")), exitCodeHelp());
  return kExitUsage;
}

}  // namespace

int runIdentify(const QStringList& args) {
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
  if (const auto done = parseArguments(parser, args, "identify")) return *done;
  if (parser.positionalArguments().size() != 1) {
    return usage(parser, "expected exactly one trial file");
  }

  IdentifyOptions o;
  o.trial_path = parser.positionalArguments().at(0).toStdString();
  o.rig_path = parser.value(rig_opt).toStdString();
  o.json = parser.isSet(json_opt);
  o.window_text = parser.value(window_opt).toStdString();
  o.sigma_text = parser.value(sigma_opt).toStdString();
  try {
    o.fit.method = ident::fitMethodFromString(parser.value(method_opt).toStdString());
    o.fit.min_speed_counts_per_sample = std::stod(parser.value(speed_opt).toStdString());
    if (parser.isSet(filter_opt)) {
      o.fit.current_filter_hz = std::stod(parser.value(filter_opt).toStdString());
      o.filter_hz_given = true;
    }
    if (parser.isSet(k_opt)) o.fit.known_k_nm_per_a = std::stod(parser.value(k_opt).toStdString());
    o.fit.fit_offset = parser.isSet(offset_opt);
    o.fit.row_stride = std::stoi(parser.value(stride_opt).toStdString());
  } catch (const std::invalid_argument& e) {
    return usage(parser, e.what());
  } catch (const std::out_of_range& e) {
    return usage(parser, std::string("number out of range: ") + e.what());
  }

  std::optional<ident::RigCalibration> rig;
  daq::Trial trial;
  try {
    if (!o.rig_path.empty()) rig = readRigFile(o.rig_path);
    trial = daq::readTrialFile(o.trial_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rapid identify: %s\n", e.what());
    return kExitInvalidInput;
  }

  try {
    const double rate_hz = trial.metadata.sampleRateHz();
    const double window = samplesFrom(o.window_text, rate_hz, "--smoothing-window");
    o.fit.smoothing_sigma_samples = samplesFrom(o.sigma_text, rate_hz, "--smoothing-sigma");
    if (o.window_text.back() == 's') {
      // A width in seconds becomes the nearest odd number of taps.
      o.fit.smoothing_window_samples = 2 * static_cast<int>(std::lround((window - 1.0) / 2.0)) + 1;
    } else if (window != std::floor(window) || static_cast<long>(window) % 2 == 0) {
      throw std::invalid_argument("--smoothing-window " + o.window_text +
                                  ": expected an odd number of samples (e.g. 21) or seconds "
                                  "(e.g. 0.21s)");
    } else {
      o.fit.smoothing_window_samples = static_cast<int>(window);
    }
    o.fit = fitOptionsForTrial(trial, o.fit, o.filter_hz_given);
    o.fit.validate();
  } catch (const std::invalid_argument& e) {
    return usage(parser, e.what());
  }

  try {
    const IdentifyResult result = identifyTrial(trial, o.fit, rig ? &*rig : nullptr);
    if (o.json) {
      std::printf("%s\n", identifyReportJson(result, o.trial_path).dump(2).c_str());
    } else {
      std::fputs(identifyReportText(result, o.trial_path).c_str(), stdout);
    }
    return kExitOk;
  } catch (const ident::IdentificationRefused& e) {
    std::fprintf(stderr, "rapid identify: %s: refused: %s\n", o.trial_path.c_str(), e.what());
    return kExitRefused;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "rapid identify: %s: %s\n", o.trial_path.c_str(), e.what());
    return kExitInvalidInput;
  }
}

}  // namespace rapid::app
