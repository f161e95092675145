// rapid rig: the dynamometer's mechanical loads (sections 2.1 and 5.3.1): bolt and nut inertia
// from the mechanical parameter file, the 35 symmetric disc loads, and a load recommendation.

#include <QCommandLineParser>

#include <cstdio>
#include <optional>
#include <string>

#include "app/cli.h"
#include "app/cli_json.h"
#include "app/rig_file.h"
#include "app/rig_params.h"
#include "ident/disc_loads.h"

namespace rapid::app {
namespace {

constexpr const char* kRigDescription =
    "The RAPID rig's inertial loads.\n\n"
    "  rapid rig params    [--params FILE] [--json]\n"
    "      bolt and nut masses and inertia about the shaft axis, from the parameter file\n"
    "  rapid rig loads     [--rig RIG.json] [--params FILE] [--json]\n"
    "      every symmetric load: bolts in opposite pairs, both bolts of a pair with the same\n"
    "      0..3 nuts; the load depends only on the totals (eq. 2.9), so 8 holes give\n"
    "      1 + 4 + 7 + 10 + 13 = 35 loads (bare disc included). With --rig, J_Bolt and J_Nut\n"
    "      come from the rig file and totals include its J_B. 'placed' is the inertia with\n"
    "      the nuts as listed, against the heads (per-slot values; eq. 2.9 uses their mean).\n"
    "  rapid rig recommend --torque-nm T [--accel-rad-s2 A] [--motor-inertia-kgm2 J_E]\n"
    "                      [--rig RIG.json] [--params FILE] [--json]\n"
    "      the load whose total inertia J_S = J_B + load + J_E is nearest (log scale) to T/A:\n"
    "      the motor's expected torque T then accelerates the disc at about A. The default\n"
    "      A = 27 rad/s^2 reproduces the seed's choice of four bolts for a ~1e-2 N*m motor\n"
    "      (section 5.3.3); lower A for smoother, slower sweeps. Without --rig, J_B = 3.37e-5\n"
    "      kg*m^2 (the seed's calibration).\n\n"
    "The parameter file defaults to the repository's mechanical/rapid_params.scad.\n"
    "--json prints one object (schema rapid-rig-<subcommand>, docs/cli-json.md).";

constexpr double kSeedJbKgm2 = 3.37e-5;

/// How the nuts sit for a load: per bolt pair, the nuts on each of its two bolts, as evenly as
/// possible (e.g. 4 bolts, 10 nuts -> "3+2": one pair with 3 nuts per bolt, one with 2).
std::string arrangement(int bolts, int nuts) {
  const int pairs = bolts / 2;
  if (pairs == 0) return "-";
  const int nut_pairs = nuts / 2;
  std::string out;
  for (int p = 0; p < pairs; ++p) {
    const int here = nut_pairs / pairs + (p < nut_pairs % pairs ? 1 : 0);
    if (!out.empty()) out += "+";
    out += std::to_string(here);
  }
  return out;
}

/// The parser every rig subcommand starts from: the description, --help, --params and --json.
struct RigParser {
  QCommandLineParser parser;
  QCommandLineOption params{"params", "mechanical parameter file", "FILE",
                            QString::fromStdString(defaultRigParamsPath().string())};
  QCommandLineOption json{"json", "print JSON"};
  RigParser() {
    parser.setApplicationDescription(kRigDescription);
    parser.addHelpOption();
    parser.addOptions({params, json});
  }
};

struct Inertias {
  ident::BoltNutGeometry geometry;
  ident::BoltNutInertia inertia;
  std::string params_path;
};

Inertias loadParams(const std::string& path) {
  return readingInput([&] {
    const RigParams p = readRigParams(path);
    Inertias out;
    out.params_path = path;
    out.geometry = boltNutGeometry(p);
    out.inertia = ident::boltNutInertia(out.geometry);
    return out;
  });
}

struct ParamsOptions {
  std::string params_path;
  bool json = false;
};

std::optional<ParamsOptions> parseParams(const QStringList& args) {
  RigParser p;
  if (!parseOrHelp(p.parser, args, "rig params")) return std::nullopt;
  requireNoPositional(p.parser);
  return ParamsOptions{textValue(p.parser, p.params), p.parser.isSet(p.json)};
}

void showParams(const ParamsOptions& o) {
  const Inertias in = loadParams(o.params_path);
  const auto& g = in.geometry;
  const auto& r = in.inertia;
  const double full_load_kgm2 =
      g.hole_count * r.jbolt_kgm2 + g.hole_count * g.max_nuts_per_bolt * r.jnut_kgm2;
  if (o.json) {
    Json j = jsonDocument("rig-params");
    j["params_file"] = in.params_path;
    j["hole_count"] = g.hole_count;
    j["nuts_per_bolt_max"] = g.max_nuts_per_bolt;
    j["bolt_tip_radius_m"] = r.bolt_tip_radius_m;
    j["bolt_head_outer_radius_m"] = r.bolt_head_outer_radius_m;
    j["bolt_geometric_mass_kg"] = r.bolt_geometric_mass_kg;
    j["bolt_mass_kg"] = r.bolt_mass_kg;
    j["nut_geometric_mass_kg"] = r.nut_geometric_mass_kg;
    j["nut_mass_kg"] = r.nut_mass_kg;
    j["jbolt_kgm2"] = r.jbolt_kgm2;
    j["jnut_kgm2"] = r.jnut_kgm2;
    j["jnut_slot_kgm2"] = r.jnut_slot_kgm2;
    j["max_added_kgm2"] = full_load_kgm2;
    printJson(j);
    return;
  }
  std::printf("parameter file     %s\n", in.params_path.c_str());
  std::printf("holes              %d, up to %d nuts per bolt\n", g.hole_count, g.max_nuts_per_bolt);
  std::printf("bolt               tip at r = %.2f mm, head outer face at r = %.2f mm\n",
              1e3 * r.bolt_tip_radius_m, 1e3 * r.bolt_head_outer_radius_m);
  std::printf("bolt mass          %.4f g (ISO geometry %.4f g)\n", 1e3 * r.bolt_mass_kg,
              1e3 * r.bolt_geometric_mass_kg);
  std::printf("nut mass           %.4f g (ISO geometry %.4f g)\n", 1e3 * r.nut_mass_kg,
              1e3 * r.nut_geometric_mass_kg);
  std::printf("J_Bolt             %.5e kg*m^2\n", r.jbolt_kgm2);
  std::printf("J_Nut              %.5e kg*m^2 (mean of the slots:", r.jnut_kgm2);
  for (double s : r.jnut_slot_kgm2) std::printf(" %.4e", s);
  std::printf(")\n");
  std::printf("full load          %.5e kg*m^2 (%d bolts, %d nuts)\n", full_load_kgm2, g.hole_count,
              g.hole_count * g.max_nuts_per_bolt);
}

struct LoadsSetup {
  double jbolt = 0.0, jnut = 0.0;
  double params_jbolt = 0.0;
  std::vector<double> nut_slots;  ///< per-slot J_Nut from the parameter file
  int holes = 8, max_nuts = 3;
  std::optional<ident::RigCalibration> rig;
  std::string source;
  std::vector<ident::DiscLoad> loads;  ///< every symmetric load
};

/// J_Bolt/J_Nut from --rig if given, else the parameter file; hole and nut counts always from
/// the parameter file. @throws InvalidInput.
LoadsSetup loadsSetup(const std::string& rig_path, const std::string& params_path) {
  LoadsSetup s;
  const Inertias in = loadParams(params_path);
  s.holes = in.geometry.hole_count;
  s.max_nuts = in.geometry.max_nuts_per_bolt;
  s.jbolt = in.inertia.jbolt_kgm2;
  s.jnut = in.inertia.jnut_kgm2;
  s.params_jbolt = in.inertia.jbolt_kgm2;
  s.nut_slots = in.inertia.jnut_slot_kgm2;
  s.source = params_path;
  if (!rig_path.empty()) {
    s.rig = readRigFile(rig_path);
    s.jbolt = s.rig->jbolt_kgm2;
    s.jnut = s.rig->jnut_kgm2;
    s.source = rig_path;
  }
  s.loads =
      readingInput([&] { return ident::enumerateDiscLoads(s.holes, s.max_nuts, s.jbolt, s.jnut); });
  return s;
}

struct LoadsOptions {
  std::string rig_path, params_path;
  bool json = false;
};

std::optional<LoadsOptions> parseLoads(const QStringList& args) {
  RigParser p;
  const QCommandLineOption rig_opt("rig", "rig calibration (J_B, J_Bolt, J_Nut)", "RIG.json");
  p.parser.addOption(rig_opt);
  if (!parseOrHelp(p.parser, args, "rig loads")) return std::nullopt;
  requireNoPositional(p.parser);
  return LoadsOptions{textValue(p.parser, rig_opt), textValue(p.parser, p.params),
                      p.parser.isSet(p.json)};
}

void showLoads(const LoadsOptions& o) {
  const LoadsSetup s = loadsSetup(o.rig_path, o.params_path);
  const auto& loads = s.loads;
  if (o.json) {
    Json j = jsonDocument("rig-loads");
    j["source"] = s.source;
    j["jbolt_kgm2"] = s.jbolt;
    j["jnut_kgm2"] = s.jnut;
    j["jb_kgm2"] = s.rig ? Json(s.rig->jb_kgm2) : Json(nullptr);
    j["count"] = loads.size();
    j["smallest_relative_gap"] = ident::smallestRelativeGap(loads);
    Json list = Json::array();
    for (const auto& l : loads) {
      Json e;
      e["bolts"] = l.bolts;
      e["nuts"] = l.nuts;
      e["nuts_per_bolt_pair"] = arrangement(l.bolts, l.nuts);
      e["added_kgm2"] = l.added_kgm2;
      e["placed_kgm2"] = ident::placedLoadKgm2(l, s.params_jbolt, s.nut_slots);
      e["total_kgm2"] = s.rig ? Json(s.rig->jb_kgm2 + l.added_kgm2) : Json(nullptr);
      list.push_back(e);
    }
    j["loads"] = list;
    printJson(j);
    return;
  }
  std::printf("J_Bolt = %.5e kg*m^2, J_Nut = %.5e kg*m^2 (from %s)\n", s.jbolt, s.jnut,
              s.source.c_str());
  if (s.rig) std::printf("J_B = %.5e kg*m^2\n", s.rig->jb_kgm2);
  std::printf("\n  #  bolts  nuts  nuts/bolt per pair  added kg*m^2  placed kg*m^2%s\n",
              s.rig ? "   total kg*m^2" : "");
  for (std::size_t i = 0; i < loads.size(); ++i) {
    const auto& l = loads[i];
    std::printf(" %2zu  %5d  %4d  %-18s  %12.4e  %13.4e", i + 1, l.bolts, l.nuts,
                arrangement(l.bolts, l.nuts).c_str(), l.added_kgm2,
                ident::placedLoadKgm2(l, s.params_jbolt, s.nut_slots));
    if (s.rig) std::printf("   %12.4e", s.rig->jb_kgm2 + l.added_kgm2);
    std::printf("\n");
  }
  std::printf("\n%zu loads; consecutive loads differ by at least %.1f %%\n", loads.size(),
              100.0 * ident::smallestRelativeGap(loads));
  std::printf(
      "added: eq. 2.9, bolts*J_Bolt + nuts*J_Nut (J_Nut = mean over the nut slots).\n"
      "placed: with the nuts as listed, against the heads, per-slot inertia from the\n"
      "parameter file; the two agree when every bolt has all its nuts or none.\n");
}

struct RecommendOptions {
  double torque_nm = 0.0;
  double accel_rad_s2 = 27.0;
  double motor_inertia_kgm2 = 0.0;
  std::string rig_path, params_path;
  bool json = false;
};

std::optional<RecommendOptions> parseRecommend(const QStringList& args) {
  RigParser p;
  const QCommandLineOption torque_opt("torque-nm", "expected motor torque (N*m)", "T");
  const QCommandLineOption accel_opt("accel-rad-s2", "target acceleration (rad/s^2), default 27",
                                     "A", "27");
  const QCommandLineOption je_opt("motor-inertia-kgm2", "motor+gearbox inertia J_E, default 0",
                                  "J_E", "0");
  const QCommandLineOption rig_opt("rig", "rig calibration (J_B, J_Bolt, J_Nut)", "RIG.json");
  p.parser.addOptions({torque_opt, accel_opt, je_opt, rig_opt});
  if (!parseOrHelp(p.parser, args, "rig recommend")) return std::nullopt;
  requireNoPositional(p.parser);
  if (!p.parser.isSet(torque_opt)) throw UsageError("--torque-nm is required");
  RecommendOptions o;
  o.torque_nm = numberValue(p.parser, torque_opt, base::Range::positive());
  o.accel_rad_s2 = numberValue(p.parser, accel_opt, base::Range::positive());
  o.motor_inertia_kgm2 = numberValue(p.parser, je_opt, base::Range::nonNegative());
  o.rig_path = textValue(p.parser, rig_opt);
  o.params_path = textValue(p.parser, p.params);
  o.json = p.parser.isSet(p.json);
  return o;
}

void showRecommendation(const RecommendOptions& o) {
  const LoadsSetup s = loadsSetup(o.rig_path, o.params_path);
  const double jb = s.rig ? s.rig->jb_kgm2 : kSeedJbKgm2;
  const ident::LoadRecommendation rec =
      ident::recommendLoad(s.loads, jb, o.torque_nm, o.accel_rad_s2, o.motor_inertia_kgm2);
  std::string note;
  if (rec.below_range) {
    note = "the motor is too weak for the target even on the bare disc: expect a slower sweep";
  }
  if (rec.above_range) {
    note =
        "the motor is too strong for the target even fully loaded: expect faster "
        "accelerations";
  }
  if (o.json) {
    Json j = jsonDocument("rig-recommend");
    j["torque_nm"] = o.torque_nm;
    j["target_accel_rad_s2"] = o.accel_rad_s2;
    j["jb_kgm2"] = jb;
    j["motor_inertia_kgm2"] = o.motor_inertia_kgm2;
    j["bolts"] = rec.load.bolts;
    j["nuts"] = rec.load.nuts;
    j["nuts_per_bolt_pair"] = arrangement(rec.load.bolts, rec.load.nuts);
    j["added_kgm2"] = rec.load.added_kgm2;
    j["total_kgm2"] = rec.total_inertia_kgm2;
    j["expected_accel_rad_s2"] = rec.expected_accel_rad_s2;
    j["below_range"] = rec.below_range;
    j["above_range"] = rec.above_range;
    j["note"] = note.empty() ? Json(nullptr) : Json(note);
    printJson(j);
    return;
  }
  std::printf("target J_S = T/A = %.4g / %.4g = %.4e kg*m^2\n", o.torque_nm, o.accel_rad_s2,
              o.torque_nm / o.accel_rad_s2);
  std::printf("recommended: %d bolts, %d nuts (nuts per bolt, per pair: %s)\n", rec.load.bolts,
              rec.load.nuts, arrangement(rec.load.bolts, rec.load.nuts).c_str());
  std::printf("  J_S = J_B %.4e + load %.4e + J_E %.4e = %.4e kg*m^2 -> about %.3g rad/s^2\n", jb,
              rec.load.added_kgm2, o.motor_inertia_kgm2, rec.total_inertia_kgm2,
              rec.expected_accel_rad_s2);
  if (!note.empty()) std::printf("note: %s\n", note.c_str());
}

}  // namespace

void runRig(const QStringList& args) {
  const QString sub = args.size() > 1 ? args.at(1) : QString();
  QStringList rest = args.mid(2);
  rest.prepend(QStringLiteral("rapid rig ") + sub);
  if (sub == "params") {
    if (const auto o = parseParams(rest)) showParams(*o);
    return;
  }
  if (sub == "loads") {
    if (const auto o = parseLoads(rest)) showLoads(*o);
    return;
  }
  if (sub == "recommend") {
    if (const auto o = parseRecommend(rest)) showRecommendation(*o);
    return;
  }
  if (sub == "--help" || sub == "-h" || sub == "help") {
    std::printf("Usage: rapid rig params|loads|recommend [options]\n\n%s\n\n%s", kRigDescription,
                exitCodeHelp());
    return;
  }
  throw UsageError(sub.isEmpty() ? std::string("expected a subcommand: params, loads or recommend")
                                 : "unknown subcommand '" + sub.toStdString() +
                                       "' (expected params, loads or recommend)");
}

}  // namespace rapid::app
