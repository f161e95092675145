# rapid_base (exported as rapid::base): the floor every library stands on. Plain C++20 and
# nlohmann_json, no Qt, no globals: atomic file writes, whole-file reads, JSON documents with
# line:column errors, validation messages, small numerics. See base/README.md.
rapid_library(rapid_base
  SOURCES
    check.cpp
    error.cpp
    file.cpp
    format.cpp
    json.cpp
  HEADERS
    check.h
    error.h
    file.h
    format.h
    json.h
    numeric.h
)
target_link_libraries(rapid_base PUBLIC nlohmann_json::nlohmann_json)
