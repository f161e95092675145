#!/usr/bin/env bash
# End-to-end batch benchmark (docs/benchmarks.md, "## Batch"): N simulated sweep trials of
# 6,001-12,001 samples (generated, not committed), then, on the same files, side by side:
#   rapid batch   read, parse, identify with the rig calibration, store trial and result into a
#                 fresh database, lot summary
#   the peer      tests/bench/peer/batch_peer.py: numpy + pandas, the paper's plain pipeline
#                 (eq. 4.2, 4.3), read-only, no store
# and prints both wall times, CPU times, peak memory (max RSS), the ratio, and the database's
# bytes per sample.
# Usage: tests/bench/batch_bench.sh [BUILD_DIR=build] [N=1000] [JOBS=nproc]
#   TRIALS=DIR  generate into DIR and keep it (reused when it already holds N trials)
#   PEER=0      skip the peer
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${1:-build}
n=${2:-1000}
jobs=${3:-$(nproc)}
work=$(mktemp -d "${TMPDIR:-/tmp}/rapid-batch-bench.XXXXXX")
trap 'rm -rf "$work"' EXIT
trials=${TRIALS:-$work/trials}

have=0
[ -d "$trials" ] && have=$(find "$trials" -maxdepth 1 -name '*.csv' | wc -l)
if [ "$have" -ne "$n" ]; then
  rm -rf "$trials"
  gen_start=$(date +%s.%N)
  "$build/tests/bench/batch_bench" generate "$trials" "$n" 1
  echo "generated $n trials in $(echo "$(date +%s.%N) - $gen_start" | bc) s"
fi
rows=$(cat "$trials"/*.csv | grep -cv '^#\|^time_s')
bytes=$(cat "$trials"/*.csv | wc -c)
echo "lot: $n trials, $rows samples, $bytes CSV bytes; machine: $(nproc) cores"

# timed PREFIX OUT ERR CMD...: runs CMD (stdout to OUT, stderr to ERR) under /usr/bin/time -v,
# sets <prefix>_wall/_cpu/_rss/_rc.
timed() {
  local prefix=$1 out=$2 err=$3
  shift 3
  local log="$work/$prefix.time"
  echo "load average before $prefix: $(cut -d' ' -f1-3 /proc/loadavg)"
  set +e
  /usr/bin/time -v -o "$log" "$@" >"$out" 2>"$err"
  local rc=$?
  set -e
  local wall user sys
  wall=$(grep 'Elapsed (wall clock)' "$log" | awk -F': ' '{print $2}' |
    awk -F: '{ if (NF == 3) print $1*3600 + $2*60 + $3; else print $1*60 + $2 }')
  user=$(grep 'User time' "$log" | awk -F': ' '{print $2}')
  sys=$(grep 'System time' "$log" | awk -F': ' '{print $2}')
  printf -v "${prefix}_wall" '%s' "$wall"
  printf -v "${prefix}_cpu" '%s' "$(echo "$user + $sys" | bc)"
  printf -v "${prefix}_rss" '%s' "$(grep 'Maximum resident' "$log" | awk -F': ' '{print $2}')"
  printf -v "${prefix}_rc" '%s' "$rc"
}

timed rapid "$work/summary.txt" "$work/batch.err" "$build/app/rapid" batch "$trials" --lot bench \
  --rig fixtures/rig/rapid-rig.json --db "$work/bench.db" --jobs "$jobs"
tail -1 "$work/batch.err"
db_bytes=$(stat -c %s "$work/bench.db")
echo "rapid batch: exit $rapid_rc, wall $rapid_wall s, CPU $rapid_cpu s, max RSS $rapid_rss KB," \
  "$(echo "scale=0; $rows / $rapid_wall" | bc) samples/s end to end, jobs $jobs"
echo "database: $db_bytes bytes, $(echo "scale=2; $db_bytes / $rows" | bc) bytes per sample"
if [ "${PEER:-1}" != 0 ]; then
  timed peer "$work/peer.txt" "$work/peer.err" /usr/bin/python3 tests/bench/peer/batch_peer.py \
    "$trials"
  tail -1 "$work/peer.err"
  echo "peer: exit $peer_rc, wall $peer_wall s, CPU $peer_cpu s, max RSS $peer_rss KB"
  echo "ratio peer/rapid: wall $(echo "scale=2; $peer_wall / $rapid_wall" | bc)x," \
    "CPU $(echo "scale=2; $peer_cpu / $rapid_cpu" | bc)x"
fi
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
head -14 "$work/summary.txt"
exit "$rapid_rc"
