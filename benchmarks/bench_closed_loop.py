"""One closed-loop case, every way twbr can run it, against a naive numpy RK4 loop.

The paper's MM-controller case (MM plant, Table 5 with eq. (14)'s wheels, gamma0 = pi/4, sgn,
1 kHz, 1 RK4 step per sample) for ``t_end`` seconds:

- ``compiled``: ``simulate_closed_loop`` as ``twbr run`` runs it (the numba kernel of
  sim/case_kernels.py; the first call in a process loads it from numba's disk cache, timed
  apart as ``load``);
- ``numpy``: the same loop in numpy (``engine="numpy"``, the reference the kernel equals);
- ``naive``: :func:`naive_loop` below, the closed loop as a user would write it in ~60 lines of
  numpy (mass matrix solved with ``np.linalg.solve``, the eq. (30) coefficients probed from the
  right-hand side, RK4 on a numpy vector);
- ``solve_ivp``: twbr's numpy loop with one DOP853 solve per sample (rtol = atol = 1e-11).

Prints wall time, simulated case-seconds per wall second, the ratios, and each path's largest
state difference from the compiled one. Usage::

    .venv/bin/python benchmarks/bench_closed_loop.py [t_end]     # default 5 s of simulated time
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from twbr_cli.control import sliding_mode as control_sliding_mode
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.sim import closed_loop as sim_closed_loop
from twbr_cli.sim.settings import IntegrationSettings


def naive_loop(p: RobotParams, x0: np.ndarray, t_end: float, rate_hz: float = 1000.0) -> np.ndarray:
    """The paper's sliding-mode closed loop in plain numpy; states at every 10th sample (7, n)."""
    k1, k2, k3, k4, k5, k6, c1, c2, c3 = 2.0, 4.0, 0.4, 0.2, 0.4, 0.2, 0.4, 0.4, 0.4
    mh, K = p.m_ch * p.h, p.I_xx + p.m_ch * p.h**2 - p.I_zz

    def accel(g, u, thd, gd, tau1, tau2):
        M = np.array([[p.M_u, 0.0, mh * np.cos(g)],
                      [0.0, p.J_0 + (p.I_xx + p.m_ch * p.h**2) * np.sin(g)**2 + p.I_zz * np.cos(g)**2, 0.0],
                      [mh * np.cos(g), 0.0, p.A_gamma]])
        f = np.array([mh * np.sin(g) * (gd**2 + thd**2) + (tau1 + tau2) / p.r_w,
                      -K * np.sin(2 * g) * gd * thd - mh * np.sin(g) * thd * u + p.l * (tau2 - tau1) / p.r_w,
                      0.5 * K * np.sin(2 * g) * thd**2 + p.m_ch * p.g * p.h * np.sin(g) - tau1 - tau2])
        return np.linalg.solve(M, f)  # (udot, thddot, gddot)

    def rhs(x, tau1, tau2):
        a = accel(x[3], x[4], x[5], x[6], tau1, tau2)
        return np.array([x[4] * np.cos(x[2]), x[4] * np.sin(x[2]), x[5], x[6], a[0], a[1], a[2]])

    def control(x, z):
        g, u, thd, gd = x[3], x[4], x[5], x[6]
        a0 = accel(g, 0, 0, 0, 0, 0)
        L = accel(g, 0, 1, 0, 0, 0) - a0
        P = accel(g, 0, 0, 1, 0, 0) - a0
        X = accel(g, 0, 0, 0, 0.5, 0.5) - a0
        Lt, Pt, Xt = accel(g, 1, 1, 0, 0, 0)[1], accel(g, 0, 1, 1, 0, 0)[1], accel(g, 0, 0, 0, 0.5, -0.5)[1]
        b = X[2] / X[0]
        s1 = u - z[2] + c1 * (z[0] - z[1])
        s2 = gd + c2 * g
        s3 = thd - 1.0 + c3 * (x[2] - z[3])
        udot_d = (-(L[2] - b * L[0]) * thd**2 - (P[2] - b * P[0]) * gd**2 - (a0[2] - b * a0[0])
                  - c2 * gd - k3 * np.sign(s2) - k4 * s2) / b
        tau_v = (-L[0] * thd**2 - P[0] * gd**2 - a0[0] + udot_d - c1 * (u - z[2])
                 - k1 * np.sign(s1) - k2 * s1) / X[0]
        tau_w = (-Lt * thd * u - Pt * gd * thd - c3 * (thd - 1.0) - k5 * np.sign(s3) - k6 * s3) / Xt
        return 0.5 * (tau_v + tau_w), 0.5 * (tau_v - tau_w), udot_d

    dt = 1.0 / rate_hz
    n = int(round(t_end * rate_hz))
    x, z = np.array(x0, dtype=float), np.array([0.0, 0.0, x0[4], x0[2]])
    out = [x.copy()]
    for k in range(n):
        tau1, tau2, udot_d = control(x, z)
        z = z + dt * np.array([x[4], z[2], udot_d, 1.0])
        k_1 = rhs(x, tau1, tau2)
        k_2 = rhs(x + 0.5 * dt * k_1, tau1, tau2)
        k_3 = rhs(x + 0.5 * dt * k_2, tau1, tau2)
        k_4 = rhs(x + dt * k_3, tau1, tau2)
        x = x + dt / 6 * (k_1 + 2 * k_2 + 2 * k_3 + k_4)
        if (k + 1) % 10 == 0:
            out.append(x.copy())
    return np.array(out).T


def main(t_end: float = 5.0) -> None:
    p = RobotParams.eq14()
    x0 = np.array([0.0, 0.0, 0.0, math.pi / 4, 0.0, 0.0, 0.0])
    cfg = control_sliding_mode.ControllerConfig(model="modified", params=p)
    settings = IntegrationSettings(t_end=t_end, sample_dt=0.01, rtol=1e-11, atol=1e-11)

    start = time.perf_counter()
    short = IntegrationSettings(t_end=0.01, sample_dt=0.01)
    sim_closed_loop.simulate_closed_loop("modified", p, x0, cfg, short)
    load = time.perf_counter() - start
    def twbr(**kw):
        return lambda: sim_closed_loop.simulate_closed_loop("modified", p, x0, cfg, settings, **kw).states

    paths = {"compiled": twbr(), "numpy": twbr(engine="numpy"), "naive": lambda: naive_loop(p, x0, t_end),
             "solve_ivp": twbr(integrator="solve_ivp")}
    runs = {}
    for label, run in paths.items():
        repeats = 20 if label == "compiled" else 1
        start = time.perf_counter()
        for _ in range(repeats):
            states = run()
        runs[label] = ((time.perf_counter() - start) / repeats, states)
    print(f"paper MM-controller case, {t_end:g} s simulated, 1 kHz, RK4 x1; "
          f"kernel load (numba cache) {load:.3f} s")
    compiled_s, compiled = runs["compiled"]
    naive_s = runs["naive"][0]
    for label, (seconds, states) in runs.items():
        diff = float(np.max(np.abs(states - compiled)))
        print(f"{label:<10} {seconds:8.4f} s  {t_end / seconds:9.1f} case-s/s  "
              f"{seconds / compiled_s:7.1f}x the compiled time  max |state - compiled| = {diff:.1e}")
    print(f"compiled / naive numpy RK4 loop: {naive_s / compiled_s:.0f}x (the issue asks >= 10x)")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 5.0)
