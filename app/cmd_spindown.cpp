// rapid spindown: calibrate the bare rig, J_B, α and β, from spin-down trials (section 2.1).

#include <QCommandLineParser>
#include <QDateTime>

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/bench_store.h"
#include "app/cli.h"
#include "app/identify_report.h"
#include "app/rig_file.h"
#include "app/rig_params.h"
#include "base/file.h"
#include "daq/trial_file.h"
#include "ident/disc_loads.h"
#include "ident/spindown.h"
#include "store/store.h"

namespace rapid::app {
namespace {

constexpr const char* kSpindownDescription =
    "Calibrate the bare rig from spin-down trials (motor removed; section 2.1).\n\n"
    "Each trial (trial_kind: spindown, disc_bolts, disc_nuts in its metadata) holds rest, a\n"
    "hand spin, a coast-down to rest, rest. Per trial the coast-down is found automatically\n"
    "(from where |w| falls below 90 % of its peak until it falls below 5 %) and |w|(t) is\n"
    "fitted by a straight line, J*dw/dt = -c*sgn(w) (eq. 2.1); R^2 below --r2-warning is\n"
    "flagged. Slopes are averaged per configuration (both directions alike) and\n"
    "c = alpha + beta*J (eq. 2.2) is solved across configurations for J_B, alpha and beta by\n"
    "weighted least squares, linear in (J_B, gamma = alpha + beta*J_B, beta), refined by\n"
    "Gauss-Newton; with the seed's three loads (0, J_N, 2*J_N) the closed form of eq. 2.3 is\n"
    "reported too. At least three configurations of different inertia are needed.\n\n"
    "J_Bolt and J_Nut come from the mechanical parameter file (--params, default the\n"
    "repository's mechanical/rapid_params.scad) unless --jbolt/--jnut override them.\n"
    "--out writes the rig description (rapid-rig JSON) with the trials, per-configuration\n"
    "slopes and R^2 as provenance; --json prints that rig description (schema rapid-rig).\n"
    "The spin-down trials and the calibration are stored in the rapid store (--db PATH, else\n"
    "$XDG_DATA_HOME/rapid/rapid.db) unless --no-store: the provenance names each trial's store\n"
    "id, SHA-256 and XXH3-128 (xxh128sum), and 'rapid identify --rig-calibration ID' uses the\n"
    "stored calibration.";

struct SpindownOptions {
  std::vector<std::string> trials;
  std::optional<double> jbolt_kgm2, jnut_kgm2;  ///< override the parameter file
  std::string params_path;
  std::string out_path;  ///< empty: no rig file written
  bool json = false;
  ident::SpindownOptions fit;
  StoreSelection store;
};

/// nullopt after --help. @throws UsageError.
std::optional<SpindownOptions> parseSpindown(const QStringList& args) {
  QCommandLineParser parser;
  parser.setApplicationDescription(kSpindownDescription);
  parser.addHelpOption();
  parser.addPositionalArgument("trials", "spin-down trial files (rapid-trial CSV)", "TRIALS...");
  const QCommandLineOption jbolt_opt("jbolt", "inertia one bolt adds (kg*m^2)", "KGM2");
  const QCommandLineOption jnut_opt("jnut", "inertia one nut adds (kg*m^2)", "KGM2");
  const QCommandLineOption params_opt("params", "mechanical parameter file", "FILE",
                                      QString::fromStdString(defaultRigParamsPath().string()));
  const QCommandLineOption json_opt("json", "print the rig description (JSON) instead of a table");
  const QCommandLineOption out_opt("out", "write the rig description here (JSON)", "RIG.json");
  const QCommandLineOption r2_opt("r2-warning", "warn below this R^2 (default 0.98)", "R2", "0.98");
  parser.addOptions({jbolt_opt, jnut_opt, params_opt, json_opt, out_opt, r2_opt});
  const StoreOptionSet store_opts;
  store_opts.addTo(parser);
  if (!parseOrHelp(parser, args, "spindown")) return std::nullopt;

  SpindownOptions o;
  for (const QString& t : parser.positionalArguments()) o.trials.push_back(t.toStdString());
  if (o.trials.empty()) throw UsageError("expected spin-down trial files");
  if (parser.isSet(jbolt_opt)) {
    o.jbolt_kgm2 = numberValue(parser, jbolt_opt, base::Range::nonNegative());
  }
  if (parser.isSet(jnut_opt)) {
    o.jnut_kgm2 = numberValue(parser, jnut_opt, base::Range::nonNegative());
  }
  o.fit.r2_warning = numberValue(parser, r2_opt, base::Range::closed(0.0, 1.0));
  o.params_path = textValue(parser, params_opt);
  o.out_path = textValue(parser, out_opt);
  o.json = parser.isSet(json_opt);
  o.store = storeSelection(parser, store_opts);
  return o;
}

std::string configName(int bolts, int nuts) {
  std::string s = std::to_string(bolts);
  s += " bolts, ";
  s += std::to_string(nuts);
  s += " nuts";
  return s;
}

/// J_Bolt and J_Nut: the parameter file's, unless the command line gives them.
struct BoltNutInertias {
  double jbolt_kgm2 = 0.0, jnut_kgm2 = 0.0;
  std::string source;
};

BoltNutInertias boltNutInertias(const SpindownOptions& o) {
  BoltNutInertias out;
  if (!o.jbolt_kgm2 || !o.jnut_kgm2) {
    const ident::BoltNutInertia in = readingInput(
        [&] { return ident::boltNutInertia(boltNutGeometry(readRigParams(o.params_path))); });
    out.jbolt_kgm2 = in.jbolt_kgm2;
    out.jnut_kgm2 = in.jnut_kgm2;
    out.source = o.params_path;
  }
  if (o.jbolt_kgm2) out.jbolt_kgm2 = *o.jbolt_kgm2;
  if (o.jnut_kgm2) out.jnut_kgm2 = *o.jnut_kgm2;
  if (o.jbolt_kgm2 || o.jnut_kgm2) {
    out.source =
        (o.jbolt_kgm2 && o.jnut_kgm2) ? "command line" : "command line and " + o.params_path;
  }
  return out;
}

struct TrialResult {
  std::string path;
  std::string bytes;  ///< the file's exact bytes (what the store keeps)
  daq::Trial trial;
  int bolts = 0, nuts = 0;
  ident::CoastDownFit fit;
};

/// One trial: read, check its kind, fit the coast-down (eq. 2.1). Quality warnings are added.
TrialResult fitTrial(const std::string& path, const ident::SpindownOptions& options,
                     std::vector<std::string>& warnings) {
  TrialResult r;
  r.bytes = base::readFile(path);
  r.trial = daq::parseTrial(r.bytes, path);
  const daq::Trial& trial = r.trial;
  if (readingInput([&] { return trial.metadata.trialKind(); }, path) != daq::TrialKind::kSpindown) {
    throw InvalidInput(path + ": expected trial_kind: spindown, got '" +
                       trial.metadata.get("trial_kind").value_or("sweep") +
                       "' (a sweep trial is identified with 'rapid identify')");
  }
  r.path = path;
  try {
    r.bolts = trial.metadata.discBolts();
    r.nuts = trial.metadata.discNuts();
    requireTrialDiscLoad(r.bolts, r.nuts);
    r.fit = ident::fitCoastDown({trial.time_s, trial.encoder_counts, trial.metadata.encoderCpr()},
                                options);
  } catch (const ident::SpindownRefused& e) {
    throw Refused(path + ": refused: " + e.what());
  } catch (const std::invalid_argument& e) {
    throw InvalidInput(path + ": " + e.what());
  }
  if (r.fit.low_r2) {
    char buf[200];
    std::snprintf(buf, sizeof buf, "%s: R^2 = %.4f is below %.3g (not a clean coast-down?)",
                  path.c_str(), r.fit.r2, options.r2_warning);
    warnings.emplace_back(buf);
  }
  if (!r.fit.stopped) {
    warnings.push_back(path + ": the trial ends before the disc stops; fitted what there is");
  }
  return r;
}

/// The rig from the trials' slopes: c = alpha + beta*J (eq. 2.2) across configurations, and
/// eq. 2.3 as a cross-check when the design is the seed's (loads 0, J_N, 2*J_N).
struct RigFit {
  std::vector<ident::ConfigurationSlope> configs;
  ident::RigSolution solution;
  std::optional<ident::RigSolution> closed_form;
};

RigFit solveRig(const std::vector<TrialResult>& results, const BoltNutInertias& inertias) {
  std::vector<ident::TrialSlope> slopes;
  for (const auto& r : results) {
    slopes.push_back({r.bolts, r.nuts, r.fit.slope_rad_s2, r.fit.slope_se_rad_s2});
  }
  RigFit out;
  try {
    out.configs = ident::groupByConfiguration(slopes, inertias.jbolt_kgm2, inertias.jnut_kgm2);
    out.solution = ident::solveRig(out.configs);
  } catch (const ident::SpindownRefused& e) {
    std::string message = std::string("refused: ") + e.what();
    for (const auto& c : out.configs) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "\n  (%s): mean slope %.4g rad/s^2 over %zu trial(s):",
                    configName(c.bolts, c.nuts).c_str(), c.mean_slope_rad_s2, c.trials.size());
      message += buf;
      for (std::size_t i : c.trials) message += " " + results[i].path;
    }
    throw Refused(message);
  } catch (const std::invalid_argument& e) {
    throw InvalidInput(e.what());
  }
  const auto& c = out.configs;
  if (c.size() == 3 && c[0].added_kgm2 == 0.0 &&
      std::abs(c[2].added_kgm2 - 2.0 * c[1].added_kgm2) <= 1e-9 * c[2].added_kgm2) {
    try {
      out.closed_form = ident::solveRigClosedForm(c[0].mean_slope_rad_s2, c[1].mean_slope_rad_s2,
                                                  c[2].mean_slope_rad_s2, c[1].added_kgm2);
    } catch (const ident::SpindownRefused&) {
      out.closed_form.reset();  // least squares already succeeded; the check is optional
    }
  }
  return out;
}

/// What the rig file records about how it was made: trials, configurations, uncertainties.
nlohmann::json provenance(const std::vector<TrialResult>& results, const RigFit& fit,
                          const BoltNutInertias& inertias,
                          const std::vector<std::string>& warnings) {
  const ident::RigSolution& sol = fit.solution;
  nlohmann::json prov;
  prov["software"] = std::string("rapid spindown ") + RAPID_VERSION;
  prov["date"] = QDateTime::currentDateTimeUtc().toString(Qt::ISODate).toStdString();
  prov["method"] = "weighted least squares in (J_B, gamma, beta), Gauss-Newton refined";
  prov["jbolt_jnut_source"] = inertias.source;
  prov["uncertainty"] = {{"jb_kgm2_se", sol.jb_kgm2.se},
                         {"alpha_nm_se", sol.alpha_nm.se},
                         {"beta_per_s2_se", sol.beta_per_s2.se},
                         {"chi2", sol.chi2},
                         {"dof", sol.dof}};
  if (fit.closed_form) {
    prov["eq_2_3"] = {{"jb_kgm2", fit.closed_form->jb_kgm2.value},
                      {"alpha_nm", fit.closed_form->alpha_nm.value},
                      {"beta_per_s2", fit.closed_form->beta_per_s2.value}};
  }
  nlohmann::json trials_json = nlohmann::json::array();
  for (const auto& r : results) {
    trials_json.push_back({{"file", r.path},
                           {"sha256", store::sha256Hex(r.bytes)},
                           // the store's key of the trial (schema v9), which names it in
                           // `rapid report` also when the rig file was made with --no-store
                           {"xxh128", store::xxh128Hex(r.bytes)},
                           {"bolts", r.bolts},
                           {"nuts", r.nuts},
                           {"direction", r.fit.direction},
                           {"slope_rad_s2", r.fit.slope_rad_s2},
                           {"slope_se_rad_s2", r.fit.slope_se_rad_s2},
                           {"r2", r.fit.r2},
                           {"n_points", r.fit.n_points},
                           {"speed_from_rad_s", r.fit.start_speed_rad_s},
                           {"speed_to_rad_s", r.fit.end_speed_rad_s},
                           {"time_from_s", r.fit.start_time_s},
                           {"time_to_s", r.fit.end_time_s}});
  }
  prov["trials"] = trials_json;
  nlohmann::json configs_json = nlohmann::json::array();
  for (std::size_t i = 0; i < fit.configs.size(); ++i) {
    const auto& c = fit.configs[i];
    double min_r2 = 1.0;
    for (std::size_t t : c.trials) min_r2 = std::min(min_r2, results[t].fit.r2);
    configs_json.push_back({{"bolts", c.bolts},
                            {"nuts", c.nuts},
                            {"added_kgm2", c.added_kgm2},
                            {"trials", c.trials.size()},
                            {"mean_slope_rad_s2", c.mean_slope_rad_s2},
                            {"spread_rad_s2", c.spread_rad_s2},
                            {"se_rad_s2", c.se_rad_s2},
                            {"min_r2", min_r2},
                            {"predicted_slope_rad_s2", sol.predicted_slope_rad_s2[i]}});
  }
  prov["configurations"] = configs_json;
  if (!warnings.empty()) prov["warnings"] = warnings;
  return prov;
}

void printTables(const std::vector<TrialResult>& results, const RigFit& fit,
                 const BoltNutInertias& inertias) {
  const ident::RigSolution& sol = fit.solution;
  std::printf("%-40s %5s %4s %3s %12s %8s %6s %17s\n", "trial", "bolts", "nuts", "dir",
              "slope rad/s^2", "R^2", "points", "|w| range rad/s");
  for (const auto& r : results) {
    std::string name = r.path;
    if (name.size() > 40) name = "..." + name.substr(name.size() - 37);
    std::printf("%-40s %5d %4d %3s %12.4f %8.5f %6zu %7.2f -> %6.2f\n", name.c_str(), r.bolts,
                r.nuts, r.fit.direction > 0 ? "+" : "-", r.fit.slope_rad_s2, r.fit.r2,
                r.fit.n_points, r.fit.start_speed_rad_s, r.fit.end_speed_rad_s);
  }
  std::printf("\n%-20s %12s %6s %14s %10s %10s %14s\n", "configuration", "added kg*m^2", "trials",
              "mean slope", "spread", "se", "model slope");
  for (std::size_t i = 0; i < fit.configs.size(); ++i) {
    const auto& c = fit.configs[i];
    std::printf("%-20s %12.4e %6zu %14.4f %10.4f %10.4f %14.4f\n",
                configName(c.bolts, c.nuts).c_str(), c.added_kgm2, c.trials.size(),
                c.mean_slope_rad_s2, c.spread_rad_s2, c.se_rad_s2, sol.predicted_slope_rad_s2[i]);
  }
  std::printf("\nJ_B    = %.4e +- %.2e kg*m^2\n", sol.jb_kgm2.value, sol.jb_kgm2.se);
  std::printf("alpha  = %.4e +- %.2e N*m\n", sol.alpha_nm.value, sol.alpha_nm.se);
  std::printf("beta   = %.4f +- %.4f N*m/(kg*m^2)\n", sol.beta_per_s2.value, sol.beta_per_s2.se);
  std::printf("(J_Bolt = %.4e, J_Nut = %.4e kg*m^2 from %s; chi^2 = %.3g, dof = %d)\n",
              inertias.jbolt_kgm2, inertias.jnut_kgm2, inertias.source.c_str(), sol.chi2, sol.dof);
  if (fit.closed_form) {
    std::printf("eq. 2.3: J_B = %.4e, alpha = %.4e, beta = %.4f\n", fit.closed_form->jb_kgm2.value,
                fit.closed_form->alpha_nm.value, fit.closed_form->beta_per_s2.value);
  }
}

void spindown(const SpindownOptions& o) {
  const BoltNutInertias inertias = boltNutInertias(o);
  std::vector<TrialResult> results;
  std::vector<std::string> warnings;
  for (const std::string& path : o.trials) results.push_back(fitTrial(path, o.fit, warnings));
  const RigFit fit = solveRig(results, inertias);
  for (const auto& w : fit.solution.warnings) warnings.push_back(w);

  ident::RigCalibration rig;
  rig.jb_kgm2 = fit.solution.jb_kgm2.value;
  rig.alpha_nm = fit.solution.alpha_nm.value;
  rig.beta_per_s2 = fit.solution.beta_per_s2.value;
  rig.jbolt_kgm2 = inertias.jbolt_kgm2;
  rig.jnut_kgm2 = inertias.jnut_kgm2;
  nlohmann::json prov = provenance(results, fit, inertias, warnings);
  std::optional<BenchStore> bench = openBenchStore(o.store);
  std::string stored;
  if (bench) {
    // The trials first (each whole), their ids into the provenance, then the calibration from
    // the very bytes of the rig file, so `identify --rig` with that file finds the same row.
    std::vector<std::int64_t> ids;
    for (std::size_t i = 0; i < results.size(); ++i) {
      const auto& r = results[i];
      ids.push_back(storeTrial(*bench, std::filesystem::path(r.path).filename().string(), r.bytes,
                               r.trial, nullptr, {})
                        .trial_id);
      prov["trials"][i]["trial_id"] = ids.back();
    }
    prov["store"] = bench->path.string();
    const std::string bytes = formatRigFile(rig, prov);
    const std::string name = o.out_path.empty()
                                 ? std::string("rapid spindown")
                                 : std::filesystem::path(o.out_path).filename().string();
    const std::int64_t rig_id = storing(*bench, "store the rig calibration", [&] {
      return bench->store->importRigCalibration(
          {rig, name, bytes, prov["date"].get<std::string>()});
    });
    stored.append("stored in ").append(bench->path.string());
    stored.append(": rig calibration ").append(std::to_string(rig_id));
    stored.append(", spin-down trials");
    for (const auto id : ids) stored.append(" ").append(std::to_string(id));
    stored.append("\n");
  }
  if (!o.out_path.empty()) writeRigFile(o.out_path, rig, prov);

  for (const auto& w : warnings) std::fprintf(stderr, "rapid spindown: warning: %s\n", w.c_str());
  if (o.json) {
    // The rig description itself: `rapid spindown ... --json > rig.json` is a valid rig file.
    std::printf("%s\n", nlohmann::json::parse(formatRigFile(rig, prov)).dump(2).c_str());
    std::fputs(stored.c_str(), stderr);
    return;
  }
  printTables(results, fit, inertias);
  if (!o.out_path.empty()) std::printf("wrote %s\n", o.out_path.c_str());
  std::fputs(stored.c_str(), stdout);
}

}  // namespace

void runSpindown(const QStringList& args) {
  if (const auto options = parseSpindown(args)) spindown(*options);
}

}  // namespace rapid::app
