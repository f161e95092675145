# rapid_daq: samples, trial files, the bench model, the sweep, backends and the acquisition session.
rapid_library(rapid_daq)
target_link_libraries(rapid_daq PUBLIC rapid_base Eigen3::Eigen nlohmann_json::nlohmann_json)
# fast_float (header-only, libfast-float-dev): the trial reader's decimal parser, only in
# daq/trial_file.cpp.
find_path(FAST_FLOAT_INCLUDE_DIR fast_float/fast_float.h
          DOC "fast_float headers (Debian: libfast-float-dev; scripts/install-deps.sh)" REQUIRED)
target_include_directories(rapid_daq SYSTEM PRIVATE ${FAST_FLOAT_INCLUDE_DIR})
# libcomedi, for the comedi backend (daq/backend_comedi.*, daq/comedi_api.*): only those files
# include comedilib.h.
find_package(PkgConfig REQUIRED)
pkg_check_modules(COMEDILIB REQUIRED IMPORTED_TARGET comedilib)
target_link_libraries(rapid_daq PRIVATE PkgConfig::COMEDILIB)
