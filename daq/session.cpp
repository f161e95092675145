#include "daq/session.h"

#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <limits>
#include <numbers>
#include <optional>
#include <vector>

#include "base/check.h"
#include "base/format.h"
#include "base/numeric.h"
#include "daq/trial_file.h"

namespace rapid::daq {

namespace {

std::string signalName(int sig) {
  if (sig == SIGINT) return "SIGINT";
  if (sig == SIGTERM) return "SIGTERM";
  return "signal " + std::to_string(sig);
}

timespec toTimespec(double t_s) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(std::floor(t_s));
  ts.tv_nsec = static_cast<long>((t_s - std::floor(t_s)) * 1e9);
  if (ts.tv_nsec >= 1'000'000'000L) {
    ts.tv_sec += 1;
    ts.tv_nsec -= 1'000'000'000L;
  }
  return ts;
}

bool stopRequested(const std::atomic<int>* flag) {
  return flag != nullptr && flag->load(std::memory_order_relaxed) != 0;
}

/// Sleeps until the absolute monotonic time `deadline_s` (TIMER_ABSTIME: an early wake-up or a
/// slow tick never shifts the grid). Returns early if a stop is requested.
void sleepUntil(double deadline_s, const std::atomic<int>* stop) {
  const timespec ts = toTimespec(deadline_s);
  for (;;) {
    const int rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
    if (rc == 0) return;
    if (rc != EINTR) return;  // EINVAL cannot happen for a normalised timespec
    if (stopRequested(stop)) return;
  }
}

void stopQuietly(Backend& backend) noexcept {
  try {
    backend.stop();
  } catch (...) {
    // Already failing before the run: the first error is the one worth reporting.
  }
}

double percentile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size()))) - 1;
  const auto idx = std::min(k, v.size() - 1);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(idx), v.end());
  return v[idx];
}

}  // namespace

std::string_view toString(AbortKind kind) {
  switch (kind) {
    case AbortKind::kNone:
      return "none";
    case AbortKind::kLimit:
      return "limit";
    case AbortKind::kDevice:
      return "device";
    case AbortKind::kStall:
      return "stall";
    case AbortKind::kSignal:
      return "signal";
    case AbortKind::kFile:
      return "file";
  }
  return "unknown";
}

void SafetyLimits::validate() const {
  using base::Range;
  base::require("SafetyLimits.max_current_a", max_current_a, Range::positive());
  base::require("SafetyLimits.max_speed_rad_s", max_speed_rad_s, Range::positive());
  base::require("SafetyLimits.max_abs_duty", max_abs_duty, Range::leftOpen(0.0, 1.0));
}

void SessionOptions::validate() const {
  using base::Range;
  base::require("SessionOptions.sample_rate_hz", sample_rate_hz, Range::leftOpen(0.0, 100'000.0));
  base::require("SessionOptions.stall_timeout_s", stall_timeout_s, Range::positive());
  // At most 1 s: a crash may lose at most the rows of one flush interval.
  base::require("SessionOptions.flush_interval_s", flush_interval_s, Range::leftOpen(0.0, 1.0));
  base::require("SessionOptions.progress_interval_s", progress_interval_s, Range::positive());
  limits.validate();
}

SessionReport runSession(Backend& backend, const DutySequence& requested, TrialMetadata metadata,
                         const std::filesystem::path& out, const SessionOptions& options) {
  try {
    options.validate();
  } catch (const std::invalid_argument& e) {
    throw SessionRefused(std::string("session options: ") + e.what());
  }
  // Every duty is checked before the motor moves: one pass over the sequence, nothing kept.
  for (std::size_t k = 0; k < requested.size(); ++k) {
    const double d = requested[k];
    if (!std::isfinite(d) || std::abs(d) > options.limits.max_abs_duty) {
      throw SessionRefused("duty sequence: tick " + std::to_string(k) + " asks for duty " +
                           base::shortestDecimal(d) + ", beyond the limit |duty| <= " +
                           base::shortestDecimal(options.limits.max_abs_duty));
    }
  }
  const std::size_t ticks = requested.size();
  const DeviceCapabilities caps = backend.capabilities();
  if (caps.max_ticks && ticks > *caps.max_ticks) {
    throw SessionRefused(caps.device + ": " + std::to_string(ticks) +
                         " ticks asked, the recording has " + std::to_string(*caps.max_ticks));
  }
  if (caps.max_sample_rate_hz > 0.0 && options.sample_rate_hz > caps.max_sample_rate_hz) {
    throw SessionRefused(caps.device + ": " + base::shortestDecimal(options.sample_rate_hz) +
                         " Hz exceeds the device's " +
                         base::shortestDecimal(caps.max_sample_rate_hz) + " Hz");
  }

  int steps = 0;
  try {
    backend.configure({options.sample_rate_hz});
    // What the device's PWM can apply, so that the trial records what the motor got.
    steps = backend.capabilities().duty_steps;
  } catch (...) {
    stopQuietly(backend);  // a half-configured device gets its outputs off
    throw;
  }
  const auto dutyAt = [&requested, steps](std::size_t k) {
    const double d = requested[k];
    return steps > 0 ? std::round(d * steps) / steps : d;
  };
  try {
    if (backend.capabilities().feeds_ahead) {
      // The sequence is known: a self-clocked device is fed ahead, so it gets all of it.
      std::vector<double> plan(ticks);
      for (std::size_t k = 0; k < ticks; ++k) plan[k] = dutyAt(k);
      backend.planDuties(plan);
    }
  } catch (...) {
    stopQuietly(backend);  // a half-configured device gets its outputs off
    throw;
  }
  // start() only zeroes sensors and arms counters (motor off), so a failure here, or an
  // unwritable output below, is still "before the motor moved": stop, no file, rethrow.
  try {
    backend.start();
  } catch (...) {
    stopQuietly(backend);
    throw;
  }

  backend.describe(metadata);  // after start(): measured values such as the current zero
  metadata.set("sample_rate_hz", base::shortestDecimal(options.sample_rate_hz));
  metadata.set("encoder_cpr", std::to_string(caps.encoder_cpr));

  SessionReport report;
  report.out = out;
  // configure() decided the pacing: a board clock makes read() block, so the loop must not sleep.
  const bool hardware_clock = backend.capabilities().hardware_paced;
  const bool lateness_aborts = !backend.capabilities().device_guards_lateness;
  const bool paced = caps.needs_wall_clock || options.realtime || hardware_clock;
  report.timing.paced = paced;
  report.timing.hardware_clock = hardware_clock;
  const double period_s = 1.0 / options.sample_rate_hz;
  const double rad_per_count = 2.0 * std::numbers::pi / (4.0 * caps.encoder_cpr);
  const auto flush_every = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::floor(options.flush_interval_s * options.sample_rate_hz)));
  const auto progress_every = std::max<std::size_t>(
      1,
      static_cast<std::size_t>(std::floor(options.progress_interval_s * options.sample_rate_hz)));

  std::optional<TrialStreamWriter> writer_slot;
  try {
    writer_slot.emplace(out, metadata);
  } catch (...) {
    stopQuietly(backend);
    throw;
  }
  TrialStreamWriter& writer = *writer_slot;

  AbortKind abort_kind = AbortKind::kNone;
  std::string reason;
  auto abortWith = [&](AbortKind kind, std::string why) {
    if (abort_kind == AbortKind::kNone) {
      abort_kind = kind;
      reason = std::move(why);
    }
  };

  std::vector<double> lateness_s;  // hardware clock: raw, made relative to the minimum at the end
  if (paced) lateness_s.reserve(ticks);
  double min_raw_s = std::numeric_limits<double>::infinity();
  std::optional<Sample> previous;
  std::optional<Sample> limit_row;  // the row whose reading tripped a limit (duty 0 recorded)
  const double t0 = base::monotonicS();

  for (std::size_t k = 0; k < ticks && abort_kind == AbortKind::kNone; ++k) {
    const double duty_k = dutyAt(k);
    const double deadline = t0 + static_cast<double>(k) * period_s;
    if (paced && !hardware_clock) {
      sleepUntil(deadline, options.stop_request);
      const double late = base::monotonicS() - deadline;
      lateness_s.push_back(late);
      if (late > 0.5e-3) ++report.timing.late_ticks;
      if (late >= period_s) ++report.timing.missed_ticks;
    }
    if (stopRequested(options.stop_request)) {
      abortWith(AbortKind::kSignal, "stopped by " + signalName(options.stop_request->load()) +
                                        " at tick " + std::to_string(k));
      break;
    }

    Sample s;
    const double before_read = base::monotonicS();
    try {
      s = backend.read();
    } catch (const SampleLost&) {
      // The device ticked and applies duty k regardless; no row, so the trial shows the gap.
      ++report.lost_ticks;
      try {
        backend.write(duty_k);
      } catch (const DeviceError& e) {
        abortWith(AbortKind::kDevice, std::string("device error: ") + e.what());
        break;
      }
      continue;
    } catch (const DeviceError& e) {
      abortWith(AbortKind::kDevice, std::string("device error: ") + e.what());
      break;
    }
    const double after_read = base::monotonicS();
    const bool slow_read = lateness_aborts && after_read - before_read > options.stall_timeout_s;
    double behind_s = after_read - deadline;  // software: behind the sleep's deadline
    if (hardware_clock) {
      // Behind the board's clock, relative to the best delivery so far.
      const double raw = (after_read - t0) - s.time_s;
      behind_s = 0.0;
      if (std::isfinite(raw)) {
        min_raw_s = std::min(min_raw_s, raw);
        lateness_s.push_back(raw);
        behind_s = raw - min_raw_s;
      }
    }
    if (slow_read || (paced && lateness_aborts && behind_s > options.stall_timeout_s)) {
      abortWith(AbortKind::kStall,
                "data stream stalled: tick " + std::to_string(k) +
                    (hardware_clock
                         ? " arrived " + base::shortestDecimal(behind_s) +
                               " s later than the board's clock allows"
                         : " read " + base::shortestDecimal(behind_s) + " s after its deadline"));
      break;
    }
    if (!std::isfinite(s.time_s) || !std::isfinite(s.supply_v) || !std::isfinite(s.current_a) ||
        (previous && !(s.time_s > previous->time_s))) {
      abortWith(AbortKind::kDevice, "device error: tick " + std::to_string(k) +
                                        " returned an invalid sample (time_s " +
                                        base::shortestDecimal(s.time_s) + ")");
      break;
    }

    // Safety limits, on what was just read, before the next duty goes out.
    double speed_rad_s = 0.0;
    if (previous) {
      speed_rad_s = static_cast<double>(s.encoder_counts - previous->encoder_counts) *
                    rad_per_count / (s.time_s - previous->time_s);
    }
    if (std::abs(s.current_a) > options.limits.max_current_a) {
      abortWith(AbortKind::kLimit, "current limit: |" + base::shortestDecimal(s.current_a) +
                                       "| A > " +
                                       base::shortestDecimal(options.limits.max_current_a) +
                                       " A at t=" + base::shortestDecimal(s.time_s) + " s");
      limit_row = s;
      break;
    }
    if (std::abs(speed_rad_s) > options.limits.max_speed_rad_s) {
      abortWith(AbortKind::kLimit, "speed limit: |" + base::shortestDecimal(speed_rad_s) +
                                       "| rad/s > " +
                                       base::shortestDecimal(options.limits.max_speed_rad_s) +
                                       " rad/s at t=" + base::shortestDecimal(s.time_s) + " s");
      limit_row = s;
      break;
    }

    s.duty = duty_k;
    try {
      backend.write(s.duty);
    } catch (const DeviceError& e) {
      abortWith(AbortKind::kDevice, std::string("device error: ") + e.what());
      break;
    }
    try {
      writer.append(s);
      if ((k + 1) % flush_every == 0) writer.flush();
    } catch (const std::exception& e) {
      abortWith(AbortKind::kFile, std::string("trial file error: ") + e.what());
      break;
    }
    previous = s;
    report.rows = writer.rows();
    if (options.on_progress && (k % progress_every == 0 || k + 1 == ticks)) {
      options.on_progress({k + 1, ticks, s.time_s, static_cast<double>(ticks - 1) * period_s,
                           s.current_a, speed_rad_s});
    }
  }

  // Duty 0 first, whatever happened.
  try {
    backend.stop();
  } catch (const DeviceError& e) {
    if (abort_kind == AbortKind::kNone) {
      abortWith(AbortKind::kDevice, std::string("device error while stopping: ") + e.what());
    } else {
      reason += "; stopping also failed: " + std::string(e.what());
    }
  }

  if (limit_row && abort_kind == AbortKind::kLimit) {
    limit_row->duty = 0.0;  // what the motor got: stop() zeroed it
    try {
      writer.append(*limit_row);
    } catch (const std::exception&) {
      // The row that tripped the limit is a courtesy; the reason already names its value.
    }
  }
  report.rows = writer.rows();

  if (hardware_clock) {
    for (double& late : lateness_s) {
      late -= min_raw_s;
      if (late > 0.5e-3) ++report.timing.late_ticks;
      if (late >= period_s) ++report.timing.missed_ticks;
    }
  }
  if (paced) {
    report.timing.ticks = lateness_s.size();
    if (!lateness_s.empty()) {
      report.timing.max_s = *std::max_element(lateness_s.begin(), lateness_s.end());
      report.timing.p99_s = percentile(lateness_s, 0.99);
      report.timing.p50_s = percentile(lateness_s, 0.50);
    }
  }

  report.abort_kind = abort_kind;
  report.abort_reason = reason;
  if (abort_kind == AbortKind::kNone) {
    try {
      writer.finish();
      return report;
    } catch (const std::exception& e) {
      report.abort_kind = AbortKind::kFile;
      report.abort_reason = std::string("trial file error at finish: ") + e.what();
    }
  }
  writer.finishAborted(report.abort_reason);  // throws only if even this cannot be written
  return report;
}

}  // namespace rapid::daq
