#include "app/lot_summary.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <stdexcept>
#include <string_view>
#include <utility>

namespace rapid::app {

using store::ResultRow;

double lotQuantityValue(const store::ResultRow& r, LotQuantity q, bool motor_own) {
  switch (q) {
    case LotQuantity::kR:
      return r.r_ohm.value;
    case LotQuantity::kK:
      return r.k_nm_per_a.value;
    case LotQuantity::kJ:
      return motor_own && r.je_kgm2 ? r.je_kgm2->value : r.js_kgm2.value;
    case LotQuantity::kB:
      return r.b_nm_s.value;
    case LotQuantity::kC:
      return motor_own && r.cm_nm ? r.cm_nm->value : r.cs_nm.value;
    case LotQuantity::kMseV:
      return r.mse_v2;
    case LotQuantity::kMseNm:
      return r.mse_nm2;
    case LotQuantity::kR2:
      return r.r2;
    case LotQuantity::kCount:
      break;
  }
  throw std::logic_error("lotQuantityValue: bad quantity");
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::optional<double> specOf(const robots::MotorParameters& spec, LotQuantity q, bool motor_own) {
  switch (q) {
    case LotQuantity::kR:
      return spec.r_ohm.value;
    case LotQuantity::kK:
      return spec.k_nm_per_a.value;
    case LotQuantity::kB:
      return spec.b_nm_s.value;
    // A specification states the motor's own inertia and friction; J_S and c_S include the disc.
    case LotQuantity::kJ:
      return motor_own ? std::optional(spec.je_kgm2.value) : std::nullopt;
    case LotQuantity::kC:
      return motor_own ? std::optional(spec.cm_nm.value) : std::nullopt;
    default:
      return std::nullopt;
  }
}

/// Summed in ascending order, so that the same values give the same digits in whatever order
/// they come: rapid batch stores a lot in the order its workers finish, which changes from run to
/// run, and a lot's --json summary must not change with it (its last digit did).
MeanStd meanStd(std::vector<double> x) {
  std::sort(x.begin(), x.end());
  MeanStd out;
  out.n = x.size();
  double sum = 0.0;
  for (const double v : x) sum += v;
  out.mean = sum / static_cast<double>(x.size());
  if (x.size() < 2) {
    out.std = kNaN;
    return out;
  }
  double ss = 0.0;
  for (const double v : x) ss += (v - out.mean) * (v - out.mean);
  out.std = std::sqrt(ss / static_cast<double>(x.size() - 1));
  return out;
}

double median(std::vector<double> x) {
  std::sort(x.begin(), x.end());
  const std::size_t n = x.size();
  return n % 2 == 1 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

std::string pad(const std::string& s, std::size_t width) {
  return s.size() >= width ? s + " " : s + std::string(width - s.size(), ' ');
}

// RFC 4180: quote a field holding a comma, quote or line break; double its quotes.
std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

}  // namespace

QuantityInfo quantityInfo(LotQuantity q, bool motor_own) {
  switch (q) {
    case LotQuantity::kR:
      return {"r_ohm", "r", "ohm"};
    case LotQuantity::kK:
      return {"k_nm_per_a", "k", "N*m/A"};
    case LotQuantity::kJ:
      return motor_own ? QuantityInfo{"je_kgm2", "J_E", "kg*m^2"}
                       : QuantityInfo{"js_kgm2", "J_S", "kg*m^2"};
    case LotQuantity::kB:
      return {"b_nm_s", "b", "N*m*s"};
    case LotQuantity::kC:
      return motor_own ? QuantityInfo{"cm_nm", "c_M", "N*m"} : QuantityInfo{"cs_nm", "c_S", "N*m"};
    case LotQuantity::kMseV:
      return {"mse_v2", "MSE (voltage)", "V^2"};
    case LotQuantity::kMseNm:
      return {"mse_nm2", "MSE (torque)", "(N*m)^2"};
    case LotQuantity::kR2:
      return {"r2", "R^2", "1"};
    case LotQuantity::kCount:
      break;
  }
  throw std::logic_error("quantityInfo: bad quantity");
}

void LotSummarizer::add(const ResultRow& r) {
  ++trials_;
  const bool own = r.je_kgm2 && r.cm_nm;
  motor_own_ = motor_own_ && own;
  if (r.validations > 0) {
    ++validated_;
    if (!r.poor_validation_reason.empty()) {
      poor_validations_.push_back({r.motor_serial, r.trial_name,
                                   r.worst_validation_speed_fit_pct.value_or(kNaN),
                                   r.poor_validation_reason});
    }
  }
  auto [it, first] = motors_.try_emplace(r.motor_serial);
  Motor& m = it->second;
  if (first) m.model = r.motor_model;
  for (std::size_t q = 0; q < kLotQuantities; ++q) {
    m.values[q].push_back(lotQuantityValue(r, LotQuantity(q), true));
  }
  // The system's J and c too: whether the lot is motor-own throughout is known at the end.
  m.js_kgm2.push_back(r.js_kgm2.value);
  m.cs_nm.push_back(r.cs_nm.value);
}

LotSummary LotSummarizer::finish(std::string_view lot, const robots::MotorParameters* spec,
                                 std::string_view spec_source) const {
  if (trials_ == 0) {
    throw std::invalid_argument("lot '" + std::string(lot) + "' has no identification results");
  }
  LotSummary s;
  s.name = lot;
  s.trials = trials_;
  s.motor_own = motor_own_;
  if (spec != nullptr) s.spec_source = std::string(spec_source);
  s.validated = validated_;
  s.poor_validations = poor_validations_;
  for (const auto& [serial, motor] : motors_) {
    MotorSummary m;
    m.serial = serial;
    m.model = motor.model;
    m.trials = motor.values[0].size();
    for (std::size_t q = 0; q < kLotQuantities; ++q) {
      const auto quantity = static_cast<LotQuantity>(q);
      // J and c are the system's in a lot that is not motor-own throughout.
      const bool system_jc =
          !s.motor_own && (quantity == LotQuantity::kJ || quantity == LotQuantity::kC);
      const std::vector<double>& x = !system_jc                    ? motor.values[q]
                                     : quantity == LotQuantity::kJ ? motor.js_kgm2
                                                                   : motor.cs_nm;
      m.stats[q] = meanStd(x);
      if (spec != nullptr) {
        if (const auto ref = specOf(*spec, quantity, s.motor_own); ref && *ref != 0.0) {
          m.spec_deviation_pct[q] = 100.0 * (m.stats[q].mean - *ref) / *ref;
        }
      }
    }
    s.motors.push_back(std::move(m));
  }

  for (std::size_t q = 0; q < kLotQuantities; ++q) {
    std::vector<double> means;
    for (const auto& m : s.motors) means.push_back(m.stats[q].mean);
    const MeanStd ms = meanStd(means);
    LotStats& ls = s.across[q];
    ls.mean = ms.mean;
    ls.std = ms.std;
    ls.min = *std::min_element(means.begin(), means.end());
    ls.max = *std::max_element(means.begin(), means.end());
    ls.median = median(means);
    std::vector<double> dev;
    for (const double v : means) dev.push_back(std::abs(v - ls.median));
    ls.mad = median(dev);
    // MAD relative to the median guards against round-off "spreads" among equal values.
    if (ls.mad <= 1e-12 * std::abs(ls.median) || ls.mad == 0.0) continue;
    // The MAD is floored at kMinRelativeMad of the median: in a lot of near-identical motors the
    // MAD shrinks to the identification noise, and the z-score would flag differences of a few
    // tenths of a percent that no QA decision should rest on.
    const double scale = std::max(ls.mad, kMinRelativeMad * std::abs(ls.median));
    for (auto& m : s.motors) {
      const double z = 0.6745 * (m.stats[q].mean - ls.median) / scale;
      m.robust_z[q] = z;
      if (std::abs(z) > kOutlierThreshold) {
        s.outliers.push_back({m.serial, LotQuantity(q), m.stats[q].mean, z});
      }
    }
  }
  return s;
}

store::QueryFilter lotFilter(std::string_view lot) {
  return {.lot = std::string(lot), .newest_per_trial = true};
}

std::vector<ResultRow> lotResults(store::Store& store, std::string_view lot) {
  return store.results(lotFilter(lot));
}

LotSummarizer storedLotSummarizer(store::Store& store, std::string_view lot) {
  LotSummarizer summarizer;
  store.forEachResult(lotFilter(lot), [&](const ResultRow& r) { summarizer.add(r); });
  return summarizer;
}

LotSummary summarizeLot(std::string_view lot, const std::vector<ResultRow>& results,
                        const robots::MotorParameters* spec, std::string_view spec_source) {
  LotSummarizer summarizer;
  for (const ResultRow& r : results) summarizer.add(r);
  return summarizer.finish(lot, spec, spec_source);
}

namespace {

// The text table: one motor per row, one quantity per column, within 100 columns for serials up
// to kMaxSerialWidth characters (a longer serial widens its rows only).
constexpr std::size_t kMaxSerialWidth = 14, kCountWidth = 6, kCell = 10, kR2Cell = 9;

/// `v` in at most `width` characters, 4 significant digits where they fit; "-" when undefined.
std::string cellValue(double v, std::size_t width) {
  if (!std::isfinite(v)) return "-";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  for (int digits = 3; digits >= 1 && std::string_view(buf).size() > width; --digits) {
    std::snprintf(buf, sizeof buf, "%.*e", digits, v);
  }
  return buf;
}

/// R² with enough decimals to show how far it is from 1 (two digits of 1 − R², 4 to 7
/// decimals): 0.99998 prints as 0.999980, not as 1.
std::string r2Value(double r2) {
  if (!std::isfinite(r2)) return "-";
  int decimals = 4;
  if (r2 < 1.0 && r2 > 0.0) {
    decimals = std::clamp(static_cast<int>(std::ceil(-std::log10(1.0 - r2))) + 1, 4, 7);
  }
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, r2);
  return buf;
}

std::string quantityCell(LotQuantity q, double v) {
  return q == LotQuantity::kR2 ? pad(r2Value(v), kR2Cell) : pad(cellValue(v, kCell - 1), kCell);
}

/// The largest within-motor spread of quantity q: 100·std/|mean| over the motors with >= 2
/// trials; NaN when no motor has two.
double largestTrialSpreadPct(const LotSummary& s, std::size_t q) {
  double worst = kNaN;
  for (const auto& m : s.motors) {
    const MeanStd& st = m.stats[q];
    if (st.n < 2 || !std::isfinite(st.std) || st.mean == 0.0) continue;
    const double pct = 100.0 * st.std / std::abs(st.mean);
    if (!(pct <= worst)) worst = pct;  // also replaces the initial NaN
  }
  return worst;
}

}  // namespace

std::string formatLotSummaryText(const LotSummary& s) {
  std::string out;
  out += "Lot '" + s.name + "': " + std::to_string(s.motors.size()) + " motor(s), " +
         std::to_string(s.trials) + " identified trial(s)\n";
  out += s.motor_own ? "J and c are the motor's own J_E and c_M (rig calibration applied)\n"
                     : "J and c are the system's J_S and c_S (no rig calibration for every "
                       "trial; disc included)\n";
  out += "k, J, b, c refer to the gearbox output shaft (the shaft the encoder measures).\n";
  out += "Per motor: the mean over its n trials. Lot statistics (over the motor means) below.\n\n";
  std::size_t serial_width = 6;
  for (const auto& m : s.motors) serial_width = std::max(serial_width, m.serial.size() + 1);
  serial_width = std::min(serial_width, kMaxSerialWidth + 1);
  const std::size_t label_width = serial_width + kCountWidth;
  auto finish = [](std::string row) {
    while (!row.empty() && row.back() == ' ') row.pop_back();
    return row + "\n";
  };
  auto headerRow = [&](bool units) {
    std::string row =
        units ? pad("", label_width) : pad("motor", serial_width) + pad("n", kCountWidth);
    for (std::size_t q = 0; q < kLotQuantities; ++q) {
      const auto info = quantityInfo(LotQuantity(q), s.motor_own);
      // The fit columns' names, shortened to fit a cell.
      const std::string_view name = LotQuantity(q) == LotQuantity::kMseV    ? "MSE V"
                                    : LotQuantity(q) == LotQuantity::kMseNm ? "MSE T"
                                                                            : info.name;
      row += pad(std::string(units ? info.unit : name),
                 LotQuantity(q) == LotQuantity::kR2 ? kR2Cell : kCell);
    }
    return finish(row);
  };
  out += headerRow(false) + headerRow(true);
  for (const auto& m : s.motors) {
    std::string row = pad(m.serial.empty() ? "(none)" : m.serial, serial_width) +
                      pad(std::to_string(m.trials), kCountWidth);
    for (std::size_t q = 0; q < kLotQuantities; ++q) {
      row += quantityCell(LotQuantity(q), m.stats[q].mean);
    }
    out += finish(row);
  }
  out += std::string(label_width + (kLotQuantities - 1) * kCell + kR2Cell - 1, '-') + "\n";
  // `spread`: a standard deviation or a percentage, not a value of the quantity (so R² too gets
  // the plain format).
  auto statRow = [&](const char* label, bool spread, auto value_of) {
    std::string row = pad(label, label_width);
    for (std::size_t q = 0; q < kLotQuantities; ++q) {
      const bool r2 = LotQuantity(q) == LotQuantity::kR2;
      row += spread ? pad(cellValue(value_of(q), kCell - 1), r2 ? kR2Cell : kCell)
                    : quantityCell(LotQuantity(q), value_of(q));
    }
    out += finish(row);
  };
  statRow("lot mean", false, [&](std::size_t q) { return s.across[q].mean; });
  statRow("lot std", true, [&](std::size_t q) { return s.across[q].std; });
  statRow("lot min", false, [&](std::size_t q) { return s.across[q].min; });
  statRow("lot max", false, [&](std::size_t q) { return s.across[q].max; });
  statRow("trial std %", true, [&](std::size_t q) { return largestTrialSpreadPct(s, q); });
  out +=
      "(lot std: over the motor means, '-' with one motor; trial std %: the largest std over\n"
      " one motor's trials, in % of its mean, '-' when no motor has two trials)\n";
  out +=
      "\nMotors that stand out (|z| > 3.5, z = 0.6745*(x - median)/max(MAD, 0.5% of median) "
      "over\nthe motor means, on every quantity above; MSE and R^2 describe the fit):\n";
  if (s.outliers.empty()) out += "  none\n";
  for (const auto& o : s.outliers) {
    const auto info = quantityInfo(o.quantity, s.motor_own);
    char line[200];
    std::snprintf(
        line, sizeof line, "  %s: %s = %s %s (z = %+.1f)\n", o.serial.c_str(),
        std::string(info.name).c_str(),
        o.quantity == LotQuantity::kR2 ? r2Value(o.value).c_str() : cellValue(o.value, 12).c_str(),
        std::string(info.unit).c_str(), o.z);
    out += line;
  }
  if (s.validated > 0) {
    char line[320];
    std::snprintf(line, sizeof line,
                  "\nValidation on the other trials of each motor: %zu of %zu identifications "
                  "validated, %zu poor:\n",
                  s.validated, s.trials, s.poor_validations.size());
    out += line;
    if (s.poor_validations.empty()) out += "  none poor\n";
    for (const auto& p : s.poor_validations) {
      std::snprintf(line, sizeof line, "  POOR %s (%s): worst speed fit %.1f %%: %s\n",
                    p.serial.c_str(), p.trial_name.c_str(), p.worst_speed_fit_pct,
                    p.reason.c_str());
      out += line;
    }
  }
  if (s.spec_source) {
    out += "\nDeviation from the specification " + *s.spec_source + " (percent of spec):\n";
    std::vector<std::size_t> compared;
    for (std::size_t q = 0; q < kLotQuantities; ++q) {
      for (const auto& m : s.motors) {
        if (m.spec_deviation_pct[q]) {
          compared.push_back(q);
          break;
        }
      }
    }
    std::string row = pad("motor", label_width);
    for (const std::size_t q : compared) {
      row += pad(std::string(quantityInfo(LotQuantity(q), s.motor_own).name), kCell);
    }
    out += finish(row);
    for (const auto& m : s.motors) {
      row = pad(m.serial, label_width);
      for (const std::size_t q : compared) {
        char cell[32];
        if (m.spec_deviation_pct[q]) {
          std::snprintf(cell, sizeof cell, "%+.2f", *m.spec_deviation_pct[q]);
        } else {
          std::snprintf(cell, sizeof cell, "-");
        }
        row += pad(cell, kCell);
      }
      out += finish(row);
    }
    if (!s.motor_own)
      out += "(J and c not compared: the spec states J_E and c_M, the lot has J_S, c_S)\n";
  }
  return out;
}

Json lotSummaryJson(const LotSummary& s) {
  Json j;
  j["lot"] = s.name;
  j["trials"] = s.trials;
  j["motor_own"] = s.motor_own;
  j["reference_side"] = "output_shaft";
  j["outlier_rule"] = "|0.6745*(x - median)/max(MAD, 0.005*|median|)| > 3.5 over the motor means";
  Json motors = Json::array();
  for (const auto& m : s.motors) {
    Json jm;
    jm["serial"] = m.serial;
    jm["model"] = m.model;
    jm["trials"] = m.trials;
    for (std::size_t q = 0; q < kLotQuantities; ++q) {
      const auto info = quantityInfo(LotQuantity(q), s.motor_own);
      Json jq;
      jq["unit"] = info.unit;
      jq["mean"] = numberOrNull(m.stats[q].mean);
      jq["std"] = numberOrNull(m.stats[q].std);
      jq["robust_z"] = numberOrNull(m.robust_z[q]);
      if (s.spec_source) jq["spec_deviation_pct"] = numberOrNull(m.spec_deviation_pct[q]);
      jm[std::string(info.key)] = jq;
    }
    motors.push_back(jm);
  }
  j["motors"] = motors;
  Json lot;
  for (std::size_t q = 0; q < kLotQuantities; ++q) {
    const auto info = quantityInfo(LotQuantity(q), s.motor_own);
    const LotStats& ls = s.across[q];
    lot[std::string(info.key)] = {{"unit", info.unit},
                                  {"mean", numberOrNull(ls.mean)},
                                  {"std", numberOrNull(ls.std)},
                                  {"min", ls.min},
                                  {"max", ls.max},
                                  {"median", ls.median},
                                  {"mad", ls.mad}};
  }
  j["lot_stats"] = lot;
  Json outliers = Json::array();
  for (const auto& o : s.outliers) {
    outliers.push_back({{"serial", o.serial},
                        {"quantity", quantityInfo(o.quantity, s.motor_own).key},
                        {"value", o.value},
                        {"z", o.z}});
  }
  j["outliers"] = outliers;
  j["validated"] = s.validated;
  Json poor = Json::array();
  for (const auto& p : s.poor_validations) {
    poor.push_back({{"serial", p.serial},
                    {"trial", p.trial_name},
                    {"worst_speed_fit_pct", numberOrNull(p.worst_speed_fit_pct)},
                    {"reason", p.reason}});
  }
  j["poor_validations"] = poor;
  if (s.spec_source) j["spec"] = *s.spec_source;
  return j;
}

std::string formatLotSummaryCsv(const LotSummary& s) {
  std::string out = "lot,serial,quantity,unit,n,mean,std,robust_z,spec_dev_pct\n";
  auto num = [](double v) {
    if (!std::isfinite(v)) return std::string();
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return std::string(buf);
  };
  for (const auto& m : s.motors) {
    for (std::size_t q = 0; q < kLotQuantities; ++q) {
      const auto info = quantityInfo(LotQuantity(q), s.motor_own);
      out += csvField(s.name) + "," + csvField(m.serial) + "," + std::string(info.key) + "," +
             std::string(info.unit) + "," + std::to_string(m.stats[q].n) + "," +
             num(m.stats[q].mean) + "," + num(m.stats[q].std) + "," +
             num(m.robust_z[q].value_or(kNaN)) + "," + num(m.spec_deviation_pct[q].value_or(kNaN)) +
             "\n";
    }
  }
  return out;
}

}  // namespace rapid::app
