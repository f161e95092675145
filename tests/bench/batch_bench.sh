#!/usr/bin/env bash
# End-to-end batch benchmark (docs/benchmarks.md, "## Batch"): generates N simulated sweep trials
# of 6,000-12,000 samples (not committed), then times `rapid batch` over them: read, identify and
# store, with the rig calibration, into a fresh database.
# Usage: tests/bench/batch_bench.sh [BUILD_DIR=build] [N=1000] [JOBS=nproc]
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build}
n=${2:-1000}
jobs=${3:-$(nproc)}
work=$(mktemp -d "${TMPDIR:-/tmp}/rapid-batch-bench.XXXXXX")
trap 'rm -rf "$work"' EXIT

gen_start=$(date +%s.%N)
"$build/tests/bench/batch_bench" generate "$work/trials" "$n" 1
gen_end=$(date +%s.%N)
rows=$(cat "$work"/trials/*.csv | grep -cv '^#\|^time_s')
bytes=$(cat "$work"/trials/*.csv | wc -c)
echo "generated $n trials, $rows samples, $bytes bytes in $(echo "$gen_end - $gen_start" | bc) s"
echo "machine: $(nproc) cores, load average before the run: $(cut -d' ' -f1-3 /proc/loadavg)"

start=$(date +%s.%N)
set +e
"$build/app/rapid" batch "$work/trials" --lot bench --rig fixtures/rig/rapid-rig.json \
  --db "$work/bench.db" --jobs "$jobs" >"$work/summary.txt" 2>"$work/batch.err"
rc=$?
set -e
end=$(date +%s.%N)
tail -1 "$work/batch.err"
elapsed=$(echo "$end - $start" | bc)
echo "rapid batch exit $rc, wall $elapsed s (process start to exit), jobs $jobs"
echo "end to end: $(echo "scale=1; $n / $elapsed" | bc) trials/s, $(echo "scale=0; $rows / $elapsed" | bc) samples/s"
echo "database: $(du -h "$work/bench.db" | cut -f1)"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
head -14 "$work/summary.txt"
exit $rc
