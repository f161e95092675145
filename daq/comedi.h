#pragma once
// The comedi backend as the rest of rapid sees it, in every build. With -DRAPID_WITH_COMEDI=OFF
// (a machine without libcomedi) these two entry points still exist and refuse with one message,
// so the CLI and the other backends (sim, replay) build and run unchanged; with comedi they
// open the real board (daq/backend_comedi.h, daq/comedi_api.h).

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daq/backend.h"
#include "daq/channel_map.h"

namespace rapid::daq {

/// True when this rapid was built with the comedi backend.
[[nodiscard]] bool comediBuilt();

/// The comedi backend on `device` (not opened until configure()). @throws DeviceError when this
/// rapid was built without comedi.
[[nodiscard]] std::unique_ptr<Backend> makeComediBackend(std::string device, ChannelMap map);

struct ComediDeviceInfo {
  std::filesystem::path path;
  std::string driver, board;
  int subdevices = 0;
  std::string open_error;             ///< non-empty if it could not be opened
  std::vector<std::string> problems;  ///< channel-map misfit (when a map was given)
  /// When the map fits: "command (...)" or "software (...)", what a run at the sample rate with
  /// the map's "pacing" would use (the command is only tested, never started).
  std::string pacing;
  std::string pacing_error;  ///< the map's "pacing": "command" that the board refuses
};

/// Every /dev/comediN under `dev_dir`, opened for its names, checked against `map` (and, when it
/// fits, the pacing a run at `sample_rate_hz` would get), through the linked libcomedi.
/// @throws DeviceError when this rapid was built without comedi.
[[nodiscard]] std::vector<ComediDeviceInfo> findComediDevices(
    const std::optional<ChannelMap>& map, const std::filesystem::path& dev_dir = "/dev",
    double sample_rate_hz = 100.0);

}  // namespace rapid::daq
