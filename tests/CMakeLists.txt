find_package(GTest REQUIRED)
include(GoogleTest)

# One GoogleTest executable per folder, mirroring the source tree.
function(rapid_test_suite name dir)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(${name} ${sources})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             RAPID_BINARY="$<TARGET_FILE:rapid>")
  rapid_target_defaults(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${dir})
endfunction()

rapid_test_suite(base_tests base rapid_base)
rapid_test_suite(daq_tests daq rapid_daq)
rapid_test_suite(ident_tests ident rapid_ident rapid_daq)
rapid_test_suite(robots_tests robots rapid_robots)
rapid_test_suite(store_tests store rapid_store SQLiteCpp)
target_compile_definitions(store_tests PRIVATE RAPID_VERSION="${PROJECT_VERSION}")
rapid_test_suite(app_tests app rapid_app SQLiteCpp)
# End-to-end tests in several suites run the real binary: build it first.
foreach(suite daq_tests ident_tests robots_tests store_tests app_tests)
  if(TARGET ${suite})
    add_dependencies(${suite} rapid)
  endif()
endforeach()

add_subdirectory(bench)

# The identification bias study (docs/identification.md): a program, not a test.
add_executable(ident_study study/ident_study.cpp)
target_link_libraries(ident_study PRIVATE rapid_ident rapid_daq)
rapid_target_defaults(ident_study)
add_subdirectory(mechanical)

# The encoder-velocity study (docs/estimation.md) and the bench's speed signal
# (docs/identification.md): a program, not a test.
add_executable(encoder_study study/encoder_study.cpp)
target_link_libraries(encoder_study PRIVATE rapid_robots rapid_ident rapid_daq)
rapid_target_defaults(encoder_study)

# What the Sdot-nu term is worth (docs/skysweeper.md): a program, not a test.
add_executable(skysweeper_study study/skysweeper_study.cpp)
target_link_libraries(skysweeper_study PRIVATE rapid_robots)
rapid_target_defaults(skysweeper_study)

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
