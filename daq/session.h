#pragma once
// The acquisition session: the 100 Hz loop over a duty sequence on any Backend, streaming the
// trial file as it goes, with the safety limits (written here once) and the abort path.
//
// The duties come from a DutySequence (daq/sweep.h), one per tick as the loop reaches it: a sweep
// is generated tick by tick and the rows go to the file as they come, so a run's memory does not
// grow with its length (the paced runs' tick-timing record, 8 bytes a tick, aside). Each duty is
// rounded to the device's duty resolution, if it has one (DeviceCapabilities::duty_steps); only a
// device fed ahead of time (DeviceCapabilities::feeds_ahead, the USB bench's queue) gets the
// whole rounded sequence first (Backend::planDuties). Per tick k:  wait for deadline k
// (software-paced runs only; absolute-time clock_nanosleep, so lateness never accumulates) → check
// the stop flag → s = read() → check limits on s → write(duty_k) → append row (s, duty_k) → flush
// every flush_interval_s. A reading lost on the way (Backend's SampleLost) is counted, its duty
// still written, and no row appended: the trial shows the gap.
//
// Two kinds of paced run, told apart by DeviceCapabilities::hardware_paced after start():
//  * software-paced (hardware without a sample clock of its own, or --realtime): the loop sleeps
//    to deadline_k = t0 + k·period; lateness_k = wake-up time − deadline_k.
//  * hardware-paced (a comedi command): the loop does not sleep, read() blocks until the board's
//    clock delivers scan k, stamped s.time_s on the board's clock. raw_k = (wall time when read()
//    returns − t0) − s.time_s, and lateness_k = raw_k − min over the run of raw (the minimum is
//    the board's fixed delivery latency, which the host cannot see; what is left is how much later
//    than its best the host got scan k, and so how late duty_k went out).
// Either way a tick more than 0.5 ms late is "late", one a whole period or more late is "missed",
// and a read that takes longer than stall_timeout_s or is later than that is a stalled stream
// (for the hardware clock: later than the minimum so far). A device that guards its own
// lateness and stalls (DeviceCapabilities::device_guards_lateness) is not judged so.
// On a limit, a device error, a stalled data stream or a stop request (SIGINT/SIGTERM, polled
// through an atomic the app's handler sets) the backend is stopped FIRST (duty 0), then the file
// is closed as a valid trial marked `aborted: <reason>` (daq/trial_file.h, TrialStreamWriter).

#include <atomic>
#include <cstddef>
#include <filesystem>
#include <functional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

#include "daq/backend.h"
#include "daq/sweep.h"
#include "daq/trial.h"

namespace rapid::daq {

struct SafetyLimits {
  double max_current_a = 3.0;      ///< |current|; the ACS712-05B reads ±5 A
  double max_speed_rad_s = 100.0;  ///< |ω| of the disc shaft from the encoder
  double max_abs_duty = 1.0;       ///< |duty| the sequence may ask for (checked before start)
  /// @throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

struct SessionProgress {
  std::size_t tick = 0;
  std::size_t total_ticks = 0;
  double time_s = 0.0;
  double duration_s = 0.0;
  double current_a = 0.0;
  double speed_rad_s = 0.0;
};

struct SessionOptions {
  double sample_rate_hz = 100.0;
  /// Pace virtual-time backends (sim, replay) at the sample rate too. Hardware backends
  /// (DeviceCapabilities::needs_wall_clock) are always paced.
  bool realtime = false;
  SafetyLimits limits;
  /// A read that returns this much later than its deadline (or takes this long) is a stalled
  /// data stream.
  double stall_timeout_s = 0.5;
  double flush_interval_s = 1.0;  ///< in trial time; the file loses at most this on a crash
  /// Polled every tick (and while waiting); non-zero = stop, the value names the signal.
  const std::atomic<int>* stop_request = nullptr;
  /// Called every progress_interval_s of trial time, from the loop (keep it cheap).
  std::function<void(const SessionProgress&)> on_progress;
  double progress_interval_s = 0.25;
  /// @throws std::invalid_argument naming the field, its value and the constraint.
  void validate() const;
};

enum class AbortKind { kNone, kLimit, kDevice, kStall, kSignal, kFile };

struct TickTiming {
  bool paced = false;
  /// Lateness against the board's sample clock (relative to its minimum), not a sleep's deadline.
  bool hardware_clock = false;
  std::size_t ticks = 0;
  std::size_t late_ticks = 0;                    ///< more than 0.5 ms late
  std::size_t missed_ticks = 0;                  ///< a whole period or more late
  double p50_s = 0.0, p99_s = 0.0, max_s = 0.0;  ///< lateness (paced runs), see the top
};

struct SessionReport {
  std::filesystem::path out;
  std::size_t rows = 0;
  std::size_t lost_ticks = 0;  ///< readings lost on the way (gaps in the trial)
  AbortKind abort_kind = AbortKind::kNone;
  std::string abort_reason;  ///< as recorded in the file's `aborted:` line
  TickTiming timing;
  [[nodiscard]] bool aborted() const { return abort_kind != AbortKind::kNone; }
};

/// Thrown when the run is refused before the motor moves (bad options, a duty beyond the limit,
/// a sequence longer than a replay). No file is written.
class SessionRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Runs `duties` on `backend`, streaming the trial to `out` (via `<out>.partial`).
/// `metadata` is the caller's (trial_kind, motor, serial, loads...); the session adds the
/// backend's description, sample_rate_hz and encoder_cpr.
/// @throws SessionRefused, DeviceError (from configure/start) or std::runtime_error (output not
/// writable) before the motor moves, with no file written; std::runtime_error also if even the
/// aborted file cannot be written (the motor is stopped first).
/// Aborts during the run are not exceptions: they are in the report and in the file.
SessionReport runSession(Backend& backend, const DutySequence& duties, TrialMetadata metadata,
                         const std::filesystem::path& out, const SessionOptions& options);

std::string_view toString(AbortKind kind);

}  // namespace rapid::daq
