"""What the robot-simulation peers (mip_peer.py, switchblade_peer.py, switchbot_peer.py,
skysweeper_peer.py; issue 15) share: the energies of planar bodies and the Euler-Lagrange step of
the derivation, the accelerations under constraint rows by Lagrange multipliers, the control tick
of a plant with one one-sided contact, and the command line that times a run and writes its
trajectory, so every peer is driven and reports the same way (tests/bench/sim_vs_peer.py)."""

import argparse
import json
import math
import time

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp


def planar_lagrangian(bodies, q, qd, g):
    """T - V of planar rigid bodies, each (mass, inertia about its centre, centre x, centre y,
    angle) as sympy expressions of q: T = sum m |v|^2 / 2 + J w^2 / 2, V = sum m g y."""
    def rate(e):
        return (sp.Matrix([e]).jacobian(q) * qd)[0]

    t_kin = sum(sp.Rational(1, 2) * (m * (rate(bx) ** 2 + rate(by) ** 2) + j * rate(b) ** 2)
                for m, j, bx, by, b in bodies)
    return t_kin - sum(m * g * by for m, _, _, by, _ in bodies)


def euler_lagrange(lagrangian, q, qd):
    """M and F of d/dt dL/dqd - dL/dq = M qdd + F for L(q, qd) (q, qd sympy column matrices)."""
    dl_dqd = sp.Matrix([lagrangian]).jacobian(qd).T
    m_mat = dl_dqd.jacobian(qd)
    f_vec = dl_dqd.jacobian(q) * qd - sp.Matrix([lagrangian]).jacobian(q).T
    return m_mat, f_vec


def multiplier_accelerations(m_mat, a_mat, rhs, rate):
    """qdd and the multipliers lambda of M qdd = rhs + A^T lambda with the rows A qdd = -rate
    (rate = Adot qd: the rows' positions held, differentiated twice), the method of Lagrange
    multipliers as one linear system [M -A^T; A 0] (qdd, lambda) = (rhs, -rate) (eq. 2.63). A
    row that vanishes (a constraint whose Jacobian is zero at q, as Switchbot's left pulley
    height with all four leg links vertical) makes the system singular; then the least-squares
    solution, lambda 0 along it (the Moore-Penrose reading of eq. 2.60)."""
    n, n_c = m_mat.shape[0], a_mat.shape[0]
    big = np.zeros((n + n_c, n + n_c))
    big[:n, :n], big[:n, n:], big[n:, :n] = m_mat, -a_mat.T, a_mat
    rhs_big = np.concatenate([rhs, -rate])
    try:
        sol = np.linalg.solve(big, rhs_big)
    except np.linalg.LinAlgError:
        sol = np.linalg.lstsq(big, rhs_big, rcond=None)[0]
    return sol[:n], sol[n:]


def rk4(deriv, t, h, y, substeps, args):
    """y at t + h by `substeps` classical Runge-Kutta steps of deriv(t, y, *args): the C++'s
    integrator, for a peer's --fixed-step model check (its difference to the C++ is then the
    model's and the loop's alone, not the integrators')."""
    dt = h / substeps
    y = np.asarray(y, dtype=float)
    for i in range(substeps):
        ti = t + i * dt
        k1 = np.asarray(deriv(ti, y, *args))
        k2 = np.asarray(deriv(ti + dt / 2, y + dt / 2 * k1, *args))
        k3 = np.asarray(deriv(ti + dt / 2, y + dt / 2 * k2, *args))
        k4 = np.asarray(deriv(ti + dt, y + dt * k3, *args))
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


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


def timed_main(description, derive, simulate, header, fixed_step=False):
    """The peers' command line: SETUP.json [--out CSV] [--repeat N] [--fixed-step [SUBSTEPS]]
    (the last for a peer that offers it, `fixed_step`: simulate(setup, model, substeps) then
    integrates with rk4 at SUBSTEPS per tick, 0 the setup's, None solve_ivp). `derive(setup)`
    builds the
    model once (not timed: a user derives once and simulates many times), `simulate(setup, model)`
    returns the trajectory rows (time first), `header` names the CSV's columns (or, a function,
    names them for the setup: a peer of several scenarios). Prints one JSON
    line: simulated s, the best wall and CPU time of the repeats, the derivation's wall time and
    the simulated seconds per wall and per CPU second."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("setup", help="JSON written by the C++ runner's --setup")
    ap.add_argument("--out", help="trajectory CSV" + ("" if callable(header) else
                                                       " (" + header + ")"))
    ap.add_argument("--repeat", type=int, default=1, help="runs to time (the best is reported)")
    if fixed_step:
        ap.add_argument("--fixed-step", type=int, nargs="?", const=0, default=None,
                        metavar="SUBSTEPS",
                        help="integrate as the C++ does (classical RK4 at the setup's substeps "
                             "per tick, or SUBSTEPS) instead of solve_ivp: the model check")
    args = ap.parse_args()
    if fixed_step and args.fixed_step is not None and args.fixed_step < 0:
        ap.error(f"--fixed-step: expected a substep count >= 1 (or none: the setup's), got "
                 f"{args.fixed_step}")
    with open(args.setup, encoding="utf-8") as f:
        setup = json.load(f)
    t0 = time.perf_counter()
    model = derive(setup)
    derive_s = time.perf_counter() - t0
    run = ((lambda: simulate(setup, model, args.fixed_step)) if fixed_step else
           (lambda: simulate(setup, model)))
    best = best_cpu = math.inf
    rows = []
    for _ in range(max(1, args.repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        rows = run()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write((header(setup) if callable(header) else header) + "\n")
            for row in rows:
                f.write(",".join(repr(float(v)) for v in row) + "\n")
    simulated = rows[-1][0]
    print(json.dumps({"simulated_s": simulated, "wall_s": best, "derive_s": derive_s,
                      "sim_s_per_wall_s": simulated / best, "cpu_s": best_cpu,
                      "sim_s_per_cpu_s": simulated / best_cpu}))
    return 0
