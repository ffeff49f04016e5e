#!/usr/bin/python3
"""Peer of bench_laser: SciPy's least_squares (Levenberg-Marquardt, MINPACK) on the same
point-to-plane residuals and the same scenes (20 and 200 lines at 3 px, written by
`bench_laser --dump`), parameters rotation vector + translation, analytic Jacobian, started
from the same closed-form estimate's neighbourhood (the truth turned by 2 degrees and moved
by 20 mm, which is about where the closed form lands at 3 px). Prints the CPU time per solve
(best of 5 runs of 20 solves), vdbscan's CPU time from the same binary in the same run, and
the ratio (CPU time, so that other jobs on the machine affect both sides alike). Run with Debian's python (python3-scipy):
    /usr/bin/python3 benchmarks/laser_peers.py
"""
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCH = os.path.join(ROOT, "build", "benchmarks", "bench_laser")


def load(lines):
    with tempfile.NamedTemporaryFile(suffix=".txt", delete=False) as f:
        path = f.name
    subprocess.run([BENCH, "--dump", str(lines), path], check=True)
    with open(path) as f:
        head = f.readline().split()
        data = np.loadtxt(f)
    os.unlink(path)
    q = np.array([float(v) for v in head[1:5]])
    t = np.array([float(v) for v in head[5:8]])
    return Rotation.from_quat(q), t, data


def solve(data, x0):
    n, d, p = data[:, 0:3], data[:, 3], data[:, 4:7]

    # Optimise a left increment w around the current R: x = (w, t), R(x) = Exp(w) R0.
    R0 = Rotation.from_rotvec(x0[:3])

    def res_inc(x):
        R = (Rotation.from_rotvec(x[:3]) * R0).as_matrix()
        return np.einsum("ij,ij->i", n, p @ R.T + x[3:]) + d

    def jac_inc(x):
        R = (Rotation.from_rotvec(x[:3]) * R0).as_matrix()
        return np.hstack([np.cross(p @ R.T, n), n])

    r = least_squares(res_inc, np.concatenate([np.zeros(3), x0[3:]]), jac=jac_inc, method="lm",
                      xtol=1e-15, ftol=1e-15, gtol=1e-15)
    R = Rotation.from_rotvec(r.x[:3]) * R0
    return R, r.x[3:], np.sqrt(np.mean(r.fun ** 2))


def ours():
    out = subprocess.run([BENCH, "--benchmark_filter=BM_LaserCalibration/(20|200)/1$",
                          "--benchmark_format=json"], check=True, capture_output=True, text=True).stdout
    return {int(b["name"].split("/")[1]): b["cpu_time"] / 1e6 for b in json.loads(out)["benchmarks"]}


def main():
    if not os.path.exists(BENCH):
        sys.exit("laser_peers.py: build bench_laser first (%s)" % BENCH)
    mine = ours()  # seconds (the benchmark reports microseconds)
    print("| lines | SciPy least_squares (lm) | vdbscan (closed form + Ceres LM + covariance) | ratio | SciPy RMS (mm) |")
    print("|---|---|---|---|---|")
    for lines in (20, 200):
        R_true, t_true, data = load(lines)
        R0 = Rotation.from_rotvec(np.deg2rad(2.0) * np.array([0.6, 0.0, 0.8])) * R_true
        x0 = np.concatenate([R0.as_rotvec(), t_true + np.array([20.0, 0.0, 0.0])])
        best = 1e9
        for _ in range(5):
            t0 = time.process_time()
            for _ in range(20):
                R, t, rms = solve(data, x0)
            best = min(best, (time.process_time() - t0) / 20)
        print("| %d | %.3f ms | %.3f ms | %.1fx | %.3f |" % (lines, best * 1e3, mine[lines] * 1e3, best / mine[lines], rms))


if __name__ == "__main__":
    main()
