#!/usr/bin/env python3
"""How busy each thread of a run was, in time bins (docs/benchmarks.md, "thirteenth session"),
from `perf sched timehist`: each line's run time is spread over the bins it covers, and each
bin prints every thread's share of one CPU and their total (two cores: at most 200 %). The last
line sums the cores' idle time (docs/benchmarks.md, "sixteenth session") in three parts: the
start (the bins before the first one at three quarters of all cores or more), the end (the bins
after the last such one) and the middle.

Usage:
  perf sched record -o sched.data -- BUILD/app/rapid batch LOT --lot s \\
      --rig fixtures/rig/rapid-rig.json --db /tmp/s.db --jobs 2
  perf sched timehist -i sched.data > timehist.txt
  tests/bench/sched_timeline.py timehist.txt [BIN_S=0.05] [COMMAND=rapid]
"""
import collections
import os
import sys


def main():
    if len(sys.argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    bin_s = float(sys.argv[2]) if len(sys.argv) > 2 else 0.05
    command = sys.argv[3] if len(sys.argv) > 3 else "rapid"
    runs = []  # (end time s, thread, run time s)
    for line in open(sys.argv[1], encoding="utf-8", errors="replace").read().splitlines()[3:]:
        fields = line.split()
        if len(fields) < 6:
            continue
        try:
            end, run_s = float(fields[0]), float(fields[-1]) / 1000
        except ValueError:
            continue
        thread = " ".join(fields[2:-3])
        if command in thread:
            runs.append((end, thread, run_s))
    if not runs:
        print(f"no run of a thread named like '{command}'", file=sys.stderr)
        return 1
    start = min(end - run_s for end, _, run_s in runs)
    bins = int((max(end for end, _, _ in runs) - start) / bin_s) + 1
    busy = collections.defaultdict(lambda: [0.0] * bins)
    for end, thread, run_s in runs:
        t = end - run_s
        while t < end - 1e-9:
            b = min(int((t - start) / bin_s), bins - 1)
            piece = max(min(end, start + (b + 1) * bin_s) - t, 1e-9)
            busy[thread][b] += piece
            t += piece
    threads = sorted(busy)
    print("span %.3f s; columns: %s" % (bins * bin_s, ", ".join(threads)))
    for b in range(bins):
        shares = [busy[k][b] / bin_s * 100 for k in threads]
        print("%6.2f s " % (b * bin_s) + " ".join("%5.0f" % x for x in shares) +
              "   total %4.0f %%" % sum(shares))
    for k in threads:
        print("%s: %.3f s on a CPU" % (k, sum(busy[k])))
    cores = os.cpu_count() or 1
    total = [sum(busy[k][b] for k in threads) for b in range(bins)]
    full = [b for b in range(bins) if total[b] >= 0.75 * cores * bin_s]
    if full:
        def idle(part):
            return sum(cores * bin_s - total[b] for b in part)
        head, tail = range(full[0]), range(full[-1] + 1, bins)
        middle = range(full[0], full[-1] + 1)
        print("idle of %d cores: start %.3f s long, %.3f core-s; middle %.3f s, %.3f core-s; "
              "end %.3f s, %.3f core-s" % (cores, len(head) * bin_s, idle(head),
                                           len(middle) * bin_s, idle(middle),
                                           len(tail) * bin_s, idle(tail)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
