#pragma once
// The USB bench simulator in a thread of the test: the firmware ELF the build made
// (RAPID_FIRMWARE_ELF), the bench plant of a fixture motor with 4 bolts on the disc, its pty
// behind DIR/ttyACM0 for whatever the test runs against it (the backend, or `rapid run`), DIR a
// TempDir (tests/temp_dir.h) of the test.

#include <atomic>
#include <exception>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/hil/hil_bench.h"
#include "tests/hil/hil_plant.h"

namespace rapid::hil::testing {

inline std::filesystem::path sourcePath(const std::string& relative) {
  return std::filesystem::path(RAPID_SOURCE_DIR) / relative;
}

/// The tests' stall timeout (the bench file's frame_timeout_s, 0.25 s shipped). In lockstep a
/// frame waits for the host's previous answer, and on a loaded machine the pty's round trip
/// alone has taken 0.19 s. (It was 5 s for a while: UsbCli.ResetStopsTheRunWithADeviceFault
/// sometimes saw a stall. That was not slowness: a reset that cut a frame short made the host
/// read BOOT as the fragment's tail and drop it, until firmware 1.0.1 sent a delimiter first;
/// the reset-mid-frame tests pin it.)
constexpr double kTestFrameTimeoutS = 2.0;

/// The shipped bench file with the tests' stall timeout, written as DIR/bench.json.
inline std::filesystem::path testBenchFile(const std::filesystem::path& dir) {
  std::ifstream in(sourcePath("electrical/usb-bench/arduino-mega2560.json"));
  std::stringstream text;
  text << in.rdbuf();
  std::string json = text.str();
  const std::string anchor = "\"schema_version\": 1,";
  json.insert(json.find(anchor) + anchor.size(),
              " \"frame_timeout_s\": " + std::to_string(kTestFrameTimeoutS) + ",");
  const auto path = dir / "bench.json";
  std::ofstream(path) << json;
  return path;
}

/// The plant `rapid run --motor maxon-amax22-64 --bolts 4` simulates.
inline daq::BenchPlantParameters fixturePlant() {
  return plantFromFiles(sourcePath("fixtures/motors/maxon-amax22-64.json"),
                        sourcePath("fixtures/rig/rapid-rig.json"), 4, 0, 0.0);
}

inline HilOptions hilOptions(const std::filesystem::path& dir, std::vector<Fault> faults = {}) {
  HilOptions o;
  o.elf = RAPID_FIRMWARE_ELF;
  o.link = dir / "ttyACM0";
  o.plant = fixturePlant();
  // The device waits for the host after each tick and otherwise runs as fast as it can: no
  // outcome depends on the machine's speed or load (the faults' times are simulated, from the
  // run's tick 0).
  o.lockstep = true;
  o.speed = 0.0;
  o.faults = std::move(faults);
  return o;
}

class HilThread {
 public:
  explicit HilThread(HilOptions options) : bench_(std::move(options)) {
    thread_ = std::thread([this] {
      try {
        bench_.run(quit_);
      } catch (...) {
        error_ = std::current_exception();
      }
    });
  }
  ~HilThread() {
    quit_ = true;
    if (thread_.joinable()) thread_.join();
  }
  HilThread(const HilThread&) = delete;
  HilThread& operator=(const HilThread&) = delete;

  /// Stops the simulation and returns what it measured; rethrows a simulator failure.
  HilReport finish() {
    quit_ = true;
    if (thread_.joinable()) thread_.join();
    if (error_) std::rethrow_exception(error_);
    return bench_.report();
  }

 private:
  HilBench bench_;
  std::atomic<bool> quit_{false};
  std::thread thread_;
  std::exception_ptr error_;
};

}  // namespace rapid::hil::testing
