#pragma once
// What `rapid run` and `rapid replay` share: the SIGINT/SIGTERM flag, terminal progress, the
// session call with its failures translated into the CLI's kinds, and the tail of the pipeline
// (summary, identification). Owned with cmd_run.cpp.

#include <atomic>
#include <chrono>
#include <filesystem>
#include <span>
#include <string>

#include "app/bench_store.h"
#include "app/cli_json.h"
#include "daq/backend_usb.h"
#include "daq/bench_model.h"
#include "daq/session.h"
#include "ident/rig.h"
#include "robots/motor_file.h"

namespace rapid::app {

/// The simulated bench from the motor file and the rig: J_S = J_E + J_disc(bolts, nuts)
/// (eq. 2.9), c_S = c_M + α + β·J_disc (eq. 2.11); stiction defaults to 1.3·c_M on the motor side.
/// The sim backend's plant, and the plant of the USB bench's simulator (tests/hil/).
daq::BenchPlantParameters simulatedBenchPlant(const robots::MotorParameters& m,
                                              const ident::RigCalibration& rig, int bolts, int nuts,
                                              double supply_v);

/// Installs SIGINT/SIGTERM handlers that only store the signal number in an atomic (the session
/// polls it); restores the previous handlers on destruction.
class StopSignalGuard {
 public:
  StopSignalGuard();
  ~StopSignalGuard();
  StopSignalGuard(const StopSignalGuard&) = delete;
  StopSignalGuard& operator=(const StopSignalGuard&) = delete;
  [[nodiscard]] const std::atomic<int>* flag() const;
};

/// Real-time scheduling for a paced run: SCHED_FIFO at `priority` and memory locked, so the 100 Hz
/// wake-ups preempt ordinary work (needs root or CAP_SYS_NICE). Returns an empty string on
/// success, else why not (the run then continues at normal priority).
std::string enableRealtimePriority(int priority);

/// Progress on stderr: a live line when stderr is a terminal (at most 5 updates per second),
/// otherwise one line every 10 s of wall time.
class ProgressLine {
 public:
  explicit ProgressLine(std::string label);
  void update(const daq::SessionProgress& p);
  /// Ends a live line left open (a run stopped before its last tick), so what follows starts on
  /// a line of its own.
  void end();

 private:
  std::string label_;
  bool tty_;
  bool open_ = false;
  std::chrono::steady_clock::duration interval_;
  std::chrono::steady_clock::time_point last_;
};

/// @throws InvalidInput before anything moves if `out` cannot be a new trial file here: it is a
/// directory, its directory does not exist or is not writable, or it exists and `force` is not
/// set (a trial is never overwritten by accident).
void requireWritableTrialOutput(const std::filesystem::path& out, bool force);

/// daq::runSession with its failures before the motor moves as CLI errors: a refused sequence
/// is a UsageError, a device that cannot start a DeviceFault, an output that cannot be written
/// (or an aborted run that could not be saved) InvalidInput. Progress goes to `progress`, which
/// is ended either way.
daq::SessionReport runTrialSession(daq::Backend& backend, const daq::DutySequence& duties,
                                   daq::TrialMetadata metadata, const std::filesystem::path& out,
                                   daq::SessionOptions options, ProgressLine& progress);

/// How a run or replay ends.
struct RunFinish {
  bool identify = true;
  const ident::RigCalibration* rig = nullptr;  ///< with one, also J_E and c_M
  /// Where the trial and its identification are kept (nullptr: --no-store), and the record of
  /// the calibration `rig` came from.
  BenchStore* store = nullptr;
  RigUse rig_use;
  /// Print `document` (see docs/cli-json.md) instead of the text summary.
  bool json = false;
  Json document;  ///< jsonDocument("run") plus the command's own keys
};

/// Prints the run summary (stdout), identifies a completed trial and stores it with its
/// identification (an aborted run or a refused fit without one; "stored" in the JSON).
/// @throws RunAborted / DeviceFault for an aborted run (after its JSON, with --json), Refused or
///         InvalidInput when the saved trial cannot be identified (the message says where it is).
void finishRun(const daq::SessionReport& report, RunFinish finish);

/// The USB bench's link over the run (frames, losses, the queue's margin), on stdout after a
/// completed run, on stderr after an abort.
void printUsbLink(const char* command, const daq::UsbLinkStats& link, bool aborted);

/// The same link as the `usb_link` object of `rapid run --json` (docs/cli-json.md).
Json usbLinkJson(const daq::UsbLinkStats& link);

}  // namespace rapid::app
