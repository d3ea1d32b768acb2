"""``twbr run``: integrate every case of a scenario and write its report folder atomically.

:func:`run_scenario` computes (no I/O; each case by its kind, :data:`twbr_cli.kinds.KINDS`);
:func:`write_outputs` writes ``DIR/<name>/`` (``index.html``, ``summary.json``,
``trajectory-<case id>.csv`` and the marker ``.twbr-report``) through
:func:`twbr_cli.run.files.report_folder`, so a failed or interrupted run keeps the previous
report; :func:`run_scenario_file` does both, checking before the first case runs that the
report folder and ``DIR/index.html`` may be replaced (twbr's own, :mod:`twbr_cli.run.files`)
and that ``DIR`` can be written, and turning an interruption (Ctrl-C, SIGTERM, SIGHUP) into
:class:`twbr_cli.errors.Interrupted`, whose line says what was kept.
"""

from __future__ import annotations

import contextlib
import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.paper import paper_comparison
from ..config.scenario import load_scenario
from ..dynamics.state import STATE_LABELS
from ..errors import Interrupted
from ..kinds import DEFAULT_KIND, KINDS, kind_of, run_case
from ..kinds.base import CSV_COLUMNS
from ..process import forked_pool, stopped_at_end, usable_cpus
from ..records import Case, CaseResult, Scenario, ScenarioResult
from ..report.common import versions
from ..sim.settings import IntegrationSettings
from ..sim.wheels import WHEEL_COLUMNS
from . import engine
from .files import FolderWrite, json_safe, report_folder, strict_json, written_meanwhile
from .index import check_index, write_index

SUMMARY_SCHEMA_VERSION = 1


def settings_dict(settings: IntegrationSettings) -> dict[str, Any]:
    """Integration settings as JSON (``max_step`` infinite written as ``"inf"``)."""
    return {
        "method": settings.method, "rtol": settings.rtol, "atol": settings.atol,
        "max_step": settings.max_step if np.isfinite(settings.max_step) else "inf",
        "t_end": settings.t_end, "sample_dt": settings.sample_dt,
    }


def case_workers(scenario: Scenario, workers: int | None = None) -> int:
    """How many worker processes :func:`run_scenario` gives the scenario's long cases
    (:attr:`~twbr_cli.kinds.base.CaseKind.runs_long`): ``workers`` (default: the CPUs this
    process may use), at most one per long case; 0 when fewer than two would run, when
    ``fork`` is not a start method, or with ``TWBR_SERIAL_CASES=1``."""
    long = sum(kind_of(c).runs_long for c in scenario.cases)
    if not engine.cases_may_fork():
        return 0
    n = min(usable_cpus() if workers is None else workers, long)
    return n if n >= 2 else 0


def run_scenario(scenario: Scenario, on_case: Callable[[CaseResult], None] | None = None,
                 on_case_start: Callable[[Case, int, int], None] | None = None,
                 workers: int | None = 1, started: Mapping[int, Future] | None = None,
                 meanwhile: Callable[[], None] | None = None) -> ScenarioResult:
    """Run every case (no files written).

    A case whose simulation fails (the integrator, or a non-finite state) is kept as a failed
    result: its trajectory up to the failure and ``failure`` (message, time); the other
    cases still run. ``on_case_start(case, index, total)`` is called as each case starts and
    ``on_case`` with its result as it finishes (the CLI prints a line for each), in the
    scenario's order.

    ``workers``: processes for the long cases (:func:`case_workers`; ``None``: one per CPU;
    the default 1 runs everything here, as library use expects). They are forked at the start
    and run the long cases while this process runs the others; within
    :func:`~twbr_cli.run.engine.case_engine` (the CLI's) the others run on the engine's worker
    instead. The results are the same numbers either way (each case is computed alone). On
    Ctrl-C or an error the workers are killed before the exception goes on.

    ``started``: cases already started elsewhere, by index (:func:`start_long_cases`: the
    futures of their results); they are collected, not run again. ``meanwhile()``, when given, is
    called once every case is handed out and before the first result is awaited: work of this
    process that overlaps the cases running on workers (the report writer imports its page).
    """
    cases, total = scenario.cases, len(scenario.cases)
    started = dict(started or {})
    rest = dataclasses.replace(scenario, cases=tuple(c for i, c in enumerate(cases) if i not in started))
    n = case_workers(rest, workers) if workers != 1 else 0
    results = []
    workers_block = stopped_at_end(forked_pool(n)) if n else contextlib.nullcontext(None)
    with workers_block as pool:  # killed if a case, a callback or Ctrl-C ends the block
        futures = ({i: pool.submit(run_case, c) for i, c in enumerate(cases)
                    if kind_of(c).runs_long and i not in started} if pool is not None else {})
        futures.update(started)
        on_engine = {i: engine.submit(c) for i, c in enumerate(cases) if i not in futures}
        if meanwhile is not None:
            meanwhile()
        for index, case in enumerate(cases):
            if on_case_start is not None:
                on_case_start(case, index, total)
            result = engine.result(futures[index] if index in futures else on_engine[index], case)
            results.append(result)
            if on_case is not None:
                on_case(result)
    return ScenarioResult(scenario=scenario, cases=results)


def start_long_cases(scenarios: Sequence[Scenario]
                     ) -> tuple[ProcessPoolExecutor | None, list[dict[int, Future]]]:
    """Start every long case of ``scenarios`` (:attr:`~twbr_cli.kinds.base.CaseKind.runs_long`:
    MuJoCo's) at once, in the background: on forked workers at the lowest priority
    (:func:`~twbr_cli.process.forked_pool` ``background``), so that they compute while the
    studies before theirs run and draw, on whatever CPU those leave idle, and take no time from
    them. Returns the pool (None when nothing started: no long case, no ``fork``, a single CPU,
    ``TWBR_SERIAL_CASES=1``) and, per scenario, the ``started`` futures of :func:`run_scenario`.
    The caller stops the pool (:func:`~twbr_cli.process.stopped_at_end`)."""
    long = [(si, ci, c) for si, s in enumerate(scenarios) for ci, c in enumerate(s.cases)
            if kind_of(c).runs_long]
    started: list[dict[int, Future]] = [{} for _ in scenarios]
    if not long or not engine.cases_may_fork() or usable_cpus() < 2:
        return None, started
    pool = forked_pool(min(usable_cpus(), len(long)), background=True)
    for si, ci, case in long:
        started[si][ci] = pool.submit(run_case, case)
    return pool, started


def csv_header(result: CaseResult) -> tuple[str, ...]:
    """Columns of ``trajectory-<id>.csv``: :data:`CSV_COLUMNS`, the kind's own, then the wheel
    angles :data:`twbr_cli.sim.wheels.WHEEL_COLUMNS` (always last)."""
    return CSV_COLUMNS + kind_of(result.case).csv_columns + WHEEL_COLUMNS


def trajectory_table(result: CaseResult) -> np.ndarray:
    """The trajectory as one ``(samples, columns)`` array, columns :func:`csv_header`."""
    columns = [result.t, result.states.T, result.kinetic, result.potential, result.energy_series]
    columns += kind_of(result.case).csv_values(result)
    columns += kind_of(result.case).wheel_angles(result)
    return np.column_stack(columns)


def write_csv(path: Path, result: CaseResult) -> None:
    """``trajectory-<id>.csv``: one row per output sample, header :func:`csv_header`."""
    table = trajectory_table(result)
    np.savetxt(path, table, delimiter=",", header=",".join(csv_header(result)), comments="", fmt="%.17g")


def case_summary(result: CaseResult) -> dict[str, Any]:
    """The case's entry in ``summary.json``."""
    case = result.case
    return {
        "kind": case.kind,
        "model": result.model.value,
        "passed": result.passed,
        "status": result.status,
        **({"failure": json_safe(result.failure)} if result.failure is not None else {}),
        "checks": [{"passed": ok, "message": msg} for ok, msg in result.checks],
        "energy": json_safe(result.energy),
        "contact": json_safe(result.contact),
        "final_state": {k: float(v) for k, v in zip(STATE_LABELS, result.trajectory.final_state)},
        "initial_state": {k: float(v) for k, v in zip(STATE_LABELS, case.x0)},
        "params": case.params.as_dict(),
        "tau": list(case.tau),
        "integration": settings_dict(case.settings),
        "samples": int(result.t.size),
        "nfev": result.trajectory.nfev,
        "seconds": round(result.seconds, 3),
        **({"metrics": json_safe(result.metrics)} if result.metrics else {}),
        **kind_of(case).summary(result),
    }


def summary_dict(result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Everything ``summary.json`` holds (see the README for the schema)."""
    s = result.scenario
    return {
        "schema": SUMMARY_SCHEMA_VERSION,
        "scenario": s.name,
        "title": s.title,
        "source": s.source,
        "passed": result.passed,
        "simulation_failed": result.simulation_failed,
        "integration": settings_dict(s.settings),
        "cases": {c.case_id: case_summary(c) for c in result.cases},
        "paper_comparison": paper_rows,
        "versions": versions(),
        "seconds": {k: round(v, 3) for k, v in result.seconds.items()},
    }


def page_kind(result: ScenarioResult) -> str:
    """The kind that draws the study page: the cases' kind, or for a scenario of mixed kinds the
    default's, unless one of its kinds ranks higher (a MuJoCo case makes it a cross-check page)."""
    kinds = sorted({c.case.kind for c in result.cases})
    kind = kinds[0] if len(kinds) == 1 else DEFAULT_KIND
    top = max(kinds, key=lambda k: KINDS[k].page_rank)
    return top if KINDS[top].page_rank > KINDS[kind].page_rank else kind


def render_scenario(result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> str:
    """The study page, drawn by :func:`page_kind`."""
    return KINDS[page_kind(result)].render(result, paper_rows)


def _write_csvs(result: ScenarioResult, tmp: Path) -> Callable[[], None]:
    """Start writing every case's ``trajectory-<id>.csv`` into ``tmp`` on a thread
    (:func:`~twbr_cli.run.files.written_meanwhile`); the returned function waits for it and
    raises what writing raised.

    The CSVs (``%.17g`` for every number: ~0.27 s a 30,000-sample case) are written while the
    page's figures draw on the figure pool and this process would otherwise wait for them; the
    files are the same bytes as written one after another."""

    def write() -> None:
        for c in result.cases:
            write_csv(tmp / f"trajectory-{c.case_id}.csv", c)

    return written_meanwhile(write, "twbr-csv")


def _write_report(result: ScenarioResult, tmp: Path) -> None:
    """The report's files into ``tmp`` (the temporary folder of :func:`report_folder`)."""
    csvs_written = _write_csvs(result, tmp)
    try:
        start = time.perf_counter()
        rows = paper_comparison(result.scenario)
        html = render_scenario(result, rows)
        result.seconds["report"] = time.perf_counter() - start
    finally:
        csvs_written()  # (an exception of the page's goes on after the CSVs are done)
    (tmp / "index.html").write_text(html, encoding="utf-8")
    summary = summary_dict(result, rows)
    (tmp / "summary.json").write_text(strict_json(summary, indent=2) + "\n", encoding="utf-8")


def write_outputs(result: ScenarioResult, out: Path | str) -> Path:
    """Write ``out/<name>/`` atomically and return it; the previous report survives a failure.
    ``out/<name>`` must be absent or twbr's report (else :class:`InputError`, nothing changed)."""
    final = Path(out) / result.scenario.name
    check_index(out)
    with report_folder(final, kind="study") as w:
        _write_report(result, w.path)
    result.out_dir = final
    write_index(out)  # the page links back to it; it lists every report of the folder
    return final


def _load_reports(scenario: Scenario) -> None:
    """Import the report pages of the scenario's kinds (matplotlib: 0.35-0.9 s) while its
    cases run on the case engine, not after they return."""
    for kind in {kind_of(c) for c in scenario.cases}:  # (each kind is one registry instance)
        kind.load_report()


def run_scenario_file(path: Path | str, out: Path | str = "reports",
                      on_case: Callable[[CaseResult], None] | None = None,
                      on_case_start: Callable[[Case, int, int], None] | None = None,
                      scenario: Scenario | None = None,
                      started: Mapping[int, Future] | None = None) -> ScenarioResult:
    """``twbr run``: load (InputError, exit 2, nothing written), run, write the report.

    Returns the result; ``result.passed`` is False when a declared check failed or a case's
    simulation failed (``result.simulation_failed``); the report is written all the same
    and shows the failure. Before the first case runs, ``out/<name>`` and ``out/index.html``
    must be absent or twbr's and ``out`` writable (else :class:`InputError`, nothing written);
    a KeyboardInterrupt (Ctrl-C, or SIGTERM/SIGHUP as the CLI maps them) becomes
    :class:`Interrupted` saying what was kept.

    ``scenario``: the file as already loaded (``reproduce-paper`` checks every file first);
    ``started``: its cases already started (:func:`run_scenario`).
    """
    start = time.perf_counter()
    scenario = load_scenario(path) if scenario is None else scenario
    final = Path(out) / scenario.name
    w: FolderWrite | None = None
    try:
        check_index(out)
        with report_folder(final, kind="study") as w:
            result = run_scenario(scenario, on_case, on_case_start, workers=None, started=started,
                                  meanwhile=lambda: _load_reports(scenario))
            result.seconds["simulate"] = sum(c.seconds for c in result.cases)
            _write_report(result, w.path)
        result.out_dir = final
        write_index(out)  # the page links back to it; it lists every report of the folder
    except KeyboardInterrupt:
        kept = w.kept() if w is not None else FolderWrite(final, final, final.exists()).kept()
        raise Interrupted(f"interrupted: {kept}") from None
    result.seconds["total"] = time.perf_counter() - start
    return result
