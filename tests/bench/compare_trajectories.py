#!/usr/bin/env python3
"""Compares two directories of robots_traj_dump CSVs (t, q..., qd... per row) sample by sample:
prints per file the number of samples and max |dq|, max |dqd|; exit 1 if a file is missing, the
sample counts differ or max |dq| exceeds --tolerance (docs/benchmarks.md, issue 15)."""
import argparse
import csv
import os
import sys


def read(path):
    with open(path, newline="") as f:
        return [[float(x) for x in row] for row in csv.reader(f) if row]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--tolerance", type=float, default=1e-9, help="max |dq| allowed (default 1e-9)")
    ap.add_argument("--until", type=float, default=None, help="compare samples with t <= this only")
    a = ap.parse_args()
    names = sorted(n for n in os.listdir(a.before) if n.endswith(".csv"))
    if not names:
        print(f"no CSV files in {a.before}", file=sys.stderr)
        return 1
    failed = False
    for name in names:
        other = os.path.join(a.after, name)
        if not os.path.exists(other):
            print(f"{name}: missing in {a.after}")
            failed = True
            continue
        x, y = read(os.path.join(a.before, name)), read(other)
        note = ""
        if len(x) != len(y):
            note = f" (sample counts differ: {len(x)} vs {len(y)})"
            failed = True
        dq = dqd = 0.0
        n = 0
        for rx, ry in zip(x, y):
            if a.until is not None and rx[0] > a.until + 1e-12:
                break
            half = (len(rx) - 1) // 2
            dq = max([dq] + [abs(u - v) for u, v in zip(rx[1:1 + half], ry[1:1 + half])])
            dqd = max([dqd] + [abs(u - v) for u, v in zip(rx[1 + half:], ry[1 + half:])])
            n += 1
        flag = "" if dq <= a.tolerance else "  EXCEEDS"
        failed = failed or dq > a.tolerance
        print(f"{name:40s} {n:6d} samples  max|dq| {dq:.3g}  max|dqd| {dqd:.3g}{flag}{note}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
