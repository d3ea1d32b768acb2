"""Run scenarios: integrate every case, check energy, write the report folder atomically.

:func:`run_scenario` computes (no I/O); :func:`write_outputs` writes ``DIR/<name>/``
(``index.html``, ``summary.json``, ``trajectory-<case id>.csv``) into a temporary folder
and moves it into place at the end, so a failed or interrupted run keeps the previous
report; :func:`run_scenario_file` does both for ``twbr run``; :func:`reproduce_paper`
runs every ``paper-*.yaml`` and writes ``index.html`` linking each report.

A case kind is run by its entry in :data:`CASE_RUNNERS` (``{kind: runner(case) ->
CaseResult}``); adding a kind means one parser in :mod:`twbr_cli.scenario` and one runner here.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import models
from .errors import InputError, TwbrError
from .models import Model
from .scenario import Case, Scenario, load_scenario
from .simulate import IntegrationSettings, SimulationError, Trajectory, simulate_open_loop
from .state import STATE_LABELS

#: Columns of ``trajectory-<case id>.csv``: time, the state, then energies (SI units).
CSV_COLUMNS: tuple[str, ...] = ("t", *STATE_LABELS, "kinetic", "potential", "energy")

#: Columns of a closed-loop case's CSV: the open-loop ones, then the held torques [N m], the
#: sliding variables (s1 [m/s], s2, s3 [rad/s]), the motor work W and E - E0 - W [J].
CLOSED_LOOP_CSV_COLUMNS: tuple[str, ...] = (
    *CSV_COLUMNS, "tau1", "tau2", "s1", "s2", "s3", "work", "work_energy_residual")

SUMMARY_SCHEMA_VERSION = 1


@dataclass
class CaseResult:
    """One case's trajectory, energy summary and checks."""

    case: Case
    trajectory: Trajectory
    energy: dict[str, float]
    checks: list[tuple[bool, str]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def case_id(self) -> str:
        return self.case.id

    @property
    def model(self) -> Model:
        return self.trajectory.model

    @property
    def t(self) -> np.ndarray:
        return self.trajectory.t

    @property
    def states(self) -> np.ndarray:
        return self.trajectory.states

    @property
    def energy_series(self) -> np.ndarray:
        return self._energy_series

    def __post_init__(self) -> None:
        traj = self.trajectory
        self.kinetic = traj.kinetic
        self.potential = traj.potential
        self._energy_series = self.kinetic + self.potential
        self.contact_forces = case_contact_forces(self.case, traj)
        self.contact = contact_summary(self.t, self.contact_forces)

    @property
    def passed(self) -> bool:
        return all(ok for ok, _ in self.checks)

    def summary(self) -> dict[str, Any]:
        """The case's entry in ``summary.json``."""
        return {
            "kind": self.case.kind,
            "model": self.model.value,
            "passed": self.passed,
            "checks": [{"passed": ok, "message": msg} for ok, msg in self.checks],
            "energy": self.energy,
            "contact": _json_safe(self.contact),
            "final_state": {k: float(v) for k, v in zip(STATE_LABELS, self.trajectory.final_state)},
            "initial_state": {k: float(v) for k, v in zip(STATE_LABELS, self.case.x0)},
            "params": self.case.params.as_dict(),
            "tau": list(self.case.tau),
            "integration": settings_dict(self.case.settings),
            "samples": int(self.t.size),
            "nfev": self.trajectory.nfev,
            "seconds": round(self.seconds, 3),
            **({"metrics": _json_safe(self.metrics)} if self.metrics else {}),
            **self._controller_summary(),
        }

    def _controller_summary(self) -> dict[str, Any]:
        if self.case.controller is None:
            return {}
        from .report_closed_loop import controller_rows

        options = self.case.closed_loop
        return {"controller_model": self.case.controller.model.value,
                "controller": controller_rows(self.case.controller),
                "plant_integrator": {"method": options.plant_integrator, "substeps": options.substeps}}


def settings_dict(settings: IntegrationSettings) -> dict[str, Any]:
    """Integration settings as JSON (``max_step`` infinite written as ``"inf"``)."""
    return {
        "method": settings.method, "rtol": settings.rtol, "atol": settings.atol,
        "max_step": settings.max_step if np.isfinite(settings.max_step) else "inf",
        "t_end": settings.t_end, "sample_dt": settings.sample_dt,
    }


def _json_safe(values: dict[str, Any]) -> dict[str, Any]:
    """Metrics for JSON: NaN and infinities (e.g. a tilt that never settles) become null."""
    return {k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in values.items()}


def case_contact_forces(case: Case, traj: Trajectory) -> models.ContactForces:
    """The ground's forces on the wheels at every output sample (:func:`models.wheel_contact_forces`).

    Open loop: the case's constant torques. Closed loop: the torques held at each sample
    (``traj.extra["tau1"]``, ``["tau2"]``). The accelerations are the case model's own.
    """
    if "tau1" in traj.extra and "tau2" in traj.extra:
        tau1, tau2 = traj.extra["tau1"], traj.extra["tau2"]
    else:
        tau1, tau2 = case.tau
    return models.wheel_contact_forces(traj.states, traj.params, tau1, tau2, traj.model)


def first_crossing(t: np.ndarray, values: np.ndarray) -> float | None:
    """The first time ``values`` goes below zero, linear between samples; None if never.

    A series already negative at ``t[0]`` crosses at ``t[0]``.
    """
    below = np.flatnonzero(values < 0)
    if below.size == 0:
        return None
    k = int(below[0])
    if k == 0:
        return float(t[0])
    v0, v1 = float(values[k - 1]), float(values[k])
    return float(t[k - 1] + (t[k] - t[k - 1]) * v0 / (v0 - v1))


def contact_summary(t: np.ndarray, cf: models.ContactForces) -> dict[str, Any]:
    """Does the motion keep both wheels on the ground? (``summary.json``: ``cases.<id>.contact``)

    Returns
    -------
    dict
        ``min_N1``, ``min_N2`` [N] (normal forces, positive up); ``first_lift_time`` [s]: the
        first time a normal force falls below zero (the model's no-lift assumption fails
        there; None if never), and ``first_lift_wheel`` (1, 2 or None); ``max_friction_ratio``:
        the largest ``|(F_x1 + F_x2, F_y)| / (N1 + N2)`` over the samples while both wheels
        push, the least friction coefficient that keeps the motion from slipping there.
    """
    times = {1: first_crossing(t, cf.N1), 2: first_crossing(t, cf.N2)}
    lifted = {w: v for w, v in times.items() if v is not None}
    wheel = min(lifted, key=lifted.get) if lifted else None
    total = cf.N1 + cf.N2
    friction = np.hypot(cf.F_x1 + cf.F_x2, cf.F_y)
    pushing = (cf.N1 > 0) & (cf.N2 > 0)
    ratio = float(np.max(friction[pushing] / total[pushing])) if np.any(pushing) else float("nan")
    return {
        "min_N1": float(np.min(cf.N1)),
        "min_N2": float(np.min(cf.N2)),
        "first_lift_time": lifted[wheel] if wheel is not None else None,
        "first_lift_wheel": wheel,
        "max_friction_ratio": ratio,
    }


def energy_summary(kinetic: np.ndarray, potential: np.ndarray) -> dict[str, float]:
    """Initial energies and the drift ``max |E(t) - E0|`` (absolute [J] and over ``|E0|``)."""
    energy = kinetic + potential
    e0 = float(energy[0])
    drift = float(np.max(np.abs(energy - e0)))
    return {
        "initial_kinetic": float(kinetic[0]),
        "initial_potential": float(potential[0]),
        "initial_total": e0,
        "final_total": float(energy[-1]),
        "max_abs_drift": drift,
        "max_rel_drift": drift / abs(e0) if e0 != 0 else float("inf"),
    }


def run_open_loop_case(case: Case) -> CaseResult:
    """Free (or constant-torque) response of one case, with its energy check."""
    start = time.perf_counter()
    traj = simulate_open_loop(case.model, case.params, case.x0, case.settings, tau=case.tau, label=case.id)
    seconds = time.perf_counter() - start
    result = CaseResult(case=case, trajectory=traj, energy={}, seconds=seconds)
    result.energy = energy_summary(result.kinetic, result.potential)
    if case.expect is not None:
        result.checks.append(case.expect.check(result.energy["max_rel_drift"]))
    return result


def run_closed_loop_case(case: Case) -> CaseResult:
    """The digital sliding-mode closed loop of one case, its metrics and declared checks."""
    from . import control

    options = case.closed_loop
    start = time.perf_counter()
    traj = control.simulate_closed_loop(case.model, case.params, case.x0, case.controller, case.settings,
                                        label=case.id, integrator=options.plant_integrator,
                                        substeps=options.substeps)
    seconds = time.perf_counter() - start
    result = CaseResult(case=case, trajectory=traj, energy={}, seconds=seconds)
    result.energy = energy_summary(result.kinetic, result.potential)
    result.metrics = control.closed_loop_metrics(traj, case.controller)
    result.checks.extend(options.checks.check(result.metrics))
    return result


#: How each case kind is run: ``{kind: runner(case) -> CaseResult}``.
CASE_RUNNERS: dict[str, Callable[[Case], CaseResult]] = {
    "open_loop": run_open_loop_case, "closed_loop": run_closed_loop_case}


@dataclass
class ScenarioResult:
    """All case results of a scenario and where the report went."""

    scenario: Scenario
    cases: list[CaseResult]
    out_dir: Path | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.cases)

    def describe(self) -> str:
        """A few lines for the terminal: each case, its checks, and where the report is."""
        lines = []
        for c in self.cases:
            e = c.energy
            state = "PASS" if c.passed else "FAIL"
            if c.case.controller is not None:
                m = c.metrics
                lines.append(f"{state}  {c.case_id:<12} plant {c.model.short}, controller "
                             f"{c.case.controller.model.short}  "
                             f"final |gamma| = {m['final_abs_gamma']:.2e} rad, "
                             f"max |thetadot - thetadot_d| after 5 s = "
                             f"{m['max_abs_theta_dot_error']:.3g} rad/s, "
                             f"work-energy residual = {m['work_energy_residual']:.2e} J")
            else:
                lines.append(f"{state}  {c.case_id:<12} {c.model.short}  E0 = {e['initial_total']:.4f} J, "
                             f"max |E - E0| / E0 = {e['max_rel_drift']:.3e}")
            for ok, msg in c.checks:
                if not ok:
                    lines.append(f"      failed: {msg}")
        where = self.out_dir / "index.html" if self.out_dir else "(not written)"
        verdict = "passed" if self.passed else "FAILED"
        lines.append(f"{self.scenario.name}: {verdict}; report: {where}")
        return "\n".join(lines)


def run_scenario(scenario: Scenario) -> ScenarioResult:
    """Run every case (no files written). A solver failure raises :class:`TwbrError` (exit 1)."""
    results = []
    for case in scenario.cases:
        try:
            results.append(CASE_RUNNERS[case.kind](case))
        except SimulationError as err:
            raise TwbrError(f"{scenario.source}: {err}") from None
    return ScenarioResult(scenario=scenario, cases=results)


def write_csv(path: Path, result: CaseResult) -> None:
    """``trajectory-<id>.csv``: one row per output sample, header :data:`CSV_COLUMNS`
    (closed loop: :data:`CLOSED_LOOP_CSV_COLUMNS`)."""
    columns = [result.t, result.states.T, result.kinetic, result.potential, result.energy_series]
    header = CSV_COLUMNS
    if result.case.controller is not None:
        header = CLOSED_LOOP_CSV_COLUMNS
        columns += [result.trajectory.extra[k] for k in CLOSED_LOOP_CSV_COLUMNS[len(CSV_COLUMNS):]]
    table = np.column_stack(columns)
    np.savetxt(path, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")


def summary_dict(result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Everything ``summary.json`` holds (see the README for the schema)."""
    from .report import versions

    s = result.scenario
    return {
        "schema": SUMMARY_SCHEMA_VERSION,
        "scenario": s.name,
        "title": s.title,
        "source": s.source,
        "passed": result.passed,
        "integration": settings_dict(s.settings),
        "cases": {c.case_id: c.summary() for c in result.cases},
        "paper_comparison": paper_rows,
        "versions": versions(),
        "seconds": {k: round(v, 3) for k, v in result.seconds.items()},
    }


def write_outputs(result: ScenarioResult, out: Path | str) -> Path:
    """Write ``out/<name>/`` atomically and return it; the previous report survives a failure."""
    from . import report

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    name = result.scenario.name
    final = out / name
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.tmp-", dir=out))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private; a report folder is not
    try:
        for c in result.cases:
            write_csv(tmp / f"trajectory-{c.case_id}.csv", c)
        start = time.perf_counter()
        rows = report.paper_comparison(result.scenario)
        html = report.render_scenario(result, rows)
        result.seconds["report"] = time.perf_counter() - start
        (tmp / "index.html").write_text(html, encoding="utf-8")
        summary = summary_dict(result, rows)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        _replace_dir(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    result.out_dir = final
    return final


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _replace_dir(new: Path, final: Path) -> None:
    """Move ``new`` to ``final``; an existing ``final`` is set aside first and removed after."""
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
        os.rmdir(old)
        os.replace(final, old)
    try:
        os.replace(new, final)
    except BaseException:
        if old is not None:
            os.replace(old, final)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def run_scenario_file(path: Path | str, out: Path | str = "reports") -> ScenarioResult:
    """``twbr run``: load (InputError, exit 2, nothing written), run, write the report.

    Returns the result; ``result.passed`` is False when a declared check failed (the
    report is written all the same and shows the failure).
    """
    start = time.perf_counter()
    scenario = load_scenario(path)
    result = run_scenario(scenario)
    result.seconds["simulate"] = sum(c.seconds for c in result.cases)
    write_outputs(result, out)
    result.seconds["total"] = time.perf_counter() - start
    return result


@dataclass
class IndexEntry:
    """One line of ``reports/index.html``."""

    name: str
    title: str
    href: str
    passed: bool
    error: str = ""
    cases: dict[str, bool] = field(default_factory=dict)


def reproduce_paper(scenarios_dir: Path | str, out: Path | str = "reports") -> bool:
    """Run every ``scenarios_dir/paper-*.yaml`` and write ``out/index.html``; True if all passed.

    Every file is validated before anything runs (a bad file: :class:`InputError`, nothing
    written). A scenario whose simulation fails is listed as failed with its error, and the
    others still run. The index reads each report's ``summary.json``, whatever kind of study
    it is.
    """
    from . import report

    scenarios_dir, out = Path(scenarios_dir), Path(out)
    files = sorted(scenarios_dir.glob("paper-*.yaml"), key=lambda f: f.stem)
    if not files:
        raise InputError(f"{scenarios_dir}: no paper-*.yaml scenario files")
    problems: list[str] = []
    for f in files:
        try:
            load_scenario(f)
        except InputError as err:
            problems.extend(err.problems)
    if problems:
        raise InputError(problems)
    from . import ledger

    entries: list[IndexEntry] = []
    records: dict[str, dict[str, Any]] = {}
    for f in files:
        try:
            res = run_scenario_file(f, out)
            print(res.describe(), flush=True)
        except TwbrError as err:
            print(f"error: {err}", flush=True)
            name = load_scenario(f).name
            entries.append(IndexEntry(name=name, title=name, href="", passed=False, error=str(err)))
            continue
        name = res.scenario.name
        entries.append(_entry_from_summary(out, name))
        summary = json.loads((out / name / "summary.json").read_text(encoding="utf-8"))
        records[name] = ledger.study_record(summary, res)
    derived = ledger.derive_record()
    if derived is not None:
        records[ledger.DERIVE] = derived
    book = ledger.ledger(records, hrefs={e.name: e.href for e in entries if e.href})
    tmp = out / ".ledger.json.tmp"
    tmp.write_text(json.dumps(_json_safe_deep(book), indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, out / "ledger.json")
    html = report.render_index(entries, book)
    tmp = out / ".index.html.tmp"
    tmp.write_text(html, encoding="utf-8")
    os.replace(tmp, out / "index.html")
    print(f"ledger: {out / 'ledger.json'} ({', '.join(f'{n} {s}' for s, n in book['counts'].items() if n)})",
          flush=True)
    print(f"index: {out / 'index.html'}", flush=True)
    return all(e.passed for e in entries)


def _json_safe_deep(value: Any) -> Any:
    """``value`` for JSON: non-finite floats at any depth become null."""
    if isinstance(value, dict):
        return {k: _json_safe_deep(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe_deep(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _entry_from_summary(out: Path, name: str) -> IndexEntry:
    summary = json.loads((out / name / "summary.json").read_text(encoding="utf-8"))
    cases = {cid: bool(c.get("passed", False)) for cid, c in summary.get("cases", {}).items()}
    return IndexEntry(name=summary.get("scenario", name), title=summary.get("title", name),
                      href=f"{name}/index.html", passed=bool(summary.get("passed", False)), cases=cases)
