#pragma once
// The one acquisition-device interface. comedi hardware, a replayed recording and the simulated
// bench are ordinary implementations; the session (daq/session.h) never asks which one it runs.
//
// Life cycle:  configure() → [planDuties(all)] → start() → { read(); write(duty); } per tick →
// stop(). Row k of a trial is read() at tick k followed by write(duty_k) (zero-order hold,
// daq/sample.h). A device that keeps its own clock and applies duties itself at its ticks (the
// USB bench, daq/backend_usb.h) is fed ahead of time from planDuties(); others ignore it.

#include <cstddef>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>

#include "daq/sample.h"
#include "daq/trial.h"

namespace rapid::daq {

/// A hardware or device-level failure (open failed, wrong subdevice, read error, duty mismatch
/// in a replay). The message names the device and what failed.
class DeviceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// read() for a tick whose reading was lost on the way (a frame with a bad CRC) while the
/// device carried on: the tick happened and the device applies its duty regardless. The caller
/// records no row for it (the trial shows a gap, daq/trial_file.h) and still writes the tick's
/// duty. The message names the device and the tick.
class SampleLost : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct DeviceCapabilities {
  std::string backend;      ///< "sim", "replay", "comedi"
  std::string device;       ///< what was opened: /dev/comedi0, a motor file, a trial file
  std::string description;  ///< driver and board, model, or recording
  /// Real hardware: ticks happen in wall-clock time, so the session must pace the loop.
  /// Virtual-time backends (sim, replay) may run as fast as possible.
  bool needs_wall_clock = false;
  /// The device's own sample clock paces the reads (a comedi command): read() blocks until the
  /// next sample and stamps it on that clock, so the session does not sleep. Decided by
  /// configure(): ask again after it.
  bool hardware_paced = false;
  /// The device applies each duty on its own clock from a queue it holds and stops the motor
  /// itself when the host falls behind (the USB bench: duties run out, a duty too late), and
  /// read() throws DeviceError when the stream stalls (its own timeout). How late the host
  /// reads is then reported, not a reason to abort: the device's stop is the guard, and its
  /// clock need not be the host's (a simulated device runs at its own pace).
  bool device_guards_lateness = false;
  double max_sample_rate_hz = 0.0;  ///< 0 = no limit
  int encoder_cpr = 2500;           ///< counts per revolution before x4 quadrature
  /// The device applies duty as round(duty·steps)/steps (its PWM resolution); 0 = continuous.
  /// The session rounds the sequence to it before the run, so the trial records the duty the
  /// motor got. Decided by configure(): ask again after it.
  int duty_steps = 0;
  /// The device is fed the duty sequence ahead of time (planDuties: the USB bench's queue), so
  /// the session hands it the whole sequence; every other backend gets one duty per tick and
  /// the sequence is never held whole.
  bool feeds_ahead = false;
  /// Replay: the recording's rate and length. The session refuses a different rate or a longer
  /// duty sequence before the first tick.
  std::optional<double> fixed_sample_rate_hz;
  std::optional<std::size_t> max_ticks;
};

struct AcquisitionConfig {
  double sample_rate_hz = 100.0;
};

class Backend {
 public:
  virtual ~Backend() = default;
  Backend() = default;
  Backend(const Backend&) = delete;
  Backend& operator=(const Backend&) = delete;

  [[nodiscard]] virtual DeviceCapabilities capabilities() const = 0;
  /// Checks and configures the device. @throws DeviceError; the motor has not moved.
  virtual void configure(const AcquisitionConfig& config) = 0;
  /// The whole duty sequence, when it is known before the run (a sweep) and the device is fed
  /// ahead (DeviceCapabilities::feeds_ahead; the session never holds it whole otherwise): called
  /// after configure() and before start(). write() is then called once per tick with exactly these
  /// values, in order. A closed-loop caller, whose duties depend on what it reads, does not call
  /// it: write() alone carries the duties then. The backend keeps its own copy.
  /// @throws DeviceError (e.g. a sequence the device cannot take).
  virtual void planDuties(std::span<const double> duties) { (void)duties; }
  /// Motor off, current offset zeroed, counters armed; the next read() is time 0.
  /// @throws DeviceError.
  virtual void start() = 0;
  /// Samples the sensors now (time_s on the device's clock since start; duty left 0).
  /// @throws DeviceError; SampleLost for a tick whose reading did not arrive.
  [[nodiscard]] virtual Sample read() = 0;
  /// Applies `duty` in [-1, 1] until the next read(). @throws DeviceError.
  virtual void write(double duty) = 0;
  /// Duty 0 and release. Idempotent, valid in any state (also after a failed start).
  /// @throws DeviceError if the device could not be told to stop.
  virtual void stop() = 0;
  /// Adds what the trial should record about the device (e.g. `device`, `board`).
  virtual void describe(TrialMetadata& metadata) const { (void)metadata; }
};

}  // namespace rapid::daq
