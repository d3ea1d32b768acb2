"""The open-loop case kind (``kind: open_loop``, the default): the free, constant-torque or
driven response of one model, with its energy or work-energy check.

Schema (beyond :data:`twbr_cli.kinds.base.COMMON_CASE_KEYS`)::

    tau: [0, 0]              # constant motor torques (tau1 left, tau2 right) [N m], or
                             # {tau1: PROFILE, tau2: PROFILE} (twbr_cli.kinds.torques);
                             # also a top-level default
    expect: conserved        # optional: conserved | not-conserved | work-energy ...
    tolerance: 1.0e-8        # ... against max |E - E0| / |E0| (work-energy: max |E - E0 - W| / |E0|)

The trajectory CSV adds :data:`CSV_EXTRA` after the common columns; the page is
:func:`twbr_cli.report.open_loop.render_open_loop`.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..dynamics.state import STATE_LABELS
from ..dynamics.torques import Drive
from ..records import Case, CaseResult, ScenarioResult
from ..schema.located import Node, Problems, join, read_number, read_string
from ..schema.reference import Key, names
from ..sim import batch
from ..sim.open_loop import simulate_open_loop
from ..sim.settings import Trajectory
from .base import CaseContext, CaseKind, case_result, whole_multiple
from .torques import read_tau

EXPECTATIONS: tuple[str, ...] = ("conserved", "not-conserved", "work-energy")

#: Columns an open-loop trajectory CSV adds after the common ones: the torques [N m], the
#: motors' work W [J] and the ground's normal forces on the wheels N1, N2 [N].
CSV_EXTRA: tuple[str, ...] = ("tau1", "tau2", "work", "N1", "N2")

#: The keys an open-loop case adds to :data:`twbr_cli.kinds.base.CASE_TABLE`.
OPEN_LOOP_TABLE: tuple[Key, ...] = (
    Key("tau", "[tau1, tau2] or mapping", "[0, 0] or the top-level tau",
        "motor torques (tau1 left, tau2 right): two constants, or {tau1: PROFILE, tau2: PROFILE} "
        "(PROFILE: below)", unit="N m"),
    Key("expect", "string", doc="the energy check: conserved passes when max |E - E0| / |E0| <= tolerance "
        "(torques that are not all zero: use work-energy), not-conserved when it exceeds it, "
        "work-energy when max |E - E0 - W| / |E0| <= tolerance (W: the motors' work)",
        choices=EXPECTATIONS),
    Key("tolerance", "number > 0", doc="bound of the relative drift or residual (with expect)"),
)


@dataclass(frozen=True)
class Expectation:
    """A declared energy check against ``tolerance`` (relative to ``|E0|``).

    ``conserved`` passes when ``max |E - E0| / |E0|`` is at most ``tolerance``;
    ``not-conserved`` passes when it exceeds ``tolerance``; ``work-energy`` passes when
    ``max |E - E0 - W| / |E0|`` (``W``: the motors' work) is at most ``tolerance``.
    """

    kind: str
    tolerance: float

    def check(self, max_rel_drift: float, max_rel_work_residual: float | None = None,
              max_abs_drift: float | None = None) -> tuple[bool, str]:
        """``(passed, one-line explanation)``; a relative drift against ``E0 = 0`` is undefined:
        the check fails and says so, with the absolute drift (``max_abs_drift`` [J])."""
        if self.kind == "work-energy":
            res = float(max_rel_work_residual if max_rel_work_residual is not None else np.nan)
            ok = bool(res <= self.tolerance)
            rel = "<=" if ok else ">"
            return ok, (f"work-energy: max |E - E0 - W| / |E0| = {res:.3e} {rel} "
                        f"tolerance {self.tolerance:.1e}")
        if not np.isfinite(max_rel_drift):
            absolute = "" if max_abs_drift is None else f" (absolute drift {max_abs_drift:.3e} J)"
            what = "conserved" if self.kind == "conserved" else "not conserved"
            return False, (f"energy {what}: cannot be checked, E0 = 0 so the relative drift "
                           f"max |E - E0| / |E0| is undefined{absolute}")
        if self.kind == "conserved":
            ok = max_rel_drift <= self.tolerance
            rel = "<=" if ok else ">"
            return ok, (f"energy conserved: max relative drift {max_rel_drift:.3e} {rel} "
                        f"tolerance {self.tolerance:.1e}")
        ok = max_rel_drift > self.tolerance
        rel = ">" if ok else "<="
        return ok, (f"energy not conserved: max relative drift {max_rel_drift:.3e} {rel} "
                    f"threshold {self.tolerance:.1e}")


def work_energy_residual(result: CaseResult) -> float:
    """``max_t |E(t) - E0 - W(t)| / |E0|`` (absolute [J] when ``E0 = 0``)."""
    e = result.energy_series
    res = np.abs(e - e[0] - result.trajectory.extra["work"])
    scale = abs(float(e[0])) or 1.0
    return float(np.max(res) / scale) if res.size else float("nan")


def _does_work(case: Case) -> bool:
    """Whether a case's torques are not all identically zero (its motors can do work)."""
    drive = case.options
    return not drive.is_zero if isinstance(drive, Drive) else any(v != 0 for v in case.tau)


def _parse_top_tau(node: Node, problems: Problems) -> Any:
    return read_tau(node, problems)


class OpenLoop(CaseKind):
    """Free, constant-torque or driven response, integrated by ``solve_ivp``."""

    name: ClassVar[str] = "open_loop"
    keys: ClassVar[tuple[str, ...]] = names(OPEN_LOOP_TABLE)
    sections: ClassVar[dict[str, Any]] = {"tau": _parse_top_tau}
    csv_columns: ClassVar[tuple[str, ...]] = CSV_EXTRA

    def parse(self, mapping: dict[str, Node], node: Node, problems: Problems, common: dict[str, Any] | None,
              ctx: CaseContext) -> Case | None:
        expect = None
        ok = True
        if "expect" in mapping:
            kind = read_string(mapping["expect"], problems, choices=EXPECTATIONS)
            if "tolerance" not in mapping:
                problems.add(node, join(node.path, "tolerance"),
                             "missing (expect needs a relative tolerance)")
                ok = False
            else:
                tol = read_number(mapping["tolerance"], problems, positive=True)
                if kind is not None and tol is not None:
                    expect = Expectation(kind, tol)
                else:
                    ok = False
        elif "tolerance" in mapping:
            problems.add(mapping["tolerance"], mapping["tolerance"].path, "tolerance without expect")
            ok = False
        tau: Any = (0.0, 0.0)
        if "tau" in mapping:
            tau = read_tau(mapping["tau"], problems)
        elif "tau" in ctx.sections:
            tau = ctx.sections["tau"]
        if tau is None:
            return None
        drive = tau if isinstance(tau, Drive) else None
        does_work = drive is not None and not drive.is_zero or drive is None and any(v != 0 for v in tau)
        if expect is not None and expect.kind == "conserved" and does_work:
            problems.add(mapping["expect"], mapping["expect"].path,
                         "the motors do work on this case (its tau is not zero), so its energy changes by "
                         "that work: use expect: work-energy (max |E - E0 - W| / |E0| <= tolerance)")
            return None
        if common is None or not ok:
            return None
        constant = (0.0, 0.0) if drive is not None else (float(tau[0]), float(tau[1]))
        return Case(kind=self.name, tau=constant, checks=expect, options=drive, line=node.line, **common)

    def run(self, case: Case) -> CaseResult:
        start = time.process_time()
        traj = simulate_open_loop(case.model, case.params, case.x0, case.settings, tau=case.tau,
                                  label=case.id, drive=case.options)
        seconds = time.process_time() - start
        if case.options is None:  # constant torques: the contact forces of the scalars, as before
            result = case_result(case, traj, seconds, *case.tau)
        else:
            result = case_result(case, traj, seconds, traj.extra["tau1"], traj.extra["tau2"])
        result.metrics = {"work_final": float(traj.extra["work"][-1]),
                          "max_rel_work_energy_residual": work_energy_residual(result)}
        if case.checks is not None:
            result.checks.append(case.checks.check(result.energy["max_rel_drift"],
                                                   result.metrics["max_rel_work_energy_residual"],
                                                   result.energy["max_abs_drift"]))
        return result

    def failed(self, case: Case, err: Any, seconds: float) -> CaseResult:
        traj = err.trajectory
        # the simulator kept nothing (no trajectory, or one without a sample: a failure in the
        # first step): x0 alone, with the torques at t = 0 and no work, so the CSV keeps its columns
        if traj is None or traj.t.size == 0 or "work" not in traj.extra:
            drive = case.options if case.options is not None else None
            t = np.zeros(1)
            tau1, tau2 = drive(t) if drive is not None else (np.full(1, case.tau[0]), np.full(1, case.tau[1]))
            err.trajectory = Trajectory(t=t, states=np.asarray(case.x0, float)[:, None], model=case.model,
                                        params=case.params,
                                        extra={"tau1": tau1, "tau2": tau2, "work": np.zeros(1)})
        return super().failed(case, err, seconds)

    def csv_values(self, result: CaseResult) -> list[np.ndarray]:
        ex, n = result.trajectory.extra, result.t.size
        forces = result.contact_forces
        return [np.broadcast_to(np.asarray(v, dtype=float), (n,))
                for v in (ex["tau1"], ex["tau2"], ex["work"], forces.N1, forces.N2)]

    def summary(self, result: CaseResult) -> dict[str, Any]:
        drive = result.case.options
        return {"tau": drive.as_dict()} if drive is not None else {}

    def torque_words(self, case: Case) -> list[str]:
        """The case's torques in words (the report's inputs table)."""
        if case.options is not None:
            return case.options.describe()
        return [f"tau1 = {case.tau[0]:.6g} N m", f"tau2 = {case.tau[1]:.6g} N m"]

    def describe(self, result: CaseResult) -> str:
        e = result.energy
        drift = (f"max |E - E0| / E0 = {e['max_rel_drift']:.3e}" if np.isfinite(e["max_rel_drift"])
                 else f"max |E - E0| = {e['max_abs_drift']:.3e} J (E0 = 0: no relative drift)")
        line = f"{result.case_id:<12} {result.model.short}  E0 = {e['initial_total']:.4f} J, {drift}"
        if _does_work(result.case):
            line += (f", W(t_end) = {result.metrics['work_final']:.4g} J, max |E - E0 - W| / E0 = "
                     f"{result.metrics['max_rel_work_energy_residual']:.3e}")
        return line

    def load_report(self) -> None:
        from ..report import open_loop  # noqa: F401

    def render(self, result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> str:
        from ..report.open_loop import render_open_loop

        return render_open_loop(result, paper_rows)

    @property
    def figures(self) -> dict[str, Any]:
        from ..report.open_loop import FIGURES

        return FIGURES

    # ---- sweeps

    def sweep_metric_names(self, path: str) -> tuple[str, ...]:
        return batch.OPEN_LOOP_METRICS + (("nfev",) if path == "single" else ())

    def sweep_period_problems(self, case: Case, path: str, t_end: float, dt: float,
                              samples: dict[str, np.ndarray]) -> list[tuple[str | None, str]]:
        if path == "batch" and case.options is not None:
            return [("base", "the base case's torques are profiles of time; the batch path integrates "
                             "constant torques only (use simulation.path: single)")]
        if path == "batch" and not whole_multiple(t_end, dt):
            return [(None, f"{{what}} = {t_end:g} s is not a whole number of steps dt = {dt:g} s")]
        return []

    def sweep_single(self, case: Case, t_end: float, label: str) -> dict[str, float]:
        settings = dataclasses.replace(case.settings, t_end=t_end)
        traj = simulate_open_loop(case.model, case.params, case.x0, settings, tuple(case.tau), label,
                                  drive=case.options)
        e = traj.energy
        drift = float(np.max(np.abs(e - e[0])))
        residual = float(np.max(np.abs(e - e[0] - traj.extra["work"])))  # the batch's, at the samples
        out = {"energy_initial": float(e[0]), "energy_max_abs_drift": drift,
               "energy_max_rel_drift": drift / abs(float(e[0])), "work_energy_residual": residual,
               "nfev": float(traj.nfev)}
        out.update({f"final_{s}": float(traj.final_state[i]) for i, s in enumerate(STATE_LABELS)})
        return out

    def sweep_batch(self, case: Case, x0: np.ndarray, t_end: float, dt: float, substeps: int,
                    backend: str) -> Any:
        return batch.simulate_open_loop_batch(case.model, case.params, x0, t_end, dt, case.tau, backend)

    def sweep_warm_up(self, case: Case, dt: float, backend: str) -> None:
        batch.simulate_open_loop_batch(case.model, case.params, case.x0, 2 * dt, dt, case.tau, backend)


OPEN_LOOP = OpenLoop()
