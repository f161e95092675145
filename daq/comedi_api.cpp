#include "daq/comedi_api.h"

#include <dlfcn.h>

#include <string>

#include "daq/backend.h"

namespace rapid::daq {

namespace {

// Why dlopen rather than linking -lcomedi: the build links rapid_daq without libcomedi (the
// folder's CMakeLists is shared), and `rapid` must run sim/replay where libcomedi is absent.
// The table is still type-checked against comedilib.h: each entry is cast from dlsym to
// decltype(&comedi_xxx), the exact signature the header declares.
template <typename F>
void bind(void* lib, F& slot, const char* name, std::string& missing) {
  void* sym = ::dlsym(lib, name);
  if (sym == nullptr) {
    missing += std::string(missing.empty() ? "" : ", ") + name;
    return;
  }
  slot = reinterpret_cast<F>(sym);
}

ComediApi load() {
  void* lib = ::dlopen("libcomedi.so.0", RTLD_NOW | RTLD_LOCAL);
  if (lib == nullptr) {
    const char* err = ::dlerror();
    throw DeviceError(std::string("libcomedi is not available (install libcomedi0): ") +
                      (err != nullptr ? err : "dlopen failed"));
  }
  ComediApi api{};
  std::string missing;
  bind(lib, api.open, "comedi_open", missing);
  bind(lib, api.close, "comedi_close", missing);
  bind(lib, api.errno_, "comedi_errno", missing);
  bind(lib, api.strerror, "comedi_strerror", missing);
  bind(lib, api.get_driver_name, "comedi_get_driver_name", missing);
  bind(lib, api.get_board_name, "comedi_get_board_name", missing);
  bind(lib, api.get_n_subdevices, "comedi_get_n_subdevices", missing);
  bind(lib, api.get_subdevice_type, "comedi_get_subdevice_type", missing);
  bind(lib, api.get_n_channels, "comedi_get_n_channels", missing);
  bind(lib, api.get_n_ranges, "comedi_get_n_ranges", missing);
  bind(lib, api.get_maxdata, "comedi_get_maxdata", missing);
  bind(lib, api.get_range, "comedi_get_range", missing);
  bind(lib, api.to_phys, "comedi_to_phys", missing);
  bind(lib, api.data_read, "comedi_data_read", missing);
  bind(lib, api.data_write, "comedi_data_write", missing);
  bind(lib, api.dio_config, "comedi_dio_config", missing);
  bind(lib, api.dio_write, "comedi_dio_write", missing);
  bind(lib, api.do_insn, "comedi_do_insn", missing);
  bind(lib, api.reset, "comedi_reset", missing);
  bind(lib, api.arm, "comedi_arm", missing);
  bind(lib, api.set_counter_mode, "comedi_set_counter_mode", missing);
  bind(lib, api.set_gate_source, "comedi_set_gate_source", missing);
  bind(lib, api.set_clock_source, "comedi_set_clock_source", missing);
  if (!missing.empty()) {
    throw DeviceError("libcomedi.so.0 lacks " + missing + " (comedilib >= 0.10 needed)");
  }
  // Signatures must match the header exactly, or the calls would be undefined behaviour.
  static_assert(std::is_same_v<decltype(api.open), decltype(&comedi_open)>);
  static_assert(std::is_same_v<decltype(api.data_read), decltype(&comedi_data_read)>);
  static_assert(std::is_same_v<decltype(api.data_write), decltype(&comedi_data_write)>);
  static_assert(std::is_same_v<decltype(api.get_range), decltype(&comedi_get_range)>);
  static_assert(std::is_same_v<decltype(api.to_phys), decltype(&comedi_to_phys)>);
  static_assert(std::is_same_v<decltype(api.do_insn), decltype(&comedi_do_insn)>);
  static_assert(std::is_same_v<decltype(api.set_counter_mode), decltype(&comedi_set_counter_mode)>);
  static_assert(std::is_same_v<decltype(api.set_clock_source), decltype(&comedi_set_clock_source)>);
  static_assert(std::is_same_v<decltype(api.set_gate_source), decltype(&comedi_set_gate_source)>);
  static_assert(std::is_same_v<decltype(api.arm), decltype(&comedi_arm)>);
  static_assert(std::is_same_v<decltype(api.reset), decltype(&comedi_reset)>);
  static_assert(std::is_same_v<decltype(api.dio_config), decltype(&comedi_dio_config)>);
  static_assert(std::is_same_v<decltype(api.dio_write), decltype(&comedi_dio_write)>);
  static_assert(std::is_same_v<decltype(api.get_maxdata), decltype(&comedi_get_maxdata)>);
  static_assert(std::is_same_v<decltype(api.get_n_ranges), decltype(&comedi_get_n_ranges)>);
  static_assert(std::is_same_v<decltype(api.get_n_channels), decltype(&comedi_get_n_channels)>);
  static_assert(
      std::is_same_v<decltype(api.get_subdevice_type), decltype(&comedi_get_subdevice_type)>);
  static_assert(std::is_same_v<decltype(api.get_n_subdevices), decltype(&comedi_get_n_subdevices)>);
  static_assert(std::is_same_v<decltype(api.get_driver_name), decltype(&comedi_get_driver_name)>);
  static_assert(std::is_same_v<decltype(api.get_board_name), decltype(&comedi_get_board_name)>);
  static_assert(std::is_same_v<decltype(api.errno_), decltype(&comedi_errno)>);
  static_assert(std::is_same_v<decltype(api.strerror), decltype(&comedi_strerror)>);
  static_assert(std::is_same_v<decltype(api.close), decltype(&comedi_close)>);
  return api;
}

}  // namespace

const ComediApi& realComediApi() {
  static const ComediApi api = load();  // a failed load throws and is retried on the next call
  return api;
}

}  // namespace rapid::daq
