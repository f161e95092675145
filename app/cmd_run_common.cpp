#include "app/cmd_run_common.h"

#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <optional>
#include <string>
#include <system_error>

#include "app/cli.h"
#include "app/identify_report.h"
#include "base/file.h"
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

ProgressLine::ProgressLine(std::string label)
    : label_(std::move(label)),
      tty_(::isatty(STDERR_FILENO) == 1),
      interval_(tty_ ? std::chrono::milliseconds(200) : std::chrono::milliseconds(10'000)),
      last_(std::chrono::steady_clock::now()) {}

void ProgressLine::update(const daq::SessionProgress& p) {
  const auto now = std::chrono::steady_clock::now();
  const bool done = p.tick == p.total_ticks;
  if (now - last_ < interval_ && !done) return;
  last_ = now;
  std::fprintf(stderr, "%s%s: %6.1f / %.1f s  current %+7.3f A  speed %+8.2f rad/s%s",
               tty_ ? "\r" : "", label_.c_str(), p.time_s, p.duration_s, p.current_a, p.speed_rad_s,
               tty_ ? (done ? "\n" : "") : "\n");
  open_ = tty_ && !done;
  std::fflush(stderr);
}

void ProgressLine::end() {
  if (open_) std::fputc('\n', stderr);
  open_ = false;
}

void requireWritableTrialOutput(const std::filesystem::path& out, bool force) {
  std::error_code ec;
  if (std::filesystem::is_directory(out, ec)) {
    throw InvalidInput("--out " + out.string() + ": is a directory; expected a trial file name");
  }
  if (!force && std::filesystem::exists(out, ec)) {
    throw InvalidInput("--out " + out.string() +
                       ": exists; not overwriting a trial (pass --force, or another --out)");
  }
  const std::filesystem::path dir = out.has_parent_path() ? out.parent_path() : ".";
  if (!std::filesystem::is_directory(dir, ec)) {
    throw InvalidInput("--out " + out.string() + ": directory " + dir.string() + " does not exist");
  }
  if (::access(dir.c_str(), W_OK) != 0) {
    throw InvalidInput("--out " + out.string() + ": directory " + dir.string() +
                       " is not writable: " + std::strerror(errno));
  }
}

daq::SessionReport runTrialSession(daq::Backend& backend, const daq::DutySequence& duties,
                                   daq::TrialMetadata metadata, const std::filesystem::path& out,
                                   daq::SessionOptions options, ProgressLine& progress) {
  options.on_progress = [&progress](const daq::SessionProgress& p) { progress.update(p); };
  try {
    daq::SessionReport report = daq::runSession(backend, duties, std::move(metadata), out, options);
    progress.end();
    return report;
  } catch (const daq::SessionRefused& e) {
    progress.end();
    throw UsageError(std::string("refused before the motor moved: ") + e.what());
  } catch (const daq::DeviceError& e) {
    progress.end();
    throw DeviceFault(std::string("device error (the motor did not move): ") + e.what());
  } catch (const daq::TrialFormatError&) {
    progress.end();
    throw;
  } catch (const std::invalid_argument& e) {
    // The trial writer refused the header before the motor moved: a value from an input file
    // (a motor model on two lines) it cannot write.
    progress.end();
    throw InvalidInput(std::string("trial header: ") + e.what());
  } catch (const std::runtime_error& e) {
    // The output could not be created, or an aborted run could not be saved; runSession has
    // stopped the backend before it lets anything escape from the loop. Say where the rows are.
    progress.end();
    std::filesystem::path partial = out;
    partial += ".partial";
    std::error_code ec;
    const std::string where =
        std::filesystem::exists(partial, ec) && std::filesystem::file_size(partial, ec) > 0
            ? "; the motor is stopped and the rows recorded so far are in " + partial.string() +
                  " (rapid replay --recover " + partial.string() + " --out FILE)"
            : "";
    throw InvalidInput(std::string("trial file: ") + e.what() + where);
  }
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

Json usbLinkJson(const daq::UsbLinkStats& link) {
  return {{"frames", link.frames},
          {"bad_frames", link.bad_frames},
          {"lost_ticks", link.lost_ticks},
          {"device_rx_errors", link.device_rx_errors},
          {"encoder_errors", link.encoder_errors},
          {"min_queue_ticks", link.min_level >= 0 ? Json(link.min_level) : Json(nullptr)},
          {"max_tick_latency_us", link.max_tick_latency_us}};
}

namespace {

/// The run summary keys of docs/cli-json.md, identification null until there is one.
void putRunSummary(Json& doc, const daq::SessionReport& report) {
  const auto& t = report.timing;
  doc["trial_file"] = report.out.string();
  doc["rows"] = report.rows;
  doc["lost_ticks"] = report.lost_ticks;
  if (report.aborted()) {
    doc["aborted"] = {{"kind", std::string(daq::toString(report.abort_kind))},
                      {"reason", report.abort_reason}};
  } else {
    doc["aborted"] = nullptr;
  }
  if (t.paced) {
    doc["timing"] = {{"hardware_clock", t.hardware_clock}, {"ticks", t.ticks},
                     {"lateness_p50_s", t.p50_s},          {"lateness_p99_s", t.p99_s},
                     {"lateness_max_s", t.max_s},          {"late_ticks", t.late_ticks},
                     {"missed_ticks", t.missed_ticks}};
  } else {
    doc["timing"] = nullptr;
  }
  doc["identification"] = nullptr;
  doc["stored"] = nullptr;
}

void printRunSummary(const daq::SessionReport& report) {
  const auto& t = report.timing;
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
}

/// The failure an aborted run is: a device fault, or an abort (limit, signal, stall, file).
[[noreturn]] void throwAborted(const daq::SessionReport& report) {
  const std::string message = "run ABORTED (" + std::string(daq::toString(report.abort_kind)) +
                              "): " + report.abort_reason + "; motor stopped, " +
                              std::to_string(report.rows) + " rows saved to " +
                              report.out.string() + ", marked aborted";
  if (report.abort_kind == daq::AbortKind::kDevice) throw DeviceFault(message);
  throw RunAborted(message);
}

/// The trial just written, as bytes (what the store keeps) and parsed.
struct SavedTrial {
  std::string bytes;
  daq::Trial trial;
};

/// The same identification `rapid identify` runs, on the trial just written. A failure comes
/// back as the exception to throw once the output is printed (the JSON document needs it whole).
std::optional<IdentifyResult> identifySavedTrial(const std::filesystem::path& out,
                                                 const std::optional<SavedTrial>& saved_trial,
                                                 const ident::RigCalibration* rig,
                                                 std::exception_ptr& failure) {
  const std::string saved = "trial saved to " + out.string();
  try {
    std::optional<daq::Trial> reread;
    const daq::Trial& trial =
        saved_trial ? saved_trial->trial : reread.emplace(daq::readTrialFile(out));
    return identifyTrial(trial, fitOptionsForTrial(trial, ident::FitOptions{}, false), rig);
  } catch (const ident::IdentificationRefused& e) {
    failure = std::make_exception_ptr(Refused(saved + ", but identification refused: " + e.what()));
  } catch (const daq::TrialFormatError& e) {
    failure = std::make_exception_ptr(
        InvalidInput(saved + ", but it could not be read back: " + e.what()));
  } catch (const std::invalid_argument& e) {
    failure = std::make_exception_ptr(
        InvalidInput(saved + ", but it could not be identified: " + e.what()));
  }
  return std::nullopt;
}

/// Reads back the saved trial for the store; nullopt (and a warning) when it cannot be read,
/// which the identification then reports in its own words.
std::optional<SavedTrial> readSavedTrial(const std::filesystem::path& out) {
  try {
    SavedTrial s;
    s.bytes = base::readFile(out);
    s.trial = daq::parseTrial(s.bytes, out.string());
    return s;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rapid: warning: %s not stored: %s\n", out.c_str(), e.what());
    return std::nullopt;
  }
}

/// Stores the saved trial (and `result`); the stored line goes to `text_out` unless JSON.
void storeSaved(const RunFinish& finish, Json& doc, const std::filesystem::path& out,
                const std::optional<SavedTrial>& saved, const IdentifyResult* result,
                std::FILE* text_out) {
  if (finish.store == nullptr || !saved) return;
  const StoredTrial stored = storeTrial(*finish.store, out.filename().string(), saved->bytes,
                                        saved->trial, result, finish.rig_use);
  doc["stored"] = storedJson(*finish.store, stored);
  if (!finish.json) std::fputs(storedLine(*finish.store, stored).c_str(), text_out);
}

}  // namespace

void finishRun(const daq::SessionReport& report, RunFinish finish) {
  Json& doc = finish.document;
  putRunSummary(doc, report);
  std::optional<SavedTrial> saved;
  if (finish.store != nullptr || (finish.identify && !report.aborted())) {
    saved = readSavedTrial(report.out);
  }
  if (report.aborted()) {
    // Kept as aborted, with its reason (the trial file says it), before the failure is thrown.
    storeSaved(finish, doc, report.out, saved, nullptr, stderr);
    if (finish.json) printJson(doc);
    throwAborted(report);
  }
  if (!finish.json) printRunSummary(report);
  std::exception_ptr failure;
  std::optional<IdentifyResult> result;
  if (finish.identify) result = identifySavedTrial(report.out, saved, finish.rig, failure);
  if (!finish.json && result) {
    std::fputs(identifyReportText(*result, report.out.string()).c_str(), stdout);
  }
  storeSaved(finish, doc, report.out, saved, result ? &*result : nullptr, stdout);
  if (finish.json) {
    if (result) doc["identification"] = identifyReportJson(*result, report.out.string());
    printJson(doc);
  }
  if (failure) std::rethrow_exception(failure);
}

}  // namespace rapid::app
