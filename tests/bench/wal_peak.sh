#!/usr/bin/env bash
# The largest the write-ahead log's file grows during one `rapid batch` (docs/benchmarks.md,
# "fourteenth session"): the batch into a fresh database, the log's size sampled every 3 ms.
#
# Usage: tests/bench/wal_peak.sh LOT_DIR RAPID [RUNS=2]
#   RIG=FILE   the rig calibration (default fixtures/rig/rapid-rig.json)
# Prints one line per run: the peak in bytes, and the batch's exit code.
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ $# -lt 2 ]; then
  sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
fi
lot=$1
rapid=$2
runs=${3:-2}
rig=${RIG:-fixtures/rig/rapid-rig.json}
[ -d "$lot" ] || { echo "not a folder: $lot" >&2; exit 2; }
[ -x "$rapid" ] || { echo "not an executable: $rapid" >&2; exit 2; }
work=$(mktemp -d "${TMPDIR:-/tmp}/rapid-wal-peak.XXXXXX")
trap 'rm -rf "$work"' EXIT
for run in $(seq 1 "$runs"); do
  rm -f "$work"/w.db*
  "$rapid" batch "$lot" --lot peak --rig "$rig" --db "$work/w.db" --jobs 2 >/dev/null 2>&1 &
  pid=$!
  peak=0
  while kill -0 "$pid" 2>/dev/null; do
    size=$(stat -c %s "$work/w.db-wal" 2>/dev/null || echo 0)
    [ "$size" -gt "$peak" ] && peak=$size
    sleep 0.003
  done
  code=0
  wait "$pid" || code=$?
  echo "run $run: log peak $peak B, exit $code"
done
