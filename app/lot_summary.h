#pragma once
// The lot summary of section 5.3.3 / Table 5.2: per motor (by motor_serial) the mean ± standard
// deviation over its trials of r, k, J, b, c, MSE and R²; across the lot the mean, spread and
// the motors that stand out; optionally each motor's deviation from a specification.
//
// J and c are the motor's own J_E and c_M (eqs. 2.9, 2.11) when EVERY result in the lot was
// identified with a rig calibration, else the system's J_S and c_S for all (never a mix).
//
// Standing out: the modified z-score of Iglewicz & Hoaglin over the motor means,
//   z = 0.6745·(x − median)/MAD,  MAD = median |x − median|,
// flagged when |z| > 3.5 (their recommended threshold) on any quantity the summary prints: r, k,
// J, b, c, and the fit's MSEs and R² (a motor whose trials fit the model worse than its lot's
// is worth a look too). Median and MAD are not pulled by the
// outlier itself, unlike mean and standard deviation. With MAD = 0 (fewer than three distinct
// motor means) no z is defined and nothing is flagged. The MAD is floored at 0.5 % of the
// median (kMinRelativeMad), so a lot whose motors agree to a fraction of a percent flags nothing.

#include <array>
#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "app/cli_json.h"
#include "robots/motor_file.h"
#include "store/store.h"

namespace rapid::app {

enum class LotQuantity : std::size_t { kR, kK, kJ, kB, kC, kMseV, kMseNm, kR2, kCount };
inline constexpr std::size_t kLotQuantities = static_cast<std::size_t>(LotQuantity::kCount);
/// The quantity of one identification; J and c are the motor's own (J_E, c_M) when `motor_own`
/// and the row has them, else the system's (J_S, c_S).
double lotQuantityValue(const store::ResultRow& r, LotQuantity q, bool motor_own);
inline constexpr double kOutlierThreshold = 3.5;
/// Floor of the MAD used in the z-score, relative to the median (see above).
inline constexpr double kMinRelativeMad = 0.005;

struct QuantityInfo {
  std::string_view key;   ///< machine name, e.g. "k_nm_per_a"
  std::string_view name;  ///< as Table 5.2 prints it
  std::string_view unit;
};
/// `motor_own`: J/c are J_E/c_M (else J_S/c_S).
QuantityInfo quantityInfo(LotQuantity q, bool motor_own);

struct MeanStd {
  double mean = 0.0;
  double std = 0.0;  ///< sample standard deviation (n − 1); NaN when n < 2
  std::size_t n = 0;
};

struct MotorSummary {
  std::string serial, model;
  std::size_t trials = 0;
  std::array<MeanStd, kLotQuantities> stats{};
  std::array<std::optional<double>, kLotQuantities> robust_z{};  ///< of the motor mean
  /// 100·(mean − spec)/spec for r, k, J, b, c, when a spec was given (J, c: motor-own only).
  std::array<std::optional<double>, kLotQuantities> spec_deviation_pct{};
};

struct LotStats {
  double mean = 0.0, std = 0.0, min = 0.0, max = 0.0, median = 0.0, mad = 0.0;
};

struct Outlier {
  std::string serial;
  LotQuantity quantity;
  double value = 0.0;
  double z = 0.0;
};

/// An identification whose model explains another trial of its motor poorly (rapid batch
/// --validate): below ident::kPoorSpeedFitPercent, or far below its own estimation fit.
struct PoorValidation {
  std::string serial, trial_name;
  double worst_speed_fit_pct = 0.0;
  std::string reason;
};

struct LotSummary {
  std::string name;
  bool motor_own = false;  ///< J/c are J_E/c_M
  std::size_t trials = 0;
  std::vector<MotorSummary> motors;               ///< sorted by serial
  std::array<LotStats, kLotQuantities> across{};  ///< over the motor means (one vote per motor)
  std::vector<Outlier> outliers;
  std::optional<std::string> spec_source;
  std::size_t validated = 0;  ///< identifications with at least one validation
  std::vector<PoorValidation> poor_validations;
};

/// A lot summary built from identification results given one at a time, as a store query
/// steps through them (store::Store::forEachResult), so that a lot of any size is summarised
/// without its rows: of each result it keeps the quantities' values, and the validation of a
/// poor one.
class LotSummarizer {
 public:
  void add(const store::ResultRow& r);
  [[nodiscard]] bool empty() const { return trials_ == 0; }
  /// Throws std::invalid_argument when no result was added.
  [[nodiscard]] LotSummary finish(std::string_view lot,
                                  const robots::MotorParameters* spec = nullptr,
                                  std::string_view spec_source = {}) const;

 private:
  struct Motor {
    std::string model;  ///< of its first result
    /// Each quantity's values in the order added: J and c the motor's own where the result
    /// has them, and the system's J_S and c_S for a lot in which not every result has them.
    std::array<std::vector<double>, kLotQuantities> values;
    std::vector<double> js_kgm2, cs_nm;
  };
  std::map<std::string, Motor> motors_;  ///< by serial
  std::size_t trials_ = 0;
  bool motor_own_ = true;  ///< every result so far has J_E and c_M
  std::size_t validated_ = 0;
  std::vector<PoorValidation> poor_validations_;
};

/// The identifications of a lot's trials, the newest of each trial (a trial re-identified with
/// `identify --trial` counts once, with its latest result), as store::Store::results orders them:
/// the filter, the rows, and the summarizer given them as the query steps (empty when the lot
/// has no identified trial).
store::QueryFilter lotFilter(std::string_view lot);
std::vector<store::ResultRow> lotResults(store::Store& store, std::string_view lot);
LotSummarizer storedLotSummarizer(store::Store& store, std::string_view lot);

/// Summarises identification results (e.g. lotResults): a LotSummarizer given each. Throws
/// std::invalid_argument when `results` is empty.
LotSummary summarizeLot(std::string_view lot, const std::vector<store::ResultRow>& results,
                        const robots::MotorParameters* spec = nullptr,
                        std::string_view spec_source = {});

/// One motor per row, one quantity per column (Table 5.2 transposed, so that a lot of any size
/// grows downwards and fits 100 columns), the lot statistics below, then the outliers.
std::string formatLotSummaryText(const LotSummary& s);
Json lotSummaryJson(const LotSummary& s);
/// One row per motor and quantity: lot,serial,quantity,unit,n,mean,std,robust_z,spec_dev_pct.
std::string formatLotSummaryCsv(const LotSummary& s);

}  // namespace rapid::app
