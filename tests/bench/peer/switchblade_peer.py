#!/usr/bin/python3
"""Switchblade's V-balancing uprighting (Fig. 3.1, section 3.2.1) as a control engineer writes it
in Python: the peer `rapid sim switchblade --scenario upright --ideal-sensors` is measured
against (issue 15, docs/benchmarks.md "Switchblade against a scipy peer").

The plant is derived with sympy as section 2.4.1 states it: q = (x, phi, alpha, theta), the
sprockets at (x, r), the chassis and the tread assemblies at L_C and L_T from the axle along theta
and alpha (a body at angle b from P has its centre at P + L(-sin b, cos b)), T and V of the three
bodies, Euler-Lagrange for M and F, the two chassis motors of eq. 2.30 (tau_S on phi - theta,
tau_T on alpha - theta, B = [0 0; 1 0; 0 1; -1 -1]) with tau = sigma sat(u) - zeta w, the no-slip
constraint x + r phi = 0 (2.25) by the basis S: (phid, alphad, thetad) -> qd, and the one-sided
contact of the tread on the ground, alpha <= pi/2, as a second constraint set (alpha held, the
basis (phid, thetad) -> qd). Each mode's reduced accelerations S^T M S qr_dd = S^T (B tau - F)
are solved symbolically and lambdified to numpy once (cse=True).

The contact switches as a control engineer writes it with solve_ivp: lying on the tread, it
lets go when the free motion would accelerate alpha away from the ground (checked at each tick
under the new duty, and inside a tick by a terminal event on that acceleration); in the air, a
terminal event on alpha reaching pi/2 from below lands the tread (an inelastic impact onto
alphad = 0, the generalised momentum kept along the free directions) and the integration
restarts in the new mode. Each controller tick restarts solve_ivp (RK45, rtol 1e-8, atol 1e-10)
over [t, t + h) with the duty held (ZOH). The controller is the scenario's (robots/
switchblade_sim.cpp `upright`): u = sat(K (q_r - q_r*, qd_r) + u*), the gain point of
designVBalance read from the JSON `switched_sim_run --setup` writes, with the true state fed
back; the run stops when |theta| exceeds the fall angle.

Usage: switchblade_peer.py SETUP.json [--out traj.csv] [--repeat N]; prints one JSON line with
the simulated time, the best wall and CPU time of the repeats (the sympy derivation, done once,
apart) and the simulated seconds per wall and per CPU second.
Needs python3-numpy, python3-scipy, python3-sympy (Debian).
"""

import sys

import numpy as np
import sympy as sp

from sim_peer_common import contact_tick, euler_lagrange, planar_lagrangian, timed_main

HEADER = "t_s,x,phi,alpha,theta,xd,phid,alphad,thetad,u_S,u_T,modes"


def derive_plant(p):
    """Lambdified reduced accelerations of both contact modes, the free motion's alpha_dd (the
    release test) and the reduced mass matrix (the impact)."""
    x, phi, alpha, theta = sp.symbols("x phi alpha theta", real=True)
    xd, phid, alphad, thetad = sp.symbols("xd phid alphad thetad", real=True)
    tau_s, tau_t = sp.symbols("tau_S tau_T", real=True)
    q = sp.Matrix([x, phi, alpha, theta])
    qd = sp.Matrix([xd, phid, alphad, thetad])
    names = ["m_S", "m_C", "m_T", "J_S", "J_C", "J_T", "L_C", "L_T", "r", "g"]
    ms, mc, mt, js, jc, jt, lc, lt, r, g = sp.symbols(" ".join(names), positive=True)
    # Body centres and angles (section 2.4.1).
    bodies = [(ms, js, x, r, phi),
              (mc, jc, x - lc * sp.sin(theta), r + lc * sp.cos(theta), theta),
              (mt, jt, x - lt * sp.sin(alpha), r + lt * sp.cos(alpha), alpha)]
    m_mat, f_vec = euler_lagrange(planar_lagrangian(bodies, q, qd, g), q, qd)
    b_tau = sp.Matrix([0, tau_s, tau_t, -tau_s - tau_t])  # eq. 2.30
    values = dict(zip((ms, mc, mt, js, jc, jt, lc, lt, r, g), (p[n] for n in names)))
    m_mat, f_vec = m_mat.subs(values), f_vec.subs(values)
    r_v = p["r"]
    # No slip (2.25) eliminates x: qd = S qrd. Free: qr = (phi, alpha, theta); on the ground
    # alpha = pi/2 too: qr = (phi, theta).
    s_free = sp.Matrix([[-r_v, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    s_ground = sp.Matrix([[-r_v, 0], [1, 0], [0, 0], [0, 1]])
    on_slip = {x: -r_v * phi, xd: -r_v * phid}
    args = (phi, alpha, theta, phid, alphad, thetad, tau_s, tau_t)

    def reduced(s_mat):
        mr = (s_mat.T * m_mat * s_mat).subs(on_slip)
        rhs = (s_mat.T * (b_tau - f_vec)).subs(on_slip)
        return mr, mr.LUsolve(rhs)

    mr_free, qrdd_free = reduced(s_free)
    _, qrdd_ground = reduced(s_ground)
    return {"free": sp.lambdify(args, list(qrdd_free), "numpy", cse=True),
            "ground": sp.lambdify(args, list(qrdd_ground), "numpy", cse=True),
            "mass_free": sp.lambdify((phi, alpha, theta), mr_free, "numpy", cse=True)}


def simulate(setup, plant):
    p, c, o = setup["parameters"], setup["controller"], setup["options"]
    h = c["sample_time_s"]
    k = np.array(c["k"], dtype=float).reshape(c["k_rows"], -1)
    u_star = np.array(c["u_star"], dtype=float)
    qr_star = np.array(c["qr_star"], dtype=float)
    limit = setup["contact"]["alpha_limit_rad"]
    r = p["r"]
    free, ground, mass_free = plant["free"], plant["ground"], plant["mass_free"]

    def sat(v):
        return min(1.0, max(-1.0, v))

    def torques(u, y):  # tau = sigma sat(u) - zeta w, w = phid - thetad, alphad - thetad
        return (p["sigma_S"] * u[0] - p["zeta_S"] * (y[3] - y[5]),
                p["sigma_T"] * u[1] - p["zeta_T"] * (y[4] - y[5]))

    def deriv_free(t, y, u):
        a = free(*y, *torques(u, y))
        return [y[3], y[4], y[5], a[0], a[1], a[2]]

    def deriv_ground(t, y, u):
        a = ground(*y, *torques(u, y))
        return [y[3], 0.0, y[5], a[0], 0.0, a[1]]

    def lifts(t, y, u):  # alpha_dd of the free motion: < 0 pulls the tread off the ground
        return free(*y, *torques(u, y))[1]

    def lands(t, y, u):
        return y[1] - limit

    lifts.terminal, lifts.direction = True, -1
    lands.terminal, lands.direction = True, 1

    def impact(y):  # onto alphad = 0: qrd+ = qrd- - Mr^-1 a^T (a Mr^-1 a^T)^-1 a qrd-
        mr = np.array(mass_free(y[0], y[1], y[2]), dtype=float)
        minv_a = np.linalg.solve(mr, np.array([0.0, 1.0, 0.0]))
        out = np.array(y, dtype=float)
        out[1] = limit
        out[3:] -= minv_a * (y[4] / minv_a[1])
        return out

    y = np.array([*o["initial_qr"], 0.0, 0.0, 0.0])  # at rest, lying on the tread
    on_ground = True
    steps = int(round(o["duration_s"] / h))
    contact = {"ground": deriv_ground, "free": deriv_free, "lifts": lifts, "lands": lands,
               "impact": impact, "limit": limit, "rate": 4}
    rows = []
    for kk in range(steps + 1):
        t = kk * h
        err = np.concatenate([y[:3] - qr_star, y[3:]])
        u = [sat(v) for v in k @ err + u_star]
        rows.append((t, -r * y[0], *y[:3], -r * y[3], *y[3:], *u, 1.0 if on_ground else 0.0))
        if abs(y[2]) > o["fall_theta_rad"] or kk == steps:
            break
        y, on_ground = contact_tick(t, h, y, u, on_ground, contact)
    return rows


def main():
    return timed_main(__doc__.split("\n\n")[0], lambda setup: derive_plant(setup["parameters"]),
                      simulate, HEADER)


if __name__ == "__main__":
    sys.exit(main())
