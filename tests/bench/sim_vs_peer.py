#!/usr/bin/python3
"""A robot simulation against its scipy peer, side by side in one run (issue 15; docs/benchmarks.md,
"Robot simulation against a scipy peer" and the platforms' sections after it).

1. Agreement: both sides simulate the scenario with ideal sensors (the true state fed back) from
   the same setup (parameters, gains, options written by the C++ runner); the platform's angles
   (MIP: phi, theta; Switchblade: phi, alpha, theta; Switchbot stand: phi, alpha, gamma, theta;
   moonwalk: both legs' phi, alpha, gamma and theta; SkySweeper: theta, gamma, alpha) must agree
   to --tolerance rad at every 100 Hz sample, and a switched platform's modes (contacts;
   SkySweeper's machine state and clamps) at every sample, else exit 1. For the MIP, with the
   deterministic sensor sequence (quantised encoder, biases, complementary filter, no white
   noise) the difference is printed too (not checked: a quantisation step flips when the two
   trajectories straddle a count boundary; not with --check-only).
   Switchbot's moonwalk is checked twice: first with the peer integrating as the C++ does
   (--fixed-step: the classical RK4 at the runner's substeps, its constraint stabilisation), a
   check of the model, the constraints and the loop that does not depend on the integrators,
   then against the peer's solve_ivp as every scenario is (the C++'s moonwalk integrates at
   4 kHz for that: its 1 kHz step erred by 5e-4 rad where the legs pass all vertical,
   docs/benchmarks.md "fifth step"). With --check-only (the ctest) only the solve_ivp check
   runs: it is the stronger one, and the first costs as much again (the peer's RK4 at 4 kHz
   makes as many evaluations as its solve_ivp); run without it to tell a model error from an
   integrator's.
2. Speed (skipped with --check-only): the C++ best of --repeat runs, the peer one run; prints
   simulated seconds per wall second and per CPU second of each and the ratios (on a shared
   machine the CPU figures are the steadier ones). The MIP is timed again with `rapid sim mip`'s
   default noisy sensors and filter on both sides (each side its own noise stream).

Usage: sim_vs_peer.py --runner build/tests/bench/mip_sim_run [--scenario tilt|push|drive]
                      [--duration S] [--tolerance RAD] [--repeat N] [--check-only]
       sim_vs_peer.py --platform switchblade|switchbot|skysweeper
                      --runner build/tests/bench/switched_sim_run
                      [--scenario upright|stand|moonwalk|inchworm|swing-roll|backflip|swing-up]
                      [--cycles N] [--duration S] ...
       sim_vs_peer.py --platform P [--scenario S] --compare A.csv B.csv
   (SkySweeper: --duration caps the maneuver, which otherwise runs to its end condition.)
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

PEER_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peer")
# Per platform: its peer, the angles compared (rad), whether the CSVs carry contact modes, the
# scenarios both sides know, the sensor modes beyond ideal the runner takes (None: ideal only).
PLATFORMS = {
    "mip": {"peer": "mip_peer.py", "angles": ["phi_rad", "theta_rad"], "modes": False,
            "scenarios": ["tilt", "push", "drive"], "sensors": ["deterministic", "noisy"]},
    "switchblade": {"peer": "switchblade_peer.py", "angles": ["phi", "alpha", "theta"],
                    "modes": True, "scenarios": ["upright"], "sensors": None,
                    "contact": ("alpha", "alphad")},
    # Switchbot's scenarios run different models: stand the 4-DOF one with its kneeling contact,
    # moonwalk the 7-DOF one (no switched constraint: its modes are 0 on both sides).
    "switchbot": {"peer": "switchbot_peer.py", "scenarios": ["stand", "moonwalk"],
                  "angles": {"stand": ["phi", "alpha", "gamma", "theta"],
                             "moonwalk": ["phi_R", "phi_L", "alpha_R", "alpha_L", "gamma_R",
                                          "gamma_L", "theta"]},
                  "modes": True, "sensors": None, "contact": {"stand": ("alpha", "alphad")},
                  # The moonwalk is also checked with the peer integrating as the C++ does
                  # (RK4 at its substeps, its stabilisation): the model's check, apart from
                  # the integrators' (docs/benchmarks.md, "fifth step").
                  "fixed_step_check": {"moonwalk": True}},
    # SkySweeper's modes: 100 x the state machine's state + 10 x clamp 1 + clamp 2 (holding).
    "skysweeper": {"peer": "skysweeper_peer.py", "angles": ["theta", "gamma", "alpha"],
                   "modes": True, "scenarios": ["inchworm", "swing-roll", "backflip", "swing-up"],
                   "sensors": None},
}


def per_scenario(entry, scenario):
    """A PLATFORMS entry that may differ by scenario (a dict keyed by scenario; None where the
    scenario has none) or not."""
    return entry.get(scenario) if isinstance(entry, dict) else entry


def run(cmd):
    done = subprocess.run(cmd, check=False, capture_output=True, text=True)
    if done.returncode != 0:
        sys.stderr.write(f"sim_vs_peer: {' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
        sys.exit(1)
    return json.loads(done.stdout.strip().splitlines()[-1])


def read(path):
    with open(path, encoding="utf-8") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def max_difference(a, b, angles, modes, tie=None):
    """Largest |difference| of each angle over the samples (sample counts and times must match),
    the first sample time whose modes differ (None: none) and the times of the mode differences
    that are ties. `tie` = (angle, rate, limit, tolerance): a one-sided contact's coordinate; a
    sample where both sides sit on the limit at rest (|angle - limit| and |rate| within the
    tolerance) has zero contact force, so either mode is right there (the release test compares
    rounding noise) and the difference is a tie, reported, not a failure."""
    if len(a) != len(b):
        sys.stderr.write(f"sim_vs_peer: {len(a)} samples from C++, {len(b)} from the peer\n")
        sys.exit(1)
    worst = {key: 0.0 for key in angles}
    first_mode_difference = None
    ties = []
    for ra, rb in zip(a, b):
        if abs(ra["t_s"] - rb["t_s"]) > 1e-9:
            sys.stderr.write(f"sim_vs_peer: sample times differ: {ra['t_s']} vs {rb['t_s']}\n")
            sys.exit(1)
        for key in worst:
            worst[key] = max(worst[key], abs(ra[key] - rb[key]))
        if modes and first_mode_difference is None and ra["modes"] != rb["modes"]:
            if tie is not None and all(abs(r[tie[0]] - tie[2]) <= tie[3] and
                                       abs(r[tie[1]]) <= tie[3] for r in (ra, rb)):
                ties.append(ra["t_s"])
            else:
                first_mode_difference = ra["t_s"]
    return worst, first_mode_difference, ties


def side_by_side(args, tmp, sensors, repeat_cpp, repeat_peer, peer_options=()):
    platform = PLATFORMS[args.platform]
    setup = os.path.join(tmp, f"setup-{sensors}.json")
    cpp_csv, peer_csv = os.path.join(tmp, f"cpp-{sensors}.csv"), os.path.join(tmp, f"peer-{sensors}.csv")
    common = ["--scenario", args.scenario, "--duration", str(args.duration)]
    if args.platform != "mip":  # the switched runner serves several platforms
        common += ["--platform", args.platform]
    if args.platform == "skysweeper":
        common += ["--cycles", str(args.cycles)]
    if platform["sensors"] is not None:
        common += ["--sensors", sensors]
    cpp = run([args.runner, *common, "--repeat", str(repeat_cpp), "--setup", setup, "--out", cpp_csv])
    peer = run([sys.executable, os.path.join(PEER_DIR, platform["peer"]), setup, "--out", peer_csv,
                "--repeat", str(repeat_peer), *peer_options])
    tie = None
    contact = per_scenario(platform.get("contact"), args.scenario)
    if contact:  # the one-sided contact's coordinate, its limit from the setup
        with open(setup, encoding="utf-8") as f:
            limit = json.load(f)["contact"]["alpha_limit_rad"]
        tie = (*contact, limit, args.tolerance)
    diff, mode_difference, ties = max_difference(read(cpp_csv), read(peer_csv),
                                                 per_scenario(platform["angles"], args.scenario),
                                                 platform["modes"], tie)
    return cpp, peer, diff, (mode_difference, ties)


def describe(diff):
    return ", ".join(f"max |{key.removesuffix('_rad')} diff| {value:.3g} rad"
                     for key, value in diff.items())


def report(what, cpp, peer):
    for clock in ("wall", "cpu"):
        c, p = cpp[f"sim_s_per_{clock}_s"], peer[f"sim_s_per_{clock}_s"]
        print(f"{what}, {clock}: C++ {cpp[f'{clock}_s'] * 1e3:.1f} ms = {c:.0f} simulated s per "
              f"{clock} s, peer {peer[f'{clock}_s']:.2f} s = {p:.1f}: ratio {c / p:.1f}x")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--platform", default="mip", choices=sorted(PLATFORMS))
    ap.add_argument("--runner",
                    help="the C++ runner: mip_sim_run (mip), switched_sim_run (the others); "
                         "needed but with --compare")
    ap.add_argument("--scenario",
                    help="mip: tilt (default), push, drive; switchblade: upright; switchbot: "
                         "stand (default), moonwalk; skysweeper: inchworm (default), "
                         "swing-roll, backflip, swing-up")
    ap.add_argument("--duration", type=float, default=100.0, help="simulated seconds")
    ap.add_argument("--cycles", type=int, default=1,
                    help="skysweeper: strokes, rolls or flips of the maneuver")
    ap.add_argument("--tolerance", type=float, default=1e-6, help="rad, on every compared angle")
    ap.add_argument("--repeat", type=int, default=5, help="C++ runs to time (best reported)")
    ap.add_argument("--check-only", action="store_true", help="the agreement check alone")
    ap.add_argument("--compare", nargs=2, metavar="CSV",
                    help="no runs: the largest differences of the platform's angles between two "
                         "trajectories already written (a runner's or a peer's --out)")
    args = ap.parse_args()
    platform = PLATFORMS[args.platform]
    args.scenario = args.scenario or platform["scenarios"][0]
    if args.scenario not in platform["scenarios"]:
        ap.error(f"--scenario: {args.platform} has {', '.join(platform['scenarios'])}, "
                 f"got '{args.scenario}'")
    if args.compare:
        diff, _, _ = max_difference(read(args.compare[0]), read(args.compare[1]),
                                    per_scenario(platform["angles"], args.scenario), False)
        print(f"{args.compare[0]} vs {args.compare[1]}: {describe(diff)}")
        return 0
    if not args.runner:
        ap.error("--runner: needed (but with --compare)")
    length = (f"{args.cycles} cycle(s) to the end condition (at most {args.duration:g} s)"
              if args.platform == "skysweeper" else f"{args.duration:g} s simulated")
    print(f"{args.platform} {args.scenario}, {length}, RK4 (C++) vs "
          f"solve_ivp RK45 rtol 1e-8 per 10 ms tick (peer), controller 100 Hz")
    has_fixed_step_check = bool(per_scenario(platform.get("fixed_step_check"), args.scenario))
    fixed_step = has_fixed_step_check and not args.check_only

    def verdict(diff, mode_difference, ties):
        good = max(diff.values()) <= args.tolerance and mode_difference is None
        modes = ""
        if platform["modes"]:
            modes = (", modes equal at every sample" if mode_difference is None else
                     f", modes first differ at {mode_difference:g} s")
            if ties and mode_difference is None:
                modes = (f", modes equal at every sample but {len(ties)} ties ({ties[0]:g}-"
                         f"{ties[-1]:g} s: the contact on its limit at rest, zero contact force, "
                         f"either mode right)")
        return good, (f"{describe(diff)} (tolerance {args.tolerance:g}){modes}: "
                      f"{'ok' if good else 'FAILED'}")

    with tempfile.TemporaryDirectory(prefix="sim_vs_peer.") as tmp:
        ok = True
        if fixed_step:
            cpp, _, diff, modes = side_by_side(args, tmp, "ideal", 1, 1, ["--fixed-step"])
            ok, text = verdict(diff, *modes)
            print(f"ideal sensors, the peer integrating as the C++ (RK4, its substeps and "
                  f"stabilisation), {cpp['simulated_s']:g} s simulated: {text}")
        cpp, peer, diff, modes = side_by_side(args, tmp, "ideal",
                                              1 if args.check_only else args.repeat, 1)
        good, text = verdict(diff, *modes)
        ok = ok and good
        what = "ideal sensors, the peer's solve_ivp" if has_fixed_step_check else "ideal sensors"
        print(f"{what}, {cpp['simulated_s']:g} s simulated: {text}")
        if not args.check_only:
            report("ideal sensors", cpp, peer)
        if not args.check_only and platform["sensors"] is not None:
            _, _, det, _ = side_by_side(args, tmp, "deterministic", 1, 1)
            print(f"deterministic sensors: {describe(det)} (not checked)")
            cpp, peer, _, _ = side_by_side(args, tmp, "noisy", args.repeat, 1)
            report("noisy sensors + filter (rapid sim mip's default)", cpp, peer)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
