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
option(RAPID_BUILD_TESTS "Build the GoogleTest suites and benchmarks" ON)

include(cmake/Rapid.cmake)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.10 REQUIRED)

add_subdirectory(daq)
add_subdirectory(ident)
add_subdirectory(robots)
add_subdirectory(app)

if(RAPID_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
