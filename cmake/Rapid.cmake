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
  list(APPEND RAPID_WARNING_FLAGS -Wno-maybe-uninitialized)
  add_link_options(-fsanitize=address,undefined)
endif()

function(rapid_target_defaults target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${RAPID_WARNING_FLAGS}>)
  target_compile_features(${target} PUBLIC cxx_std_20)
endfunction()

# rapid_library(name): a static library of every .cpp in the calling folder, rooted includes.
function(rapid_library name)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  list(REMOVE_ITEM sources ${ARGN})
  if(NOT sources)  # a folder whose first source has not landed yet still configures
    set(sources ${CMAKE_CURRENT_BINARY_DIR}/${name}_empty.cpp)
    file(WRITE ${sources} "")
  endif()
  add_library(${name} STATIC ${sources})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
  rapid_target_defaults(${name})
endfunction()
