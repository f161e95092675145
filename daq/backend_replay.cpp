#include "daq/backend_replay.h"

#include <cmath>
#include <string>
#include <utility>

#include "base/format.h"

namespace rapid::daq {

ReplayBackend::ReplayBackend(Trial trial, std::string source, double duty_tolerance)
    : trial_(std::move(trial)), source_(std::move(source)), duty_tolerance_(duty_tolerance) {}

DeviceCapabilities ReplayBackend::capabilities() const {
  DeviceCapabilities c;
  c.backend = "replay";
  c.device = source_;
  c.description = "recording of " + std::to_string(trial_.size()) + " rows";
  c.needs_wall_clock = false;
  c.encoder_cpr = trial_.metadata.encoderCpr();
  c.fixed_sample_rate_hz = trial_.metadata.sampleRateHz();
  c.max_ticks = trial_.size();
  return c;
}

void ReplayBackend::configure(const AcquisitionConfig& config) {
  const double rate = trial_.metadata.sampleRateHz();
  if (std::abs(config.sample_rate_hz - rate) > 1e-9 * rate) {
    throw DeviceError(source_ + ": recorded at " + base::shortestDecimal(rate) + " Hz, asked for " +
                      base::shortestDecimal(config.sample_rate_hz) + " Hz");
  }
}

void ReplayBackend::start() {
  row_ = 0;
  started_ = true;
  read_pending_ = false;
}

Sample ReplayBackend::read() {
  if (!started_) throw DeviceError(source_ + ": read() before start()");
  if (row_ >= trial_.size()) {
    throw DeviceError(source_ + ": end of recording after " + std::to_string(trial_.size()) +
                      " rows");
  }
  Sample s = trial_.sample(row_);
  s.duty = 0.0;
  read_pending_ = true;
  return s;
}

void ReplayBackend::write(double duty) {
  if (!read_pending_) {
    // A write without a read is the session stopping the motor (duty 0); nothing to compare.
    if (duty == 0.0) return;
    throw DeviceError(source_ + ": duty " + base::shortestDecimal(duty) +
                      " written without a read");
  }
  const double recorded = trial_.duty[row_];
  if (!(std::abs(duty - recorded) <= duty_tolerance_)) {
    // Rows start on the line after the header; the recording's line is not known here, so the
    // row (0-based) is what identifies it.
    throw DeviceError(source_ + ": row " + std::to_string(row_) + " (time_s " +
                      base::shortestDecimal(trial_.time_s[row_]) + "): duty written " +
                      base::shortestDecimal(duty) + ", recorded " +
                      base::shortestDecimal(recorded));
  }
  read_pending_ = false;
  ++row_;
}

void ReplayBackend::describe(TrialMetadata& metadata) const {
  // Carry the recording's own metadata through, its status too: a replay of an aborted run is
  // the same cut-short data, and must not pass for a complete trial (issue 17). The keys the
  // replay sets itself (here, and the caller's replay_source_sha256) keep the recording's value
  // as source_<key>.
  for (const auto& [key, value] : trial_.metadata.entries()) {
    if (key == "backend" || key == "replay_source" || key == "replay_source_sha256") {
      metadata.set("source_" + key, value);
    } else {
      metadata.set(key, value);
    }
  }
  metadata.set("backend", "replay");
  metadata.set("replay_source", source_);
}

}  // namespace rapid::daq
