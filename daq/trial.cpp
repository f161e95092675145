#include "daq/trial.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <regex>
#include <stdexcept>
#include <system_error>

#include "base/format.h"

namespace rapid::daq {

namespace {

[[noreturn]] void throwBadValue(std::string_view key, std::string_view value,
                                std::string_view expected) {
  throw std::invalid_argument(std::string(key) + ": expected " + std::string(expected) + ", got " +
                              base::quote(value));
}

// The whole value must be the number: "100 Hz" or "1e2x" is refused, not read as 100.
template <typename T>
bool parseWhole(std::string_view text, T& out) {
  const char* first = text.data();
  const char* last = first + text.size();
  auto [ptr, ec] = std::from_chars(first, last, out);
  return ec == std::errc() && ptr == last && !text.empty();
}

double positiveFinite(std::string_view key, const std::string& value) {
  double v = 0.0;
  if (!parseWhole(value, v) || !std::isfinite(v) || v <= 0.0) {
    throwBadValue(key, value, "a positive finite number");
  }
  return v;
}

int intInRange(std::string_view key, const std::string& value, int lo, int hi,
               std::string_view expected) {
  int v = 0;
  if (!parseWhole(value, v) || v < lo || v > hi) throwBadValue(key, value, expected);
  return v;
}

}  // namespace

std::optional<std::string> TrialMetadata::get(std::string_view key) const {
  for (const auto& [k, v] : entries_) {
    if (k == key) return v;
  }
  return std::nullopt;
}

void TrialMetadata::set(std::string_view key, std::string value) {
  for (auto& [k, v] : entries_) {
    if (k == key) {
      v = std::move(value);
      return;
    }
  }
  entries_.emplace_back(std::string(key), std::move(value));
}

void TrialMetadata::erase(std::string_view key) {
  std::erase_if(entries_, [key](const auto& e) { return e.first == key; });
}

TrialKind TrialMetadata::trialKind() const {
  const auto v = get("trial_kind");
  if (!v || *v == "sweep") return TrialKind::kSweep;
  if (*v == "spindown") return TrialKind::kSpindown;
  throwBadValue("trial_kind", *v, "'sweep' or 'spindown'");
}

double TrialMetadata::sampleRateHz() const {
  const auto v = get("sample_rate_hz");
  return v ? positiveFinite("sample_rate_hz", *v) : 100.0;
}

int TrialMetadata::encoderCpr() const {
  const auto v = get("encoder_cpr");
  return v ? intInRange("encoder_cpr", *v, 1, 1'000'000'000, "a positive integer") : 2500;
}

int TrialMetadata::discBolts() const {
  // The disc has 8 radial bolt holes (section 2.1).
  const auto v = get("disc_bolts");
  return v ? intInRange("disc_bolts", *v, 0, 8, "an integer from 0 to 8") : 0;
}

int TrialMetadata::discNuts() const {
  const auto v = get("disc_nuts");
  return v ? intInRange("disc_nuts", *v, 0, 1'000'000, "a non-negative integer") : 0;
}

std::optional<double> TrialMetadata::supplyNominalV() const {
  const auto v = get("supply_nominal_v");
  if (!v) return std::nullopt;
  return positiveFinite("supply_nominal_v", *v);
}

std::optional<double> gearRatioOf(const TrialMetadata& metadata) {
  if (const auto text = metadata.get("gear_ratio")) return positiveFinite("gear_ratio", *text);
  // "N:1" standing alone ("12:30", a time, is not a ratio: no ":1").
  static const std::regex kRatio(R"((^|[^0-9.])([0-9]+(\.[0-9]+)?)\s*:\s*1([^0-9]|$))");
  const std::string model = metadata.motor();
  std::smatch m;
  if (std::regex_search(model, m, kRatio)) {
    double value = 0.0;
    if (parseWhole(std::string_view(m[2].first, m[2].second), value) && value > 0.0) return value;
  }
  return std::nullopt;
}

std::string TrialMetadata::motor() const {
  return get("motor").value_or("");
}

std::string TrialMetadata::motorSerial() const {
  return get("motor_serial").value_or("");
}

std::optional<std::string> TrialMetadata::aborted() const {
  return get("aborted");
}

void Trial::reserve(std::size_t n) {
  time_s.reserve(n);
  duty.reserve(n);
  supply_v.reserve(n);
  current_a.reserve(n);
  encoder_counts.reserve(n);
}

void Trial::append(const Sample& s) {
  time_s.push_back(s.time_s);
  duty.push_back(s.duty);
  supply_v.push_back(s.supply_v);
  current_a.push_back(s.current_a);
  encoder_counts.push_back(s.encoder_counts);
}

}  // namespace rapid::daq
