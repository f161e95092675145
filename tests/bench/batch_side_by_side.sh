#!/usr/bin/env bash
# Side by side on the same lot (docs/benchmarks.md, "Issue 15, twelfth session"): `rapid batch`
# of build A and of build B alternated (A B, then B A, ...), a fresh database each run, and the
# Python peer (tests/bench/peer/batch_peer.py) after every second pair; then each build's mean
# wall and CPU, samples/s, and the ratio of each peer run to the mean of the two runs of B just
# before it, and the ratio of the peer's mean to each build's. The machine's speed drifts by the
# minute, so only alternated runs are compared, and the load average is printed with each run.
#
# Usage: tests/bench/batch_side_by_side.sh LOT_DIR RAPID_A RAPID_B [PAIRS=8] [JOBS=2]
#   RAPID_A, RAPID_B  two `rapid` binaries (e.g. main's build and a branch's); the same path
#                     twice measures the noise
#   PEER=0            no peer runs
#   RIG=FILE          the rig calibration (default fixtures/rig/rapid-rig.json)
# Prints one line per run, then the summary. Exit 1 if a run fails.
set -euo pipefail
source "$(dirname "$0")/lot_script.sh"
lot_script_args 3 "$@"
lot=$1
rapid_a=$2
rapid_b=$3
pairs=${4:-8}
jobs=${5:-2}
lot_script_binary "$rapid_a"
lot_script_binary "$rapid_b"
lot_script_lot "$lot"
lot_script_workdir side-by-side

samples=$(cat "$lot"/*.csv | grep -cv '^#\|^time_s')  # also brings the lot into the page cache
echo "lot $lot: $samples samples; A $rapid_a; B $rapid_b; $pairs pairs, --jobs $jobs"

results="$work/results"
: >"$results"
# run LABEL BIN: one timed batch into a fresh database; appends "LABEL wall cpu rss bytes".
run() {
  rm -f "$work"/x.db*
  local load
  load=$(cut -d' ' -f1 /proc/loadavg)
  if ! /usr/bin/time -f "%e %U %S %M" -o "$work/t" "$2" batch "$lot" --lot bench --rig "$rig" \
    --db "$work/x.db" --jobs "$jobs" >/dev/null 2>"$work/err"; then
    echo "run $1 failed:" >&2
    tail -3 "$work/err" >&2
    exit 1
  fi
  local wall user sys rss
  read -r wall user sys rss <"$work/t"
  local cpu bytes
  cpu=$(awk -v u="$user" -v s="$sys" 'BEGIN {printf "%.2f", u + s}')
  bytes=$(stat -c %s "$work/x.db")
  echo "$1 $wall $cpu $rss $bytes" >>"$results"
  echo "$(date -u +%H:%M:%S) $1 load $load wall $wall s cpu $cpu s max RSS $rss KB" \
    "database $bytes B"
}
peer() {
  local load
  load=$(cut -d' ' -f1 /proc/loadavg)
  /usr/bin/time -f "%e %U %S" -o "$work/t" /usr/bin/python3 tests/bench/peer/batch_peer.py \
    "$lot" >/dev/null 2>"$work/err" || { echo "peer failed" >&2; exit 1; }
  local wall user sys
  read -r wall user sys <"$work/t"
  # the ratio to the two B runs just before
  local b_mean
  b_mean=$(grep '^B ' "$results" | tail -2 | awk '{s += $2} END {print s / NR}')
  echo "peer $wall $b_mean" >>"$results"
  echo "$(date -u +%H:%M:%S) peer load $load wall $wall s: $(awk -v p="$wall" -v b="$b_mean" 'BEGIN {printf "%.1f", p / b}')x" \
    "B's last two runs"
}
for i in $(seq 1 "$pairs"); do
  if [ $((i % 2)) = 1 ]; then run A "$rapid_a"; run B "$rapid_b"; else run B "$rapid_b"; run A "$rapid_a"; fi
  if [ "${PEER:-1}" != 0 ] && [ $((i % 2)) = 0 ]; then peer; fi
done
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
awk -v samples="$samples" '
  $1 == "A" || $1 == "B" {
    n[$1]++; wall[$1] += $2; cpu[$1] += $3
    if (!($1 in best) || $2 < best[$1]) best[$1] = $2
    bytes[$1] = $5
  }
  $1 == "peer" { np++; ratio = $2 / $3; if (np == 1 || ratio < rmin) rmin = ratio
                 if (np == 1 || ratio > rmax) rmax = ratio; peer_wall += $2 }
  END {
    for (b = 0; b < 2; b++) {
      k = b == 0 ? "A" : "B"
      if (!(k in n)) continue
      printf "%s: mean wall %.3f s, mean CPU %.3f s, %.2f M samples/s on the mean (%.2f M best), %.2f B/sample\n",
        k, wall[k] / n[k], cpu[k] / n[k], samples / (wall[k] / n[k]) / 1e6, samples / best[k] / 1e6,
        bytes[k] / samples
    }
    if (np > 0) {
      printf "peer / B: %.1f-%.1fx over %d peer runs\n", rmin, rmax, np
      # The ratio of the means: each run of either side is one sample of how fast the machine ran
      # in those minutes, and the mean over all of them moves less than any one pair.
      for (b = 0; b < 2; b++) {
        k = b == 0 ? "A" : "B"
        if (k in n) printf "mean peer / mean %s: %.1fx\n", k, (peer_wall / np) / (wall[k] / n[k])
      }
    }
  }' "$results"
