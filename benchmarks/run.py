"""Benchmark of twbr's batch path against the single-case paths, measured in one run.

    .venv/bin/python benchmarks/run.py            # about a minute on 2 cores
    .venv/bin/python benchmarks/run.py --quick    # smaller batches

Every path simulates the paper's closed loop (MM plant, MM-based controller, paper gains,
1 kHz control, 1 RK4 substep) or the paper's open-loop free response, from spread initial
tilts. Each is timed on as many cases as keeps it to a few seconds, and reported as
*simulated case-seconds per wall second* (and RK4 steps per second for the fixed-step paths),
so paths of very different speed compare as ratios measured on the same machine, same load:

- batch, numba backend, one process (twbr_cli.batch)
- batch, numpy backend (the batch as an array dimension over models.rhs / control_sliding_mode.py)
- single case, sim_closed_loop.simulate_closed_loop (RK4 per sample, numpy, one case at a time)
- plain per-case solve_ivp loop: sim_closed_loop.simulate_closed_loop(integrator="solve_ivp"), one
  DOP853 solve per control sample, as a user would write with scipy
- open loop: batch numba RK4 (h = 1 ms) vs simulate_open_loop (solve_ivp DOP853 per case)
- and, if scenarios/sweep-roa.yaml loads, the whole `twbr sweep` of it (both cores)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from twbr_cli.control import sliding_mode as control_sliding_mode  # noqa: E402
from twbr_cli.dynamics.params import RobotParams  # noqa: E402
from twbr_cli.sim import batch  # noqa: E402
from twbr_cli.sim import closed_loop as sim_closed_loop  # noqa: E402
from twbr_cli.sim.open_loop import simulate_open_loop  # noqa: E402
from twbr_cli.sim.settings import IntegrationSettings  # noqa: E402

P = RobotParams.eq14()


def starts(n: int) -> np.ndarray:
    x0 = np.zeros((7, n))
    x0[3] = np.linspace(-1.0, 1.0, n)
    x0[6] = np.linspace(0.5, -0.5, n)
    return x0


CPU: list[float] = []


def timed(fn) -> float:
    """Wall time of ``fn()``; its CPU time (this process) goes to CPU (the machine is shared)."""
    t, c = time.perf_counter(), time.process_time()
    fn()
    CPU.append(time.process_time() - c)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-sweep", action="store_true", help="skip the full twbr sweep of sweep-roa.yaml")
    args = ap.parse_args()
    q = 0.25 if args.quick else 1.0
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=P)
    rows: list[tuple[str, int, float, float, float]] = []  # name, cases, span, wall, case-s/s

    batch.simulate_closed_loop_batch("MM", P, starts(2), cfg, 0.01)  # compile / load the kernels
    n, span = int(1000 * q), 10.0
    wall = timed(lambda: batch.simulate_closed_loop_batch("MM", P, starts(n), cfg, span, backend="numba"))
    rows.append(("closed loop, batch numba (1 process)", n, span, wall, n * span / wall))
    n, span = int(1000 * q), 1.0
    wall = timed(lambda: batch.simulate_closed_loop_batch("MM", P, starts(n), cfg, span, backend="numpy"))
    rows.append(("closed loop, batch numpy (1 process)", n, span, wall, n * span / wall))
    n, span = 2, 2.0 * q
    x0 = starts(n)
    st = IntegrationSettings(t_end=span, sample_dt=0.01)
    wall = timed(lambda: [sim_closed_loop.simulate_closed_loop("MM", P, x0[:, i], cfg, st) for i in range(n)])
    rows.append(("closed loop, single case (RK4, control_sliding_mode.py)", n, span, wall, n * span / wall))
    n, span = 1, 1.0 * q
    st = IntegrationSettings(t_end=span, sample_dt=0.01, rtol=1e-8, atol=1e-10)
    x1 = starts(1)[:, 0]
    wall = timed(lambda: sim_closed_loop.simulate_closed_loop("MM", P, x1, cfg, st, integrator="solve_ivp"))
    rows.append(("closed loop, per-case solve_ivp per sample", n, span, wall, n * span / wall))

    x_ol = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])
    n, span = int(1000 * q), 10.0
    wall = timed(lambda: batch.simulate_open_loop_batch("MM", P, np.tile(x_ol[:, None], (1, n)), span, 1e-3))
    rows.append(("open loop, batch numba RK4 h=1ms", n, span, wall, n * span / wall))
    n = 3
    st = IntegrationSettings(t_end=span, sample_dt=0.01, rtol=1e-10, atol=1e-10)
    wall = timed(lambda: [simulate_open_loop("MM", P, x_ol, st) for _ in range(n)])
    rows.append(("open loop, per-case solve_ivp DOP853 1e-10", n, span, wall, n * span / wall))

    print(f"{'path':46s} {'cases':>6s} {'span':>6s} {'wall s':>8s} {'cpu s':>7s} {'case-s/s':>10s} "
          f"{'M RK4/s':>8s} {'ratio':>8s} {'cpu ratio':>9s}")
    for i, ((name, n, span, wall, rate), cpu) in enumerate(zip(rows, CPU)):
        r = 0 if i < 4 else 4  # closed-loop paths against the closed-loop batch, open loop against its batch
        ref, ref_cpu = rows[r][4], rows[r][1] * rows[r][2] / CPU[r]
        steps = f"{rate * 1000 / 1e6:8.3g}" if "solve_ivp" not in name else f"{'-':>8s}"
        print(f"{name:46s} {n:6d} {span:6.1f} {wall:8.2f} {cpu:7.2f} {rate:10.1f} {steps} {ref / rate:7.1f}x "
              f"{ref_cpu / (n * span / cpu):8.1f}x")
    print("ratio: how many times faster the batch numba path (closed or open loop) is than that path\n"
          "(same machine, same run); cpu ratio: the same from this process's CPU time (less sensitive\n"
          "to other load on a shared machine)")

    roa = ROOT / "scenarios" / "sweep-roa.yaml"
    if not args.no_sweep and roa.exists():
        out = Path(os.environ.get("TMPDIR", "/tmp")) / "twbr-bench"
        cmd = [str(ROOT / ".venv" / "bin" / "twbr"), "sweep", str(roa), "--out", str(out)]
        t = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - t
        last = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else proc.stderr
        print(f"\n$ {' '.join(cmd)}\n{last}")
        print(f"whole command, wall: {wall:.1f} s (exit {proc.returncode})")


if __name__ == "__main__":
    main()
