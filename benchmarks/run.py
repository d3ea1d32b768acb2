"""Benchmark of every simulation path of twbr, and the roofline of the sweep kernel, in one run.

    .venv/bin/python benchmarks/run.py            # a few minutes on 2 cores
    .venv/bin/python benchmarks/run.py --quick    # smaller batches

Every path simulates the paper's closed loop (MM plant, MM-based controller, paper gains,
1 kHz control, 1 RK4 substep) or the paper's open-loop free response, from spread initial
tilts. Each is timed on as many cases as keeps it to a few seconds, and reported as
*simulated case-seconds per wall second* (and RK4 steps per second for the fixed-step paths),
so paths of very different speed compare as ratios measured on the same machine, same load:

- the sweep kernel: batch, numba backend, one process (sweep_kernels.closed_loop_lanes, cases in
  SIMD lanes)
- the per-case compiled kernel it replaced (batch_kernels.closed_loop, one case at a time)
- batch, numpy backend (the batch as an array dimension over models.rhs / control_sliding_mode.py)
- single case, sim_closed_loop.simulate_closed_loop (the public function, whatever engine it uses)
- single case with one solve_ivp per sample (simulate_closed_loop(integrator="solve_ivp"))
- the naive numpy RK4 loop and the naive per-case solve_ivp loop (benchmarks/naive.py)
- open loop: batch numba RK4 (h = 1 ms), simulate_open_loop (the public single case), naive solve_ivp
- and, if scenarios/sweep-roa.yaml loads, the whole `twbr sweep` of it (both cores)

The roofline line: flops, divisions and sine-cosine pairs per RK4 step of the sweep kernel,
counted by executing its code on counting numbers (benchmarks/roofline_count.py: the operations
as written, and the distinct ones LLVM keeps after common-subexpression elimination), against
this CPU's peak measured here: a numba-vectorised loop of independent fused multiply-adds, and
the throughput of vec_math.sincos vectorised over an array. Rates are per CPU second of this
process (one core), the measure least disturbed by a shared machine.
"""

from __future__ import annotations

import argparse
import json
import math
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

sys.path.insert(0, str(ROOT / "benchmarks"))
import naive  # noqa: E402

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


def peaks() -> tuple[float, float, float]:
    """``(GFLOP/s of FMA code, M sincos pairs/s vectorised, M libm sin+cos pairs/s)`` on one core."""
    from numba import njit

    from twbr_cli.sim.vec_math import sincos

    @njit(fastmath={"contract"})
    def fma(a, b, c, reps):  # 16 dependent FMAs per element, elements independent: vectorised
        for _ in range(reps):
            for i in range(a.size):
                v = a[i]
                for _k in range(16):
                    v = v * b + c
                a[i] = v

    @njit
    def ours(x, s, c, reps):
        for _ in range(reps):
            for i in range(x.size):
                s[i], c[i] = sincos(x[i])

    @njit
    def libm(x, s, c, reps):
        for _ in range(reps):
            for i in range(x.size):
                s[i] = math.sin(x[i])
                c[i] = math.cos(x[i])

    a = np.ones(256)
    fma(a, 0.999999, 1e-6, 1)
    t = time.process_time()
    fma(a, 0.999999, 1e-6, 100_000)
    gflops = 2 * 16 * a.size * 100_000 / (time.process_time() - t) / 1e9
    x = np.linspace(-3.0, 3.0, 256)
    s, c = np.empty_like(x), np.empty_like(x)
    rates = []
    for f, reps in ((ours, 20_000), (libm, 2_000)):
        f(x, s, c, 1)
        t = time.process_time()
        f(x, s, c, reps)
        rates.append(x.size * reps / (time.process_time() - t) / 1e6)
    return gflops, rates[0], rates[1]


def op_counts() -> dict:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "roofline_count.py")], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def roofline(steps_per_cpu_s: float) -> None:
    gflops, sc_rate, libm_rate = peaks()
    ops = op_counts()
    per = {}
    for kind in ("written", "distinct"):
        per[kind] = {k: ops["sample"][kind].get(k, 0) + ops["rk4"][kind].get(k, 0)
                     for k in ("add", "mul", "div")}
    pairs = ops["sample"]["sincos"] + ops["rk4"]["sincos"]
    flops = sum(per["distinct"].values())
    sc_flops = sum(ops["one_sincos"].values())
    achieved = flops * steps_per_cpu_s / 1e9
    print("\nroofline of the sweep kernel (paper's closed loop, 1 substep; per RK4 step of one case):")
    print(f"  counted: {flops:.0f} flops after CSE ({sum(per['written'].values()):.0f} as written): "
          f"{per['distinct']['add']:.0f} add/sub, {per['distinct']['mul']:.0f} mul, "
          f"{per['distinct']['div']:.0f} div; "
          f"{pairs:.0f} sine-cosine pairs (each {sc_flops} of those flops: one reduction, two polynomials), "
          f"of which the control sample {sum(ops['sample']['distinct'].values()):.0f} flops and 1 pair")
    print(f"  peak here (one core): {gflops:.1f} GFLOP/s of vectorised FMA code; "
          f"{sc_rate:.0f} M sincos pairs/s "
          f"vectorised ({libm_rate:.0f} M/s libm sin+cos)")
    print(f"  reached: {steps_per_cpu_s / 1e6:.1f} M steps per CPU second = {achieved:.1f} GFLOP/s = "
          f"{achieved / gflops:.0%} of the FMA peak; {pairs * steps_per_cpu_s / 1e6:.0f} M sincos pairs/s = "
          f"{pairs * steps_per_cpu_s / 1e6 / sc_rate:.0%} of the sincos peak")
    print(f"ROOFLINE flops/step={flops:.0f} div/step={per['distinct']['div']:.0f} sincos/step={pairs:.0f} "
          f"peak={gflops:.1f}GFLOP/s reached={achieved:.1f}GFLOP/s fraction={achieved / gflops:.2f}")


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
    rows.append(("closed loop, sweep kernel (lanes, 1 process)", n, span, wall, n * span / wall))
    n, span = int(250 * q), 10.0
    per_case = batch._kernels()["closed_loop_per_case"]
    ka = batch.closed_loop_kernel_args(np.ones(n), P, starts(n), cfg, span, 1)
    per_case(*ka[:10], np.full(n, ka[10]), *ka[11:])
    wall = timed(lambda: per_case(*ka[:10], np.full(n, ka[10]), *ka[11:]))
    rows.append(("closed loop, per-case compiled kernel (before)", n, span, wall, n * span / wall))
    n, span = int(1000 * q), 1.0
    wall = timed(lambda: batch.simulate_closed_loop_batch("MM", P, starts(n), cfg, span, backend="numpy"))
    rows.append(("closed loop, batch numpy (1 process)", n, span, wall, n * span / wall))
    n, span = 2, 10.0 * q
    x0 = starts(n)
    st = IntegrationSettings(t_end=span, sample_dt=0.01)
    warm = IntegrationSettings(t_end=0.02, sample_dt=0.01)
    sim_closed_loop.simulate_closed_loop("MM", P, x0[:, 0], cfg, warm)  # compile whatever it dispatches to
    wall = timed(lambda: [sim_closed_loop.simulate_closed_loop("MM", P, x0[:, i], cfg, st) for i in range(n)])
    rows.append(("closed loop, single case (public function)", n, span, wall, n * span / wall))
    n, span = 1, 1.0 * q
    st = IntegrationSettings(t_end=span, sample_dt=0.01, rtol=1e-8, atol=1e-10)
    x1 = starts(1)[:, 0]
    wall = timed(lambda: sim_closed_loop.simulate_closed_loop("MM", P, x1, cfg, st, integrator="solve_ivp"))
    rows.append(("closed loop, single case, solve_ivp per sample", n, span, wall, n * span / wall))
    n, span = 1, 2.0 * q
    wall = timed(lambda: naive.closed_loop_rk4(x1, P, cfg, span))
    rows.append(("closed loop, naive numpy RK4 loop", n, span, wall, n * span / wall))
    n, span = 1, 0.5 * q
    wall = timed(lambda: naive.closed_loop_solve_ivp(x1, P, cfg, span))
    rows.append(("closed loop, naive per-case solve_ivp per sample", n, span, wall, n * span / wall))
    n_closed = len(rows)

    x_ol = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])
    n, span = int(1000 * q), 10.0
    wall = timed(lambda: batch.simulate_open_loop_batch("MM", P, np.tile(x_ol[:, None], (1, n)), span, 1e-3))
    rows.append(("open loop, batch numba RK4 h=1ms", n, span, wall, n * span / wall))
    n = 3
    st = IntegrationSettings(t_end=span, sample_dt=0.01, rtol=1e-10, atol=1e-10)
    wall = timed(lambda: [simulate_open_loop("MM", P, x_ol, st) for _ in range(n)])
    rows.append(("open loop, single case (public function)", n, span, wall, n * span / wall))
    wall = timed(lambda: [naive.open_loop_solve_ivp(x_ol, P, span) for _ in range(n)])
    rows.append(("open loop, naive solve_ivp DOP853 1e-10", n, span, wall, n * span / wall))

    print(f"{'path':46s} {'cases':>6s} {'span':>6s} {'wall s':>8s} {'cpu s':>7s} {'case-s/s':>10s} "
          f"{'M RK4/s':>8s} {'ratio':>8s} {'cpu ratio':>9s}")
    for i, ((name, n, span, wall, rate), cpu) in enumerate(zip(rows, CPU)):
        r = 0 if i < n_closed else n_closed  # closed loop: against the sweep kernel; open loop: its batch
        ref, ref_cpu = rows[r][4], rows[r][1] * rows[r][2] / CPU[r]
        fixed_step = "solve_ivp" not in name and "open loop, single" not in name
        steps = f"{rate * 1000 / 1e6:8.3g}" if fixed_step else f"{'-':>8s}"
        print(f"{name:46s} {n:6d} {span:6.1f} {wall:8.2f} {cpu:7.2f} {rate:10.1f} {steps} {ref / rate:7.1f}x "
              f"{ref_cpu / (n * span / cpu):8.1f}x")
    print("ratio: how many times faster the sweep kernel (closed loop) or the open-loop batch is\n"
          "than that path (same machine, same run); cpu ratio: the same from this process's CPU time\n"
          "(less sensitive to other load on a shared machine)")

    roofline(rows[0][1] * rows[0][2] * 1000 / CPU[0])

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
