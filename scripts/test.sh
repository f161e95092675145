#!/usr/bin/env bash
# Sets up a fresh Debian machine, builds rapid and runs every test suite.
# Usage: scripts/test.sh [--sanitize]   (--sanitize: the ASan+UBSan pass, in build-asan/)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh "$@"
build_dir=build
[ "${1:-}" = "--sanitize" ] && build_dir=build-asan
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
ctest --test-dir "$build_dir" --output-on-failure -j"$(nproc)"
