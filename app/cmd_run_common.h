#pragma once
// What `rapid run` and `rapid replay` share: the SIGINT/SIGTERM flag, terminal progress, and the
// tail of the pipeline (summary, identification, exit code). Owned with cmd_run.cpp.

#include <atomic>
#include <filesystem>
#include <functional>
#include <string>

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
std::function<void(const daq::SessionProgress&)> makeProgressPrinter(const char* command);

/// Prints the run summary (stdout) or the abort (stderr), then identifies a completed trial
/// unless `identify` is false (with `rig`, also J_E and c_M). Returns the exit code.
int finishRun(const char* command, const daq::SessionReport& report, bool identify,
              const ident::RigCalibration* rig = nullptr);

/// The USB bench's link over the run (frames, losses, the queue's margin), on stdout after a
/// completed run, on stderr after an abort.
void printUsbLink(const char* command, const daq::UsbLinkStats& link, bool aborted);

/// The exit code for an exception escaping runSession (refused, device, I/O); prints it.
int reportSessionException(const char* command, const std::exception& e);

}  // namespace rapid::app
