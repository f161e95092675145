cmake_minimum_required(VERSION 3.25)
project(rapid VERSION 0.1.0 DESCRIPTION "RAPID brushed-DC-motor dynamometer" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(RAPID_WERROR "Treat warnings as errors" ON)
option(RAPID_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(RAPID_BUILD_TESTS "Build the GoogleTest suites" ON)
option(RAPID_BUILD_BENCHMARKS "Build the Google Benchmark programs and the identification study"
       ON)
option(RAPID_WITH_COMEDI "Build the comedi hardware backend (needs libcomedi)" ON)

include(GNUInstallDirs)
include(cmake/Rapid.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(SQLiteCpp 3.2 REQUIRED)  # the store (store/); Debian libsqlitecpp-dev, finds SQLite3

add_subdirectory(base)
add_subdirectory(daq)
add_subdirectory(ident)
add_subdirectory(robots)
add_subdirectory(store)
add_subdirectory(plot)
add_subdirectory(app)
add_subdirectory(electrical/firmware)

if(RAPID_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# Install, in two components that cpack makes two Debian packages of:
#   runtime      (rapid)      the `rapid` command line and its data in <datadir>/rapid (app/)
#   development  (rapid-dev)  the Qt-free libraries rapid::base, rapid::ident, rapid::robots with
#                             their headers (<includedir>/rapid), and find_package(rapid), whose
#                             rapid_motor_header() turns a motor file into a firmware header.
include(CMakePackageConfigHelpers)
set(RAPID_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/rapid)
set(RAPID_INSTALL_MOTORDIR ${CMAKE_INSTALL_DATADIR}/rapid/motors)
install(TARGETS rapid RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
set(rapid_exported_libraries rapid_base rapid_ident rapid_robots)
foreach(lib ${rapid_exported_libraries})
  string(REPLACE "rapid_" "" export_name ${lib})
  # PIC: a controller may link them into a shared library.
  set_target_properties(${lib} PROPERTIES EXPORT_NAME ${export_name} POSITION_INDEPENDENT_CODE ON)
endforeach()
install(TARGETS ${rapid_exported_libraries} EXPORT rapidTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT development
        FILE_SET HEADERS DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/rapid COMPONENT development)
install(EXPORT rapidTargets NAMESPACE rapid:: DESTINATION ${RAPID_INSTALL_CMAKEDIR}
        COMPONENT development)
configure_package_config_file(cmake/rapidConfig.cmake.in ${PROJECT_BINARY_DIR}/rapidConfig.cmake
                              INSTALL_DESTINATION ${RAPID_INSTALL_CMAKEDIR}
                              PATH_VARS CMAKE_INSTALL_BINDIR RAPID_INSTALL_MOTORDIR)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/rapidConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/rapidConfig.cmake ${PROJECT_BINARY_DIR}/rapidConfigVersion.cmake
              cmake/RapidMotorHeader.cmake DESTINATION ${RAPID_INSTALL_CMAKEDIR}
        COMPONENT development)
include(cmake/RapidPackage.cmake)
if(RAPID_BUILD_TESTS)
  # Installs into a scratch prefix and builds tests/consumer against it (needs `rapid` built).
  add_test(NAME consumer_find_package
           COMMAND ${CMAKE_COMMAND} -DRAPID_BUILD_DIR=${PROJECT_BINARY_DIR}
                   -DRAPID_SOURCE_DIR=${PROJECT_SOURCE_DIR}
                   -DWORK_DIR=${PROJECT_BINARY_DIR}/consumer_test
                   -P ${PROJECT_SOURCE_DIR}/tests/consumer/run_consumer_test.cmake)
  set_tests_properties(consumer_find_package PROPERTIES LABELS consumer TIMEOUT 300)
endif()
