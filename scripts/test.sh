#!/usr/bin/env bash
# Sets up a fresh Debian machine, builds rapid and runs every test suite.
# Usage: scripts/test.sh [--sanitize | --no-comedi]   (see scripts/build.sh)
#   --sanitize   the ASan+UBSan pass, in build-asan/: every suite of our C++ code, without the
#                tests whose subject is not that code (the OpenSCAD renders, the
#                install-and-consume test, the reports opened in Chromium and the scipy peers'
#                agreement, all run by the default pass), and the peak-memory test of a long
#                `rapid run` (RunMemory: it measures the resident set, which under ASan is the
#                sanitizer's allocator, shadow and quarantine; its 1,200 s sweep took 82 s there.
#                The sanitizer pass runs `rapid run` in the other CLI tests)
#   --no-comedi  build/ without the comedi backend: checks that nothing built includes
#                comedilib.h or links libcomedi, then runs the suites whose code the option can
#                change: every suite that links the daq library (daq, ident, store, app, hil)
#                and every test that runs the rebuilt `rapid` (robots_tests' Cli.* too). Not
#                run again: the tests of code that never sees the option (base, plot, robots,
#                robots_alloc: the reconfiguration recompiles none of their objects or libraries),
#                the CAD (mechanical), the install-and-consume test of the Qt-free libraries and
#                the reports opened in Chromium, all run by the default pass
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh "$@"
build_dir=build
[ "${1:-}" = "--sanitize" ] && build_dir=build-asan
ctest_args=()
more_ctest_args=()  # a second selection, run after the first
if [ "${1:-}" = "--no-comedi" ]; then
  # The targets of this configuration whose recorded dependencies include comedilib.h (the
  # deps log still remembers objects of the comedi configuration, so only current targets count).
  current=$(ninja -C "$build_dir" -t targets all | sed 's/: .*//')
  offenders=$(ninja -C "$build_dir" -t deps | awk '
    /^[^ ].*: #deps/ { target = $1; sub(/:$/, "", target); next }
    /comedilib\.h/ { print target }' | sort -u | grep -Fxf <(printf '%s\n' "$current") || true)
  if [ -n "$offenders" ]; then
    echo "test.sh --no-comedi: built with comedilib.h: $offenders" >&2
    exit 1
  fi
  if ldd "$build_dir/app/rapid" | grep -q comedi; then
    echo "test.sh --no-comedi: rapid links libcomedi" >&2
    exit 1
  fi
  echo "test.sh --no-comedi: no target includes comedilib.h or links libcomedi"
  ctest_args=(-LE '^(consumer|base|plot|robots|robots_alloc|mechanical)$' -E '^report\.browser$')
  more_ctest_args=(-L '^robots$' -R '^Cli\.')
fi
if [ "${1:-}" = "--sanitize" ]; then
  ctest_args=(-LE '^(consumer|report|bench)$' -E '^(mechanical\.render\.|RunMemory\.)')
fi
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
# The suites' temporary files go to a directory of this run's own, which must be empty at the
# end: a test that leaves a file behind fails the run (each run left 24 directories in /tmp
# until the USB bench tests got tests/temp_dir.h).
scratch=$(mktemp -d "${TMPDIR:-/tmp}/rapid-test.XXXXXX")
trap 'rm -rf "$scratch"' EXIT
TMPDIR=$scratch ctest --test-dir "$build_dir" --output-on-failure -j"$(nproc)" "${ctest_args[@]}"
if [ ${#more_ctest_args[@]} -ne 0 ]; then
  TMPDIR=$scratch ctest --test-dir "$build_dir" --output-on-failure -j"$(nproc)" "${more_ctest_args[@]}"
fi
if [ -n "$(ls -A "$scratch")" ]; then
  echo "test.sh: the tests left these in their temporary directory:" >&2
  (cd "$scratch" && find . -mindepth 1 -maxdepth 2 | sort | head -40) >&2
  exit 1
fi
