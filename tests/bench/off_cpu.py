#!/usr/bin/env python3
"""Where each thread of a run spent its time off the CPU (docs/benchmarks.md, "thirteenth
session"), from a `perf script` dump of `perf record -e sched:sched_switch -g`.

Each switch away from a thread is classed by its state and its kernel stack: waiting for a file's
pages to be read (D, under filemap_read), for a sync (D, under a *sync* function), for mmap_lock
(D, rwsem), other D; sleeping on a condition variable or a mutex (S); preempted (R). The time
until the thread runs again is summed per thread and class.

Usage:
  perf record -e sched:sched_switch -g -o sw.data -- BUILD/app/rapid batch LOT --lot s \
      --rig fixtures/rig/rapid-rig.json --db /tmp/s.db --jobs 2
  perf script -i sw.data > sw.txt
  tests/bench/off_cpu.py sw.txt
"""
import collections
import re
import sys

HEADER = re.compile(r" (\d+\.\d+): sched:sched_switch: prev_comm=(\S+) prev_pid=(\d+) "
                    r"prev_prio=\d+ prev_state=(\S+) ==> next_comm=(\S+) next_pid=(\d+)")


def classify(state, stack):
    if state.startswith("D"):
        if "rwsem_down" in stack:
            return "D mmap_lock"
        if "filemap_read" in stack:
            return "D reading a file"
        if "sync" in stack:
            return "D a sync"
        return "D other"
    if state.startswith("S"):
        if "cond_wait" in stack:
            return "S condition variable"
        if "lll_lock" in stack:
            return "S mutex"
        return "S other (futex, poll)"
    return "R preempted"


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    switched_out = {}  # tid -> (time, class)
    total = collections.defaultdict(float)
    count = collections.Counter()
    names = {}
    for event in open(sys.argv[1], encoding="utf-8", errors="replace").read().split("\n\n"):
        lines = event.strip().split("\n")
        m = HEADER.search(lines[0]) if lines else None
        if not m:
            continue
        t = float(m.group(1))
        prev, state, nxt = m.group(3), m.group(4), m.group(6)
        names.setdefault(prev, m.group(2))
        stack = " ".join(line.split()[1] for line in lines[1:] if len(line.split()) > 1)
        switched_out[prev] = (t, classify(state, stack))
        if nxt in switched_out:
            t0, kind = switched_out.pop(nxt)
            total[(nxt, kind)] += t - t0
            count[(nxt, kind)] += 1
    for (tid, kind) in sorted(total):
        print(f"{names.get(tid, '?')}[{tid}] {kind}: {total[(tid, kind)] * 1000:.1f} ms "
              f"in {count[(tid, kind)]} waits")
    return 0


if __name__ == "__main__":
    sys.exit(main())
