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
    "or far below the estimation trial's own, is flagged POOR (exit code stays 0).\n";

struct IdentifyOptions {
  std::string trial_path;
  std::string rig_path;
  std::string validate_path;
  bool json = false;
  ident::FitOptions fit;
  bool filter_hz_given = false;
};

/// A smoothing length: "21" → samples; "0.21s" → seconds. Throws std::invalid_argument.
struct Length {
  double value = 0.0;
  bool seconds = false;
};
Length lengthFrom(const std::string& text, const char* option) {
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
  if (used == 0 || used != number.size() || !std::isfinite(value) || value <= 0.0) {
    throw std::invalid_argument(std::string(option) + " '" + text +
                                "': expected a positive number of samples, or seconds with "
                                "an 's' suffix (e.g. 21 or 0.21s)");
  }
  return {value, seconds};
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
  if (const auto done = parseArguments(parser, args, "identify")) return *done;
  if (parser.positionalArguments().size() != 1) {
    return usage(parser, "expected exactly one trial file");
  }

  IdentifyOptions o;
  o.trial_path = parser.positionalArguments().at(0).toStdString();
  o.rig_path = parser.value(rig_opt).toStdString();
  o.validate_path = parser.value(validate_opt).toStdString();
  o.json = parser.isSet(json_opt);
  try {
    o.fit.method = ident::fitMethodFromString(parser.value(method_opt).toStdString());
    o.fit.min_speed_counts_per_sample = std::stod(parser.value(speed_opt).toStdString());
    if (parser.isSet(filter_opt)) {
      o.fit.current_filter_hz = std::stod(parser.value(filter_opt).toStdString());
      o.filter_hz_given = true;
    }
    if (parser.isSet(inductance_opt)) {
      o.fit.inductance_h = std::stod(parser.value(inductance_opt).toStdString());
    }
    if (parser.isSet(k_opt)) o.fit.known_k_nm_per_a = std::stod(parser.value(k_opt).toStdString());
    o.fit.fit_offset = parser.isSet(offset_opt);
    o.fit.torque_only = parser.isSet(torque_only_opt);
    if (o.fit.torque_only && !o.fit.known_k_nm_per_a) {
      throw std::invalid_argument(
          "--torque-only needs --k-nm-per-a (the torque balance alone cannot fix the scale of k, "
          "J_S, b and c_S)");
    }
    if (parser.isSet(stride_opt)) {
      o.fit.row_stride = std::stoi(parser.value(stride_opt).toStdString());
    }
    if (parser.isSet(window_opt)) {
      const Length w = lengthFrom(parser.value(window_opt).toStdString(), "--smoothing-window");
      if (w.seconds) {
        o.fit.smoothing_window_s = w.value;
      } else if (w.value != std::floor(w.value) || std::fmod(w.value, 2.0) != 1.0) {
        throw std::invalid_argument("--smoothing-window " + parser.value(window_opt).toStdString() +
                                    ": expected an odd number of samples (e.g. 21) or seconds "
                                    "(e.g. 0.21s)");
      } else {
        o.fit.smoothing_window_samples = static_cast<int>(w.value);
      }
    }
    if (parser.isSet(sigma_opt)) {
      const Length s = lengthFrom(parser.value(sigma_opt).toStdString(), "--smoothing-sigma");
      if (s.seconds) {
        o.fit.smoothing_sigma_s = s.value;
      } else {
        o.fit.smoothing_sigma_samples = s.value;
      }
    }
    o.fit.validate();
  } catch (const std::invalid_argument& e) {
    return usage(parser, e.what());
  } catch (const std::out_of_range& e) {
    return usage(parser, std::string("number out of range: ") + e.what());
  }

  std::optional<ident::RigCalibration> rig;
  daq::Trial trial;
  daq::Trial validation;
  try {
    if (!o.rig_path.empty()) rig = readRigFile(o.rig_path);
    trial = daq::readTrialFile(o.trial_path);
    if (!o.validate_path.empty()) validation = daq::readTrialFile(o.validate_path);
    // What the metadata adds is checked by identifyMotor (exit 3, naming the field).
    o.fit = fitOptionsForTrial(trial, o.fit, o.filter_hz_given);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rapid identify: %s\n", e.what());
    return kExitInvalidInput;
  }

  std::string stage = o.trial_path;
  try {
    IdentifyResult result = identifyTrial(trial, o.fit, rig ? &*rig : nullptr);
    if (!o.validate_path.empty()) {
      stage = o.validate_path + " (validation)";
      validateOnTrial(result, o.fit, trial, validation, o.validate_path);
    }
    if (o.json) {
      std::printf("%s\n", identifyReportJson(result, o.trial_path).dump(2).c_str());
    } else {
      std::fputs(identifyReportText(result, o.trial_path).c_str(), stdout);
    }
    return kExitOk;
  } catch (const ident::IdentificationRefused& e) {
    std::fprintf(stderr, "rapid identify: %s: refused: %s\n", stage.c_str(), e.what());
    return kExitRefused;
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "rapid identify: %s: %s\n", stage.c_str(), e.what());
    return kExitInvalidInput;
  }
}

}  // namespace rapid::app
