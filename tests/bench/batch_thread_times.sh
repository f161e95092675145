#!/usr/bin/env bash
# Where each thread of a `rapid batch` run spends its wall time (docs/benchmarks.md, "Batch",
# fifth pass), from the scheduler's own switch events (`perf sched record`, needs root or
# kernel.perf_event_paranoid <= 1): per thread its CPU time ("run"), the time it was runnable
# but waited for a CPU ("runnable": preempted, or woken and not yet running: the machine's load),
# the time it slept ("sleeping": an empty or full queue, a mutex) and the time it waited for the
# disk ("disk": uninterruptible, e.g. fsync), and when it started and ended after the process
# started. Unlike schedstat (run_queue_wait.sh) this separates sleeping from waiting for the disk
# and misses no thread's last 0.1 s.
# Usage: tests/bench/batch_thread_times.sh RAPID TRIALS_DIR [JOBS=2]
set -euo pipefail
[ $# -ge 2 ] || {
  echo "usage: $0 RAPID TRIALS_DIR [JOBS]" >&2
  exit 2
}
rapid=$1
trials=$2
jobs=${3:-2}
cd "$(dirname "$0")/../.."
work=$(mktemp -d "${TMPDIR:-/tmp}/rapid-batch-threads.XXXXXX")
trap 'rm -rf "$work"' EXIT
echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
perf sched record -q -o "$work/sched.data" -- "$rapid" batch "$trials" --lot threads \
  --rig fixtures/rig/rapid-rig.json --db "$work/threads.db" --jobs "$jobs" >/dev/null 2>"$work/err"
tail -1 "$work/err"
perf sched timehist -i "$work/sched.data" --state 2>/dev/null | grep ' rapid\[' | /usr/bin/python3 -c '
import collections, sys
# timehist columns: time, cpu, task, wait time (ms: since the thread last ran), scheduling
# delay (ms: woken until running), run time (ms), state the thread left the CPU in.
# A row'"'"'s wait belongs to the state of the thread'"'"'s previous row: R preempted, S sleeping,
# D disk.
totals = collections.defaultdict(lambda: collections.defaultdict(float))
previous, first, last = {}, {}, {}
for line in sys.stdin:
    f = line.split()
    if len(f) < 7:
        continue
    t, task = float(f[0]), f[2]
    wait, delay, run, state = float(f[3]), float(f[4]), float(f[5]), f[6]
    first.setdefault(task, t - (wait + delay + run) / 1000)
    last[task] = t
    x = totals[task]
    x["run"] += run
    x["runnable"] += delay
    kind = {"R": "runnable", "S": "sleeping", "D": "disk"}.get(previous.get(task, ""), "other")
    x[kind] += wait
    previous[task] = state
main = min(first, key=first.get)
for task in sorted(totals, key=first.get):
    x = totals[task]
    print("%-18s run %5.0f ms, runnable %5.0f, sleeping %5.0f, disk %4.0f, other %3.0f;"
          " from +%4.0f to +%5.0f ms" % (task, x["run"], x["runnable"], x["sleeping"],
          x["disk"], x["other"], (first[task] - first[main]) * 1e3,
          (last[task] - first[main]) * 1e3))
'
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
