#!/usr/bin/env python3
"""Runs two robots_bench binaries (before and after a change) alternately in one invocation and
prints, per benchmark, the best CPU and wall time of each over the rounds, simulated seconds per
CPU second and the speed-up (docs/benchmarks.md, issue 15). Interleaving keeps both exposed to the
same machine load; the best of several rounds is the least disturbed one."""
import argparse
import json
import subprocess
import sys


def run(binary, flt, min_time):
    out = subprocess.run([binary, f"--benchmark_filter={flt}", f"--benchmark_min_time={min_time}",
                          "--benchmark_format=json"], check=True, capture_output=True, text=True)
    return {b["name"]: b for b in json.loads(out.stdout)["benchmarks"]}


def to_ms(b, key):
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
    return b[key] * scale


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--before", required=True, help="robots_bench built before the change")
    ap.add_argument("--after", required=True, help="robots_bench built after the change")
    ap.add_argument("--filter", default="Switch|Backlash|SkySweeper|MipSimRk4")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--min-time", default="0.3")
    a = ap.parse_args()
    best = {"before": {}, "after": {}}
    for _ in range(a.rounds):
        for side, binary in (("before", a.before), ("after", a.after)):
            for name, b in run(binary, a.filter, a.min_time).items():
                cpu, wall = to_ms(b, "cpu_time"), to_ms(b, "real_time")
                rate = b.get("sim_s_per_wall_s")
                sim_s = rate * wall / 1e3 if rate else None  # simulated seconds per run
                old = best[side].get(name)
                if old is None or cpu < old[0]:
                    best[side][name] = (cpu, wall, sim_s)
    print(f"{'benchmark':34s} {'sim s':>6s} | {'before CPU':>10s} {'wall':>9s} {'sim/CPU s':>9s} |"
          f" {'after CPU':>10s} {'wall':>9s} {'sim/CPU s':>9s} | speed-up (CPU)")
    for name, (cpu_b, wall_b, sim_b) in best["before"].items():
        if name not in best["after"]:
            continue
        cpu_a, wall_a, sim_a = best["after"][name]
        sim = sim_a or sim_b
        rb = f"{sim / cpu_b * 1e3:9.0f}" if sim else " " * 9
        ra = f"{sim / cpu_a * 1e3:9.0f}" if sim else " " * 9
        sims = f"{sim:6.2f}" if sim else " " * 6
        print(f"{name:34s} {sims} | {cpu_b:8.2f}ms {wall_b:7.1f}ms {rb} | {cpu_a:8.2f}ms"
              f" {wall_a:7.1f}ms {ra} | {cpu_b / cpu_a:5.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
