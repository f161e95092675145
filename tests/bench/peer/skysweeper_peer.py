#!/usr/bin/python3
"""SkySweeper's maneuvers on the cable (sections 2.5, 3.3) as a control engineer writes them in
Python: the peer `rapid sim skysweeper --maneuver M --ideal-sensors` is measured against (issue
15, docs/benchmarks.md "SkySweeper against a scipy peer").

The plant is derived with sympy as section 2.5 states it: q = (x, y, theta, gamma, alpha), (x, y)
the end of link 1 (clamp 1), link 1's centre at (x + L sin theta, y - L cos theta), the elbow at
twice that, link 2's centre at L from the elbow along alpha, clamp 2 at 2L; T = T_1 + T_J + T_2
and V = k(alpha - gamma)^2/2 + m_L g (y_1 + y_2) of the three bodies, Euler-Lagrange for M and F
(eq. 2.62), B = (0 0 -1 1 0)^T and the motor tau = sigma sat(u) - zeta (gammad - thetad) of eq.
2.66 (0 when the bridge is off, "allowed to spin idly"). The clamps are not the seed's null-space
bases: each clamp coordinate on the cable (clamp 1 or 2 at height 0; a pivoting clamp also at
its anchor's x) is one row of A(q), the Jacobian of that coordinate derived in sympy, and the
accelerations come from the method of Lagrange multipliers (eq. 2.63) solved as one linear
system, [M -A^T; A 0] (qdd, lambda) = (B tau - F, -Adot qd), by numpy at every evaluation (M, F,
the clamp Jacobians and Adot qd lambdified once, cse=True). A rolling clamp resists with
c_rr |N| tanh(v/v_s), N its vertical constraint force from the frictionless solution and v its
speed along the cable (robots/skysweeper.h's model), and the system is solved again with it.

The loop is the scenario's (robots/skysweeper_sim.cpp), with ideal sensors: at each 10 ms tick
the clamp commands that have waited the clamp delay take effect (closing catches the cable only
within the grasp window; a new constraint seats the robot onto the cable by mass-weighted Newton
steps and is an inelastic collision keeping 85 % of the generalised momentum along the free
directions; opening releases without an impulse), then the state machine reads the separation
theta + pi - alpha, the spring deflection alpha - gamma, the grasp sensors and the time, takes at
most one transition and commands the clamps and the motor (held over the tick), exactly as the
table `switched_sim_run --platform skysweeper --setup` exports it. solve_ivp (RK45, rtol 1e-8,
atol 1e-10) is restarted every tick with the clamps and the duty held (nothing switches inside a
tick: clamp changes happen at ticks), and the robot is projected back onto its constraints after
each tick (the C++ loop's drift correction, in the same mass-weighted form). The run stops where
the C++ one does: a failure state, a physical failure (both clamps open, a clamp struck the cable
from below, the elbow above the cable, the links folded), the machine's end plus the end hold, or
the duration cap.

Usage: skysweeper_peer.py SETUP.json [--out traj.csv] [--repeat N]; prints one JSON line with
the simulated time, the best wall and CPU time of the repeats (the sympy derivation, done once,
apart) and the simulated seconds per wall and per CPU second.
Needs python3-numpy, python3-scipy, python3-sympy (Debian).
"""

import math
import sys

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from sim_peer_common import euler_lagrange, multiplier_accelerations, timed_main

HEADER = "t_s,x,y,theta,gamma,alpha,xd,yd,thetad,gammad,alphad,duty,coast,modes"
OPEN, ROLLING, PIVOTING = 0, 1, 2  # the clamp codes of the setup JSON


def derive_plant(p):
    """Lambdified M(q), F(q, qd), the four clamp rows (clamp 1 y, x; clamp 2 y, x), their
    Adot qd and the clamp positions."""
    q = sp.Matrix(sp.symbols("x y theta gamma alpha", real=True))
    qd = sp.Matrix(sp.symbols("xd yd thetad gammad alphad", real=True))
    x, y, theta, gamma, alpha = q
    ml, l, jl, jj, k, g = sp.symbols("m_L L J_L J_J k g", positive=True)
    c1 = sp.Matrix([x + l * sp.sin(theta), y - l * sp.cos(theta)])  # link 1's centre
    elbow = sp.Matrix([x + 2 * l * sp.sin(theta), y - 2 * l * sp.cos(theta)])
    c2 = elbow + sp.Matrix([l * sp.sin(alpha), -l * sp.cos(alpha)])
    clamp2 = elbow + sp.Matrix([2 * l * sp.sin(alpha), -2 * l * sp.cos(alpha)])
    v1, v2 = c1.jacobian(q) * qd, c2.jacobian(q) * qd
    t_kin = (sp.Rational(1, 2) * (ml * v1.dot(v1) + jl * qd[2] ** 2) +
             sp.Rational(1, 2) * jj * qd[3] ** 2 +
             sp.Rational(1, 2) * (ml * v2.dot(v2) + jl * qd[4] ** 2))
    v_pot = sp.Rational(1, 2) * k * (alpha - gamma) ** 2 + ml * g * (c1[1] + c2[1])
    m_mat, f_vec = euler_lagrange(t_kin - v_pot, q, qd)
    # The constrained clamp coordinates and their Jacobians: A q_dot = 0, A q_dd = -Adot q_dot.
    coords = sp.Matrix([y, x, clamp2[1], clamp2[0]])
    a_mat = coords.jacobian(q)
    adot_qd = (a_mat * qd).jacobian(q) * qd
    values = {ml: p["m_L"], l: p["L"], jl: p["J_L"], jj: p["J_J"], k: p["k"], g: p["g"]}
    m_mat, f_vec, a_mat, adot_qd, coords = (e.subs(values) for e in
                                            (m_mat, f_vec, a_mat, adot_qd, coords))
    qs, qds = list(q), list(qd)
    return {"mass": sp.lambdify([qs], m_mat, "numpy", cse=True),
            "bias": sp.lambdify([qs, qds], f_vec, "numpy", cse=True),
            "rows": sp.lambdify([qs], a_mat, "numpy", cse=True),
            "rows_rate": sp.lambdify([qs, qds], adot_qd, "numpy", cse=True),
            "coords": sp.lambdify([qs], coords, "numpy", cse=True)}


def simulate(setup, plant):
    p, o, machine = setup["parameters"], setup["options"], setup["machine"]["states"]
    h = o["control_period_s"]
    b_vec = np.array([0.0, 0.0, -1.0, 1.0, 0.0])
    mass, bias, rows, rows_rate, coords = (plant[n] for n in
                                           ("mass", "bias", "rows", "rows_rate", "coords"))
    window, c_rr, v_s = p["grasp_window_m"], p["rolling_resistance"], p["rolling_speed_scale_mps"]

    def active(clamps):  # indices into the four rows: a clamp's y, and x if it pivots
        out = []
        for i, c in enumerate(clamps):
            if c != OPEN:
                out.append(2 * i)
            if c == PIVOTING:
                out.append(2 * i + 1)
        return out

    def motor_torque(motor, v):
        if motor[1]:
            return 0.0
        return p["sigma"] * min(1.0, max(-1.0, motor[0])) - p["zeta"] * (v[3] - v[2])

    def accelerations(qq, v, clamps, motor):
        m_mat = np.array(mass(qq), dtype=float)
        rhs = b_vec * motor_torque(motor, v) - np.array(bias(qq, v), dtype=float).ravel()
        idx = active(clamps)
        if not idx:
            return np.linalg.solve(m_mat, rhs)
        all_rows = np.array(rows(qq), dtype=float)
        a_mat = all_rows[idx]
        rate = np.array(rows_rate(qq, v), dtype=float).ravel()[idx]
        qdd, lam = multiplier_accelerations(m_mat, a_mat, rhs, rate)
        extra = np.zeros(5)
        for i, c in enumerate(clamps):
            if c == ROLLING and c_rr > 0.0:
                along = all_rows[2 * i + 1]  # the clamp's x: its speed along the cable
                normal = lam[idx.index(2 * i)]
                extra += along * (-c_rr * abs(normal) * math.tanh(along @ v / v_s))
        if extra.any():
            qdd, _ = multiplier_accelerations(m_mat, a_mat, rhs + extra, rate)
        return qdd

    def deriv(t, yy, clamps, motor):
        return np.concatenate([yy[5:], accelerations(yy[:5], yy[5:], clamps, motor)])

    def residual(qq, clamps, anchor):
        c = np.array(coords(qq), dtype=float).ravel()
        target = np.array([0.0, anchor[0], 0.0, anchor[1]])
        idx = active(clamps)
        return (c - target)[idx], np.array(rows(qq), dtype=float)[idx]

    def seat(qq, clamps, anchor):  # mass-weighted least-squares steps onto the constraints
        qq = np.array(qq, dtype=float)
        for _ in range(20):
            r, a_mat = residual(qq, clamps, anchor)
            if r.size == 0 or np.abs(r).max() < 1e-13:
                break
            minv_at = np.linalg.solve(np.array(mass(qq), dtype=float), a_mat.T)
            qq = qq - minv_at @ np.linalg.solve(a_mat @ minv_at, r)
        return qq

    def collide(qq, v, clamps, kept):  # plastic impact onto A v = 0, then the kept fraction
        idx = active(clamps)
        a_mat = np.array(rows(qq), dtype=float)[idx]
        minv_at = np.linalg.solve(np.array(mass(qq), dtype=float), a_mat.T)
        return kept * (v - minv_at @ np.linalg.solve(a_mat @ minv_at, a_mat @ v))

    def clamp_xy(qq, i):
        c = np.array(coords(qq), dtype=float).ravel()
        return c[2 * i + 1], c[2 * i]

    q = np.array(o["initial_q"], dtype=float)
    v = np.zeros(5)
    mech = list(o["initial_clamps"])
    holding = [c != OPEN for c in mech]
    anchor = [clamp_xy(q, 0)[0], clamp_xy(q, 1)[0]]
    commanded = list(mech)
    pending = [None, None]  # (state, time) of a commanded change under way
    state, cycles, entered, started = 0, 0, 0.0, False
    max_steps = math.ceil(o["max_duration_s"] / h)
    hold_steps = round(o["end_hold_s"] / h)
    finished_at = -1
    rows_out = []

    def config():
        return [mech[i] if holding[i] else OPEN for i in range(2)]

    for kk in range(max_steps + 1):
        t = kk * h
        # The clamp changes due now (robots/skysweeper_sim.cpp applyClampChanges).
        before = config()
        changed = False
        for i in range(2):
            if pending[i] is None or pending[i][1] > t + 1e-9:
                continue
            to, pending[i], changed = pending[i][0], None, True
            cx, cy = clamp_xy(q, i)
            if to == OPEN:
                holding[i] = False
            elif not holding[i]:
                holding[i] = abs(cy) <= window  # caught only if the cable is in the jaws
            if to == PIVOTING and (mech[i] != PIVOTING or not holding[i]):
                anchor[i] = cx
            mech[i] = to
        after = config()
        if changed and after != before and active(after):
            q = seat(q, after, anchor)
            added = not set(active(after)) <= set(active(before))
            v = collide(q, v, after, p["momentum_kept"] if added else 1.0)
        # The machine reads its sensors (ideal: the true angles) and steps once.
        separation, deflection = q[2] + math.pi - q[4], q[4] - q[3]
        grasp = [holding[i] or (mech[i] == OPEN and abs(clamp_xy(q, i)[1]) <= window)
                 for i in range(2)]
        if not started:
            started, entered = True, t
        spec = machine[state]
        if not spec["terminal"]:
            signals = {"separation": separation, "deflection": deflection,
                       "grasp1": 1.0 if grasp[0] else 0.0, "grasp2": 1.0 if grasp[1] else 0.0}
            for tr in spec["transitions"]:
                ok = True
                for gd in tr["all_of"]:
                    sig = gd["signal"]
                    val = (t - entered if sig == "time_in_state" else
                           cycles if sig == "cycles" else signals[sig])
                    eps = 1e-6 if sig == "time_in_state" else 0.0
                    ok = ok and (val >= gd["threshold"] - eps if gd["compare"] == "at_least"
                                 else val <= gd["threshold"] + eps)
                if ok:
                    cycles += 1 if tr["completes_cycle"] else 0
                    state, entered = tr["target"], t
                    break
        spec = machine[state]
        for i, want in enumerate((spec["clamp1"], spec["clamp2"])):
            if want != commanded[i]:
                commanded[i] = want
                pending[i] = (want, t + p["clamp_delay_s"])
        mp = spec["motor"]
        if mp["kind"] == "coast":
            motor = (0.0, True)
        elif mp["kind"] == "sine":
            motor = (mp["duty"] * math.sin(2 * math.pi * mp["frequency_hz"] * (t - entered)), False)
        else:
            motor = (mp["duty"], False)
        c_now = config()
        rows_out.append((t, *q, *v, motor[0], 1.0 if motor[1] else 0.0,
                         100 * state + 10 * c_now[0] + c_now[1]))
        if spec["failure"]:
            break
        # Physical failures (robots/skysweeper_sim.cpp physicalFailure).
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))) or not any(holding):
            break
        if any(not holding[i] and clamp_xy(q, i)[1] > window for i in range(2)):
            break
        if q[1] - 2 * p["L"] * math.cos(q[2]) > 0.0 or not 0.0 < separation < 2 * math.pi:
            break
        if spec["terminal"] and finished_at < 0:
            finished_at = kk
        if finished_at >= 0 and kk - finished_at >= hold_steps:
            break
        if kk >= max_steps:
            break
        sol = solve_ivp(deriv, (t, t + h), np.concatenate([q, v]), method="RK45", rtol=1e-8,
                        atol=1e-10, args=(c_now, motor))
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {t}: {sol.message}")
        q, v = sol.y[:5, -1], sol.y[5:, -1]
        if o["drift_correction"] and active(c_now):
            q = seat(q, c_now, anchor)
            v = collide(q, v, c_now, 1.0)
    return rows_out


def main():
    return timed_main(__doc__.split("\n\n")[0], lambda setup: derive_plant(setup["parameters"]),
                      simulate, HEADER)


if __name__ == "__main__":
    sys.exit(main())
