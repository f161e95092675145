#!/usr/bin/env bash
# The largest the write-ahead log's file grows during one `rapid batch` (docs/benchmarks.md,
# "fourteenth session"): the batch into a fresh database, the log's size sampled every 3 ms.
#
# Usage: tests/bench/wal_peak.sh LOT_DIR RAPID [RUNS=2]
#   RIG=FILE   the rig calibration (default fixtures/rig/rapid-rig.json)
# Prints one line per run: the peak in bytes, and the batch's exit code.
set -euo pipefail
source "$(dirname "$0")/lot_script.sh"
lot_script_args 2 "$@"
lot=$1
rapid=$2
runs=${3:-2}
lot_script_lot "$lot"
lot_script_binary "$rapid"
lot_script_workdir wal-peak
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
