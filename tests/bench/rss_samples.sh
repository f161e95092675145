#!/usr/bin/env bash
# A command's memory over its run (docs/benchmarks.md, "Issue 15, sixteenth session"): its
# resident set and the anonymous part of it (the heap, the stacks; not the mapped libraries),
# from /proc/PID/smaps_rollup every INTERVAL seconds, one line a sample, then the largest of
# each and the command's own max RSS (GNU time's %M, which counts the peak between samples too).
#
# Usage: INTERVAL=0.1 tests/bench/rss_samples.sh COMMAND [ARGS...]   (COMMAND's output discarded)
# Prints "t_s rss_kb anon_kb" lines; exit status: the command's.
set -euo pipefail
if [ $# -eq 0 ]; then
  sed -n '2,8p' "$0" >&2
  exit 2
fi
interval=${INTERVAL:-0.1}
time_out=$(mktemp)
trap 'rm -f "$time_out"' EXIT
/usr/bin/time -f "%M" -o "$time_out" "$@" >/dev/null 2>&1 &
pid=$!
sleep 0.05
# The time process's child is the command.
child=$(pgrep -P "$pid" | head -1 || true)
start=$(date +%s.%N)
max_rss=0
max_anon=0
while [ -n "$child" ] && [ -r "/proc/$child/smaps_rollup" ]; do
  read -r rss anon < <(awk '/^Rss:/ {r = $2} /^Anonymous:/ {a = $2} END {print r + 0, a + 0}' \
    "/proc/$child/smaps_rollup" 2>/dev/null || echo "0 0")
  if [ "$rss" -gt 0 ]; then
    awk -v now="$(date +%s.%N)" -v start="$start" -v r="$rss" -v a="$anon" \
      'BEGIN { printf "%.2f %d %d\n", now - start, r, a }'
    [ "$rss" -gt "$max_rss" ] && max_rss=$rss
    [ "$anon" -gt "$max_anon" ] && max_anon=$anon
  fi
  sleep "$interval"
done
status=0
wait "$pid" || status=$?
echo "largest sample: rss $max_rss KB, anonymous $max_anon KB; max RSS (time) $(tail -1 "$time_out") KB"
exit "$status"
