// The comedi entry points of a build without libcomedi (-DRAPID_WITH_COMEDI=OFF): they refuse,
// naming the build option, instead of being missing.

#include "daq/comedi.h"

namespace rapid::daq {

namespace {

[[noreturn]] void refuse() {
  throw DeviceError(
      "this rapid was built without libcomedi (-DRAPID_WITH_COMEDI=OFF): no comedi backend; "
      "use --backend sim or replay a recorded trial");
}

}  // namespace

bool comediBuilt() {
  return false;
}

std::unique_ptr<Backend> makeComediBackend(std::string /*device*/, ChannelMap /*map*/) {
  refuse();
}

std::vector<ComediDeviceInfo> findComediDevices(const std::optional<ChannelMap>& /*map*/,
                                                const std::filesystem::path& /*dev_dir*/,
                                                double /*sample_rate_hz*/) {
  refuse();
}

}  // namespace rapid::daq
