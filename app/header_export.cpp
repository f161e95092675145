#include "app/header_export.h"

#include <QDateTime>

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "base/format.h"

namespace rapid::app {

using store::ResultRow;

namespace {

robots::Estimate aggregate(const std::vector<double>& values, const std::vector<double>& ses) {
  const std::size_t n = values.size();
  if (n == 1) return {values.front(), ses.front()};
  double sum = 0.0;
  for (const double v : values) sum += v;
  const double mean = sum / static_cast<double>(n);
  double ss = 0.0;
  for (const double v : values) ss += (v - mean) * (v - mean);
  const double std_dev = std::sqrt(ss / static_cast<double>(n - 1));
  return {mean, std_dev / std::sqrt(static_cast<double>(n))};
}

// A C double literal that reads back to the same double: the shortest round-trip form
// (std::to_chars), plus ".0" when it would otherwise be an integer literal (64 -> 64.0).
std::string literal(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("cannot write a non-finite constant");
  std::string s = base::shortestDecimal(v);
  if (s.find_first_of(".eE") == std::string::npos) s += ".0";
  return s;
}

std::string cString(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (u < 0x20 || u == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\%03o", u);
      out += buf;
    } else {
      out += c;  // UTF-8 bytes pass through: C99 string literals accept them
    }
  }
  return out + "\"";
}

// Text safe inside a /* */ comment: no "*/", no control characters.
std::string commentSafe(std::string_view s) {
  std::string out;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto u = static_cast<unsigned char>(s[i]);
    if (s[i] == '*' && i + 1 < s.size() && s[i + 1] == '/') {
      out += "* /";
      ++i;
    } else if (u < 0x20 && s[i] != '\n') {
      out += ' ';
    } else {
      out += s[i];
    }
  }
  return out;
}

bool isIdentifier(std::string_view s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s.front()))) return false;
  for (const char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_')) return false;
  }
  return true;
}

}  // namespace

robots::MotorParameters aggregateMotorParameters(const ExportSelection& selection,
                                                 std::optional<double> supply_v) {
  std::vector<const ResultRow*> used;
  nlohmann::json excluded = nlohmann::json::array();
  // A torque-only fit (no voltage balance) has no r, and the motor file needs it: σ = k·V/r and
  // ζ = k²/r (robots/motor_file.h) are what the robot library computes from it. Its k was
  // given, not identified, so it does not join a mean either.
  nlohmann::json torque_only = nlohmann::json::array();
  for (const auto& r : selection.results) {
    if (std::isnan(r.r_ohm.value)) {
      torque_only.push_back(r.id);
    } else if (r.je_kgm2 && r.cm_nm) {
      used.push_back(&r);
    } else {
      excluded.push_back(r.id);
    }
  }
  if (used.empty() && !torque_only.empty()) {
    throw ExportRefused(
        selection.what + ": " + std::to_string(torque_only.size()) + " of its " +
        std::to_string(selection.results.size()) +
        " identification(s) are torque-only fits, which have no r (no voltage balance), and " +
        (excluded.empty() ? std::string("no other is there")
                          : "the others used no rig calibration (no J_E, c_M)") +
        "; a motor parameter file needs r (sigma = k*V/r, zeta = k^2/r), so none is written: "
        "identify a voltage-driven trial of the motor with --rig RIG.json");
  }
  if (used.empty()) {
    throw ExportRefused(selection.what + ": none of its " +
                        std::to_string(selection.results.size()) +
                        " identification(s) used a rig calibration, so J_E and c_M (eqs. 2.9, "
                        "2.11) are unknown; identify with --rig RIG.json first");
  }
  std::set<std::string> models, serials;
  std::set<double> nominal_v, gear;
  bool gear_unknown = false;
  for (const ResultRow* r : used) {
    models.insert(r->motor_model);
    serials.insert(r->motor_serial);
    if (r->supply_nominal_v) nominal_v.insert(*r->supply_nominal_v);
    if (r->gear_ratio) {
      gear.insert(*r->gear_ratio);
    } else {
      gear_unknown = true;
    }
  }
  if (models.size() > 1) {
    std::string list;
    for (const auto& m : models) list += (list.empty() ? "'" : ", '") + m + "'";
    throw ExportRefused(selection.what + " mixes motor models (" + list +
                        "); one parameter file describes one model");
  }
  robots::MotorParameters p;
  p.model = *models.begin();
  p.serial = serials.size() == 1 ? *serials.begin() : "";
  p.lot = selection.lot;
  if (!gear_unknown && gear.size() == 1) p.gear_ratio = *gear.begin();
  if (supply_v) {
    p.supply_v = *supply_v;
  } else if (nominal_v.size() == 1) {
    p.supply_v = *nominal_v.begin();
  } else {
    throw ExportRefused(selection.what + ": " +
                        (nominal_v.empty() ? std::string("its trials state no supply_nominal_v")
                                           : std::string("its trials state different supplies")) +
                        "; pass --supply-v V");
  }

  auto collect = [&](auto value_of, auto se_of) {
    std::vector<double> v, s;
    for (const ResultRow* r : used) {
      v.push_back(value_of(*r));
      s.push_back(se_of(*r));
    }
    return aggregate(v, s);
  };
  p.r_ohm = collect([](const ResultRow& r) { return r.r_ohm.value; },
                    [](const ResultRow& r) { return r.r_ohm.se; });
  p.k_nm_per_a = collect([](const ResultRow& r) { return r.k_nm_per_a.value; },
                         [](const ResultRow& r) { return r.k_nm_per_a.se; });
  p.je_kgm2 = collect([](const ResultRow& r) { return r.je_kgm2->value; },
                      [](const ResultRow& r) { return r.je_kgm2->se; });
  p.b_nm_s = collect([](const ResultRow& r) { return r.b_nm_s.value; },
                     [](const ResultRow& r) { return r.b_nm_s.se; });
  p.cm_nm = collect([](const ResultRow& r) { return r.cm_nm->value; },
                    [](const ResultRow& r) { return r.cm_nm->se; });

  nlohmann::json prov;
  prov["software"] = std::string("rapid ") + RAPID_VERSION;
  prov["exported_at"] = QDateTime::currentDateTimeUtc().toString(Qt::ISODate).toStdString();
  prov["selection"] = selection.what;
  if (!selection.lot.empty()) prov["lot"] = selection.lot;
  prov["aggregation"] = used.size() == 1 ? "single identification: its value and standard error"
                                         : "mean over " + std::to_string(used.size()) +
                                               " identifications; se = sample std / sqrt(N)";
  prov["gear_ratio_source"] = p.gear_ratio
                                  ? "trial metadata gear_ratio, else 'N:1' in the model name"
                                  : (gear.size() > 1 ? "unknown: the trials disagree" : "unknown");
  nlohmann::json trials = nlohmann::json::array();
  std::set<std::string> versions, methods;
  for (const ResultRow* r : used) {
    trials.push_back({{"trial_id", r->trial_id},
                      {"result_id", r->id},
                      {"file", r->trial_name},
                      {"serial", r->motor_serial},
                      {"identified_at", r->created_at}});
    versions.insert(r->software_version);
    methods.insert(r->method);
  }
  prov["trials"] = trials;
  prov["identified_with"] = versions;
  prov["method"] = methods;
  if (!excluded.empty()) prov["excluded_results_without_rig"] = excluded;
  if (!torque_only.empty()) prov["excluded_torque_only_results"] = torque_only;
  nlohmann::json rigs = nlohmann::json::array();
  for (const auto& rig : selection.rigs) {
    rigs.push_back({{"rig_id", rig.id},
                    {"file", rig.source_name},
                    {"calibrated_at", rig.calibrated_at},
                    {"sha256", rig.sha256}});
  }
  prov["rig_calibrations"] = rigs;
  p.provenance = prov;
  return p;
}

std::string formatMotorHeader(const robots::MotorParameters& m, const HeaderOptions& options) {
  if (!isIdentifier(options.prefix)) {
    throw std::invalid_argument("header prefix '" + options.prefix +
                                "': expected a C identifier (letters, digits, _)");
  }
  const std::string P = options.prefix + "_";
  const std::string guard = options.prefix + "_H";
  std::string out;
  out += "/* Motor parameters for controller builds. Generated by rapid " RAPID_VERSION
         " (rapid export --format header); do not edit.\n";
  out += " *\n * Model: " + commentSafe(m.model) +
         (m.serial.empty() ? "" : ", serial " + commentSafe(m.serial)) +
         (m.lot.empty() ? "" : ", lot " + commentSafe(m.lot)) + "\n";
  out +=
      " * Reference side: K, JE, B and CM are at the gearbox OUTPUT shaft (gear included), the\n"
      " * shaft the RAPID dynamometer encoder measures. *_MOTOR_SIDE_* constants are the motor\n"
      " * shaft equivalents (k/g, J/g^2, b/g^2, c/g), present when the gear ratio g is known.\n"
      " * *_SE: standard errors. STALL_TORQUE = K*SUPPLY_V/R and BACK_EMF_DAMPING = K^2/R\n"
      " * (eq. 2.8 of the RAPID dissertation) at SUPPLY_V.\n *\n";
  out += " * Provenance: " + commentSafe(m.provenance.dump()) + "\n */\n";
  out += "#ifndef " + guard + "\n#define " + guard + "\n\n";
  auto def = [&](const std::string& name, const std::string& value, const std::string& note) {
    std::string line = "#define " + P + name + " " + value;
    if (!note.empty()) {
      if (line.size() < 56) line += std::string(56 - line.size(), ' ');
      line += " /* " + commentSafe(note) + " */";
    }
    out += line + "\n";
  };
  auto est = [&](const std::string& name, const robots::Estimate& e, const std::string& note) {
    def(name, literal(e.value), note);
    if (e.se) def(name + "_SE", literal(*e.se), "standard error");
  };
  def("MODEL", cString(m.model), "");
  def("SERIAL", cString(m.serial), m.serial.empty() ? "lot or catalogue value" : "");
  def("LOT", cString(m.lot), "");
  def("SUPPLY_V", literal(m.supply_v), "supply voltage the derived values assume");
  est("R_OHM", m.r_ohm, "armature + driver resistance");
  est("K_NM_PER_A", m.k_nm_per_a, "torque / back-EMF constant, output shaft");
  est("JE_KGM2", m.je_kgm2, "motor + gearbox inertia, output shaft");
  est("B_NM_S", m.b_nm_s, "viscous friction, output shaft");
  est("CM_NM", m.cm_nm, "Coulomb friction, output shaft");
  if (m.inductance_h) def("INDUCTANCE_H", literal(*m.inductance_h), "armature inductance");
  if (m.stiction_nm) def("STICTION_NM", literal(*m.stiction_nm), "breakaway torque, output shaft");
  def("STALL_TORQUE_NM", literal(m.stallTorqueNm()), "sigma = k*V/r at SUPPLY_V, output shaft");
  def("BACK_EMF_DAMPING_NM_S", literal(m.backEmfDampingNmS()), "zeta = k^2/r, output shaft");
  if (m.gear_ratio) {
    const double g = *m.gear_ratio;
    def("GEAR_RATIO_KNOWN", "1", "");
    def("GEAR_RATIO", literal(g), "output turns = motor turns / GEAR_RATIO");
    def("MOTOR_SIDE_K_NM_PER_A", literal(m.k_nm_per_a.value / g), "k/g");
    def("MOTOR_SIDE_JE_KGM2", literal(m.je_kgm2.value / (g * g)), "J_E/g^2");
    def("MOTOR_SIDE_B_NM_S", literal(m.b_nm_s.value / (g * g)), "b/g^2");
    def("MOTOR_SIDE_CM_NM", literal(m.cm_nm.value / g), "c_M/g");
  } else {
    def("GEAR_RATIO_KNOWN", "0", "no motor-side equivalents: gear ratio unknown");
  }
  out += "\n#endif /* " + guard + " */\n";
  return out;
}

}  // namespace rapid::app
