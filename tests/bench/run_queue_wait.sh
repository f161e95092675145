#!/usr/bin/env bash
# Where a command's wall time goes, per thread: CPU time, time spent runnable but waiting for a
# CPU (the scheduler's run queue: other processes' load), and the rest (blocked: I/O, fsync,
# locks, an empty queue). Read from /proc/PID/task/TID/schedstat every 0.1 s while the command
# runs, so a thread's last 0.1 s may be missing (docs/benchmarks.md, "Batch").
# Usage: tests/bench/run_queue_wait.sh CMD [ARGS...]   (CMD's stdout and stderr are discarded)
set -euo pipefail
[ $# -ge 1 ] || {
  echo "usage: $0 CMD [ARGS...]" >&2
  exit 2
}
"$@" >/dev/null 2>&1 &
pid=$!
declare -A stat name
start=$(date +%s.%N)
while kill -0 "$pid" 2>/dev/null; do
  for t in /proc/"$pid"/task/*; do
    tid=${t##*/}
    if s=$(cat "$t/schedstat" 2>/dev/null); then
      stat[$tid]=$s
      name[$tid]=$(cat "$t/comm" 2>/dev/null || echo '?')
    fi
  done
  sleep 0.1
done
set +e
wait "$pid"
rc=$?
set -e
wall=$(echo "$(date +%s.%N) - $start" | bc)
echo "exit $rc, wall $wall s, load average now $(cut -d' ' -f1-3 /proc/loadavg)"
total_cpu=0
total_wait=0
for tid in "${!stat[@]}"; do
  read -r cpu_ns wait_ns slices <<<"${stat[$tid]}"
  cpu=$(echo "scale=2; $cpu_ns / 1000000000" | bc)
  wait_s=$(echo "scale=2; $wait_ns / 1000000000" | bc)
  total_cpu=$(echo "$total_cpu + $cpu" | bc)
  total_wait=$(echo "$total_wait + $wait_s" | bc)
  echo "thread $tid (${name[$tid]}): CPU $cpu s, waiting for a CPU $wait_s s, $slices slices"
done
echo "all threads: CPU $total_cpu s, waiting for a CPU $total_wait s"
exit "$rc"
