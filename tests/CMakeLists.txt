find_package(GTest REQUIRED)
include(GoogleTest)

# Commands that store by default (run, replay, identify, spindown) must never write into the
# user's own store from a test: every test sees this XDG_DATA_HOME, in the build tree.
set(RAPID_TEST_XDG_DATA_HOME ${CMAKE_BINARY_DIR}/test-xdg-data)

# rapid_test_suite(<name> LIBS <target>... SOURCES <dir>/<x>_test.cpp... [NOT_BUILT ...]
#                  [NO_UNITY]): one GoogleTest executable per source folder, from an explicit list
# (one file per line, sorted), built as a unity build unless NO_UNITY.
# Every <dir>/*_test.cpp must be listed, in SOURCES or (switched off in this configuration) in
# NOT_BUILT.
function(rapid_test_suite name)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "NO_UNITY" "" "LIBS;SOURCES;NOT_BUILT")
  if(ARG_UNPARSED_ARGUMENTS OR NOT ARG_SOURCES)
    message(FATAL_ERROR "rapid_test_suite(${name} LIBS ... SOURCES ...): got ${ARGN}")
  endif()
  list(GET ARG_SOURCES 0 first)
  get_filename_component(label ${first} DIRECTORY)
  rapid_check_listed("${name} sources" ${CMAKE_CURRENT_SOURCE_DIR} "${label}/*_test.cpp"
                     ${ARG_SOURCES} ${ARG_NOT_BUILT})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             RAPID_BINARY="$<TARGET_FILE:rapid>")
  rapid_target_defaults(${name})
  # The tests spend their time in the libraries, so the test code itself is compiled for a quick
  # build: at -O1 in a Release build (after -O3, so it wins; 25-40 % faster per file), at -O0 in
  # the sanitizer build (robots_tests' second unit 83 -> 34 CPU-s with clang; the whole pass's
  # build 1,305 -> 962 CPU-s). -O0 there needs the libraries shared (cmake/Rapid.cmake,
  # rapid_library): an inline function (an Eigen or AutoDiff operator) that a static library
  # calls out of line is linked from whichever object defines it first, and the test objects
  # come first, so -O0 test code once made the robot simulations run their inner loops at -O0
  # (Switchbot.StandsAndMoonwalks... 20.6 s with its own test file alone, 205.7 s in the suite;
  # docs/benchmarks.md, "CI passes"). A Release build keeps -O1 and static libraries: GCC saves
  # only 6 % at -O0.
  target_compile_options(${name} PRIVATE $<$<CONFIG:Release>:-O1>)
  if(RAPID_SANITIZE)
    target_compile_options(${name} PRIVATE -O0)
  endif()
  # Unity build: a suite's files compiled a dozen at a time as one translation unit, so the
  # headers (GoogleTest, Eigen, nlohmann) are parsed and their common templates instantiated
  # once per batch rather than once per file: robots_tests' 20 files took 222 CPU-s one by one
  # and 81 CPU-s as one unit (clang ASan+UBSan at -O0; docs/benchmarks.md, "CI passes"). A file's
  # file-local names must therefore be unique within its suite.
  if(NOT ARG_NO_UNITY)
    set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 12)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${label}
                       ENVIRONMENT_MODIFICATION "XDG_DATA_HOME=set:${RAPID_TEST_XDG_DATA_HOME}")
endfunction()

rapid_test_suite(base_tests
  LIBS rapid_base
  SOURCES
    base/check_test.cpp
    base/file_test.cpp
    base/format_test.cpp
    base/json_test.cpp
    base/numeric_test.cpp
)
# The comedi backend's tests (a fake device) go with the backend.
if(RAPID_WITH_COMEDI)
  set(daq_comedi_tests daq/comedi_test.cpp)
  set(daq_tests_not_built "")
else()
  set(daq_comedi_tests "")
  set(daq_tests_not_built daq/comedi_test.cpp)
endif()
rapid_test_suite(daq_tests
  LIBS rapid_daq
  SOURCES
    daq/backend_test.cpp
    daq/session_test.cpp
    daq/trial_file_test.cpp
    daq/trial_reader_values_test.cpp
    daq/trial_rows_vector_test.cpp
    daq/trial_tokens_test.cpp
    daq/usb_backend_test.cpp
    daq/usb_protocol_test.cpp
    ${daq_comedi_tests}
  NOT_BUILT
    ${daq_tests_not_built}
)
# The reader's values against fast_float's own from_chars (tests/daq/trial_reader_values_test.cpp).
target_include_directories(daq_tests SYSTEM PRIVATE ${FAST_FLOAT_INCLUDE_DIR})
rapid_test_suite(ident_tests
  LIBS rapid_ident rapid_daq
  SOURCES
    ident/bench_axes_test.cpp
    ident/disc_loads_test.cpp
    ident/fit_series_test.cpp
    ident/lag_model_test.cpp
    ident/least_squares_test.cpp
    ident/motor_fit_stages_test.cpp
    ident/motor_fit_test.cpp
    ident/signal_test.cpp
    ident/spindown_test.cpp
    ident/torque_only_test.cpp
    ident/validation_test.cpp
)
rapid_test_suite(robots_tests
  LIBS rapid_robots
  SOURCES
    robots/backlash_test.cpp
    robots/cli_test.cpp
    robots/control_test.cpp
    robots/equilibrium_test.cpp
    robots/estimation_test.cpp
    robots/lagrangian_test.cpp
    robots/mip_sim_test.cpp
    robots/mip_test.cpp
    robots/motor_file_test.cpp
    robots/motor_model_test.cpp
    robots/projected_dynamics_test.cpp
    robots/robot_eval_test.cpp
    robots/skysweeper_cli_test.cpp
    robots/skysweeper_eval_test.cpp
    robots/skysweeper_fsm_test.cpp
    robots/skysweeper_sim_test.cpp
    robots/skysweeper_test.cpp
    robots/switchblade_test.cpp
    robots/switchbot_test.cpp
    robots/switched_test.cpp
)
rapid_test_suite(plot_tests
  LIBS rapid_plot
  SOURCES
    plot/svg_test.cpp
)
# Heap allocations counted (operator new replaced, malloc/calloc/realloc wrapped by the linker):
# its own executable so the wrapping touches no other suite.
rapid_test_suite(robots_alloc_tests
  LIBS rapid_robots
  SOURCES
    robots_alloc/no_heap_test.cpp
)
target_link_options(robots_alloc_tests PRIVATE -Wl,--wrap=malloc -Wl,--wrap=calloc
                                               -Wl,--wrap=realloc)
# Two files: a unity build would share little, and they define the same helpers (Imported,
# simTrial) differently.
rapid_test_suite(store_tests NO_UNITY
  LIBS rapid_store SQLiteCpp PkgConfig::ZSTD
  SOURCES
    store/bench_record_test.cpp
    store/sqlite_store_test.cpp
    store/wal_append_vfs_test.cpp
)
target_compile_definitions(store_tests PRIVATE RAPID_VERSION="${PROJECT_VERSION}")
rapid_test_suite(app_tests
  LIBS rapid_app SQLiteCpp
  SOURCES
    app/batch_cli_test.cpp
    app/batch_process_test.cpp
    app/batch_summary_test.cpp
    app/bench_record_cli_test.cpp
    app/crash_cli_test.cpp
    app/device_fault_test.cpp
    app/exit_codes_cli_test.cpp
    app/export_header_test.cpp
    app/hardening_cli_test.cpp
    app/identify_cli_test.cpp
    app/json_cli_test.cpp
    app/mip_sim_output_test.cpp
    app/report_failure_cli_test.cpp
    app/rig_cli_test.cpp
    app/rig_file_test.cpp
    app/rig_params_test.cpp
    app/run_cli_test.cpp
    app/run_memory_cli_test.cpp
)
# These run rapid through tests/app/batch_process_helpers.h, whose runRapid has the same
# signature as tests/app/rapid_process.h's: outside the unity build until the two are one.
set_source_files_properties(app/batch_cli_test.cpp app/batch_process_test.cpp
                            app/crash_cli_test.cpp app/hardening_cli_test.cpp PROPERTIES
                            SKIP_UNITY_BUILD_INCLUSION ON)
# Only these files differ between the builds with and without comedi (the other test objects
# stay identical, so a compiler cache shares them).
set_source_files_properties(app/json_cli_test.cpp app/run_cli_test.cpp PROPERTIES
                            COMPILE_DEFINITIONS RAPID_WITH_COMEDI=$<BOOL:${RAPID_WITH_COMEDI}>)
# End-to-end tests in several suites run the real binary: linking a suite waits for it, so that
# building a suite alone builds it too. A link dependency, not add_dependencies: that would hold
# back the compilation of every test file until rapid is linked, which in a 2-core build left one
# core idle while lagrangian_switched.cpp, the longest compile, finished (Ninja orders a target's
# objects after all its dependencies).
foreach(suite daq_tests ident_tests robots_tests store_tests app_tests)
  set_property(TARGET ${suite} APPEND PROPERTY LINK_DEPENDS $<TARGET_FILE:rapid>)
endforeach()

# rapid report's pages (trial, refused trial, spin-down, lot) in headless Debian Chromium: the DOM
# and a screenshot of each, and the size of a 600,000-row trial's report (label report).
# Debian's own python3, the one python3-pil is installed for (not a python3 earlier on PATH).
# Its 500-motor lot is written through the store API by report_synthetic_lot (no fits: seconds).
add_executable(report_synthetic_lot report/synthetic_lot.cpp)
target_link_libraries(report_synthetic_lot PRIVATE rapid_store)
rapid_target_defaults(report_synthetic_lot)
add_test(NAME report.browser
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/report/browser_test.py
                 $<TARGET_FILE:rapid> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/report-browser)
set_tests_properties(report.browser PROPERTIES LABELS report TIMEOUT 600
                     ENVIRONMENT_MODIFICATION
                     "XDG_DATA_HOME=set:${RAPID_TEST_XDG_DATA_HOME};RAPID_SYNTHETIC_LOT=set:$<TARGET_FILE:report_synthetic_lot>")

# The USB bench firmware in simavr with the simulated bench in the loop (label hil).
add_subdirectory(hil)
if(RAPID_BUILD_BENCHMARKS)
  add_subdirectory(bench)
  # The identification bias study (docs/identification.md): a program, not a test.
  add_executable(ident_study study/ident_study.cpp)
  target_link_libraries(ident_study PRIVATE rapid_ident rapid_daq)
  rapid_target_defaults(ident_study)
  # Every FitReport double in hex, to prove a refactoring leaves identification bit for bit
  # unchanged.
  add_executable(fit_digest study/fit_digest.cpp)
  target_link_libraries(fit_digest PRIVATE rapid_ident rapid_daq)
  target_compile_definitions(fit_digest PRIVATE RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  rapid_target_defaults(fit_digest)

  # The encoder-velocity study (docs/estimation.md) and the bench's speed signal
  # (docs/identification.md): a program, not a test.
  add_executable(encoder_study study/encoder_study.cpp)
  target_link_libraries(encoder_study PRIVATE rapid_robots rapid_ident rapid_daq)
  rapid_target_defaults(encoder_study)

  # The balancing loops with the sensing's lags in them (docs/estimation.md): a program.
  add_executable(sensed_loop_study study/sensed_loop_study.cpp)
  target_link_libraries(sensed_loop_study PRIVATE rapid_robots)
  target_compile_definitions(sensed_loop_study PRIVATE RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  rapid_target_defaults(sensed_loop_study)

  # What the Sdot-nu term is worth (docs/skysweeper.md): a program, not a test.
  add_executable(skysweeper_study study/skysweeper_study.cpp)
  target_link_libraries(skysweeper_study PRIVATE rapid_robots)
  rapid_target_defaults(skysweeper_study)
endif()
add_subdirectory(mechanical)

# The SIGKILL batch test preloads this into `rapid` to freeze it inside an import transaction
# (tests/app/shim/sqlite_stall.cpp). Not sanitized: it is preloaded ahead of the ASan runtime.
add_library(sqlite_stall_shim MODULE app/shim/sqlite_stall.cpp)
target_link_libraries(sqlite_stall_shim PRIVATE SQLite::SQLite3 ${CMAKE_DL_LIBS})
target_compile_options(sqlite_stall_shim PRIVATE -fno-sanitize=all)
rapid_target_defaults(sqlite_stall_shim)
if(TARGET app_tests)
  add_dependencies(app_tests sqlite_stall_shim)
  target_compile_definitions(app_tests PRIVATE
                             RAPID_SQLITE_STALL_SHIM="$<TARGET_FILE:sqlite_stall_shim>")
endif()
