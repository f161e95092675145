# Google Benchmark programs. Built with the tests, run by hand (see docs/benchmarks.md); never
# part of ctest, so no timing is ever asserted.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE rapid_app benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  rapid_target_defaults(${name})
endforeach()
