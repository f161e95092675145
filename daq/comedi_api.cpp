#include "daq/comedi_api.h"

#include <unistd.h>

#include "daq/backend_comedi.h"

namespace rapid::daq {

const ComediApi& realComediApi() {
  // rapid_daq links libcomedi (pkg-config comedilib): the table holds the library's own
  // functions, so the backend calls real libcomedi exactly the way the tests call the fake.
  static const ComediApi api{
      .open = &comedi_open,
      .close = &comedi_close,
      .errno_ = &comedi_errno,
      .strerror = &comedi_strerror,
      .get_driver_name = &comedi_get_driver_name,
      .get_board_name = &comedi_get_board_name,
      .get_n_subdevices = &comedi_get_n_subdevices,
      .get_subdevice_type = &comedi_get_subdevice_type,
      .get_subdevice_flags = &comedi_get_subdevice_flags,
      .get_n_channels = &comedi_get_n_channels,
      .get_n_ranges = &comedi_get_n_ranges,
      .get_maxdata = &comedi_get_maxdata,
      .data_read = &comedi_data_read,
      .data_write = &comedi_data_write,
      .dio_config = &comedi_dio_config,
      .dio_write = &comedi_dio_write,
      .do_insn = &comedi_do_insn,
      .reset = &comedi_reset,
      .arm = &comedi_arm,
      .set_counter_mode = &comedi_set_counter_mode,
      .set_gate_source = &comedi_set_gate_source,
      .set_clock_source = &comedi_set_clock_source,
      .get_default_calibration_path = &comedi_get_default_calibration_path,
      .parse_calibration_file = &comedi_parse_calibration_file,
      .cleanup_calibration = &comedi_cleanup_calibration,
      .get_softcal_converter = &comedi_get_softcal_converter,
      .get_hardcal_converter = &comedi_get_hardcal_converter,
      .to_physical = &comedi_to_physical,
      .get_cmd_generic_timed = &comedi_get_cmd_generic_timed,
      .command_test = &comedi_command_test,
      .command = &comedi_command,
      .cancel = &comedi_cancel,
      .get_read_subdevice = &comedi_get_read_subdevice,
      .set_read_subdevice = &comedi_set_read_subdevice,
      .fileno = &comedi_fileno,
      .read = &::read,
      .poll = &::poll,
  };
  return api;
}

bool comediBuilt() {
  return true;
}

std::unique_ptr<Backend> makeComediBackend(std::string device, ChannelMap map) {
  return std::make_unique<ComediBackend>(std::move(device), std::move(map), realComediApi());
}

std::vector<ComediDeviceInfo> findComediDevices(const std::optional<ChannelMap>& map,
                                                const std::filesystem::path& dev_dir,
                                                double sample_rate_hz) {
  return listComediDevices(realComediApi(), map, dev_dir, sample_rate_hz);
}

}  // namespace rapid::daq
