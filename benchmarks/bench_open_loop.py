"""Open loop: the compiled DOP853 (``engine="compiled"``) against ``solve_ivp`` (``engine="scipy"``).

Runs every case of the shipped open-loop scenarios both ways in one process and prints, per
case, the wall time of each (the compiled one warm; the first compiled call of the process,
which pays numba's start-up and the load of the on-disk kernel cache, is printed once), their
ratio, the evaluation counts, the largest state difference relative to each component's
largest magnitude, the largest work difference, and both energy drifts. Then, for the first
scenario, a fresh process per engine that imports twbr, loads the scenario and runs its cases
(what ``twbr run`` spends integrating, numba's import and start-up included), its wall and
CPU time. Usage::

    .venv/bin/python benchmarks/bench_open_loop.py [SCENARIO.yaml ...]
"""

from __future__ import annotations

import resource
import subprocess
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


_PROCESS = """
import sys
from twbr_cli.config.scenario import load_scenario
from twbr_cli.sim.open_loop import simulate_open_loop
for c in load_scenario(sys.argv[1]).cases:
    simulate_open_loop(c.model, c.params, c.x0, c.settings, tau=c.tau, label=c.id, drive=c.options,
                       engine=sys.argv[2])
"""


def fresh_process(path: str, engine: str, imports_only: bool = False) -> tuple[float, float]:
    """Wall and CPU time [s] of a new interpreter running ``path``'s cases with ``engine``
    (``imports_only``: the same imports, no case: what the integration adds is the difference)."""
    code = _PROCESS.split("for c in")[0] if imports_only else _PROCESS
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code, path, engine], check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def processes(path: str) -> None:
    base = fresh_process(path, "scipy", imports_only=True)
    print(f"fresh process, {Path(path).stem}: imports only {base[0]:.3f} s wall, {base[1]:.3f} s CPU")
    runs = {engine: fresh_process(path, engine) for engine in ("scipy", "compiled")}
    for engine, (wall, cpu) in runs.items():
        print(f"  + its cases, {engine:<8}: {wall:.3f} s wall, {cpu:.3f} s CPU "
              f"(integration {wall - base[0]:.3f} s wall, {cpu - base[1]:.3f} s CPU over the imports)")
    (w_ref, c_ref), (w_got, c_got) = runs["scipy"], runs["compiled"]
    print(f"  integration whole-process ratio: {(w_ref - base[0]) / (w_got - base[0]):.1f}x wall, "
          f"{(c_ref - base[1]) / (c_got - base[1]):.1f}x CPU")


if __name__ == "__main__":
    main(sys.argv[1:])
    processes(sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "scenarios" / f"{SHIPPED[0]}.yaml"))
