#!/usr/bin/python3
"""The Python peer of `rapid batch` (issue 15): the paper's plain identification pipeline the way
a QA engineer would write it with numpy and pandas, over a folder of trial CSVs. Read-only: no
store, no rig calibration, no corrections (docs/identification.md lists the biases this plain
pipeline has; the peer is for timing, its numbers are printed only to show it did the work).

Per trial (RAPID dissertation section 4.2.2 and 4.5):
  theta  = encoder_counts * 2*pi / (4 * encoder_cpr)
  omega  by eq. 4.2: (-theta[k-2] - 4 theta[k-1] + 4 theta[k+1] + theta[k+2]) / 12h
  domega by eq. 4.2 on omega smoothed with a 21-sample Gaussian window
  V      = duty * supply_v
  A(n) x = b(n) (eq. 4.3), rows [i, w, 0, 0, 0] = V and [0, -i, dw, w, sgn w] = 0,
  x = R_A^-1 R_Ab with R_A = sum A^T A, R_Ab = sum A^T b
then per motor (motor_serial) the mean and std of r, k, J_S, b, c_S.

Usage: batch_peer.py DIR      (prints the lot table, then one line of timing on stderr)
"""
import glob
import os
import sys
import time

import numpy as np
import pandas as pd


def read_trial(path):
    meta = {}
    with open(path, encoding="utf-8-sig") as f:
        for line in f:
            if not line.startswith("#"):
                break
            key, _, value = line[1:].partition(":")
            meta[key.strip()] = value.strip()
    data = pd.read_csv(path, comment="#", encoding="utf-8-sig")
    return meta, data


def eq42(x, h):
    d = np.zeros_like(x)
    d[2:-2] = (-x[:-4] - 4.0 * x[1:-3] + 4.0 * x[3:-1] + x[4:]) / (12.0 * h)
    return d


def identify(meta, data):
    h = 1.0 / float(meta.get("sample_rate_hz", 100))
    cpr = float(meta.get("encoder_cpr", 2500))
    theta = data["encoder_counts"].to_numpy(dtype=float) * 2.0 * np.pi / (4.0 * cpr)
    i = data["current_a"].to_numpy()
    v = data["duty"].to_numpy() * data["supply_v"].to_numpy()
    w = eq42(theta, h)
    n = np.arange(21) - 10
    g = np.exp(-0.5 * (n / 3.5) ** 2)
    g /= g.sum()
    dw = eq42(np.convolve(w, g, mode="same"), h)
    keep = slice(12, len(w) - 12)  # where both stencils and the window are inside the trial
    i, v, w, dw = i[keep], v[keep], w[keep], dw[keep]
    zero = np.zeros_like(i)
    a = np.vstack([np.column_stack([i, w, zero, zero, zero]),
                   np.column_stack([zero, -i, dw, w, np.sign(w)])])
    b = np.concatenate([v, zero])
    x = np.linalg.solve(a.T @ a, a.T @ b)
    return x


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    start = time.perf_counter()
    rows, samples = [], 0
    for path in sorted(glob.glob(os.path.join(sys.argv[1], "*.csv"))):
        try:
            meta, data = read_trial(path)
            x = identify(meta, data)
        except Exception as e:  # a bad file is reported and skipped, as rapid batch does
            print(f"batch_peer: {path}: {e}", file=sys.stderr)
            continue
        samples += len(data)
        rows.append([meta.get("motor_serial", ""), *x])
    lot = pd.DataFrame(rows, columns=["motor", "r_ohm", "k_nm_per_a", "js_kgm2", "b_nm_s", "cs_nm"])
    summary = lot.groupby("motor").agg(["mean", "std"])
    print(summary.to_string())
    elapsed = time.perf_counter() - start
    print(f"batch_peer: {len(rows)} trial(s), {samples} samples in {elapsed:.2f} s "
          f"({samples / elapsed:.3g} samples/s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
