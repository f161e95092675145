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
if(RAPID_SANITIZE)
  # An instrumented library needs the sanitizer runtimes wherever it is linked: the exported
  # targets carry the flag, so a consumer of the sanitizer build's install (the consumer test)
  # links (ident and robots get it through their PUBLIC link to rapid_base).
  target_link_options(rapid_base INTERFACE -fsanitize=address,undefined)
endif()
