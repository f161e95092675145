# Project-wide compile flags, applied per target with rapid_target_defaults(target).
set(RAPID_WARNING_FLAGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
    -Wcast-align -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2
    -Wimplicit-fallthrough)
if(RAPID_WERROR)
  list(APPEND RAPID_WARNING_FLAGS -Werror)
endif()

if(RAPID_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  # GCC 12 reports false -Wmaybe-uninitialized inside libstdc++ (<regex>, std::function) once the
  # sanitizers instrument it; the Release build keeps the warning as an error.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    list(APPEND RAPID_WARNING_FLAGS -Wno-maybe-uninitialized)
  endif()
  add_link_options(-fsanitize=address,undefined)
endif()

function(rapid_target_defaults target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${RAPID_WARNING_FLAGS}>)
  target_compile_features(${target} PUBLIC cxx_std_20)
endfunction()

# rapid_check_listed(<what> <dir> <glob> <listed>...): fails the configuration when a file of
# <dir> matching <glob> is in no list, so a new file is never silently left out of the build or
# a test never silently not run. The lists stay explicit; this only checks them.
function(rapid_check_listed what dir glob)
  file(GLOB present RELATIVE ${dir} ${dir}/${glob})
  foreach(file ${present})
    if(NOT file IN_LIST ARGN)
      message(FATAL_ERROR "${dir}/${file} is in no list of ${what}: add it "
                          "(one file per line, sorted)")
    endif()
  endforeach()
endfunction()

# rapid_library(<name> SOURCES <file.cpp>... [HEADERS <file.h>...] [NOT_BUILT <file.cpp>...])
# A static library (shared in the sanitizer build, below) from an explicit list of sources and
# headers (one file per line, sorted, so
# that parallel additions merge cleanly). Its headers form the target's HEADERS file set rooted at
# the repository, so `#include "ident/motor_fit.h"` works in the tree and once installed (for the
# exported libraries). NOT_BUILT names the folder's sources deliberately left out (a main(), a
# backend switched off). Every .cpp and .h of the folder must be in one of the lists.
# Built as a unity build (8 sources per translation unit): most of a source's compile time is
# parsing Qt's and Eigen's headers and instantiating the same templates, which one unit does
# once for its 8 (rapid_app: 265 -> 87 CPU-s). A source can opt out with the source property
# SKIP_UNITY_BUILD_INCLUSION (a compile long enough to be worth running beside the others).
# In the sanitizer build (RAPID_SANITIZE) every library is shared and linked with
# -Bsymbolic-functions, so that its calls to the inline functions it instantiates (Eigen's and
# AutoDiff's operators) bind to its own optimised copies, never to a copy in the program that
# links it. That is what lets the test suites be compiled at -O0 there (tests/CMakeLists.txt):
# with static libraries the linker kept the first copy it met, the test objects' (docs/
# benchmarks.md, "CI passes", ninth session).
function(rapid_library name)
  cmake_parse_arguments(PARSE_ARGV 1 ARG "" "" "SOURCES;HEADERS;NOT_BUILT")
  if(ARG_UNPARSED_ARGUMENTS OR NOT ARG_SOURCES)
    message(FATAL_ERROR "rapid_library(${name} SOURCES ... [HEADERS ...]): got ${ARGN}")
  endif()
  rapid_check_listed("${name} sources" ${CMAKE_CURRENT_SOURCE_DIR} "*.cpp" ${ARG_SOURCES}
                     ${ARG_NOT_BUILT})
  rapid_check_listed("${name} headers" ${CMAKE_CURRENT_SOURCE_DIR} "*.h" ${ARG_HEADERS})
  if(RAPID_SANITIZE)
    add_library(${name} SHARED ${ARG_SOURCES})
    target_link_options(${name} PRIVATE LINKER:-Bsymbolic-functions)
  else()
    add_library(${name} STATIC ${ARG_SOURCES})
  endif()
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
  if(ARG_HEADERS)
    target_sources(${name} PUBLIC FILE_SET HEADERS BASE_DIRS ${PROJECT_SOURCE_DIR}
                                  FILES ${ARG_HEADERS})
  else()
    target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
  endif()
  rapid_target_defaults(${name})
endfunction()
