#pragma once
// The seam between the comedi backend and libcomedi: a table of the libcomedi functions the
// backend calls, with libcomedi's own signatures. realComediApi() fills it with the linked
// library; tests fill it with a fake device. Only the comedi backend files include this header
// (libcomedi stays confined to them).
//
// The POSIX read() and poll() on the device's file descriptor (comedi_fileno) are table entries
// too: a running comedi command delivers its scans through them, and the fake device has to
// deliver its own.

#include <comedilib.h>
#include <poll.h>
#include <sys/types.h>

#include <cstddef>

namespace rapid::daq {

struct ComediApi {
  comedi_t* (*open)(const char* filename);
  int (*close)(comedi_t* dev);
  int (*errno_)();
  const char* (*strerror)(int errnum);
  const char* (*get_driver_name)(comedi_t* dev);
  const char* (*get_board_name)(comedi_t* dev);
  int (*get_n_subdevices)(comedi_t* dev);
  int (*get_subdevice_type)(comedi_t* dev, unsigned subdevice);
  int (*get_subdevice_flags)(comedi_t* dev, unsigned subdevice);
  int (*get_n_channels)(comedi_t* dev, unsigned subdevice);
  int (*get_n_ranges)(comedi_t* dev, unsigned subdevice, unsigned channel);
  lsampl_t (*get_maxdata)(comedi_t* dev, unsigned subdevice, unsigned channel);
  int (*data_read)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned range,
                   unsigned aref, lsampl_t* data);
  int (*data_write)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned range,
                    unsigned aref, lsampl_t data);
  int (*dio_config)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned direction);
  int (*dio_write)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned bit);
  int (*do_insn)(comedi_t* dev, comedi_insn* insn);
  int (*reset)(comedi_t* dev, unsigned subdevice);
  int (*arm)(comedi_t* dev, unsigned subdevice, unsigned source);
  int (*set_counter_mode)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned mode);
  int (*set_gate_source)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned gate_index,
                         unsigned gate_source);
  int (*set_clock_source)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned clock,
                          unsigned period_ns);

  // Calibrated conversion raw → volts (comedilib's polynomial converters).
  char* (*get_default_calibration_path)(comedi_t* dev);  ///< malloc'd; the caller frees it
  comedi_calibration_t* (*parse_calibration_file)(const char* path);
  void (*cleanup_calibration)(comedi_calibration_t* calibration);
  int (*get_softcal_converter)(unsigned subdevice, unsigned channel, unsigned range,
                               enum comedi_conversion_direction direction,
                               const comedi_calibration_t* calibration,
                               comedi_polynomial_t* polynomial);
  int (*get_hardcal_converter)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned range,
                               enum comedi_conversion_direction direction,
                               comedi_polynomial_t* polynomial);
  double (*to_physical)(lsampl_t data, const comedi_polynomial_t* polynomial);

  // Hardware-paced acquisition (a comedi command) and its data stream.
  int (*get_cmd_generic_timed)(comedi_t* dev, unsigned subdevice, comedi_cmd* cmd,
                               unsigned chanlist_len, unsigned scan_period_ns);
  int (*command_test)(comedi_t* dev, comedi_cmd* cmd);
  int (*command)(comedi_t* dev, comedi_cmd* cmd);
  int (*cancel)(comedi_t* dev, unsigned subdevice);
  int (*get_read_subdevice)(comedi_t* dev);
  int (*set_read_subdevice)(comedi_t* dev, unsigned subdevice);
  int (*fileno)(comedi_t* dev);
  ssize_t (*read)(int fd, void* buf, std::size_t count);         ///< POSIX read(2); sets errno
  int (*poll)(struct pollfd* fds, nfds_t nfds, int timeout_ms);  ///< POSIX poll(2); sets errno
};

/// The linked libcomedi.
const ComediApi& realComediApi();

}  // namespace rapid::daq
