#!/usr/bin/env bash
# Configures and builds rapid. Usage: scripts/build.sh [--sanitize]
#   default     Release build in build/
#   --sanitize  ASan+UBSan build in build-asan/ (-O1 -g1: line tables for stack traces; the
#               usual sanitizer setting, and it keeps the heavy Eigen units quick to compile)
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=build
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
if [ "${1:-}" = "--sanitize" ]; then
  build_dir=build-asan
  cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1"
              "-DCMAKE_C_FLAGS_RELWITHDEBINFO=-O1 -g1" -DRAPID_SANITIZE=ON)
fi
cmake -S . -B "$build_dir" -G Ninja "${cmake_args[@]}" >/dev/null
cmake --build "$build_dir" -j"$(nproc)"
