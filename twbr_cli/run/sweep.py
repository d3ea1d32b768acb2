"""``twbr sweep``: run (or resume) a sweep's chunks on local processes or a Dask cluster and
write ``DIR/<name>/`` (``results.csv``, ``index.html``, ``summary.json``, the sweep file).

The file format and the sampling are :mod:`twbr_cli.config.sweep`. Finished chunks are kept
in ``DIR/.<name>.partial/``; running the same command again skips them. Results do not
depend on the chunking or the number of workers: each case is computed independently.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ..config.sweep import SCALAR_PER_BATCH, base_value, load_sweep
from ..dynamics import models
from ..dynamics.state import STATE_LABELS
from ..errors import InputError, Interrupted, TwbrError
from ..kinds import apply_values, kind_of
from ..records import Case, Simulation, SweepResult, SweepSpec
from ..sim.jit import compiling
from ..sim.metrics import FLAG_METRICS
from ..sim.settings import SimulationError
from .chunks import ResumeFolder, chunk_identity
from .executor import Executor, Interruptions, interrupted_by
from .files import (
    FolderWrite,
    check_output_folder,
    check_replaceable,
    report_folder,
    strict_json,
    written_meanwhile,
)
from .index import check_index, write_index

__all__ = ["Interrupted", "ResumeWarning", "run_sweep", "run_sweep_file"]  # Interrupted: errors'


@dataclass(frozen=True)
class Chunk:
    """One work unit: the base case, settings, and the sample values of a slice of cases."""

    index: int
    base: Case
    simulation: Simulation
    values: dict[str, np.ndarray]  # varied key -> (n,)
    start: int = 0  # the first case's place in the sweep's sample list


def _batch_values(values: dict[str, np.ndarray]) -> dict[str, Any]:
    """Column arrays as the batch functions take them (models as coupling factors)."""
    out: dict[str, Any] = {}
    for k, v in values.items():
        if k == "model":
            out[k] = np.array([models.as_model(m).coupling for m in v])
        elif k in SCALAR_PER_BATCH:
            out[k] = v[0] if k == "controller.model" else float(v[0])  # one value per sub-batch
        else:
            out[k] = np.asarray(v, float)
    return out


def run_chunk(chunk: Chunk) -> dict[str, np.ndarray]:
    """Metrics of every case of a chunk, ``{column: (n,)}``. A top-level function, for workers."""
    sim = chunk.simulation
    base = chunk.base
    kind = kind_of(base)
    n = len(next(iter(chunk.values.values())))
    t_end = sim.t_end if sim.t_end is not None else base.settings.t_end
    if sim.path == "single":
        rows: list[dict[str, float]] = []
        for j in range(n):
            case = apply_values(base, {k: v[j] for k, v in chunk.values.items()})
            label = f"sample {chunk.index}:{j}"
            try:
                rows.append(kind.sweep_single(case, t_end, label))
            except (SimulationError, ValueError) as err:
                rows.append({"error": str(err), **kind.sweep_failed_row()})
        keys = sorted({k for r in rows for k in r if k != "error"})
        out = {k: np.array([r.get(k, math.nan) for r in rows], float) for k in keys}
        out["failed"] = np.array([1.0 if "error" in r else 0.0 for r in rows])
        return out
    for key in SCALAR_PER_BATCH:
        if key in chunk.values and len(set(np.asarray(chunk.values[key]).tolist())) > 1:
            # ControllerConfig holds one model and one rate: run each value's cases as a sub-batch
            col = np.asarray(chunk.values[key])
            parts: dict[str, np.ndarray] = {}
            for value in sorted(set(col.tolist())):
                sel = col == value
                sub = {k: np.asarray(v)[sel] for k, v in chunk.values.items()}
                for k, v in run_chunk(dataclasses.replace(chunk, values=sub)).items():
                    parts.setdefault(k, np.full(n, math.nan))[sel] = v
            return parts
    case = apply_values(base, _batch_values(chunk.values))
    x0 = case.x0 if case.x0.ndim == 2 else np.repeat(case.x0[:, None], n, axis=1)
    res = kind.sweep_batch(case, x0, t_end, sim.dt, sim.substeps, sim.backend)
    out = {k: np.asarray(v, float) for k, v in res.metrics.items()}
    out.update({f"final_{s}": res.final_states[i] for i, s in enumerate(STATE_LABELS)})
    out["failed"] = (~res.finite).astype(float)
    return out


def _chunks(spec: SweepSpec) -> list[Chunk]:
    size = spec.simulation.chunk_size
    n = spec.n_samples
    values = {k: spec.samples[k] for k in spec.varied}
    return [Chunk(i, spec.base, spec.simulation, {k: v[a:a + size] for k, v in values.items()}, a)
            for i, a in enumerate(range(0, n, size))]


def _rows(chunk: Chunk) -> int:
    return len(next(iter(chunk.values.values())))


def _warm_up(spec: SweepSpec) -> None:
    """Step the base case for two periods in this process: the numba kernels compile (or load
    from numba's cache) once, before the worker processes fork from it."""
    if spec.simulation.path == "batch":
        with compiling():  # a Ctrl-C while numba compiles would be lost in its callbacks: held till after
            kind_of(spec.base).sweep_warm_up(spec.base, spec.simulation.dt, spec.simulation.backend)


class ResumeWarning(UserWarning):
    """A kept chunk could not be used (truncated, corrupt, foreign) and is computed again."""


class Progress(Protocol):
    """What a sweep tells about its progress (the CLI draws a bar from it).

    ``start`` names the sweep whose samples follow: a ``compare:`` sweep that must run first
    starts (and stops) under its own name, then this one under its. ``warn(message)``, when the
    object has it, receives one-line warnings (a kept chunk that is computed again); without it
    they are :class:`ResumeWarning` warnings.
    """

    def start(self, total: int, completed: int, name: str) -> None: ...

    def advance(self, n: int) -> None: ...

    def stop(self) -> None: ...


def _warner(progress: Progress | None) -> Any:
    warn = getattr(progress, "warn", None)
    if warn is not None:
        return warn
    return lambda message: warnings.warn(message, ResumeWarning, stacklevel=4)


def run_sweep(spec: SweepSpec, out: Path, scheduler: str | None = None, workers: int | None = None,
              progress: Progress | None = None) -> SweepResult:
    """Run (or resume) a sweep and write ``out/<name>/`` (and its ``compare:`` sweep's folder).

    Before any work: ``out/<name>`` must be absent or twbr's report, a ``.<name>.partial`` there
    a real folder, the scheduler reachable (else :class:`InputError`, nothing written).
    Finished chunks are kept in ``out/.<name>.partial/`` (:mod:`twbr_cli.run.chunks`) until the
    report is in place. Ctrl-C, SIGTERM and SIGHUP stop the workers and raise
    :class:`Interrupted` saying what was kept; after any end of this process (a SIGKILL
    included) the next run resumes from the kept chunks and writes the same ``results.csv``,
    byte for byte, as an uninterrupted run.
    """
    out = Path(out)
    check_output_folder(out)  # a file or /dev/null: said as twbr run says it, before anything
    final = out / spec.name
    resume = ResumeFolder(out, spec.name, spec.digest(), _warner(progress))
    resume.check()  # a planted link or file refused before anything is written
    check_replaceable(final)
    check_index(out)
    executor = Executor(scheduler, workers)  # a bad --scheduler / --workers: before anything is written
    chunks = _chunks(spec)
    done: dict[int, dict[str, np.ndarray]] = {}
    opened = False
    w: FolderWrite | None = None
    try:
        with Interruptions():
            try:
                compared = None
                if spec.compare is not None:
                    compared = compared_table(spec.compare, out, scheduler, workers, progress)
                t0 = time.perf_counter()  # this sweep's own time (the compared one reports its own)
                with report_folder(final, kind="sweep") as w, resume:
                    opened = True
                    resumed = _compute(spec, chunks, done, resume, executor, progress)
                    table, result = _result(spec, chunks, done, resumed, time.perf_counter() - t0, final)
                    _write_report(spec, table, result, w.path, compared)
                write_index(out)  # the page links back to it; it lists every report of the folder
                resume.remove()
            except BaseException as err:
                executor.close(kill=True)
                if isinstance(err, TwbrError) or not interrupted_by(err):
                    raise
                kept = _kept(resume, w, opened, len(done), len(chunks))
                raise Interrupted(f"interrupted: {kept}") from None
    finally:
        executor.close()
    return result


def _kept(resume: ResumeFolder, w: FolderWrite | None, opened: bool, n_done: int, n_chunks: int) -> str:
    """What an interrupted sweep leaves, in words (the line the CLI prints)."""
    if w is not None and w.swapped:  # the signal came after the new report was in place
        resume.remove()
        return w.kept()
    if opened:
        kept = f"{n_done} of {n_chunks} chunks kept in {resume.path}"
    elif resume.path.is_dir():  # before this run opened it: an earlier run's chunks
        kept = f"the chunks of earlier runs kept in {resume.path}"
    else:
        kept = "nothing computed yet"
    report = f"; {w.kept()}" if w is not None and w.existed else ""
    return f"{kept}; run the same command to resume{report}"


def _compute(spec: SweepSpec, chunks: list[Chunk], done: dict[int, dict[str, np.ndarray]],
             resume: ResumeFolder, executor: Executor, progress: Progress | None) -> set[int]:
    """Every chunk's metrics into ``done``: the kept ones read back, the others computed (and
    kept as each finishes). Returns the indices of the chunks read back."""
    digest = spec.digest()
    ident = {ch.index: chunk_identity(digest, ch.index, ch.start, ch.values) for ch in chunks}
    for ch in chunks:
        kept = resume.load(ident[ch.index])
        if kept is not None:
            done[ch.index] = kept
    resumed = set(done)
    todo = [ch for ch in chunks if ch.index not in done]
    if not todo:
        return resumed
    _warm_up(spec)
    if progress is not None:
        progress.start(spec.n_samples, sum(_rows(c) for c in chunks if c.index in done), spec.name)

    def keep(ch: Chunk, result: dict[str, np.ndarray]) -> None:
        resume.save(ident[ch.index], result)
        done[ch.index] = result
        if progress is not None:
            progress.advance(_rows(ch))

    try:
        try:
            for ch, result in executor.map_unordered(run_chunk, todo, meanwhile=_report_imports):
                keep(ch, result)
        except BaseException:  # (an interruption, or a chunk's error): keep what is finished
            for ch, result in executor.finished():
                keep(ch, result)
            raise
    finally:
        if progress is not None:
            progress.stop()
    return resumed


def _report_imports() -> None:
    """What the report needs (matplotlib, the page), imported once the workers compute: on a
    CPU they fill, it costs the sweep about half its import time (0.35-0.6 s) instead of all of
    it before the workers start."""
    from ..report import sweep  # noqa: F401


def _result(spec: SweepSpec, chunks: list[Chunk], done: dict[int, dict[str, np.ndarray]],
            resumed: set[int], seconds: float, folder: Path) -> tuple[dict[str, np.ndarray], SweepResult]:
    """The table of ``results.csv`` and the sweep's record, from every chunk's metrics."""
    table = _table(spec, _assemble(chunks, done))
    passed = table["passed"]
    steps = 0
    if spec.simulation.path == "batch":
        t_end = spec.simulation.t_end or spec.base.settings.t_end
        kind = kind_of(spec.base)
        # only the cases computed in this run (resumed chunks cost nothing now)
        sim = spec.simulation
        steps = sum(kind.sweep_rk4_steps(spec.base, t_end, sim.dt, sim.substeps, c.values)
                    for c in chunks if c.index not in resumed)
    result = SweepResult(spec.name, folder, spec.n_samples, int(np.sum(passed == 1.0)),
                         int(np.sum(table["failed"])), len(resumed), seconds, steps, list(table),
                         base_values=_base_values(spec))
    return table, result


def compared_table(other: SweepSpec, out: Path, scheduler: str | None = None, workers: int | None = None,
                   progress: Progress | None = None) -> dict[str, np.ndarray]:
    """The results of a ``compare:`` sweep: read from ``out/<its name>/`` when its ``summary.json``
    carries its current digest (same files, same twbr), else run it there first."""
    folder = out / other.name
    try:
        current = json.loads((folder / "summary.json").read_text()).get("digest") == other.digest()
    except (OSError, ValueError):
        current = False
    if not current or not (folder / "results.csv").exists():
        run_sweep(other, out, scheduler=scheduler, workers=workers, progress=progress)
    return read_csv(folder / "results.csv")


def read_csv(path: Path | str) -> dict[str, np.ndarray]:
    """A ``results.csv`` back as columns: numbers as floats, other columns (model names) as strings."""
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().rstrip("\n").split(",")
        rows = [line.rstrip("\n").split(",") for line in fh if line.strip()]
    out: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        col = [r[i] for r in rows]
        try:
            out[name] = np.array([float(v) for v in col])
        except ValueError:
            out[name] = np.array(col)
    return out


def _base_values(spec: SweepSpec) -> dict[str, float]:
    """The base case's value of every numeric varied column (``rel.*``, ``error_size``: 0)."""
    out: dict[str, float] = {}
    for key in spec.samples:
        if key.startswith("rel.") or key == "error_size":
            out[key] = 0.0
            continue
        try:
            v = base_value(key, spec.base)
        except (AttributeError, KeyError):
            continue
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[key] = float(v)
    return out


def _assemble(chunks: list[Chunk], done: dict[int, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    keys = sorted({k for r in done.values() for k in r})
    out = {}
    for k in keys:
        parts = [done[c.index].get(k, np.full(len(next(iter(c.values.values()))), math.nan)) for c in chunks]
        out[k] = np.concatenate(parts)
    return out


def _table(spec: SweepSpec, metrics: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Columns of results.csv: sample index, the inputs, the metrics, and ``passed``."""
    n = spec.n_samples
    table: dict[str, np.ndarray] = {"sample": np.arange(n)}
    for k in spec.samples:
        table[k] = spec.samples[k]
    for k, v in metrics.items():
        table[k] = v
    metric, below = spec.success
    if metric not in metrics:
        raise InputError(f"success: no metric {metric!r} in the results ({', '.join(sorted(metrics))})",
                         spec.source)
    v = metrics[metric]
    ok = (v < below) if below is not None else (v == 1.0)
    table["passed"] = np.where(np.isfinite(v), ok, False).astype(float)
    return table


def write_csv(path: Path | str, table: dict[str, np.ndarray]) -> None:
    """One row per sample; numbers with 17 significant digits (round-trip exact)."""
    cols = list(table)
    cells = [_cells(c, table[c]) for c in cols]  # column by column: one conversion each, not a cell
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(cols) + "\n")
        fh.writelines(",".join(row) + "\n" for row in zip(*cells))


def _cells(name: str, values: np.ndarray) -> list[str]:
    """A column's CSV cells: text as is, the sample number and the 0/1 flags as integers (a
    flag that is not finite as ``nan``), every other number as ``repr`` of its float."""
    values = np.asarray(values)
    if values.dtype.kind in "USO":
        return [str(v) for v in values.tolist()]
    if name == "sample":
        return [str(int(v)) for v in values.tolist()]
    if name in FLAG_METRICS:
        return [str(int(v)) if math.isfinite(v) else "nan" for v in values.astype(float).tolist()]
    return list(map(repr, values.astype(float).tolist()))


def _write_report(spec: SweepSpec, table: dict[str, np.ndarray], result: SweepResult, tmp: Path,
                  compared: dict[str, np.ndarray] | None = None) -> None:
    """The report's files into ``tmp`` (the temporary folder of :func:`report_folder`); the
    CSV on a thread while the page's figures draw (started once they do: before, the thread
    slowed this process's share of the page fivefold, and the workers started later)."""
    from ..report.sweep import render_report  # (imported already while the chunks ran: _report_imports)

    waits: list[Callable[[], None]] = []

    def write_meanwhile() -> None:  # on a thread once the figures draw: it holds the GIL a lot
        waits.append(written_meanwhile(lambda: write_csv(tmp / "results.csv", table), "twbr-csv"))

    try:
        scheme = kind_of(spec.base).sweep_scheme(spec.base, spec.simulation.dt, spec.simulation.substeps,
                                                 spec.varied)
        html = render_report(spec, table, result, compared, meanwhile=write_meanwhile, scheme=scheme,
                             compared_base=_base_values(spec.compare) if spec.compare is not None else None)
    finally:
        if waits:
            waits[0]()
    (tmp / "sweep.yaml").write_text(spec.text, encoding="utf-8")
    summary = {
        "sweep": spec.name, "title": spec.title, "base": str(spec.base_path), "case": spec.case_id,
        "samples": spec.n_samples,
        "passed": result.n_passed, "failed_to_integrate": result.n_failed,
        "success": {"metric": spec.success[0], "below": spec.success[1]},
        "varied": list(spec.varied), "simulation": dataclasses.asdict(spec.simulation),
        "seconds": result.seconds, "rk4_steps": result.rk4_steps,
        **kind_of(spec.base).sweep_summary(table),
        "digest": spec.digest(),
    }
    if spec.compare is not None and compared is not None:
        summary["compare"] = {"sweep": spec.compare.name, "samples": spec.compare.n_samples,
                              "passed": int(np.sum(compared["passed"] == 1.0))}
    (tmp / "summary.json").write_text(strict_json(summary, indent=2), encoding="utf-8")
    (tmp / "index.html").write_text(html, encoding="utf-8")


def run_sweep_file(path: Path | str, out: Path | str = "reports", scheduler: str | None = None,
                   workers: int | None = None, progress: Progress | None = None) -> SweepResult:
    """``twbr sweep``: load, validate (errors: :class:`InputError`, nothing written), run, report."""
    spec = load_sweep(path)
    return run_sweep(spec, Path(out), scheduler=scheduler, workers=workers, progress=progress)
