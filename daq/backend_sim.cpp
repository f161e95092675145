#include "daq/backend_sim.h"

#include <cmath>
#include <string>
#include <utility>

namespace rapid::daq {

SimBackend::SimBackend(SimBackendOptions options) : options_(std::move(options)) {
  options_.plant.validate();
}

DeviceCapabilities SimBackend::capabilities() const {
  DeviceCapabilities c;
  c.backend = "sim";
  c.device = options_.source.empty() ? "simulated bench" : options_.source;
  c.description = options_.description.empty() ? "simulated RAPID bench" : options_.description;
  c.needs_wall_clock = false;
  c.encoder_cpr = options_.plant.encoder_cpr;
  return c;
}

void SimBackend::configure(const AcquisitionConfig& config) {
  if (!(config.sample_rate_hz > 0.0) || !std::isfinite(config.sample_rate_hz)) {
    throw DeviceError("sim: sample rate " + std::to_string(config.sample_rate_hz) +
                      " Hz: expected a positive finite rate");
  }
  period_s_ = 1.0 / config.sample_rate_hz;
  configured_ = true;
}

void SimBackend::start() {
  if (!configured_) throw DeviceError("sim: start() before configure()");
  plant_.emplace(options_.plant, options_.seed);  // at rest, time 0, motor off
  tick_ = 0;
}

Sample SimBackend::read() {
  if (!plant_) throw DeviceError("sim: read() before start()");
  Sample s = plant_->read();
  // The loop's nominal tick time, as on the bench's sample clock (no accumulated rounding).
  s.time_s = static_cast<double>(tick_) * period_s_;
  s.duty = 0.0;
  return s;
}

void SimBackend::write(double duty) {
  if (!plant_) throw DeviceError("sim: write() before start()");
  plant_->hold(duty, period_s_);
  ++tick_;
}

void SimBackend::stop() {
  // Nothing is energised between ticks in virtual time; the plant keeps its last state for tests.
}

void SimBackend::describe(TrialMetadata& metadata) const {
  metadata.set("backend", "sim");
  if (!options_.source.empty()) metadata.set("sim_source", options_.source);
  metadata.set("sim_seed", std::to_string(options_.seed));
  describePlant(options_.plant, metadata);  // what a bench's own documentation would state
}

}  // namespace rapid::daq
