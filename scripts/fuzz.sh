#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/, clang, ASan+UBSan) and runs each for a bounded time
# from its committed hostile corpus plus the valid files of its kind. Fails on any finding; the
# input that triggered it is left in build-fuzz/findings/ (add it to tests/fuzz/corpus/<target>/
# once fixed, so it is replayed forever after).
# Usage: scripts/fuzz.sh [seconds per target]   (default 30; .ci/run gives 20)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
scripts/install-deps.sh
CC=clang CXX=clang++ cmake -S tests/fuzz -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build-fuzz -j"$(nproc)"
mkdir -p build-fuzz/findings
export ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
declare -A valid=(
  [trial_file]="fixtures/trials fixtures/spindown"
  [motor_file]="fixtures/motors"
  [rig_file]="fixtures/rig"
  [rig_params]="mechanical"
  [channel_map]="electrical/channel-maps"
  [usb_protocol]=""
)
# One fuzzer per core at a time (each is a single process): the pass takes
# ceil(targets / cores) x seconds, not targets x seconds.
fuzz_one() {
  local target=$1
  local scratch="build-fuzz/corpus/$target"  # new inputs land here; the committed corpus stays as is
  mkdir -p "$scratch"
  local seeds=("tests/fuzz/corpus/$target")
  for d in ${valid[$target]}; do seeds+=("$d"); done
  build-fuzz/fuzz_"$target" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -max_len=262144 -print_final_stats=1 -artifact_prefix="build-fuzz/findings/$target-" \
    "$scratch" "${seeds[@]}" >"build-fuzz/$target.log" 2>&1
}
targets=(trial_file motor_file rig_file rig_params channel_map usb_protocol)
cores=$(nproc)
declare -A pid_of=()
failed=()
for ((i = 0; i < ${#targets[@]}; i += cores)); do
  for target in "${targets[@]:i:cores}"; do
    echo "fuzz: $target for ${seconds} s"
    fuzz_one "$target" &
    pid_of[$target]=$!
  done
  for target in "${targets[@]:i:cores}"; do
    if ! wait "${pid_of[$target]}"; then
      failed+=("$target")
      tail -40 "build-fuzz/$target.log"
    else
      echo "fuzz: $target: $(grep -E "stat::number_of_executed_units" "build-fuzz/$target.log" | tail -1)"
    fi
  done
done
if [ ${#failed[@]} -ne 0 ]; then
  echo "fuzz: findings in ${failed[*]} (inputs in build-fuzz/findings/)" >&2
  exit 1
fi
echo "fuzz: no findings"
