#pragma once
// The scripted device of the session tests (tests/daq/session_test.cpp), shared with the app's
// device-fault table (tests/app/device_fault_test.cpp), which runs it through `rapid run`'s own
// session, store and exit-code path.

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "daq/backend.h"
#include "daq/trial.h"

namespace rapid::daq::fakes {

/// A scripted device: records every duty it is given and what state the output file was in when
/// it was stopped, and fails on request.
class FakeBackend final : public Backend {
 public:
  std::function<double(std::size_t)> current_a = [](std::size_t) { return 0.1; };
  std::function<std::int64_t(std::size_t)> counts = [](std::size_t k) {
    return static_cast<std::int64_t>(k);
  };
  std::optional<std::size_t> fail_read_at, fail_write_at, stall_at;
  std::optional<std::size_t> gone_from;  ///< the device vanished: every read from then on fails
  bool fail_configure = false, fail_start = false, fail_stop = false;
  std::chrono::milliseconds stall_for{80};
  std::filesystem::path watch_out;  ///< the session's final output path
  /// A board with its own sample clock (a comedi command): read() returns scan k stamped
  /// k·10 ms; with `board_clock_sleeps` it blocks until that scan is due (plus `delay` at
  /// tick `delay_at`), scan k at k·`board_period` of wall time (a clock slower than its stamps).
  bool board_clock = false;
  bool board_clock_sleeps = false;
  std::chrono::milliseconds board_period{10};
  bool guards_lateness = false;  ///< DeviceCapabilities::device_guards_lateness
  bool feeds_ahead = true;       ///< DeviceCapabilities::feeds_ahead (planDuties is called)
  std::optional<std::size_t> delay_at;
  std::chrono::milliseconds delay{25};

  std::vector<std::size_t> lose_at;  ///< ticks whose reading is lost on the way
  int duty_steps = 0;
  std::vector<double> planned;
  bool planned_configured_not_started = false;
  bool started = false;

  std::vector<double> written;
  double duty_now = 0.0;
  int stops = 0;
  bool out_existed_at_first_stop = false;
  bool configured = false;

  DeviceCapabilities capabilities() const override {
    DeviceCapabilities c;
    c.backend = "fake";
    c.device = "fake0";
    c.encoder_cpr = 2500;
    c.needs_wall_clock = board_clock;
    c.hardware_paced = board_clock;
    c.device_guards_lateness = guards_lateness;
    c.duty_steps = duty_steps;
    c.feeds_ahead = feeds_ahead;
    return c;
  }
  void configure(const AcquisitionConfig&) override {
    if (fail_configure) throw DeviceError("fake0: no such device");
    configured = true;
  }
  void planDuties(std::span<const double> duties) override {
    planned.assign(duties.begin(), duties.end());
    planned_configured_not_started = configured && !started;
  }
  void start() override {
    if (fail_start) throw DeviceError("fake0: counter would not arm");
    started = true;
  }
  Sample read() override {
    const std::size_t k = tick_;
    if (fail_read_at && k == *fail_read_at) throw DeviceError("fake0: read error (EIO)");
    if (gone_from && k >= *gone_from) throw DeviceError("fake0: No such device (ENODEV)");
    if (std::find(lose_at.begin(), lose_at.end(), k) != lose_at.end()) {
      throw SampleLost("fake0: the frame of tick " + std::to_string(k) + " was lost");
    }
    if (stall_at && k == *stall_at) std::this_thread::sleep_for(stall_for);
    if (board_clock_sleeps) {
      if (k == 0) clock_start_ = std::chrono::steady_clock::now();
      auto due = clock_start_ + board_period * static_cast<long>(k);
      if (delay_at && k == *delay_at) due += delay;
      std::this_thread::sleep_until(due);
    }
    return {static_cast<double>(k) * 0.01, 0.0, 9.0, current_a(k), counts(k)};
  }
  void write(double duty) override {
    if (fail_write_at && tick_ == *fail_write_at) throw DeviceError("fake0: write error");
    written.push_back(duty);
    duty_now = duty;
    ++tick_;
  }
  void stop() override {
    if (stops++ == 0) out_existed_at_first_stop = std::filesystem::exists(watch_out);
    duty_now = 0.0;
    if (fail_stop) throw DeviceError("fake0: STBY write failed");
  }
  void describe(TrialMetadata& m) const override { m.set("backend", "fake"); }

 private:
  std::size_t tick_ = 0;
  std::chrono::steady_clock::time_point clock_start_;
};

}  // namespace rapid::daq::fakes
