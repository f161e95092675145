# libFuzzer targets for rapid's readers: a project of its own, configured with clang by
# scripts/fuzz.sh (the main build uses GCC; libFuzzer is clang's). Each target compiles exactly
# the reader sources it exercises, with the fuzzer's coverage instrumentation and ASan+UBSan.
cmake_minimum_required(VERSION 3.25)
project(rapid_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
get_filename_component(RAPID_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/../.. ABSOLUTE)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_path(FAST_FLOAT_INCLUDE_DIR fast_float/fast_float.h REQUIRED)

set(sanitizers -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
               -fno-omit-frame-pointer)
set(fuzz_flags -O1 -g ${sanitizers} -Wall -Wextra)

# base/ once, instrumented like the targets (only `-fsanitize=fuzzer` is left to the link).
add_library(fuzz_rapid_base STATIC)
foreach(s check error file format json)
  target_sources(fuzz_rapid_base PRIVATE ${RAPID_ROOT}/base/${s}.cpp)
endforeach()
target_include_directories(fuzz_rapid_base PUBLIC ${RAPID_ROOT})
target_link_libraries(fuzz_rapid_base PUBLIC nlohmann_json::nlohmann_json)
target_compile_options(fuzz_rapid_base PRIVATE -O1 -g -fsanitize=fuzzer-no-link,address,undefined
                                               -fno-sanitize-recover=all -fno-omit-frame-pointer)

# rapid_fuzz_target(name source...): fuzz_<name> from tests/fuzz/fuzz_<name>.cpp and the listed
# rapid sources (paths relative to the repository root).
function(rapid_fuzz_target name)
  set(sources ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
  foreach(s ${ARGN})
    list(APPEND sources ${RAPID_ROOT}/${s})
  endforeach()
  add_executable(fuzz_${name} ${sources})
  target_include_directories(fuzz_${name} PRIVATE ${RAPID_ROOT})
  target_include_directories(fuzz_${name} SYSTEM PRIVATE ${FAST_FLOAT_INCLUDE_DIR})
  target_link_libraries(fuzz_${name} PRIVATE fuzz_rapid_base Eigen3::Eigen)
  target_compile_options(fuzz_${name} PRIVATE ${fuzz_flags})
  target_link_options(fuzz_${name} PRIVATE ${sanitizers})
endfunction()

rapid_fuzz_target(trial_file daq/trial.cpp daq/trial_file.cpp daq/trial_rows_vector.cpp
                  daq/trial_tokens.cpp daq/trial_tokens_vector.cpp)
rapid_fuzz_target(motor_file robots/motor_file.cpp)
rapid_fuzz_target(rig_file app/rig_file.cpp)
# rig_params.cpp names its default file in the data directory (app/data_dir.h); only the
# installed layout's relative path is needed to compile it.
rapid_fuzz_target(rig_params app/rig_params.cpp app/data_dir.cpp ident/disc_loads.cpp)
set_source_files_properties(${RAPID_ROOT}/app/data_dir.cpp PROPERTIES COMPILE_DEFINITIONS
                            RAPID_DATA_FROM_BIN="../share/rapid")
rapid_fuzz_target(channel_map daq/channel_map.cpp)
rapid_fuzz_target(usb_protocol daq/usb_protocol.cpp)
