# Project-wide compile flags, applied per target with rapid_target_defaults(target).
set(RAPID_WARNING_FLAGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
    -Wcast-align -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2
    -Wimplicit-fallthrough)
if(RAPID_WERROR)
  list(APPEND RAPID_WARNING_FLAGS -Werror)
endif()

if(RAPID_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

function(rapid_target_defaults target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${RAPID_WARNING_FLAGS}>)
  target_compile_features(${target} PUBLIC cxx_std_20)
endfunction()
