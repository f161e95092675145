#!/usr/bin/env bash
# Configurations of `rapid batch` alternated round after round on one lot (docs/benchmarks.md,
# "thirteenth session"): a fresh database each run, the wall and CPU time of each, then each
# configuration's mean. A configuration is a binary and optionally environment variables, so
# that a temporary knob can be compared with the build it lives in. Runs that end with exit 3
# (a file of the lot was malformed; the rest stored) count; any other failure stops.
#
# Usage: tests/bench/batch_alternate.sh LOT_DIR LABEL=RAPID[:VAR=VALUE[:VAR=VALUE...]] ...
#   ROUNDS=4   rounds (each runs every configuration once, in the order given)
#   JOBS=2     --jobs
#   RIG=FILE   the rig calibration (default fixtures/rig/rapid-rig.json)
# Example: tests/bench/batch_alternate.sh /tmp/lots/lot1000 main=/tmp/rapid-main new=build/app/rapid
set -euo pipefail
source "$(dirname "$0")/lot_script.sh"
lot_script_args 2 "$@"
lot=$1
shift
rounds=${ROUNDS:-4}
jobs=${JOBS:-2}
lot_script_lot "$lot"
lot_script_workdir alternate
cat "$lot"/* >/dev/null  # into the page cache
: >"$work/results"
for _ in $(seq 1 "$rounds"); do
  for cfg in "$@"; do
    label=${cfg%%=*}
    rest=${cfg#*=}
    bin=${rest%%:*}
    envs=()
    if [[ $rest == *:* ]]; then IFS=: read -r -a envs <<<"${rest#*:}"; fi
    [ -x "$bin" ] || { echo "not an executable: $bin" >&2; exit 2; }
    rm -f "$work"/x.db*
    load=$(cut -d' ' -f1 /proc/loadavg)
    set +e
    env "${envs[@]}" /usr/bin/time -f "%e %U %S %M" -o "$work/t" "$bin" batch "$lot" --lot b \
      --rig "$rig" --db "$work/x.db" --jobs "$jobs" >/dev/null 2>"$work/err"
    rc=$?
    set -e
    if [ "$rc" != 0 ] && [ "$rc" != 3 ]; then
      echo "$label: exit $rc" >&2
      tail -3 "$work/err" >&2
      exit 1
    fi
    read -r wall user sys rss < <(tail -1 "$work/t")
    cpu=$(awk -v u="$user" -v s="$sys" 'BEGIN {printf "%.2f", u + s}')
    echo "$label $wall $cpu" >>"$work/results"
    echo "$(date -u +%H:%M:%S) $label load $load exit $rc wall $wall s cpu $cpu s max RSS $rss KB" \
      "database $(stat -c %s "$work/x.db") B"
  done
done
for cfg in "$@"; do
  label=${cfg%%=*}
  awk -v k="$label" '$1 == k {n++; w += $2; c += $3; list = list " " $2}
    END {printf "%s: mean wall %.3f s (%s ), mean CPU %.3f s\n", k, w / n, list, c / n}' \
    "$work/results"
done
