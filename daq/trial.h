#pragma once
// A trial in memory: its metadata and its samples as columns (struct of arrays, so that
// identification reads each signal contiguously). The file format is daq/trial_file.h.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "daq/sample.h"

namespace rapid::daq {

enum class TrialKind { kSweep, kSpindown };

/// The `# key: value` lines of a trial file, in file order. Known keys have typed accessors;
/// unknown keys are kept and written back unchanged.
class TrialMetadata {
 public:
  /// Value of `key`, or nullopt.
  [[nodiscard]] std::optional<std::string> get(std::string_view key) const;
  /// Sets `key` (replacing an existing entry in place, else appending).
  void set(std::string_view key, std::string value);
  void erase(std::string_view key);
  [[nodiscard]] const std::vector<std::pair<std::string, std::string>>& entries() const {
    return entries_;
  }

  // Typed accessors for the keys the format defines. They throw std::invalid_argument naming the
  // key and value when a present value does not parse.
  [[nodiscard]] TrialKind trialKind() const;  ///< default sweep
  [[nodiscard]] double sampleRateHz() const;  ///< default 100
  [[nodiscard]] int encoderCpr() const;       ///< default 2500
  [[nodiscard]] int discBolts() const;        ///< default 0
  [[nodiscard]] int discNuts() const;         ///< default 0
  [[nodiscard]] std::optional<double> supplyNominalV() const;
  [[nodiscard]] std::string motor() const;                   ///< default ""
  [[nodiscard]] std::string motorSerial() const;             ///< default ""
  [[nodiscard]] std::optional<std::string> aborted() const;  ///< reason, if the run was aborted

 private:
  std::vector<std::pair<std::string, std::string>> entries_;
};

/// Gear ratio γ of the trial's motor: metadata `gear_ratio` if present, else "N:1" parsed from the
/// model name (e.g. "Maxon A-max 22 64:1" -> 64), else unknown. @throws std::invalid_argument
/// when `gear_ratio` is present but not a positive finite number.
[[nodiscard]] std::optional<double> gearRatioOf(const TrialMetadata& metadata);

/// A time gap larger than 1.5 sample periods, reported by the reader (never filled in).
struct TimeGap {
  std::size_t row = 0;   ///< index of the row after the gap
  std::size_t line = 0;  ///< its 1-based line in the file
  double gap_s = 0.0;    ///< time_s[row] - time_s[row - 1]
};

struct Trial {
  TrialMetadata metadata;
  std::vector<double> time_s;
  std::vector<double> duty;
  std::vector<double> supply_v;
  std::vector<double> current_a;
  std::vector<std::int64_t> encoder_counts;
  std::vector<TimeGap> gaps;  ///< filled by the reader

  [[nodiscard]] std::size_t size() const { return time_s.size(); }
  void reserve(std::size_t n);
  void append(const Sample& s);
  [[nodiscard]] Sample sample(std::size_t i) const {
    return {time_s[i], duty[i], supply_v[i], current_a[i], encoder_counts[i]};
  }
};

}  // namespace rapid::daq
