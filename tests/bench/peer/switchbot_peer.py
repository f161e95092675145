#!/usr/bin/python3
"""Switchbot's kneel-to-stand (section 3.2.4) as a control engineer writes it in Python: the peer
`rapid sim switchbot --scenario stand --ideal-sensors` is measured against (issue 15,
docs/benchmarks.md "Switchbot against a scipy peer").

The plant is derived with sympy as section 2.4.4 states it, both legs together: q = (x, phi,
alpha, gamma, theta), the pulleys at (x, r), the lower legs' centre at L_L and the knee at L_K
from the axle along alpha, the upper legs' centre at L_U and the hip at L_H from the knee along
gamma, the body's centre at L_B from the hip along theta (a link at angle b from P has its far
point at P + L(-sin b, cos b)); per-side masses and inertias counted twice, the body once; T and
V of the four bodies, Euler-Lagrange for M and F. The three motor pairs of eqs. 2.43-2.45:
tau = 2 sigma sat(u) - 2 zeta w with the pulley motors acting on phi (B column (0 1 0 0 0)) but
their back-EMF on w = phid - alphad, the knees on alpha - gamma and the hips on gamma - theta
(B columns (0 0 1 -1 0), (0 0 0 1 -1), w the same differences). No slip x + r phi = 0 (2.46)
eliminates x; the lower legs lying on the ground, alpha <= pi/2 (kneeling), is a second
constraint set. Each mode's reduced system S^T M S qr_dd = S^T (B tau - F) (free: qr = (phi,
alpha, gamma, theta); kneeling: alpha = pi/2 held, qr = (phi, gamma, theta)) is lambdified to
numpy once (cse=True), solved symbolically as switchblade_peer.py does (LUsolve; the same
evaluation cost as lambdifying S^T M S and the right-hand side and calling numpy.linalg.solve,
about 100 us a call here).

The contact switches as in switchblade_peer.py: kneeling, the legs let go when the free motion would
accelerate alpha away from the ground (checked at each tick under the new duty, and inside a tick by
a terminal event on that acceleration); in the air a terminal event on alpha reaching pi/2 from
below (while alphad > 0) lands them (an inelastic impact onto alphad = 0) and the integration
restarts in the new mode. Each controller tick restarts solve_ivp (RK45, rtol 1e-8, atol 1e-10) over
[t, t + h) with the duty held (ZOH). The controller is the scenario's (robots/switchbot_sim.cpp
`stand`): the reference moves along s = (1 - cos(pi clamp((t - t0)/T, 0, 1)))/2, alpha* = pi/2 +
s(alpha_end - pi/2), theta* = -pi/2 (1 - s), gamma* of eq. 3.12 (the centre of mass over the
pulleys), phi* = 0; the gains and u* are the designStand schedule read from the JSON
`switched_sim_run --platform switchbot --setup` writes, interpolated linearly in s (clamped at the
ends); u = K (qr - qr*, qr_d) + u*, the true state fed back. The run stops when |theta| or |alpha|
exceeds the fall angle.

Usage: switchbot_peer.py SETUP.json [--out traj.csv] [--repeat N]; prints one JSON line with the
simulated time, the best wall and CPU time of the repeats (the sympy derivation, done once,
apart) and the simulated seconds per wall and per CPU second.
Needs python3-numpy, python3-scipy, python3-sympy (Debian).
"""

import math
import sys

import numpy as np
import sympy as sp

from sim_peer_common import contact_tick, euler_lagrange, timed_main

HEADER = "t_s,x,phi,alpha,gamma,theta,xd,phid,alphad,gammad,thetad,u_P,u_K,u_H,modes"


def derive_plant(p):
    """Lambdified reduced mass matrices and right-hand sides of both contact modes."""
    x, phi, alpha, gamma, theta = sp.symbols("x phi alpha gamma theta", real=True)
    xd, phid, alphad, gammad, thetad = sp.symbols("xd phid alphad gammad thetad", real=True)
    tau_p, tau_k, tau_h = sp.symbols("tau_P tau_K tau_H", real=True)
    q = sp.Matrix([x, phi, alpha, gamma, theta])
    qd = sp.Matrix([xd, phid, alphad, gammad, thetad])
    names = ["m_P", "m_L", "m_U", "m_B", "J_P", "J_L", "J_U", "J_B", "L_L", "L_K", "L_U", "L_H",
             "L_B", "r", "g"]
    syms = sp.symbols(" ".join(names), positive=True)
    mp, ml, mu, mb, jp, jl, ju, jb, ll, lk, lu, lh, lb, r, g = syms

    def along(px, py, length, angle):
        return px - length * sp.sin(angle), py + length * sp.cos(angle)

    knee = along(x, r, lk, alpha)
    hip = along(*knee, lh, gamma)
    # (mass, inertia, centre x, centre y, angle); both legs: per-side figures twice.
    bodies = [(2 * mp, 2 * jp, x, r, phi),
              (2 * ml, 2 * jl, *along(x, r, ll, alpha), alpha),
              (2 * mu, 2 * ju, *along(*knee, lu, gamma), gamma),
              (mb, jb, *along(*hip, lb, theta), theta)]

    def vel(e):
        return (sp.Matrix([e]).jacobian(q) * qd)[0]

    t_kin = sum(sp.Rational(1, 2) * (m * (vel(bx) ** 2 + vel(by) ** 2) + j * vel(b) ** 2)
                for m, j, bx, by, b in bodies)
    v_pot = sum(m * g * by for m, _, _, by, _ in bodies)
    m_mat, f_vec = euler_lagrange(t_kin - v_pot, q, qd)
    b_tau = sp.Matrix([0, tau_p, tau_k, -tau_k + tau_h, -tau_h])  # eq. 2.43
    values = dict(zip(syms, (p[n] for n in names)))
    m_mat, f_vec = m_mat.subs(values), f_vec.subs(values)
    r_v = p["r"]
    # No slip (2.46): qd = S qrd. Free: qr = (phi, alpha, gamma, theta); kneeling: alpha = pi/2
    # too, qr = (phi, gamma, theta).
    s_free = sp.Matrix([[-r_v, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
                        [0, 0, 0, 1]])
    s_ground = sp.Matrix([[-r_v, 0, 0], [1, 0, 0], [0, 0, 0], [0, 1, 0], [0, 0, 1]])
    on_slip = {x: -r_v * phi, xd: -r_v * phid}
    args = (phi, alpha, gamma, theta, phid, alphad, gammad, thetad, tau_p, tau_k, tau_h)

    def reduced(s_mat):
        mr = (s_mat.T * m_mat * s_mat).subs(on_slip)
        rhs = (s_mat.T * (b_tau - f_vec)).subs(on_slip)
        return mr, mr.LUsolve(rhs)

    mr_free, qrdd_free = reduced(s_free)
    _, qrdd_ground = reduced(s_ground)
    return {"free": sp.lambdify(args, list(qrdd_free), "numpy", cse=True),
            "ground": sp.lambdify(args, list(qrdd_ground), "numpy", cse=True),
            "mass_free": sp.lambdify((phi, alpha, gamma, theta), mr_free, "numpy", cse=True)}


def simulate(setup, plant):
    p, c, o = setup["parameters"], setup["controller"], setup["options"]
    h = c["sample_time_s"]
    points = [(pt["parameter"], np.array(pt["k"], dtype=float).reshape(pt["k_rows"], -1),
               np.array(pt["u_star"], dtype=float)) for pt in c["points"]]
    limit = setup["contact"]["alpha_limit_rad"]
    r = p["r"]
    free, ground, mass_free = plant["free"], plant["ground"], plant["mass_free"]
    sigma = [2 * p["sigma_P"], 2 * p["sigma_K"], 2 * p["sigma_H"]]
    zeta = [2 * p["zeta_P"], 2 * p["zeta_K"], 2 * p["zeta_H"]]
    t0, stand_s, alpha_end, fall = (o["ramp_start_s"], o["stand_s"], o["alpha_end_rad"],
                                    o["fall_rad"])

    def gamma_star(a, th):  # eq. 3.12: sum of m x = 0 over the pulleys, both legs counted
        num = ((2 * p["m_L"] * p["L_L"] + (2 * p["m_U"] + p["m_B"]) * p["L_K"]) * math.sin(a)
               + p["m_B"] * p["L_B"] * math.sin(th))
        return math.asin(-num / (2 * p["m_U"] * p["L_U"] + p["m_B"] * p["L_H"]))

    def gains(s):  # linear in s between the schedule's points, clamped at the ends
        if s <= points[0][0]:
            return points[0][1], points[0][2]
        if s >= points[-1][0]:
            return points[-1][1], points[-1][2]
        i = next(i for i in range(1, len(points)) if points[i][0] >= s)
        (sa, ka, ua), (sb, kb, ub) = points[i - 1], points[i]
        w = (s - sa) / (sb - sa)
        return (1 - w) * ka + w * kb, (1 - w) * ua + w * ub

    def pose(s):
        a = math.pi / 2 + s * (alpha_end - math.pi / 2)
        th = -math.pi / 2 * (1 - s)
        return np.array([0.0, a, gamma_star(a, th), th])

    def sat(v):
        return min(1.0, max(-1.0, v))

    def torques(u, y):  # tau = sigma sat(u) - zeta w (eq. 2.45)
        return (sigma[0] * u[0] - zeta[0] * (y[4] - y[5]),
                sigma[1] * u[1] - zeta[1] * (y[5] - y[6]),
                sigma[2] * u[2] - zeta[2] * (y[6] - y[7]))

    def deriv_free(t, y, u):
        a = free(*y, *torques(u, y))
        return [y[4], y[5], y[6], y[7], a[0], a[1], a[2], a[3]]

    def deriv_ground(t, y, u):
        a = ground(*y, *torques(u, y))
        return [y[4], 0.0, y[6], y[7], a[0], 0.0, a[1], a[2]]

    def lifts(t, y, u):  # alpha_dd of the free motion: < 0 lifts the lower legs off the ground
        return free(*y, *torques(u, y))[1]

    def lands(t, y, u):  # alpha reaching pi/2 while moving towards the ground
        # Gated on alphad > 0: legs released at rest exactly on the limit (the kneeling start,
        # where alpha_dd is rounding noise) stay exactly there for a while, and an ungated
        # alpha - pi/2 = 0 would count as an up-crossing at once, landing them again.
        return y[1] - limit if y[5] > 0.0 else y[1] - limit - 1e-9

    lifts.terminal, lifts.direction = True, -1
    lands.terminal, lands.direction = True, 1

    def impact(y):  # onto alphad = 0: qrd+ = qrd- - Mr^-1 a^T (a Mr^-1 a^T)^-1 a qrd-
        mr = np.array(mass_free(y[0], y[1], y[2], y[3]), dtype=float)
        minv_a = np.linalg.solve(mr, np.array([0.0, 1.0, 0.0, 0.0]))
        out = np.array(y, dtype=float)
        out[1] = limit
        out[4:] -= minv_a * (y[5] / minv_a[1])
        return out

    y = np.concatenate([pose(0.0), np.zeros(4)])  # at rest, kneeling
    on_ground = True
    steps = int(round(o["duration_s"] / h))
    contact = {"ground": deriv_ground, "free": deriv_free, "lifts": lifts, "lands": lands,
               "impact": impact, "limit": limit, "rate": 5}
    rows = []
    for kk in range(steps + 1):
        t = kk * h
        s = 0.5 * (1 - math.cos(math.pi * min(1.0, max(0.0, (t - t0) / stand_s))))
        k, u_star = gains(s)
        err = np.concatenate([y[:4] - pose(s), y[4:]])
        u = [sat(v) for v in k @ err + u_star]
        rows.append((t, -r * y[0], *y[:4], -r * y[4], *y[4:], *u, 1.0 if on_ground else 0.0))
        if abs(y[3]) > fall or abs(y[1]) > fall or kk == steps:
            break
        y, on_ground = contact_tick(t, h, y, u, on_ground, contact)
    return rows


def main():
    return timed_main(__doc__.split("\n\n")[0], lambda setup: derive_plant(setup["parameters"]),
                      simulate, HEADER)


if __name__ == "__main__":
    sys.exit(main())
