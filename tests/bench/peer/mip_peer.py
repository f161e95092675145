#!/usr/bin/python3
"""The MIP closed loop as a control engineer writes it in Python: the peer `rapid sim mip` is
measured against (issue 15, docs/benchmarks.md "Robot simulation against a scipy peer").

The plant is derived with sympy exactly as Appendix B's eyeFlingEOM.m does it (section 2.3):
q = (gamma, x, phi, theta), wheel and chassis centres of mass, T_W + T_C + T_M, V, Euler-Lagrange
for M and F, B = (n, 0, 0, -n), the constraints no-slip (xd + r phid = 0) and no-backlash
(gammad - phid = 0) by an orthonormal null-space basis S, reduced coordinates (phi, theta) and
qr_dd = S_B [S^T M S]^-1 S^T (B tau - F + Q_push) with tau = sigma sat(u) - (zeta + b) w - c_M sgn(w),
w = gammad - thetad. The accelerations are lambdified to numpy once; each controller tick
restarts scipy.integrate.solve_ivp (RK45, rtol 1e-8, atol 1e-10) over [t, t + h) with the duty
(ZOH) and the push (its value at the tick's midpoint) held.

The discrete controller (u = K_i (x - x_ref, xi), xi += h (phi - phi_ref), eq. 3.11), the sensors
(quantised encoder, gyro and accelerometer with bias and white noise, section 4.4) and the
complementary filter and gyro low-pass (section 4.1) follow robots/mip_sim.cpp line by line. The
parameters, gains and options come from the JSON `mip_sim_run --setup` writes, so both sides
simulate the same robot with the same controller. The noise is numpy's (a different stream from
the C++ one), so only the `ideal` and `noiseless` sensor modes give comparable trajectories.

Usage: mip_peer.py SETUP.json [--out traj.csv] [--repeat N]; prints one JSON line with the
simulated time, the best wall and CPU time of the repeats (the sympy derivation, done once, apart)
and the simulated seconds per wall and per CPU second.
Needs python3-numpy, python3-scipy, python3-sympy (Debian).
"""

import math
import sys

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

from sim_peer_common import euler_lagrange, timed_main


def derive_plant(p):
    """Lambdified qr_dd(phi, theta, phid, thetad, tau, push) of section 2.3 (Appendix B): derived
    with symbolic parameters, simplified, then the numbers substituted (as eyeFlingEOM.m does)."""
    gamma, x, phi, theta = sp.symbols("gamma x phi theta", real=True)
    gammad, xd, phid, thetad = sp.symbols("gammad xd phid thetad", real=True)
    tau, push = sp.symbols("tau push", real=True)
    mc, mw, r, lc, jw, jc, jm, g, n = sp.symbols("m_c m_w r L_c J_w J_c J_m g n", positive=True)
    q = sp.Matrix([gamma, x, phi, theta])
    qd = sp.Matrix([gammad, xd, phid, thetad])
    # Centres of mass (Appendix B lines 21-27).
    xw, yw = x, r
    xc, yc = xw - lc * sp.sin(theta), yw + lc * sp.cos(theta)

    def vel(e):
        return (sp.Matrix([e]).jacobian(q) * qd)[0]

    # Kinetic energies T_W, T_C (with m_C on both terms, Appendix B line 46) and T_M.
    t_kin = (sp.Rational(1, 2) * (mw * (vel(xw) ** 2 + vel(yw) ** 2) + jw * phid ** 2)
             + sp.Rational(1, 2) * (mc * (vel(xc) ** 2 + vel(yc) ** 2) + jc * thetad ** 2)
             + sp.Rational(1, 2) * jm * (gammad - thetad) ** 2)
    lag = t_kin - (mw * g * yw + mc * g * yc)
    m_mat, f_vec = euler_lagrange(lag, q, qd)  # lines 56-67
    b_col = sp.Matrix([n, 0, 0, -n])  # line 70
    q_push = sp.Matrix([xc]).jacobian(q).T * push  # a horizontal force on the chassis: J^T F
    # Constraints A qd = 0: no backlash, no slip; S an orthonormal basis of null(A) (lines 80-97).
    a_c = sp.Matrix([[1, 0, -1, 0], [0, 1, r, 0]])
    s_mat = sp.Matrix.hstack(*[c / c.norm() for c in a_c.nullspace()])
    s_b = s_mat[2:, :]
    reduced = {x: -r * phi, xd: -r * phid, gamma: phi, gammad: phid}  # lines 100-103
    mr = sp.simplify((s_mat.T * m_mat * s_mat).subs(reduced))
    rhs = sp.simplify((s_mat.T * (b_col * tau - f_vec + q_push)).subs(reduced))
    qrdd = s_b * mr.LUsolve(rhs)
    values = {mc: p["chassis_mass_kg"], mw: p["wheel_mass_kg"], r: p["wheel_radius_m"],
              lc: p["chassis_com_m"], jw: p["wheel_inertia_kgm2"], jc: p["chassis_inertia_kgm2"],
              jm: p["rotor_inertia_kgm2"], g: p["gravity_mps2"], n: p["motor_count"]}
    return sp.lambdify((phi, theta, phid, thetad, tau, push), list(qrdd.subs(values)), "numpy",
                       cse=True)


def simulate(setup, accel):
    p, o, c = setup["parameters"], setup["options"], setup["controller"]
    h = c["sample_time_s"]
    ki = np.array(c["ki"], dtype=float)
    k = np.array(c["k"], dtype=float)
    r = p["wheel_radius_m"]
    sigma, zeta = p["stall_torque_nm"], p["backemf_damping_nm_s"]
    b_visc, c_m = p["viscous_friction_nm_s"], p["coulomb_friction_nm"] if o["plant_coulomb"] else 0.0
    cpr = p["encoder_counts_per_rev"]
    sens = o["sensors"]
    rng = np.random.default_rng(o["seed"])

    def sat(u):
        return min(1.0, max(-1.0, u))

    def torque(u, w):
        t = sigma * sat(u) - (zeta + b_visc) * w
        if c_m != 0.0 and w != 0.0:
            t -= c_m if w > 0.0 else -c_m
        return t

    def push_at(t):
        if o["scenario"] != "push":
            return 0.0
        return o["push_force_n"] if o["push_start_s"] <= t < o["push_start_s"] + o["push_duration_s"] else 0.0

    def reference_phi(t):
        if o["scenario"] != "drive":
            return 0.0
        s = min(1.0, max(0.0, (t - 0.5) / o["drive_ramp_s"]))
        return -(o["drive_distance_m"] * s) / r

    def deriv(t, xs, u, push):
        a0, a1 = accel(xs[0], xs[1], xs[2], xs[3], torque(u, xs[2] - xs[3]), push)
        return [xs[2], xs[3], a0, a1]

    def encoder(angle):
        return angle if cpr <= 0 else math.floor(angle * cpr / (2 * math.pi)) * 2 * math.pi / cpr

    tau_c = 1.0 / o["crossover_rad_s"]
    mu_ghp, mu_alp = tau_c / (tau_c + h), h / (tau_c + h)
    mu_lp = h / (1.0 / o["gyro_lowpass_rad_s"] + h)
    acc_lp = gyro_hp = lp = enc_prev = 0.0

    x = np.zeros(4)
    if o["scenario"] == "tilt":
        x[1] = o["initial_tilt_rad"]
    steps = int(round(o["duration_s"] / h))
    u, xi = 0.0, 0.0
    rows = []
    for kk in range(steps + 1):
        t = kk * h
        ref = reference_phi(t)
        if o["sensor_mode"] == "ideal":
            xe = x.copy()
        else:
            xd = deriv(t, x, u, push_at(t))
            th, thd, thdd = x[1], x[3], xd[3]
            xdd = -r * xd[2]
            d = sens["accel_height_m"]
            ax = xdd - d * (thdd * math.cos(th) - thd * thd * math.sin(th))
            ay = -d * (thdd * math.sin(th) + thd * thd * math.cos(th))
            fx, fy = ax, ay + p["gravity_mps2"]
            noisy = o["sensor_mode"] == "noisy"
            a0 = fx * math.cos(th) + fy * math.sin(th) + sens["accel_bias_mps2"][0]
            a1 = -fx * math.sin(th) + fy * math.cos(th) + sens["accel_bias_mps2"][1]
            if noisy:
                a0 += sens["accel_noise_mps2"] * rng.standard_normal()
                a1 += sens["accel_noise_mps2"] * rng.standard_normal()
            gyro = thd + sens["gyro_bias_rad_s"]
            if noisy:
                gyro += sens["gyro_noise_rad_s"] * rng.standard_normal()
            acc_angle = math.atan2(a0, a1)
            enc = encoder(x[0] - x[1])
            if kk == 0:
                acc_lp, gyro_hp, lp, enc_prev = acc_angle, 0.0, gyro, enc
            acc_lp += mu_alp * (acc_angle - acc_lp)
            gyro_hp = mu_ghp * (gyro_hp + h * gyro)
            theta_hat = acc_lp + gyro_hp
            lp += mu_lp * (gyro - lp)
            xe = np.array([theta_hat + enc, theta_hat, lp + (enc - enc_prev) / h, lp])
            enc_prev = enc
        err = xe.copy()
        err[0] -= ref
        if o["integral_action"]:
            u = sat(float(ki[:4] @ err + ki[4] * xi))
            xi += h * err[0]
        else:
            u = sat(float(k @ err))
        rows.append((t, x[0], x[1], x[2], x[3], u))
        if abs(x[1]) > o["fall_angle_rad"] or kk == steps:
            break
        # The push held over the tick like the duty (its value at the midpoint), as in C++.
        sol = solve_ivp(deriv, (t, t + h), x, method="RK45", rtol=1e-8, atol=1e-10,
                        args=(u, push_at(t + 0.5 * h)))
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {t}: {sol.message}")
        x = sol.y[:, -1]
    return rows


def main():
    return timed_main(__doc__.split("\n\n")[0], lambda setup: derive_plant(setup["parameters"]),
                      simulate, "t_s,phi_rad,theta_rad,phid_rad_s,thetad_rad_s,u")


if __name__ == "__main__":
    sys.exit(main())
