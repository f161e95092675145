#include "app/cmd_run_common.h"

#include "app/identify_report.h"
#include "daq/trial_file.h"

#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>

#include "app/cli.h"
#include "daq/backend.h"
#include "daq/trial_file.h"

namespace rapid::app {

namespace {

// Lock-free atomics are async-signal-safe; the handler does nothing else.
std::atomic<int> g_stop_signal{0};
static_assert(std::atomic<int>::is_always_lock_free);

extern "C" void onStopSignal(int sig) {
  g_stop_signal.store(sig);
}

struct sigaction g_old_int {};
struct sigaction g_old_term {};

}  // namespace

daq::BenchPlantParameters simulatedBenchPlant(const robots::MotorParameters& m,
                                              const ident::RigCalibration& rig, int bolts, int nuts,
                                              double supply_v) {
  daq::BenchPlantParameters p;
  p.r_ohm = m.r_ohm.value;
  p.k_nm_per_a = m.k_nm_per_a.value;
  if (m.inductance_h) p.inductance_h = *m.inductance_h;
  const double disc_friction_nm = rig.discFrictionNm(bolts, nuts);
  p.js_kgm2 = m.je_kgm2.value + rig.discInertiaKgm2(bolts, nuts);
  p.b_nm_s = m.b_nm_s.value;
  p.cs_nm = m.cm_nm.value + disc_friction_nm;
  p.stiction_nm = m.stiction_nm.value_or(1.3 * m.cm_nm.value) + disc_friction_nm;
  if (p.stiction_nm < p.cs_nm) p.stiction_nm = p.cs_nm;
  p.supply_nominal_v = supply_v;
  return p;
}

StopSignalGuard::StopSignalGuard() {
  g_stop_signal.store(0);
  struct sigaction sa {};
  sa.sa_handler = &onStopSignal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = 0;  // no SA_RESTART: the pacing sleep wakes up and polls the flag
  sigaction(SIGINT, &sa, &g_old_int);
  sigaction(SIGTERM, &sa, &g_old_term);
}

StopSignalGuard::~StopSignalGuard() {
  sigaction(SIGINT, &g_old_int, nullptr);
  sigaction(SIGTERM, &g_old_term, nullptr);
}

const std::atomic<int>* StopSignalGuard::flag() const {
  return &g_stop_signal;
}

std::string enableRealtimePriority(int priority) {
  sched_param sp{};
  sp.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
    return std::string("SCHED_FIFO ") + std::to_string(priority) + ": " + std::strerror(errno);
  }
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    return std::string("mlockall: ") + std::strerror(errno) + " (SCHED_FIFO is on)";
  }
  return {};
}

std::function<void(const daq::SessionProgress&)> makeProgressPrinter(const char* command) {
  const bool tty = ::isatty(STDERR_FILENO) == 1;
  using Clock = std::chrono::steady_clock;
  const auto interval = tty ? std::chrono::milliseconds(200) : std::chrono::milliseconds(10'000);
  return [tty, interval, last = Clock::now(), command](const daq::SessionProgress& p) mutable {
    const auto now = Clock::now();
    const bool done = p.tick == p.total_ticks;
    if (now - last < interval && !done) return;
    last = now;
    std::fprintf(stderr, "%s%s: %6.1f / %.1f s  current %+7.3f A  speed %+8.2f rad/s%s",
                 tty ? "\r" : "", command, p.time_s, p.duration_s, p.current_a, p.speed_rad_s,
                 tty ? (done ? "\n" : "") : "\n");
    std::fflush(stderr);
  };
}

int finishRun(const char* command, const daq::SessionReport& report, bool identify,
              const ident::RigCalibration* rig) {
  const auto& t = report.timing;
  if (report.aborted()) {
    std::fprintf(stderr,
                 "\n%s: run ABORTED (%s): %s\n%s: motor stopped; %zu rows saved to %s, "
                 "marked aborted\n",
                 command, std::string(daq::toString(report.abort_kind)).c_str(),
                 report.abort_reason.c_str(), command, report.rows, report.out.c_str());
    return report.abort_kind == daq::AbortKind::kDevice ? kExitDevice : kExitAborted;
  }
  std::printf("wrote %s: %zu rows\n", report.out.c_str(), report.rows);
  if (report.lost_ticks > 0) {
    std::printf(
        "%zu readings lost on the way: the trial has gaps there (the motor got every duty)\n",
        report.lost_ticks);
  }
  if (t.paced) {
    std::printf(
        "timing%s: %zu ticks, lateness p50 %.3f ms, p99 %.3f ms, max %.3f ms; %zu late "
        "(> 0.5 ms), %zu missed\n",
        t.hardware_clock ? " (against the board's sample clock, above its minimum latency)" : "",
        t.ticks, 1e3 * t.p50_s, 1e3 * t.p99_s, 1e3 * t.max_s, t.late_ticks, t.missed_ticks);
  }
  if (identify) {
    // The same identification `rapid identify` runs, on the trial just written.
    try {
      const daq::Trial trial = daq::readTrialFile(report.out);
      const IdentifyResult result =
          identifyTrial(trial, fitOptionsForTrial(trial, ident::FitOptions{}, false), rig);
      std::fputs(identifyReportText(result, report.out.string()).c_str(), stdout);
    } catch (const ident::IdentificationRefused& e) {
      std::fprintf(stderr, "%s: trial saved to %s, but identification refused: %s\n", command,
                   report.out.c_str(), e.what());
      return kExitRefused;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s: trial saved to %s, but it could not be identified: %s\n", command,
                   report.out.c_str(), e.what());
      return kExitInvalidInput;
    }
  }
  return kExitOk;
}

void printUsbLink(const char* command, const daq::UsbLinkStats& link, bool aborted) {
  std::FILE* out = aborted ? stderr : stdout;
  std::fprintf(out,
               "%s: link: %zu frames, %zu lost (the trial's gaps), %zu host packets refused by "
               "the device; device tick latency up to %d us",
               command, link.frames, link.lost_ticks, link.device_rx_errors,
               link.max_tick_latency_us);
  if (link.min_level >= 0) {
    std::fprintf(out, "; duty queue at least %d ticks ahead", link.min_level);
  }
  if (link.encoder_errors > 0) {
    std::fprintf(out, "; %zu skipped encoder states (2 counts lost each)", link.encoder_errors);
  }
  std::fprintf(out, "\n");
}

int reportSessionException(const char* command, const std::exception& e) {
  if (dynamic_cast<const daq::SessionRefused*>(&e) != nullptr) {
    std::fprintf(stderr, "%s: refused before the motor moved: %s\n", command, e.what());
    return kExitUsage;
  }
  if (dynamic_cast<const daq::DeviceError*>(&e) != nullptr) {
    std::fprintf(stderr, "%s: device error (the motor did not move): %s\n", command, e.what());
    return kExitDevice;
  }
  if (dynamic_cast<const daq::TrialFormatError*>(&e) != nullptr) {
    std::fprintf(stderr, "%s: %s\n", command, e.what());
    return kExitInvalidInput;
  }
  // I/O (an unwritable output path) or a failure while saving an aborted run; runSession has
  // stopped the backend before it lets anything escape from the loop.
  std::fprintf(stderr, "%s: %s\n", command, e.what());
  return kExitDevice;
}

}  // namespace rapid::app
