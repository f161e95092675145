# rapid_base (exported as rapid::base): the floor every library stands on. Plain C++20 and
# nlohmann_json, no Qt, no globals: atomic file writes, whole-file reads, JSON documents with
# line:column errors, validation messages, small numerics. See base/README.md.
add_library(rapid_base STATIC
  check.cpp
  error.cpp
  file.cpp
  format.cpp
  json.cpp
)
target_include_directories(rapid_base PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(rapid_base PUBLIC nlohmann_json::nlohmann_json)
rapid_target_defaults(rapid_base)
