#!/usr/bin/env bash
# Configures and builds rapid. Usage: scripts/build.sh [--sanitize | --no-comedi]
#   default      Release build in build/ (comedi backend, benchmarks)
#   --sanitize   ASan+UBSan build in build-asan/, compiled with clang (-O1 -g1: line tables
#                for stack traces; the test suites' own code at -O0, the libraries shared so
#                that they keep their -O1 code: cmake/Rapid.cmake), the test suites only: the
#                benchmarks and study programs are
#                run by hand from the Release build, and building them again instrumented only
#                costs CI time. clang because it compiles the instrumented code faster than GCC
#                (robots/lagrangian_switched.cpp 117.6 -> 77.3 CPU-s) and its UBSan checks more
#                (pointer overflow) and its warnings differ: a second compiler's view of the code
#                in every CI run (docs/benchmarks.md, "CI passes")
#   --no-comedi  build/ reconfigured with -DRAPID_WITH_COMEDI=OFF (what a machine without
#                libcomedi builds), no benchmarks. It reuses build/'s objects: only the daq
#                backend list, one test file and the links change. The default mode switches
#                build/ back.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=build
cmake_args=(-DCMAKE_BUILD_TYPE=Release -DRAPID_WITH_COMEDI=ON -DRAPID_BUILD_BENCHMARKS=ON)
case "${1:-}" in
  "") ;;
  --sanitize)
    build_dir=build-asan
    cmake_args=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++
                -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1"
                "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g1" -DRAPID_SANITIZE=ON
                -DRAPID_BUILD_BENCHMARKS=OFF)
    ;;
  --no-comedi)
    cmake_args=(-DCMAKE_BUILD_TYPE=Release -DRAPID_WITH_COMEDI=OFF -DRAPID_BUILD_BENCHMARKS=OFF)
    ;;
  *) echo "usage: scripts/build.sh [--sanitize | --no-comedi]" >&2; exit 2 ;;
esac
cmake -S . -B "$build_dir" -G Ninja "${cmake_args[@]}" >/dev/null
cmake --build "$build_dir" -j"$(nproc)"
