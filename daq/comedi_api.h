#pragma once
// The seam between the comedi backend and libcomedi: a table of the libcomedi functions the
// backend calls, with libcomedi's own signatures. realComediApi() fills it with the linked
// library; tests fill it with a fake device. Only the comedi backend files include this header
// (libcomedi stays confined to them).

#include <comedilib.h>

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
  int (*get_n_channels)(comedi_t* dev, unsigned subdevice);
  int (*get_n_ranges)(comedi_t* dev, unsigned subdevice, unsigned channel);
  lsampl_t (*get_maxdata)(comedi_t* dev, unsigned subdevice, unsigned channel);
  comedi_range* (*get_range)(comedi_t* dev, unsigned subdevice, unsigned channel, unsigned range);
  double (*to_phys)(lsampl_t data, comedi_range* range, lsampl_t maxdata);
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
};

/// The linked libcomedi.
const ComediApi& realComediApi();

}  // namespace rapid::daq
