# Google Benchmark programs. Built with the tests, run by hand (see docs/benchmarks.md); never
# part of ctest, so no timing is ever asserted.
find_package(benchmark REQUIRED)
# One program per file, listed (one per line, sorted).
set(bench_programs
  batch_bench
  identify_bench
  robots_bench
  session_timing_bench
  trial_read_bench
)
list(TRANSFORM bench_programs APPEND .cpp OUTPUT_VARIABLE bench_sources)
rapid_check_listed("benchmark programs" ${CMAKE_CURRENT_SOURCE_DIR} "*_bench.cpp" ${bench_sources})
foreach(name ${bench_programs})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE rapid_app benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE RAPID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  rapid_target_defaults(${name})
endforeach()
