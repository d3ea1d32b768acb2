"""Parameter sweeps: one base case, many variations, a CSV row per sample and an HTML map.

Sweep file format (YAML; every key is checked, one line per problem with the file line)::

    name: sweep-roa                      # [A-Za-z0-9_.-]+, names the output folder
    title: ...                           # optional
    description: ...                     # optional
    base: paper-closed-loop.yaml         # a scenario file, relative to this file
    case: MM-controller                  # the id of one of its cases
    simulation:                          # optional
      path: batch                        # batch (fixed-step RK4, twbr_cli.sim.batch) | single (per case)
      t_end: 10                          # override the case's integration.t_end [s]
      dt: 0.001                          # open-loop batch RK4 step [s] (closed loop: the control period)
      substeps: 1                        # closed-loop batch: RK4 steps per control period
      backend: auto                      # auto | numba | numpy
      chunk_size: 500                    # cases per work unit (and per resumable chunk file)
    grid:                                # a Cartesian product, in key order ...
      initial_state.gamma: {start: -1.5, stop: 1.5, num: 100}     # linspace
      initial_state.gamma_dot: [-1, 0, 1]                          # or a list
      integration.rtol: {log: [1.0e-12, 1.0e-4], num: 9}          # or logspace
    random:                              # ... or random samples (not both)
      seed: 7
      samples: 2000
      vary:
        params.m_ch: {uniform: [3, 5]}               # uniform | normal: [mean, sd] | loguniform
        controller.gains.k1: {relative: {uniform: [-0.2, 0.2]}}   # base value * (1 + draw)
      relative_errors:                   # one error size per sample, every key off by it
        size: {uniform: [0, 0.5]}        # column "error_size"
        keys: [params.m_ch, params.h]    # each: base * (1 + size * U(-1, 1))
    success: balanced                    # a boolean metric, or {metric: name, below: value}
    report:
      heatmaps: [{x: KEY, y: KEY, value: METRIC}]
      success: [{x: KEY, bins: 10}]
      curves: [{x: KEY, y: METRIC, group: KEY, logx: true, logy: true}]
      scatter: [{x: KEY, y: METRIC, logy: true}]   # one point per sample, coloured by outcome

Keys that can vary (the scenario's own key names): ``model``; ``params.<symbol>`` (the
plant); ``initial_state.<component>``; ``integration.<field>``; ``tau1``, ``tau2``; and for
closed-loop cases ``controller.model``, ``controller.params.<symbol>`` (the controller's own
model, separately from the plant), ``controller.gains.<gain>`` and ``controller.<option>``
(any other field of ``sliding_mode.ControllerConfig``, e.g. ``rate_hz``, ``boundary_layer``,
``torque_limit``, ``theta_dot_d``). Varying ``params.*`` changes the plant only: the controller
keeps the parameters the base case gave it (that is a mismatch study); vary both keys to
move them together.

Execution: the samples are drawn (seeded) up front and cut into chunks; each chunk is one
task for local worker processes (default) or a Dask distributed cluster (``--scheduler``).
Finished chunks are kept in ``DIR/.<name>.partial/``; running the same command again skips
them. The final ``DIR/<name>/`` (``results.csv``, ``index.html``, ``summary.json``, the
sweep file) is written into a temporary folder and moved into place at the end. Results do
not depend on the chunking or the number of workers: each case is computed independently.
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics.params import PARAM_KEYS
from ..dynamics.state import STATE_LABELS, Idx
from ..errors import InputError
from ..kinds import kind_of
from ..records import Case, Simulation, SweepSpec
from ..sim import batch
from ..sim.settings import IntegrationSettings
from .sampling import _compose, _draw, _int, _mapping, _num, _parse_dist, _parse_values, _Problems
from .scenario import load_scenario

NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")

SETTING_KEYS = tuple(f.name for f in dataclasses.fields(IntegrationSettings))

TOP_KEYS = (
    "name", "title", "description", "base", "case", "simulation", "grid", "random", "success", "report",
)

SIMULATION_KEYS = ("path", "t_end", "dt", "substeps", "backend", "chunk_size")

PATHS = ("batch", "single")

#: Keys a batch holds as one value (run_chunk splits a chunk into sub-batches by them).
SCALAR_PER_BATCH = ("controller.model", "controller.rate_hz")


def _load_base(path: Path, case_id: str) -> tuple[Case, str]:
    """The base case of a sweep and its scenario's text; raises InputError or KeyError."""
    scenario = load_scenario(path)
    ids = [c.id for c in scenario.cases]
    if case_id not in ids:
        raise KeyError(f"no case {case_id!r} in {path} (cases: {', '.join(ids)})")
    case = scenario.cases[ids.index(case_id)]
    return dataclasses.replace(case, x0=np.asarray(case.x0, float)), scenario.text


def check_key(key: str, base: Case) -> str | None:
    """``None`` if ``key`` names something a sweep can vary in ``base``, else why not."""
    head, _, rest = key.partition(".")
    if key in ("model", "tau1", "tau2"):
        return None
    if head == "params":
        return None if rest in PARAM_KEYS else f"unknown parameter {rest!r} (one of {', '.join(PARAM_KEYS)})"
    if head == "initial_state":
        return None if rest in STATE_LABELS else f"unknown state {rest!r} (one of {', '.join(STATE_LABELS)})"
    if head == "integration":
        return None if rest in SETTING_KEYS else f"unknown integration setting {rest!r}"
    if head == "controller":
        return kind_of(base).sweep_key_problem(key)
    return ("not a key a sweep can vary "
            "(model, params.*, initial_state.*, integration.*, tau1, tau2, controller.*)")


def base_value(key: str, base: Case) -> Any:
    """Value of ``key`` in the base case (for relative variations)."""
    head, _, rest = key.partition(".")
    if key == "model":
        return base.model.value
    if key in ("tau1", "tau2"):
        return base.tau[0 if key == "tau1" else 1]
    if head == "params":
        return getattr(base.params, rest)
    if head == "initial_state":
        return float(base.x0[Idx[rest]])
    if head == "integration":
        return getattr(base.settings, rest)
    return kind_of(base).sweep_base_value(key, base)


def _check_periods(
    base: Case, sim: Simulation, samples: dict[str, np.ndarray], problems: _Problems
) -> None:
    """The span (and output interval) must be whole numbers of the step / control period."""
    t_end = sim.t_end if sim.t_end is not None else base.settings.t_end
    where = "simulation.t_end" if sim.t_end is not None else "base"
    what = "t_end" if sim.t_end is not None else "the base case's integration.t_end"
    for path, message in kind_of(base).sweep_period_problems(base, sim.path, t_end, sim.dt, samples):
        problems.add(path or where, message.replace("{what}", what))


def metric_names(base: Case, path: str) -> tuple[str, ...]:
    """The metric columns a sweep of this case and path writes (besides inputs and ``passed``)."""
    finals = tuple(f"final_{s}" for s in STATE_LABELS) + ("failed",)
    return kind_of(base).sweep_metric_names(path) + finals


def parse_sweep(text: str, source: str, folder: Path) -> SweepSpec:
    """Validate a sweep file's text and draw its samples; raise :class:`InputError` on any problem."""
    data, lines = _compose(text, source)
    problems = _Problems(lines)
    top = _mapping(data, "", problems, TOP_KEYS)
    if not top:
        raise InputError(problems.items or ["empty sweep file"], source)
    for k in ("name", "base", "case"):
        if k not in top:
            problems.add(k, "missing")
    name = top.get("name")
    if name is not None and not (isinstance(name, str) and NAME_RE.match(name)):
        problems.add("name", "expected a name of letters, digits, '_', '.', '-'")
    for k in ("title", "description"):
        if k in top and not isinstance(top[k], str):
            problems.add(k, "expected a string")
    base = None
    base_text = ""
    base_path = folder / str(top.get("base", ""))
    case_id = str(top.get("case", ""))
    if "base" in top and "case" in top:
        if not isinstance(top["base"], str):
            problems.add("base", "expected a scenario file name")
        else:
            try:
                base, base_text = _load_base(base_path, case_id)
            except InputError as err:
                problems.add("base", f"the base scenario does not load: {err.problems[0]}")
            except KeyError as err:
                problems.add("case", err.args[0])

    sim_raw = _mapping(top.get("simulation", {}), "simulation", problems, SIMULATION_KEYS)
    sim_kw: dict[str, Any] = {}
    if "path" in sim_raw:
        if sim_raw["path"] not in PATHS:
            problems.add("simulation.path", f"expected one of {', '.join(PATHS)}, got {sim_raw['path']!r}")
        else:
            sim_kw["path"] = sim_raw["path"]
    if "backend" in sim_raw:
        if sim_raw["backend"] not in batch.BACKENDS:
            problems.add("simulation.backend", f"expected one of {', '.join(batch.BACKENDS)}")
        else:
            sim_kw["backend"] = sim_raw["backend"]
    for k in ("t_end", "dt"):
        if k in sim_raw:
            sim_kw[k] = _num(sim_raw[k], f"simulation.{k}", problems, positive=True)
    for k in ("substeps", "chunk_size"):
        if k in sim_raw:
            sim_kw[k] = _int(sim_raw[k], f"simulation.{k}", problems)
    simulation = Simulation(**{k: v for k, v in sim_kw.items() if v is not None})

    samples: dict[str, np.ndarray] = {}
    varied: list[str] = []
    grid_shape = None
    has_grid, has_random = "grid" in top, "random" in top
    if has_grid == has_random:
        problems.add("grid" if has_grid else "", "give exactly one of grid or random")

    def key_ok(key: Any, path: str) -> bool:
        if not isinstance(key, str):
            problems.add(path, "a key must be a string")
            return False
        if base is None:
            return True
        why = check_key(key, base)
        if why:
            problems.add(path, why)
        return why is None

    if has_grid:
        grid = _mapping(top["grid"], "grid", problems)
        axes: list[list[Any]] = []
        for key, spec in grid.items():
            if key_ok(key, f"grid.{key}"):
                vals = _parse_values(key, spec, f"grid.{key}", problems)
                if vals is not None:
                    axes.append(vals)
                    varied.append(key)
        if axes and len(axes) == len(grid):
            grid_shape = tuple(len(a) for a in axes)
            combos = list(itertools.product(*axes))
            for j, key in enumerate(varied):
                col = [c[j] for c in combos]
                samples[key] = np.array(col, dtype=object if isinstance(col[0], str) else float)
    if has_random:
        rnd = _mapping(top["random"], "random", problems, ("seed", "samples", "vary", "relative_errors"))
        seed = _int(rnd.get("seed"), "random.seed", problems, minimum=0)
        n = _int(rnd.get("samples"), "random.samples", problems)
        if seed is not None and n is not None:
            rng = np.random.default_rng(seed)
            for key, spec in _mapping(rnd.get("vary", {}), "random.vary", problems).items():
                path = f"random.vary.{key}"
                if not key_ok(key, path):
                    continue
                if isinstance(spec, dict) and "relative" in spec:
                    _mapping(spec, path, problems, ("relative",))
                    dist = _parse_dist(spec["relative"], f"{path}.relative", problems)
                    if dist is not None and base is not None:
                        draw = _draw(rng, dist, n)
                        samples[f"rel.{key}"] = draw
                        samples[key] = float(base_value(key, base)) * (1.0 + draw)
                        varied.append(key)
                else:
                    dist = _parse_dist(spec, path, problems)
                    if dist is not None:
                        samples[key] = _draw(rng, dist, n)
                        varied.append(key)
            if "relative_errors" in rnd:
                rel = _mapping(rnd["relative_errors"], "random.relative_errors", problems, ("size", "keys"))
                dist = _parse_dist(rel.get("size"), "random.relative_errors.size", problems)
                keys = rel.get("keys")
                if not (isinstance(keys, list) and keys):
                    problems.add("random.relative_errors.keys", "expected a list of keys")
                    keys = []
                if dist is not None:
                    size = _draw(rng, dist, n)
                    samples["error_size"] = size
                    for i, key in enumerate(keys):
                        if key_ok(key, f"random.relative_errors.keys.{i}") and base is not None:
                            draw = size * rng.uniform(-1.0, 1.0, n)
                            samples[f"rel.{key}"] = draw
                            samples[key] = float(base_value(key, base)) * (1.0 + draw)
                            varied.append(key)
            if not varied:
                problems.add("random", "nothing to vary (give vary or relative_errors)")

    success = ("balanced", None)
    if "success" in top:
        s = top["success"]
        if isinstance(s, str):
            success = (s, None)
        else:
            sm = _mapping(s, "success", problems, ("metric", "below"))
            thr = _num(sm.get("below"), "success.below", problems) if "below" in sm else None
            if not isinstance(sm.get("metric"), str):
                problems.add("success.metric", "expected a metric name")
            else:
                success = (sm["metric"], thr)

    report: dict[str, list[dict[str, Any]]] = {"heatmaps": [], "success": [], "curves": [], "scatter": []}
    rep = _mapping(top.get("report", {}), "report", problems, tuple(report))
    columns = set(samples)
    needs = {"heatmaps": ("x", "y", "value"), "success": ("x",), "curves": ("x", "y"), "scatter": ("x", "y")}
    optional = {"heatmaps": ("bins",), "success": ("bins",), "curves": ("group", "logx", "logy"),
                "scatter": ("logy",)}
    for section, entries in rep.items():
        if not isinstance(entries, list):
            problems.add(f"report.{section}", "expected a list")
            continue
        for i, e in enumerate(entries):
            path = f"report.{section}.{i}"
            e = _mapping(e, path, problems, needs[section] + optional[section])
            for k in needs[section]:
                if k not in e:
                    problems.add(f"{path}.{k}", "missing")
            axes = ("x",) + (("y",) if section == "heatmaps" else ()) + (("group",) if "group" in e else ())
            for k in axes:
                if k in e and columns and e[k] not in columns:
                    known = ", ".join(sorted(columns))
                    problems.add(f"{path}.{k}", f"{e[k]!r} is not a varied column ({known})")
            if "bins" in e:
                _int(e["bins"], f"{path}.bins", problems, minimum=1)
            report[section].append(dict(e))

    if base is not None:
        known = set(metric_names(base, simulation.path)) | {"passed"}
        if success[0] not in known:
            problems.add("success", f"unknown metric {success[0]!r} (one of {', '.join(sorted(known))})")
        for section, key in (("heatmaps", "value"), ("curves", "y"), ("scatter", "y")):
            for i, e in enumerate(report[section]):
                if key in e and e[key] not in known and e[key] not in columns:
                    problems.add(f"report.{section}.{i}.{key}", f"unknown metric {e[key]!r}")
    if base is not None:
        _check_periods(base, simulation, samples, problems)
    if simulation.path == "batch":
        for k in varied:
            if k.startswith("integration."):
                problems.add("simulation.path", f"{k} varies only with path: single (the batch path steps at "
                             "a fixed dt; set its span with simulation.t_end)")
                break
    if problems.items:
        raise InputError(problems.items, source)
    assert base is not None
    return SweepSpec(
        name=name, title=top.get("title", name), description=top.get("description", ""),
        base_path=base_path, case_id=case_id, base=base, simulation=simulation, samples=samples,
        varied=tuple(varied), grid_shape=grid_shape, success=success, report=report,
        text=text, base_text=base_text, source=source,
    )


def load_sweep(path: Path | str) -> SweepSpec:
    """Read, validate and sample a sweep file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
    return parse_sweep(text, str(path), path.parent)
