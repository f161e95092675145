# The USB bench in simavr (libsimavr-dev): the harness library, the rapid-hil program the tests
# and the measurements run, and the end-to-end tests (the firmware ELF, `rapid run --backend usb`
# through a pty, every fault).
find_package(PkgConfig REQUIRED)
pkg_check_modules(SIMAVR REQUIRED simavr)
add_library(rapid_hil STATIC hil_bench.cpp hil_plant.cpp)
# simavr's headers are C with GNU extensions: included as system headers so that our warnings
# stay errors for our code only.
target_include_directories(rapid_hil SYSTEM PUBLIC ${SIMAVR_INCLUDE_DIRS})
target_link_libraries(rapid_hil PUBLIC rapid_daq rapid_app ${SIMAVR_LINK_LIBRARIES})
rapid_target_defaults(rapid_hil)

add_executable(rapid-hil rapid_hil.cpp)
target_link_libraries(rapid-hil PRIVATE rapid_hil)
rapid_target_defaults(rapid-hil)
add_dependencies(rapid-hil firmware)

find_package(GTest REQUIRED)
include(GoogleTest)
add_executable(hil_tests hil_test.cpp hil_cli_test.cpp)
target_link_libraries(hil_tests PRIVATE rapid_hil GTest::gtest GTest::gtest_main GTest::gmock)
target_compile_definitions(hil_tests PRIVATE RAPID_FIRMWARE_ELF="${RAPID_FIRMWARE_ELF}"
                                             RAPID_BINARY="$<TARGET_FILE:rapid>"
                                             RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
rapid_target_defaults(hil_tests)
add_dependencies(hil_tests firmware rapid)
# Real time: each test runs the simulated bench at the wall clock's pace.
# LSAN_OPTIONS: simavr's own teardown leaks (lsan-simavr.supp), for the sanitizer build.
gtest_discover_tests(
  hil_tests DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS hil TIMEOUT 120
             ENVIRONMENT "LSAN_OPTIONS=suppressions=${CMAKE_CURRENT_SOURCE_DIR}/lsan-simavr.supp"
             ENVIRONMENT_MODIFICATION "XDG_DATA_HOME=set:${RAPID_TEST_XDG_DATA_HOME}")

# The USB bench's figures (docs/acquisition.md): a program run by hand, not a test, so built
# with the benchmarks and studies (not in the sanitizer pass).
if(RAPID_BUILD_BENCHMARKS)
  add_executable(usb_bench_study usb_bench_study.cpp)
  target_link_libraries(usb_bench_study PRIVATE rapid_hil)
  target_compile_definitions(usb_bench_study PRIVATE RAPID_FIRMWARE_ELF="${RAPID_FIRMWARE_ELF}"
                                                     RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  rapid_target_defaults(usb_bench_study)
  add_dependencies(usb_bench_study firmware)
endif()
