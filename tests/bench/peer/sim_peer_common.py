"""What the robot-simulation peers (mip_peer.py, switchblade_peer.py, switchbot_peer.py,
skysweeper_peer.py; issue 15) share: the Euler-Lagrange step of the derivation, the control tick
of a plant with one one-sided contact, and the command line that times a run and writes its
trajectory, so every peer is driven and reports the same way (tests/bench/sim_vs_peer.py)."""

import argparse
import json
import math
import time

import sympy as sp
from scipy.integrate import solve_ivp


def euler_lagrange(lagrangian, q, qd):
    """M and F of d/dt dL/dqd - dL/dq = M qdd + F for L(q, qd) (q, qd sympy column matrices)."""
    dl_dqd = sp.Matrix([lagrangian]).jacobian(qd).T
    m_mat = dl_dqd.jacobian(qd)
    f_vec = dl_dqd.jacobian(q) * qd - sp.Matrix([lagrangian]).jacobian(q).T
    return m_mat, f_vec


def contact_tick(t, h, y, u, on_ground, contact):
    """One control tick, t to t + h under the duty u, of a plant with one one-sided contact on
    its coordinate 1 (Switchblade's tread, Switchbot's lower legs). `contact` holds the
    derivatives "ground" and "free", the terminal events "lifts" (the free motion's
    acceleration of that coordinate, < 0 pulls it off the limit) and "lands", "impact" (the state
    just after a landing), the "limit" and the index "rate" of that coordinate's rate in y. The
    duty jumps at t: the contact lets go at once if the new duty lifts it, and a free body on the
    limit moving into it lands at once; then RK45 (rtol 1e-8), restarted at every lift-off and
    landing. Returns the state at t + h and whether the contact is engaged."""
    if on_ground and contact["lifts"](t, y, u) < 0.0:
        on_ground = False
    elif not on_ground and y[1] >= contact["limit"] and y[contact["rate"]] > 0.0:
        y, on_ground = contact["impact"](y), True
    t_from = t
    while True:
        sol = solve_ivp(contact["ground"] if on_ground else contact["free"], (t_from, t + h), y,
                        method="RK45", rtol=1e-8, atol=1e-10, args=(u,),
                        events=contact["lifts"] if on_ground else contact["lands"])
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {t_from}: {sol.message}")
        if sol.status != 1:  # reached the tick's end
            return sol.y[:, -1], on_ground
        t_from, y = sol.t_events[0][0], sol.y_events[0][0]
        if on_ground:
            on_ground = False
        else:
            y, on_ground = contact["impact"](y), True


def timed_main(description, derive, simulate, header):
    """The peers' command line: SETUP.json [--out CSV] [--repeat N]. `derive(setup)` builds the
    model once (not timed: a user derives once and simulates many times), `simulate(setup, model)`
    returns the trajectory rows (time first), `header` names the CSV's columns. Prints one JSON
    line: simulated s, the best wall and CPU time of the repeats, the derivation's wall time and
    the simulated seconds per wall and per CPU second."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("setup", help="JSON written by the C++ runner's --setup")
    ap.add_argument("--out", help="trajectory CSV (" + header + ")")
    ap.add_argument("--repeat", type=int, default=1, help="runs to time (the best is reported)")
    args = ap.parse_args()
    with open(args.setup, encoding="utf-8") as f:
        setup = json.load(f)
    t0 = time.perf_counter()
    model = derive(setup)
    derive_s = time.perf_counter() - t0
    best = best_cpu = math.inf
    rows = []
    for _ in range(max(1, args.repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        rows = simulate(setup, model)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(header + "\n")
            for row in rows:
                f.write(",".join(repr(float(v)) for v in row) + "\n")
    simulated = rows[-1][0]
    print(json.dumps({"simulated_s": simulated, "wall_s": best, "derive_s": derive_s,
                      "sim_s_per_wall_s": simulated / best, "cpu_s": best_cpu,
                      "sim_s_per_cpu_s": simulated / best_cpu}))
    return 0
