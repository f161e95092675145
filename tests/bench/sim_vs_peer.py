#!/usr/bin/python3
"""`rapid sim mip` against a scipy peer, side by side in one run (issue 15; docs/benchmarks.md,
"Robot simulation against a scipy peer").

1. Agreement: both sides simulate the scenario with ideal sensors (the true state fed back) from
   the same setup (parameters, gains, options written by mip_sim_run); the trajectories of phi and
   theta must agree to --tolerance rad at every 100 Hz sample, else exit 1. With the deterministic
   sensor sequence (quantised encoder, biases, complementary filter, no white noise) the
   difference is printed too (not checked: a quantisation step flips when the two trajectories
   straddle a count boundary; not with --check-only).
2. Speed (skipped with --check-only): the closed loop with `rapid sim mip`'s default noisy sensors
   and filter on both sides (each side its own noise stream), the C++ best of --repeat runs, the
   peer one run; prints simulated seconds per wall second and per CPU second of each and the
   ratios (on a shared machine the CPU figures are the steadier ones).

Usage: sim_vs_peer.py --runner build/tests/bench/mip_sim_run [--scenario tilt|push|drive]
                      [--duration S] [--tolerance RAD] [--repeat N] [--check-only]
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

PEER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peer", "mip_peer.py")


def run(cmd):
    done = subprocess.run(cmd, check=False, capture_output=True, text=True)
    if done.returncode != 0:
        sys.stderr.write(f"sim_vs_peer: {' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
        sys.exit(1)
    return json.loads(done.stdout.strip().splitlines()[-1])


def read(path):
    with open(path, encoding="utf-8") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def max_difference(a, b):
    """Largest |difference| of phi and theta over the common samples; sample counts must match."""
    if len(a) != len(b):
        sys.stderr.write(f"sim_vs_peer: {len(a)} samples from C++, {len(b)} from the peer\n")
        sys.exit(1)
    worst = {"phi_rad": 0.0, "theta_rad": 0.0}
    for ra, rb in zip(a, b):
        if abs(ra["t_s"] - rb["t_s"]) > 1e-9:
            sys.stderr.write(f"sim_vs_peer: sample times differ: {ra['t_s']} vs {rb['t_s']}\n")
            sys.exit(1)
        for key in worst:
            worst[key] = max(worst[key], abs(ra[key] - rb[key]))
    return worst


def side_by_side(args, tmp, sensors, repeat_cpp, repeat_peer):
    setup = os.path.join(tmp, f"setup-{sensors}.json")
    cpp_csv, peer_csv = os.path.join(tmp, f"cpp-{sensors}.csv"), os.path.join(tmp, f"peer-{sensors}.csv")
    common = ["--scenario", args.scenario, "--duration", str(args.duration), "--sensors", sensors]
    cpp = run([args.runner, *common, "--repeat", str(repeat_cpp), "--setup", setup, "--out", cpp_csv])
    peer = run([sys.executable, PEER, setup, "--out", peer_csv, "--repeat", str(repeat_peer)])
    return cpp, peer, max_difference(read(cpp_csv), read(peer_csv))


def report(what, cpp, peer):
    for clock in ("wall", "cpu"):
        c, p = cpp[f"sim_s_per_{clock}_s"], peer[f"sim_s_per_{clock}_s"]
        print(f"{what}, {clock}: C++ {cpp[f'{clock}_s'] * 1e3:.1f} ms = {c:.0f} simulated s per "
              f"{clock} s, peer {peer[f'{clock}_s']:.2f} s = {p:.1f}: ratio {c / p:.1f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runner", required=True, help="the mip_sim_run program")
    ap.add_argument("--scenario", default="tilt", choices=["tilt", "push", "drive"])
    ap.add_argument("--duration", type=float, default=100.0, help="simulated seconds")
    ap.add_argument("--tolerance", type=float, default=1e-6, help="rad, on phi and theta")
    ap.add_argument("--repeat", type=int, default=5, help="C++ runs to time (best reported)")
    ap.add_argument("--check-only", action="store_true", help="the agreement check alone")
    args = ap.parse_args()
    print(f"scenario {args.scenario}, {args.duration:g} s simulated, RK4 1 kHz (C++) vs "
          f"solve_ivp RK45 rtol 1e-8 per 10 ms tick (peer), controller 100 Hz")
    with tempfile.TemporaryDirectory(prefix="sim_vs_peer.") as tmp:
        cpp, peer, diff = side_by_side(args, tmp, "ideal", 1 if args.check_only else args.repeat, 1)
        ok = max(diff.values()) <= args.tolerance
        print(f"ideal sensors: max |phi diff| {diff['phi_rad']:.3g} rad, max |theta diff| "
              f"{diff['theta_rad']:.3g} rad (tolerance {args.tolerance:g}): {'ok' if ok else 'FAILED'}")
        if not args.check_only:
            report("ideal sensors", cpp, peer)
        if not args.check_only:
            _, _, det = side_by_side(args, tmp, "deterministic", 1, 1)
            print(f"deterministic sensors: max |phi diff| {det['phi_rad']:.3g} rad, max |theta diff| "
                  f"{det['theta_rad']:.3g} rad (not checked)")
            cpp, peer, _ = side_by_side(args, tmp, "noisy", args.repeat, 1)
            report("noisy sensors + filter (rapid sim mip's default)", cpp, peer)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
