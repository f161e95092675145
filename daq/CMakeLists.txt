# rapid_daq: samples, trial files, the bench model, the sweep, backends and the acquisition session.
# With RAPID_WITH_COMEDI=OFF (a machine without libcomedi) the comedi backend is left out and
# comedi_unavailable.cpp stands in for its two entry points (daq/comedi.h), which then refuse.
set(daq_comedi_sources
  backend_comedi.cpp
  comedi_api.cpp
)
if(RAPID_WITH_COMEDI)
  set(daq_built_comedi ${daq_comedi_sources})
  set(daq_not_built comedi_unavailable.cpp)
else()
  set(daq_built_comedi comedi_unavailable.cpp)
  set(daq_not_built ${daq_comedi_sources})
endif()
rapid_library(rapid_daq
  SOURCES
    backend_replay.cpp
    backend_sim.cpp
    backend_usb.cpp
    bench_model.cpp
    channel_map.cpp
    serial_port.cpp
    session.cpp
    spindown_sim.cpp
    sweep.cpp
    trial.cpp
    trial_file.cpp
    trial_rows_vector.cpp
    trial_tokens.cpp
    trial_tokens_vector.cpp
    usb_protocol.cpp
    ${daq_built_comedi}
  HEADERS
    backend.h
    backend_comedi.h
    backend_replay.h
    backend_sim.h
    backend_usb.h
    bench_model.h
    channel_map.h
    comedi.h
    comedi_api.h
    sample.h
    serial_port.h
    session.h
    spindown_sim.h
    sweep.h
    trial.h
    trial_decimal.h
    trial_file.h
    trial_rows_vector.h
    trial_tokens.h
    trial_tokens_vector.h
    usb_protocol.h
  NOT_BUILT
    ${daq_not_built}
)
target_link_libraries(rapid_daq PUBLIC rapid_base Eigen3::Eigen nlohmann_json::nlohmann_json)
# fast_float (header-only, libfast-float-dev): the trial reader's decimal parser, only in
# daq/trial_file.cpp, daq/trial_rows_vector.cpp and daq/trial_decimal.h.
find_path(FAST_FLOAT_INCLUDE_DIR fast_float/fast_float.h
          DOC "fast_float headers (Debian: libfast-float-dev; scripts/install-deps.sh)" REQUIRED)
target_include_directories(rapid_daq SYSTEM PRIVATE ${FAST_FLOAT_INCLUDE_DIR})
# libcomedi, for the comedi backend (daq/backend_comedi.*, daq/comedi_api.*): only those files
# include comedilib.h.
if(RAPID_WITH_COMEDI)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(COMEDILIB REQUIRED IMPORTED_TARGET comedilib)
  target_link_libraries(rapid_daq PRIVATE PkgConfig::COMEDILIB)
endif()
