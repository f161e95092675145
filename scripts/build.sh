#!/usr/bin/env bash
# Configures and builds rapid. Usage: scripts/build.sh [--sanitize]
#   default     Release build in build/
#   --sanitize  RelWithDebInfo build with ASan+UBSan in build-asan/
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir=build
cmake_args=(-DCMAKE_BUILD_TYPE=Release)
if [ "${1:-}" = "--sanitize" ]; then
  build_dir=build-asan
  cmake_args=(-DCMAKE_BUILD_TYPE=RelWithDebInfo -DRAPID_SANITIZE=ON)
fi
cmake -S . -B "$build_dir" -G Ninja "${cmake_args[@]}" >/dev/null
cmake --build "$build_dir" -j"$(nproc)"
