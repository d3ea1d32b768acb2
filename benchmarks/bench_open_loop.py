"""Open loop: the compiled DOP853 (``engine="compiled"``) against ``solve_ivp`` (``engine="scipy"``).

Runs every case of the shipped open-loop scenarios both ways in one process and prints, per
case, the wall time of each (the compiled one warm; the first compiled call of the process,
which pays numba's start-up and the load of the on-disk kernel cache, is printed once), their
ratio, the evaluation counts, the largest state difference relative to each component's
largest magnitude, the largest work difference, and both energy drifts. Usage::

    .venv/bin/python benchmarks/bench_open_loop.py [SCENARIO.yaml ...]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from twbr_cli.config.scenario import load_scenario
from twbr_cli.sim.open_loop import simulate_open_loop

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("paper-open-loop", "paper-open-loop-h025", "paper-open-loop-table5", "driven-open-loop")


def _run(case, engine: str):
    start = time.perf_counter()
    traj = simulate_open_loop(case.model, case.params, case.x0, case.settings, tau=case.tau, label=case.id,
                              drive=case.options, engine=engine)
    return time.perf_counter() - start, traj


def _drift(traj) -> float:
    e = traj.energy
    return float(np.max(np.abs(e - e[0])) / abs(e[0]))


def main(paths: list[str]) -> None:
    paths = paths or [str(ROOT / "scenarios" / f"{n}.yaml") for n in SHIPPED]
    cases = [(Path(p).stem, c) for p in paths for c in load_scenario(p).cases if c.kind == "open_loop"]
    first, _ = _run(cases[0][1], "compiled")
    print(f"first compiled call in this process (numba start-up, kernel cache load, one run): {first:.3f} s")
    print(f"{'scenario':<24} {'case':<8} {'scipy':>8} {'compiled':>9} {'ratio':>6} {'nfev':>13} "
          f"{'max|dx|/|x|':>11} {'max|dW|':>9}  energy drift scipy / compiled")
    total = [0.0, 0.0]
    worst = 0.0
    for stem, case in cases:
        t_ref, ref = _run(case, "scipy")
        t_got, got = _run(case, "compiled")
        total[0] += t_ref
        total[1] += t_got
        scale = np.max(np.abs(ref.states), axis=1, keepdims=True)
        dx = float(np.max(np.abs(got.states - ref.states) / np.where(scale > 0, scale, 1.0)))
        worst = max(worst, dx / case.settings.rtol)
        dw = float(np.max(np.abs(got.extra["work"] - ref.extra["work"])))
        nfev = f"{ref.nfev}{'=' if ref.nfev == got.nfev else '!='}{got.nfev}"
        print(f"{stem:<24} {case.id:<8} {t_ref:7.3f}s {t_got:8.4f}s {t_ref / t_got:5.0f}x {nfev:>13} "
              f"{dx:11.2e} {dw:9.2e}  {_drift(ref):.6e} / {_drift(got):.6e}")
    print(f"all cases: scipy {total[0]:.3f} s, compiled {total[1]:.4f} s: {total[0] / total[1]:.0f}x faster; "
          f"largest state difference {worst:.3g} rtol")


if __name__ == "__main__":
    main(sys.argv[1:])
