#!/usr/bin/python3
"""Switchbot's kneel-to-stand and moonwalk (section 3.2.4) as a control engineer writes them in
Python: the peer `rapid sim switchbot --scenario stand|moonwalk --ideal-sensors` is measured
against (issue 15, docs/benchmarks.md "Switchbot and SkySweeper against a scipy peer" and
"Switchbot moonwalk against a scipy peer").

Stand. The plant is derived with sympy as section 2.4.4 states it, both legs together: q = (x,
phi, alpha, gamma, theta), the pulleys at (x, r), the lower legs' centre at L_L and the knee at
L_K from the axle along alpha, the upper legs' centre at L_U and the hip at L_H from the knee
along gamma, the body's centre at L_B from the hip along theta (a link at angle b from P has its
far point at P + L(-sin b, cos b)); per-side masses and inertias counted twice, the body once; T
and V of the four bodies, Euler-Lagrange for M and F. The three motor pairs of eqs. 2.43-2.45:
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

Moonwalk. The seven-body model of section 2.4.4, q = (phi_R, phi_L, alpha_R, alpha_L, gamma_R,
gamma_L, theta): the right pulley at (-r phi_R, r) (its no slip built in, x = -r phi_R), the
right leg up to the hip as above, the left leg from the hip down (the left knee at L_H, the left
pulley at L_K further, each against its link's direction), the left upper leg's centre L_U from
its knee, the left lower leg's L_L from its pulley; every mass and inertia once, T and V of the
seven bodies, Euler-Lagrange; the six motors of eqs. 2.53-2.54 (pulleys on phi_R, phi_L with
back-EMF on phi - alpha, knees on alpha - gamma, hips on gamma - theta, per leg). The left pulley
on the ground without slip is not the C++'s Udwadia-Kalaba form of eqs. 2.56-2.61 with its
printed A and b: the peer holds the left pulley's two coordinates (its height, and x + r phi_L),
takes their Jacobian A(q) and Adot qd from sympy, and solves the Lagrange multipliers' linear
system [M -A^T; A 0] (qdd, lambda) = (B tau - F, -Adot qd) with numpy at every evaluation (M, F,
A, Adot qd lambdified together once, cse=True; where all four leg links are vertical the height
row vanishes and the least-squares solution is taken). The rows are stabilised as the C++ does
(Baumgarte, -Adot qd - 2 w A qd - w^2 c with the peer's own residual c(q) and the setup's w):
without that, solve_ivp at rtol 1e-8 lets the left pulley drift off the ground as the legs come
to rest all vertical, and its trajectory is 5e-4 rad off in phi by 13 s (docs/benchmarks.md,
"Switchbot moonwalk against a scipy peer"). The controller is the scenario's
(robots/switchbot_sim.cpp `moonwalk`): alpha_R* = -alpha_L* = A sin(2 pi (t - t0)/P) over the
cycles (0 outside), gamma* of eq. 3.12 on the half model (per-side masses once,
half the body; theta* = 0), the pulleys' phi_R* = 0 and phi_L* of eq. 3.13; decentralized, each
leg u = K(alpha*) (phi - phi*, alpha - alpha*, gamma - gamma*, theta, the four rates) + u*(alpha*)
with the designMoonwalk schedule (parameter alpha*, that leg's own) interpolated as for stand.
Nothing switches, so solve_ivp needs no events. The run stops when |theta| exceeds the fall angle.

Usage: switchbot_peer.py SETUP.json [--out traj.csv] [--repeat N] [--fixed-step [SUBSTEPS]]
(the setup names the scenario; --fixed-step, moonwalk only: integrate each tick with the
classical RK4 at the setup's substeps, as the C++ does, or at SUBSTEPS, instead of solve_ivp: the
model check of sim_vs_peer.py, and the C++ integrator's convergence); prints one JSON line with
the simulated time, the best wall and CPU time of the repeats (the sympy derivation, done once,
apart) and the simulated seconds per wall and per CPU second.
Needs python3-numpy, python3-scipy, python3-sympy (Debian).
"""

import math
import sys

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from sim_peer_common import (contact_tick, euler_lagrange, multiplier_accelerations,
                             planar_lagrangian, rk4, timed_main)

HEADERS = {
    "stand": "t_s,x,phi,alpha,gamma,theta,xd,phid,alphad,gammad,thetad,u_P,u_K,u_H,modes",
    "moonwalk": "t_s,phi_R,phi_L,alpha_R,alpha_L,gamma_R,gamma_L,theta,phi_Rd,phi_Ld,alpha_Rd,"
                "alpha_Ld,gamma_Rd,gamma_Ld,thetad,u_P_R,u_P_L,u_K_R,u_K_L,u_H_R,u_H_L,modes",
}
NAMES = ["m_P", "m_L", "m_U", "m_B", "J_P", "J_L", "J_U", "J_B", "L_L", "L_K", "L_U", "L_H", "L_B",
         "r", "g"]


def along(px, py, length, angle):
    """The point `length` from (px, py) along a link at `angle` (CCW from vertical)."""
    return px - length * sp.sin(angle), py + length * sp.cos(angle)


def sat(v):
    return min(1.0, max(-1.0, v))


def gamma_star(p, alpha, theta, per_side):
    """Eq. 3.12 with per-side masses counted `per_side` times (2: both legs; 1 and half the body:
    the half model of the moonwalk design): sum of m x = 0 over the pulleys."""
    mb = p["m_B"] * per_side / 2
    num = ((per_side * p["m_L"] * p["L_L"] + (per_side * p["m_U"] + mb) * p["L_K"]) *
           math.sin(alpha) + mb * p["L_B"] * math.sin(theta))
    return math.asin(-num / (per_side * p["m_U"] * p["L_U"] + mb * p["L_H"]))


def schedule(controller):
    """K and u* at a parameter, linear between the schedule's points, clamped at the ends (as
    ScheduledController::at)."""
    points = [(pt["parameter"], np.array(pt["k"], dtype=float).reshape(pt["k_rows"], -1),
               np.array(pt["u_star"], dtype=float)) for pt in controller["points"]]

    def gains(s):
        if s <= points[0][0]:
            return points[0][1], points[0][2]
        if s >= points[-1][0]:
            return points[-1][1], points[-1][2]
        i = next(i for i in range(1, len(points)) if points[i][0] >= s)
        (sa, ka, ua), (sb, kb, ub) = points[i - 1], points[i]
        w = (s - sa) / (sb - sa)
        return (1 - w) * ka + w * kb, (1 - w) * ua + w * ub

    return gains


def derive_stand(p):
    """Lambdified reduced mass matrices and right-hand sides of both contact modes."""
    x, phi, alpha, gamma, theta = sp.symbols("x phi alpha gamma theta", real=True)
    xd, phid, alphad, gammad, thetad = sp.symbols("xd phid alphad gammad thetad", real=True)
    tau_p, tau_k, tau_h = sp.symbols("tau_P tau_K tau_H", real=True)
    q = sp.Matrix([x, phi, alpha, gamma, theta])
    qd = sp.Matrix([xd, phid, alphad, gammad, thetad])
    syms = sp.symbols(" ".join(NAMES), positive=True)
    mp, ml, mu, mb, jp, jl, ju, jb, ll, lk, lu, lh, lb, r, g = syms
    knee = along(x, r, lk, alpha)
    hip = along(*knee, lh, gamma)
    # (mass, inertia, centre x, centre y, angle); both legs: per-side figures twice.
    bodies = [(2 * mp, 2 * jp, x, r, phi),
              (2 * ml, 2 * jl, *along(x, r, ll, alpha), alpha),
              (2 * mu, 2 * ju, *along(*knee, lu, gamma), gamma),
              (mb, jb, *along(*hip, lb, theta), theta)]
    m_mat, f_vec = euler_lagrange(planar_lagrangian(bodies, q, qd, g), q, qd)
    b_tau = sp.Matrix([0, tau_p, tau_k, -tau_k + tau_h, -tau_h])  # eq. 2.43
    values = dict(zip(syms, (p[n] for n in NAMES)))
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


def derive_moonwalk(p):
    """The seven-body model: one lambdified function of (q, qd) giving M, F, the left pulley's
    rows A and their Adot qd; B and the back-EMF rows W (tau = sigma sat(u) - zeta W qd)."""
    q = sp.Matrix(sp.symbols("phi_R phi_L alpha_R alpha_L gamma_R gamma_L theta", real=True))
    qd = sp.Matrix(sp.symbols("phi_Rd phi_Ld alpha_Rd alpha_Ld gamma_Rd gamma_Ld thetad",
                              real=True))
    phr, phl, ar, al, gr, gl, th = q
    syms = sp.symbols(" ".join(NAMES), positive=True)
    mp, ml, mu, mb, jp, jl, ju, jb, ll, lk, lu, lh, lb, r, g = syms
    pulley_r = (-r * phr, r)
    knee_r = along(*pulley_r, lk, ar)
    hip = along(*knee_r, lh, gr)
    knee_l = along(*hip, -lh, gl)  # down the left leg: against the links' direction
    pulley_l = along(*knee_l, -lk, al)
    bodies = [(mp, jp, *pulley_r, phr), (mp, jp, *pulley_l, phl),
              (ml, jl, *along(*pulley_r, ll, ar), ar), (ml, jl, *along(*pulley_l, ll, al), al),
              (mu, ju, *along(*knee_r, lu, gr), gr), (mu, ju, *along(*knee_l, lu, gl), gl),
              (mb, jb, *along(*hip, lb, th), th)]
    m_mat, f_vec = euler_lagrange(planar_lagrangian(bodies, q, qd, g), q, qd)
    # The left pulley held: its height r and no slip, x_L + r phi_L = 0 (as x = -r phi_R).
    coords = sp.Matrix([pulley_l[1] - r, pulley_l[0] + r * phl])
    a_mat = coords.jacobian(q)
    adot_qd = (a_mat * qd).jacobian(q) * qd
    values = dict(zip(syms, (p[n] for n in NAMES)))
    exprs = [e.subs(values) for e in (m_mat, f_vec, a_mat, adot_qd, coords)]
    qs, qds = list(q), list(qd)
    # Motors (eqs. 2.53-2.54): pulleys R, L; knees R, L; hips R, L. B's columns, W's rows.
    unit = np.eye(7)
    pairs = [(0, 2), (1, 3), (2, 4), (3, 5), (4, 6), (5, 6)]
    w_rows = np.array([unit[a] - unit[b] for a, b in pairs])
    b_mat = np.array([unit[0], unit[1], *w_rows[2:]]).T
    sigma = np.array([p["sigma_P"]] * 2 + [p["sigma_K"]] * 2 + [p["sigma_H"]] * 2)
    zeta = np.array([p["zeta_P"]] * 2 + [p["zeta_K"]] * 2 + [p["zeta_H"]] * 2)
    return {"terms": sp.lambdify([qs, qds], exprs[:4], "numpy", cse=True),
            "residual": sp.lambdify([qs], exprs[4], "numpy", cse=True),
            "b": b_mat, "w": w_rows, "sigma": sigma, "zeta": zeta}


def derive_plant(setup):
    p = setup["parameters"]
    return derive_stand(p) if setup["scenario"] == "stand" else derive_moonwalk(p)


def simulate_stand(setup, plant):
    p, c, o = setup["parameters"], setup["controller"], setup["options"]
    h = c["sample_time_s"]
    gains = schedule(c)
    limit = setup["contact"]["alpha_limit_rad"]
    r = p["r"]
    free, ground, mass_free = plant["free"], plant["ground"], plant["mass_free"]
    sigma = [2 * p["sigma_P"], 2 * p["sigma_K"], 2 * p["sigma_H"]]
    zeta = [2 * p["zeta_P"], 2 * p["zeta_K"], 2 * p["zeta_H"]]
    t0, stand_s, alpha_end, fall = (o["ramp_start_s"], o["stand_s"], o["alpha_end_rad"],
                                    o["fall_rad"])

    def pose(s):
        a = math.pi / 2 + s * (alpha_end - math.pi / 2)
        th = -math.pi / 2 * (1 - s)
        return np.array([0.0, a, gamma_star(p, a, th, 2), th])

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


def simulate_moonwalk(setup, plant, fixed_step):
    p, c, o = setup["parameters"], setup["controller"], setup["options"]
    h = c["sample_time_s"]
    gains = schedule(c)
    terms, residual, b_mat, w_rows = plant["terms"], plant["residual"], plant["b"], plant["w"]
    sigma, zeta = plant["sigma"], plant["zeta"]
    amp, period, t0 = o["amplitude_rad"], o["period_s"], o["start_s"]
    t_end = t0 + period * o["cycles"]
    omega = setup["integrator"]["stabilisation_rad_s"]
    substeps = fixed_step or setup["integrator"]["rk4_substeps"]

    def deriv(t, y, u):
        m_mat, f_vec, a_mat, rate = (np.array(e, dtype=float) for e in terms(y[:7], y[7:]))
        tau = sigma * u - zeta * (w_rows @ y[7:])
        # Held rows: A qdd = -Adot qd, stabilised (Baumgarte) to A qdd = -Adot qd - 2 w A qd -
        # w^2 c: the twice-differentiated rows alone let the integration error drift the left
        # pulley off the ground, worst near the legs all vertical, where the height row vanishes.
        c_now = np.array(residual(y[:7]), dtype=float).ravel()
        rate = rate.ravel() + 2 * omega * (a_mat @ y[7:]) + omega ** 2 * c_now
        qdd, _ = multiplier_accelerations(m_mat, a_mat, b_mat @ tau - f_vec.ravel(), rate)
        return np.concatenate([y[7:], qdd])

    y = np.zeros(14)  # at rest, legs straight, pulleys together
    steps = int(round(o["duration_s"] / h))
    rows = []
    for kk in range(steps + 1):
        t = kk * h
        a_r = 0.0 if t < t0 or t > t_end else amp * math.sin(2 * math.pi * (t - t0) / period)
        g_r = gamma_star(p, a_r, 0.0, 1)
        phi_l = 2 / p["r"] * (p["L_K"] * math.sin(a_r) + p["L_H"] * math.sin(g_r))  # eq. 3.13
        ref = np.array([0.0, phi_l, a_r, -a_r, g_r, -g_r, 0.0])
        u = np.zeros(6)
        for side in (0, 1):  # decentralized: each leg from its own (phi, alpha, gamma) and theta
            idx = [side, 2 + side, 4 + side, 6]
            k, u_star = gains(ref[2 + side])
            err = np.concatenate([y[idx] - ref[idx], y[[i + 7 for i in idx]]])
            u[[side, 2 + side, 4 + side]] = [sat(v) for v in k @ err + u_star]
        rows.append((t, *y, *u, 0.0))
        if abs(y[6]) > o["fall_theta_rad"] or kk == steps:
            break
        if fixed_step is not None:
            y = rk4(deriv, t, h, y, substeps, (u,))
            continue
        sol = solve_ivp(deriv, (t, t + h), y, method="RK45", rtol=1e-8, atol=1e-10, args=(u,))
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {t}: {sol.message}")
        y = sol.y[:, -1]
    return rows


def simulate(setup, plant, fixed_step):
    if setup["scenario"] != "stand":
        return simulate_moonwalk(setup, plant, fixed_step)
    if fixed_step is not None:
        raise SystemExit("switchbot_peer.py: --fixed-step is the moonwalk's model check only")
    return simulate_stand(setup, plant)


def main():
    return timed_main(__doc__.split("\n\n")[0], derive_plant, simulate,
                      lambda setup: HEADERS[setup["scenario"]], fixed_step=True)


if __name__ == "__main__":
    sys.exit(main())
