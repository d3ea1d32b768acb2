"""Parameter sweeps: one base case, many variations, a CSV row per sample and an HTML map.

Sweep file format (YAML; every key is checked, one line per problem with the file line)::

    name: sweep-roa                      # [A-Za-z0-9_.-]+, names the output folder
    title: ...                           # optional
    description: ...                     # optional
    base: paper-closed-loop.yaml         # a scenario file, relative to this file
    case: MM-controller                  # the id of one of its cases
    simulation:                          # optional
      path: batch                        # batch (fixed-step RK4, twbr_cli.batch) | single (per case)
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
(any other field of ``control.ControllerConfig``, e.g. ``rate_hz``, ``boundary_layer``,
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
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from . import batch, models
from .errors import InputError, TwbrError
from .models import Model
from .params import PARAM_KEYS, RobotParams
from .simulate import IntegrationSettings, SimulationError, simulate_open_loop
from .state import STATE_LABELS, Idx

NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")
SETTING_KEYS = tuple(f.name for f in dataclasses.fields(IntegrationSettings))
DISTRIBUTIONS = ("uniform", "normal", "loguniform")
TOP_KEYS = (
    "name", "title", "description", "base", "case", "simulation", "grid", "random", "success", "report",
)
SIMULATION_KEYS = ("path", "t_end", "dt", "substeps", "backend", "chunk_size")
PATHS = ("batch", "single")
#: Keys a batch holds as one value (run_chunk splits a chunk into sub-batches by them).
SCALAR_PER_BATCH = ("controller.model", "controller.rate_hz")


# --------------------------------------------------------------------------- located YAML


def _compose(text: str, source: str) -> tuple[Any, dict[str, int]]:
    """Safe-load YAML and map every key path (``a.b.0``) to its 1-based file line."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise InputError(f"{where}not valid YAML: {getattr(err, 'problem', err)}", source) from None
    lines: dict[str, int] = {}

    def walk(n: Any, path: str) -> None:
        if isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                p = f"{path}.{k.value}" if path else str(k.value)
                lines[p] = k.start_mark.line + 1
                walk(v, p)
        elif isinstance(n, yaml.SequenceNode):
            for i, v in enumerate(n.value):
                p = f"{path}.{i}"
                lines[p] = v.start_mark.line + 1
                walk(v, p)

    if node is not None:
        walk(node, "")
    return data, lines


class _Problems:
    def __init__(self, lines: dict[str, int]) -> None:
        self.lines = lines
        self.items: list[str] = []

    def add(self, path: str, message: str) -> None:
        probe = path
        while probe and probe not in self.lines:
            probe = probe.rpartition(".")[0]
        where = f"line {self.lines[probe]}: " if probe else ""
        self.items.append(f"{where}{path or '<top>'}: {message}")


def _num(value: Any, path: str, problems: _Problems, positive: bool = False) -> float | None:
    from .scenario import eval_expression

    if isinstance(value, bool) or value is None:
        problems.add(path, f"expected a number, got {value!r}")
        return None
    if isinstance(value, str):
        try:
            value = eval_expression(value)
        except ValueError as err:
            problems.add(path, str(err))
            return None
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        problems.add(path, f"expected a finite number, got {value!r}")
        return None
    if positive and not value > 0:
        problems.add(path, f"must be positive, got {value!r}")
        return None
    return float(value)


def _int(value: Any, path: str, problems: _Problems, minimum: int = 1) -> int | None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        problems.add(path, f"expected an integer >= {minimum}, got {value!r}")
        return None
    return value


def _mapping(value: Any, path: str, problems: _Problems, allowed: tuple[str, ...] | None = None) -> dict:
    if not isinstance(value, dict):
        problems.add(path, f"expected a mapping, got {type(value).__name__}")
        return {}
    if allowed is not None:
        for k in value:
            if k not in allowed:
                where = f"{path}.{k}" if path else str(k)
                problems.add(where, f"unknown key (allowed: {', '.join(allowed)})")
    return value


# --------------------------------------------------------------------------- the base case


@dataclass(frozen=True)
class BaseCase:
    """What a sweep varies: one case of a scenario, resolved to plain values."""

    kind: str  # "open_loop" | "closed_loop"
    model: Model
    params: RobotParams
    x0: np.ndarray
    settings: IntegrationSettings
    tau: tuple[float, float] = (0.0, 0.0)
    controller: Any = None


def _load_base(path: Path, case_id: str) -> tuple[BaseCase, str]:
    from .scenario import load_scenario

    scenario = load_scenario(path)
    ids = [c.id for c in scenario.cases]
    if case_id not in ids:
        raise KeyError(f"no case {case_id!r} in {path} (cases: {', '.join(ids)})")
    case = scenario.cases[ids.index(case_id)]
    kind = "closed_loop" if case.controller is not None else "open_loop"
    return (
        BaseCase(kind, case.model, case.params, np.asarray(case.x0, float), case.settings,
                 tuple(case.tau), case.controller),
        scenario.text,
    )


def _controller_fields() -> tuple[str, ...]:
    from . import control

    return tuple(f.name for f in dataclasses.fields(control.ControllerConfig))


def _gain_fields() -> tuple[str, ...]:
    from . import control

    return tuple(f.name for f in dataclasses.fields(control.Gains))


def check_key(key: str, base: BaseCase) -> str | None:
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
        if base.kind != "closed_loop":
            return "the base case is open loop: it has no controller"
        sub, _, leaf = rest.partition(".")
        if sub == "params":
            return None if leaf in PARAM_KEYS else f"unknown parameter {leaf!r}"
        if sub == "gains":
            if leaf in _gain_fields():
                return None
            return f"unknown gain {leaf!r} (one of {', '.join(_gain_fields())})"
        if rest in _controller_fields() and rest not in ("params", "gains"):
            return None
        return f"unknown controller field {rest!r}"
    return ("not a key a sweep can vary "
            "(model, params.*, initial_state.*, integration.*, tau1, tau2, controller.*)")


def base_value(key: str, base: BaseCase) -> Any:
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
    sub, _, leaf = rest.partition(".")
    if sub == "params":
        return getattr(base.controller.params, leaf)
    if sub == "gains":
        return getattr(base.controller.gains, leaf)
    value = getattr(base.controller, rest)
    return value.value if isinstance(value, Model) else value


def _whole(a: float, b: float) -> bool:
    """Whether ``a`` is a whole, positive number of ``b``."""
    n = a / b
    return round(n) >= 1 and abs(n - round(n)) <= 1e-6 * max(1.0, n)


def _check_periods(
    base: BaseCase, sim: Simulation, samples: dict[str, np.ndarray], problems: _Problems
) -> None:
    """The span (and output interval) must be whole numbers of the step / control period."""
    t_end = sim.t_end if sim.t_end is not None else base.settings.t_end
    where = "simulation.t_end" if sim.t_end is not None else "base"
    what = "t_end" if sim.t_end is not None else "the base case's integration.t_end"
    if base.kind == "open_loop":
        if sim.path == "batch" and not _whole(t_end, sim.dt):
            problems.add(where, f"{what} = {t_end:g} s is not a whole number of steps dt = {sim.dt:g} s")
        return
    rates = samples.get("controller.rate_hz", np.array([base.controller.rate_hz]))
    for rate in sorted(set(np.asarray(rates, float).tolist())):
        if not rate > 0:
            problems.add("controller.rate_hz", f"rates must be positive, got {rate:g}")
        elif not _whole(t_end, 1.0 / rate):
            problems.add(where, f"{what} = {t_end:g} s is not a whole number of control periods "
                                f"at {rate:g} Hz")
        elif sim.path == "single" and not _whole(base.settings.sample_dt, 1.0 / rate):
            problems.add("base", f"the output interval {base.settings.sample_dt:g} s is not a whole "
                                 f"number of control periods at {rate:g} Hz")


def metric_names(kind: str, path: str) -> tuple[str, ...]:
    """The metric columns a sweep of this kind and path writes (besides inputs and ``passed``)."""
    finals = tuple(f"final_{s}" for s in STATE_LABELS) + ("failed",)
    if kind == "open_loop":
        return batch.OPEN_LOOP_METRICS + finals + (("nfev",) if path == "single" else ())
    if path == "single":
        from . import control

        return tuple(control.METRIC_KEYS) + finals
    return batch.CLOSED_LOOP_METRICS + finals


# --------------------------------------------------------------------------- the sweep spec


@dataclass(frozen=True)
class Simulation:
    path: str = "batch"
    t_end: float | None = None
    dt: float = 1e-3
    substeps: int = 1
    backend: str = "auto"
    chunk_size: int = 500


@dataclass
class SweepSpec:
    """A validated sweep file, with its samples drawn."""

    name: str
    title: str
    description: str
    base_path: Path
    case_id: str
    base: BaseCase
    simulation: Simulation
    samples: dict[str, np.ndarray]  # column -> (n,) values (floats, or str for models)
    varied: tuple[str, ...]  # the keys applied to the case (subset of the columns)
    grid_shape: tuple[int, ...] | None
    success: tuple[str, float | None]  # metric, threshold (None: the metric is boolean)
    report: dict[str, list[dict[str, Any]]]
    text: str
    base_text: str
    source: str

    @property
    def n_samples(self) -> int:
        return len(next(iter(self.samples.values())))

    def digest(self) -> str:
        """Hash of everything the results depend on (sweep file, base scenario, twbr version)."""
        from . import __version__

        h = hashlib.sha256()
        for part in (self.text, self.base_text, __version__):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()[:16]


def _parse_values(key: str, spec: Any, path: str, problems: _Problems) -> list[Any] | None:
    if key in ("model", "controller.model"):
        if not isinstance(spec, list) or not spec:
            problems.add(path, "expected a list of models (modified, conventional)")
            return None
        out = []
        for i, v in enumerate(spec):
            try:
                out.append(models.as_model(v).value)
            except ValueError:
                problems.add(f"{path}.{i}", f"unknown model {v!r} (modified | conventional)")
        return out
    if key == "integration.method":
        from .simulate import SOLVER_METHODS

        if not isinstance(spec, list) or not all(v in SOLVER_METHODS for v in spec):
            problems.add(path, f"expected a list of methods among {', '.join(SOLVER_METHODS)}")
            return None
        return list(spec)
    if isinstance(spec, list):
        if not spec:
            problems.add(path, "empty list")
            return None
        vals = [_num(v, f"{path}.{i}", problems) for i, v in enumerate(spec)]
        return None if any(v is None for v in vals) else vals
    m = _mapping(spec, path, problems)
    if not m:
        return None
    if "log" in m:
        _mapping(m, path, problems, ("log", "num"))
        lo_hi = m["log"]
        num = _int(m.get("num"), f"{path}.num", problems)
        if not (isinstance(lo_hi, list) and len(lo_hi) == 2):
            problems.add(f"{path}.log", "expected [low, high]")
            return None
        lo, hi = (_num(v, f"{path}.log.{i}", problems, positive=True) for i, v in enumerate(lo_hi))
        if lo is None or hi is None or num is None:
            return None
        return list(np.logspace(math.log10(lo), math.log10(hi), num))
    _mapping(m, path, problems, ("start", "stop", "num"))
    for k in ("start", "stop", "num"):
        if k not in m:
            problems.add(f"{path}.{k}",
                         "missing (a range needs start, stop, num; or a list; or log: [lo, hi], num)")
    if not all(k in m for k in ("start", "stop", "num")):
        return None
    a, b = _num(m["start"], f"{path}.start", problems), _num(m["stop"], f"{path}.stop", problems)
    num = _int(m["num"], f"{path}.num", problems)
    if a is None or b is None or num is None:
        return None
    return list(np.linspace(a, b, num))


def _parse_dist(spec: Any, path: str, problems: _Problems) -> tuple[str, float, float] | None:
    m = _mapping(spec, path, problems, DISTRIBUTIONS)
    kinds = [k for k in DISTRIBUTIONS if k in m]
    if len(kinds) != 1:
        if m:
            problems.add(path, f"expected exactly one of {', '.join(DISTRIBUTIONS)}")
        return None
    kind = kinds[0]
    args = m[kind]
    if not (isinstance(args, list) and len(args) == 2):
        problems.add(f"{path}.{kind}", "expected two numbers [a, b]")
        return None
    a, b = (_num(v, f"{path}.{kind}.{i}", problems) for i, v in enumerate(args))
    if a is None or b is None:
        return None
    if kind == "loguniform" and not (0 < a < b):
        problems.add(f"{path}.{kind}", "loguniform needs 0 < low < high")
        return None
    if kind != "normal" and not a <= b:
        problems.add(f"{path}.{kind}", "low must not exceed high")
        return None
    if kind == "normal" and b < 0:
        problems.add(f"{path}.{kind}", "the standard deviation must not be negative")
        return None
    return kind, a, b


def _draw(rng: np.random.Generator, dist: tuple[str, float, float], n: int) -> np.ndarray:
    kind, a, b = dist
    if kind == "uniform":
        return rng.uniform(a, b, n)
    if kind == "normal":
        return rng.normal(a, b, n)
    return np.exp(rng.uniform(math.log(a), math.log(b), n))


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
        known = set(metric_names(base.kind, simulation.path)) | {"passed"}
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


# --------------------------------------------------------------------------- running a chunk


@dataclass(frozen=True)
class Chunk:
    """One work unit: the base case, settings, and the sample values of a slice of cases."""

    index: int
    base: BaseCase
    simulation: Simulation
    values: dict[str, np.ndarray]  # varied key -> (n,)


def _apply(base: BaseCase, values: dict[str, Any]) -> BaseCase:
    """The base case with the varied keys set (scalars, or arrays (n,) for a batch)."""
    params = {k: v for k, v in values.items() if k.startswith("params.")}
    n = max((np.size(v) for v in values.values()), default=1)
    x0 = base.x0.copy()
    if any(k.startswith("initial_state.") for k in values):
        if any(np.ndim(v) for v in values.values()):
            x0 = np.repeat(base.x0[:, None], n, axis=1)
        for k, v in values.items():
            if k.startswith("initial_state."):
                x0[Idx[k.partition(".")[2]]] = v
    settings = base.settings
    sk = {k.partition(".")[2]: (v if isinstance(v, str) else float(v)) for k, v in values.items()
          if k.startswith("integration.")}
    if sk:
        settings = dataclasses.replace(settings, **sk)
    model = base.model
    if "model" in values:
        model = values["model"]  # a str, or an array of coupling factors for batches
    tau = (values.get("tau1", base.tau[0]), values.get("tau2", base.tau[1]))
    controller = base.controller
    if controller is not None:
        cp = {k.split(".", 2)[2]: v for k, v in values.items() if k.startswith("controller.params.")}
        cg = {k.split(".", 2)[2]: v for k, v in values.items() if k.startswith("controller.gains.")}
        co = {k.partition(".")[2]: v for k, v in values.items()
              if k.startswith("controller.") and k.count(".") == 1}
        if "model" in co:
            co["model"] = models.as_model(co["model"]) if isinstance(co["model"], str) else co["model"]
        changes = dict(co)
        if cp:
            changes["params"] = controller.params.replace(**cp)
        if cg:
            changes["gains"] = dataclasses.replace(controller.gains, **cg)
        if changes:
            controller = dataclasses.replace(controller, **changes)
    plant = base.params.replace(**{k.partition(".")[2]: v for k, v in params.items()})
    return BaseCase(base.kind, model, plant, x0, settings, tau, controller)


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


def _open_loop_metrics_single(case: BaseCase, label: str) -> dict[str, float]:
    traj = simulate_open_loop(case.model, case.params, case.x0, case.settings, tuple(case.tau), label)
    e = traj.energy
    drift = float(np.max(np.abs(e - e[0])))
    out = {"energy_initial": float(e[0]), "energy_max_abs_drift": drift,
           "energy_max_rel_drift": drift / abs(float(e[0])), "nfev": float(traj.nfev)}
    out.update({f"final_{s}": float(traj.final_state[i]) for i, s in enumerate(STATE_LABELS)})
    return out


def _closed_loop_metrics_single(case: BaseCase, t_end: float, label: str) -> dict[str, float]:
    from . import control

    settings = dataclasses.replace(case.settings, t_end=t_end)
    traj = control.simulate_closed_loop(case.model, case.params, case.x0, case.controller, settings,
                                        label=label)
    out = {k: float(v) for k, v in control.closed_loop_metrics(traj, case.controller).items()}
    out.update({f"final_{s}": float(traj.final_state[i]) for i, s in enumerate(STATE_LABELS)})
    return out


def run_chunk(chunk: Chunk) -> dict[str, np.ndarray]:
    """Metrics of every case of a chunk, ``{column: (n,)}``. A top-level function, for workers."""
    sim = chunk.simulation
    base = chunk.base
    n = len(next(iter(chunk.values.values())))
    t_end = sim.t_end if sim.t_end is not None else base.settings.t_end
    if sim.path == "single":
        rows: list[dict[str, float]] = []
        for j in range(n):
            case = _apply(base, {k: v[j] for k, v in chunk.values.items()})
            label = f"sample {chunk.index}:{j}"
            try:
                if base.kind == "open_loop":
                    case = dataclasses.replace(case, settings=dataclasses.replace(case.settings, t_end=t_end))
                    rows.append(_open_loop_metrics_single(case, label))
                else:
                    rows.append(_closed_loop_metrics_single(case, t_end, label))
            except (SimulationError, ValueError) as err:
                row: dict = {"error": str(err)}
                if base.kind == "closed_loop":  # as the batch path: a diverged case is lost, not balanced
                    row.update(balanced=0.0, outcome=0.0)
                rows.append(row)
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
    case = _apply(base, _batch_values(chunk.values))
    x0 = case.x0 if case.x0.ndim == 2 else np.repeat(case.x0[:, None], n, axis=1)
    if base.kind == "open_loop":
        res = batch.simulate_open_loop_batch(case.model, case.params, x0, t_end, sim.dt, case.tau,
                                             sim.backend)
    else:
        res = batch.simulate_closed_loop_batch(case.model, case.params, x0, case.controller, t_end,
                                               sim.substeps, sim.backend)
    out = {k: np.asarray(v, float) for k, v in res.metrics.items()}
    out.update({f"final_{s}": res.final_states[i] for i, s in enumerate(STATE_LABELS)})
    out["failed"] = (~res.finite).astype(float)
    return out


# --------------------------------------------------------------------------- executing


def _chunks(spec: SweepSpec) -> list[Chunk]:
    size = spec.simulation.chunk_size
    n = spec.n_samples
    values = {k: spec.samples[k] for k in spec.varied}
    return [Chunk(i, spec.base, spec.simulation, {k: v[a:a + size] for k, v in values.items()})
            for i, a in enumerate(range(0, n, size))]


def _write_atomic(path: Path, write: Any) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _savez(path: str, arrays: dict[str, np.ndarray]) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)


class _Executor:
    """Local processes (``concurrent.futures``) or a Dask distributed client."""

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        self.client = None
        self.pool = None
        if scheduler is not None:
            try:
                from distributed import Client
            except ImportError as err:  # pragma: no cover - a dependency
                raise TwbrError(f"--scheduler needs dask distributed: {err}") from None
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as err:
                raise InputError(f"--scheduler {scheduler}: cannot connect: {err}") from None
            self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        else:
            self.workers = workers if workers is not None else (os.cpu_count() or 1)
            if self.workers < 1:
                raise InputError(f"--workers must be at least 1, got {self.workers}")
            if self.workers > 1:
                import multiprocessing
                from concurrent.futures import ProcessPoolExecutor

                # fork: workers inherit the compiled kernels (warmed up before), no re-import.
                self.pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("fork"))

    def map_unordered(self, fn: Any, items: list[Any]):
        """Yield ``(item, result)`` as each finishes."""
        if self.client is not None:
            from distributed import as_completed

            futures = {self.client.submit(fn, it, pure=False): it for it in items}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        elif self.pool is not None:
            from concurrent.futures import as_completed as cf_completed

            futures = {self.pool.submit(fn, it): it for it in items}
            try:
                for fut in cf_completed(futures):
                    yield futures[fut], fut.result()
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        else:
            for it in items:
                yield it, fn(it)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)
        if self.client is not None:
            self.client.close()


def _warm_up(spec: SweepSpec) -> None:
    """Step the base case for two periods in this process: the numba kernels compile (or load
    from numba's cache) once, before the worker processes fork from it."""
    if spec.simulation.path != "batch":
        return
    b, sim = spec.base, spec.simulation
    if b.kind == "open_loop":
        batch.simulate_open_loop_batch(b.model, b.params, b.x0, 2 * sim.dt, sim.dt, b.tau, sim.backend)
    else:
        batch.simulate_closed_loop_batch(b.model, b.params, b.x0[:, None], b.controller,
                                         2.0 / float(b.controller.rate_hz), 1, sim.backend)


class Interrupted(TwbrError):
    """The user interrupted a sweep; finished chunks are kept for the next run."""

    exit_code = 130


@dataclass
class SweepResult:
    """What ``twbr sweep`` did."""

    name: str
    folder: Path
    n_samples: int
    n_passed: int
    n_failed: int
    resumed_chunks: int
    seconds: float
    rk4_steps: int = 0
    columns: list[str] = field(default_factory=list)

    def describe(self) -> str:
        rate = ""
        if self.rk4_steps and self.seconds:
            rate = f", {self.rk4_steps / self.seconds / 1e6:.1f} M RK4 steps/s"
        resumed = f" ({self.resumed_chunks} chunks resumed)" if self.resumed_chunks else ""
        failed = f", {self.n_failed} failed to integrate" if self.n_failed else ""
        return (f"{self.name}: {self.n_samples} samples, {self.n_passed} passed{failed}; "
                f"{self.seconds:.1f} s{rate}{resumed} -> {self.folder / 'index.html'}")


def _progress(total: int, description: str):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TaskProgressColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    class _Rate(TextColumn):
        def render(self, task):  # cases per second
            speed = task.finished_speed or task.speed
            return f"{speed:,.0f} cases/s" if speed else ""

    return Progress(TextColumn(description), BarColumn(), MofNCompleteColumn(), TaskProgressColumn(),
                    _Rate(""), TextColumn("elapsed"), TimeElapsedColumn(), TextColumn("eta"),
                    TimeRemainingColumn(), transient=False)


def run_sweep(spec: SweepSpec, out: Path, scheduler: str | None = None, workers: int | None = None,
              progress: bool = True) -> SweepResult:
    """Run (or resume) a sweep and write ``out/<name>/``."""
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    partial = out / f".{spec.name}.partial"
    digest = spec.digest()
    stamp = partial / "sweep.json"
    if partial.exists():
        try:
            same = json.loads(stamp.read_text()).get("digest") == digest
        except (OSError, ValueError):
            same = False
        if not same:
            shutil.rmtree(partial)
    (partial / "chunks").mkdir(parents=True, exist_ok=True)
    _write_atomic(stamp, lambda p: Path(p).write_text(json.dumps({"digest": digest, "name": spec.name})))

    chunks = _chunks(spec)
    done: dict[int, dict[str, np.ndarray]] = {}
    for ch in chunks:
        f = partial / "chunks" / f"chunk-{ch.index:05d}.npz"
        if f.exists():
            try:
                with np.load(f) as z:
                    done[ch.index] = {k: z[k] for k in z.files}
            except (OSError, ValueError):
                f.unlink()
    resumed = len(done)
    resumed_ids = set(done)
    todo = [ch for ch in chunks if ch.index not in done]
    if todo:
        _warm_up(spec)
        try:
            executor = _Executor(scheduler, workers)
        except TwbrError:
            if not done:  # nothing computed yet: leave nothing behind
                shutil.rmtree(partial, ignore_errors=True)
            raise
        bar = _progress(spec.n_samples, spec.name) if progress else None
        try:
            if bar is not None:
                bar.start()
                task = bar.add_task(spec.name, total=spec.n_samples,
                                    completed=sum(len(next(iter(c.values.values()))) for c in chunks
                                                  if c.index in done))
            for ch, result in executor.map_unordered(run_chunk, todo):
                f = partial / "chunks" / f"chunk-{ch.index:05d}.npz"
                _write_atomic(f, lambda p, r=result: _savez(p, r))
                done[ch.index] = result
                if bar is not None:
                    bar.advance(task, len(next(iter(ch.values.values()))))
        except KeyboardInterrupt:
            raise Interrupted(f"interrupted: {len(done)} of {len(chunks)} chunks kept in {partial}; "
                              "run the same command to resume") from None
        finally:
            if bar is not None:
                bar.stop()
            executor.close()

    metrics = _assemble(chunks, done)
    table = _table(spec, metrics)
    passed = table["passed"]
    folder = out / spec.name
    seconds = time.perf_counter() - t0
    steps = 0
    if spec.simulation.path == "batch":
        t_end = spec.simulation.t_end or spec.base.settings.t_end
        if spec.base.kind == "closed_loop":
            steps = int(round(t_end * float(spec.base.controller.rate_hz))) * spec.simulation.substeps
        else:
            steps = int(round(t_end / spec.simulation.dt))
        # only the cases computed in this run (resumed chunks cost nothing now)
        steps *= sum(len(next(iter(c.values.values()))) for c in chunks if c.index >= 0) - sum(
            len(next(iter(c.values.values()))) for c in chunks if c.index in resumed_ids)
    result = SweepResult(spec.name, folder, spec.n_samples, int(np.sum(passed == 1.0)),
                         int(np.sum(table["failed"])), resumed, seconds, steps, list(table))
    _write_outputs(spec, table, result, out)
    shutil.rmtree(partial, ignore_errors=True)
    return result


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
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(",".join(cols) + "\n")
        n = len(table[cols[0]])
        for i in range(n):
            cells = []
            for c in cols:
                v = table[c][i]
                if isinstance(v, str):
                    cells.append(v)
                elif c in ("sample",):
                    cells.append(str(int(v)))
                elif c in ("passed", "balanced", "failed"):
                    cells.append("nan" if not np.isfinite(v) else str(int(v)))
                else:
                    cells.append(repr(float(v)))
            fh.write(",".join(cells) + "\n")


def _write_outputs(spec: SweepSpec, table: dict[str, np.ndarray], result: SweepResult, out: Path) -> None:
    from .sweep_report import render_report

    tmp = Path(tempfile.mkdtemp(dir=out, prefix=f".{spec.name}.tmp-"))
    try:
        write_csv(tmp / "results.csv", table)
        (tmp / "sweep.yaml").write_text(spec.text, encoding="utf-8")
        summary = {
            "sweep": spec.name, "base": str(spec.base_path), "case": spec.case_id, "samples": spec.n_samples,
            "passed": result.n_passed, "failed_to_integrate": result.n_failed,
            "success": {"metric": spec.success[0], "below": spec.success[1]},
            "varied": list(spec.varied), "simulation": dataclasses.asdict(spec.simulation),
            "seconds": result.seconds, "rk4_steps": result.rk4_steps,
        }
        if "outcome" in table:
            from .control import OUTCOMES

            summary["outcomes"] = {name: int(np.sum(table["outcome"] == i))
                                   for i, name in enumerate(OUTCOMES)}
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
        (tmp / "index.html").write_text(render_report(spec, table, result), encoding="utf-8")
        final = out / spec.name
        old = None
        if final.exists():
            old = out / f".{spec.name}.old-{os.getpid()}"
            os.replace(final, old)
        os.replace(tmp, final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def run_sweep_file(path: Path | str, out: Path | str = "reports", scheduler: str | None = None,
                   workers: int | None = None, progress: bool = True) -> SweepResult:
    """``twbr sweep``: load, validate (errors: :class:`InputError`, nothing written), run, report."""
    spec = load_sweep(path)
    return run_sweep(spec, Path(out), scheduler=scheduler, workers=workers, progress=progress)
