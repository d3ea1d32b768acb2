"""Closed-loop plant integration: fixed-step RK4 (the default) against one solve_ivp per sample.

Runs the paper's MM-controller case for a few seconds both ways and prints the wall time of
each, their ratio (one run, same machine), and the largest state difference. Usage::

    .venv/bin/python benchmarks/bench_closed_loop.py [t_end]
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


def main(t_end: float = 2.0) -> None:
    p = RobotParams()
    x0 = np.array([0.0, 0.0, 0.0, math.pi / 4, 0.0, 0.0, 0.0])
    cfg = control_sliding_mode.ControllerConfig(model="modified", params=p)
    settings = IntegrationSettings(t_end=t_end, sample_dt=0.01, rtol=1e-11, atol=1e-11)
    runs = {}
    for label, kwargs in (("rk4 x1", {"substeps": 1}), ("rk4 x2", {"substeps": 2}),
                          ("solve_ivp DOP853 1e-11", {"integrator": "solve_ivp"})):
        start = time.perf_counter()
        traj = sim_closed_loop.simulate_closed_loop("modified", p, x0, cfg, settings, **kwargs)
        runs[label] = (time.perf_counter() - start, traj)
    ref_time, ref = runs["solve_ivp DOP853 1e-11"]
    n = int(round(t_end * cfg.rate_hz))
    for label, (seconds, traj) in runs.items():
        diff = float(np.max(np.abs(traj.states - ref.states)))
        print(f"{label:<24} {seconds:7.3f} s  ({1e6 * seconds / n:6.1f} us/sample)  "
              f"{ref_time / seconds:5.1f}x faster than solve_ivp  max |state - solve_ivp| = {diff:.2e}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 2.0)
