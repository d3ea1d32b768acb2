"""Parameter sweeps: one base case, many variations, a CSV row per sample and an HTML map.

Sweep file format (YAML; every key is checked, one line per problem, ``FILE:LINE: key.path: message``;
the key tables are in ``docs/formats.md``, generated from :data:`SWEEP_SECTIONS`)::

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
    compare: sweep-roa.yaml              # optional: another sweep file over the same samples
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
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics.params import PARAM_KEYS
from ..dynamics.state import STATE_LABELS, Idx
from ..errors import InputError
from ..kinds import apply_values, kind_of
from ..kinds.base import NAME_DOC, read_name
from ..records import Case, Simulation, SweepSpec
from ..schema.limits import forced
from ..schema.located import (
    Node,
    Problems,
    compose,
    read_file,
    read_int,
    read_list,
    read_mapping,
    read_number,
    read_string,
)
from ..schema.reference import Key, Section, names, required_names
from ..sim import batch
from ..sim.metrics import FLAG_METRICS
from ..sim.settings import IntegrationSettings
from .bounds import check_sweep, check_sweep_steps, sweep_steps_of
from .sampling import DISTRIBUTION_TABLE, LOG_KEYS_TABLE, RANGE_KEYS_TABLE, _draw, _parse_dist, _parse_values
from .scenario import load_scenario, scenario_marker
from .sweep_report import (
    REPORT_TABLE,
    REPORT_TABLES,
    check_figure_values,
    check_numeric_figures,
    parse_report,
)

SETTING_KEYS = tuple(f.name for f in dataclasses.fields(IntegrationSettings))

PATHS = ("batch", "single")

_SIM = Simulation()

TOP_TABLE: tuple[Key, ...] = (
    Key("name", "name", doc=f"{NAME_DOC}; names the output folder `DIR/<name>/`", required=True),
    Key("title", "string", "the name", "one line, the report's heading"),
    Key("description", "string", doc="shown in the report"),
    Key("base", "file name", doc="the base scenario file, relative to the sweep file", required=True),
    Key("case", "case id", doc="the id of one case of the base scenario", required=True),
    Key("simulation", "mapping", doc="how the samples are run (below)"),
    Key("grid", "mapping", doc="varied key -> axis: a Cartesian product in key order (give grid or random)"),
    Key("random", "mapping", doc="seeded random samples (give grid or random)"),
    Key("success", "metric name or mapping", "balanced",
        doc="a boolean metric, or `{metric: NAME, below: VALUE}`; sets the `passed` column"),
    Key("report", "mapping", doc="the figures of `index.html` (below)"),
    Key("compare", "file name", doc="another sweep file (relative to this one) over the same samples, "
        "e.g. another controller's: `twbr sweep` runs it too (or reuses its results in the same output "
        "folder when they are up to date) and draws each heatmap beside its twin; it may not compare itself"),
)

SIMULATION_TABLE: tuple[Key, ...] = (
    Key("path", "string", _SIM.path, "batch: fixed-step RK4 over many cases at once; single: each case "
        "by its own runner (needed to vary integration.*)", choices=PATHS),
    Key("t_end", "number", "the case's integration.t_end", "span of every sample", unit="s"),
    Key("dt", "number", f"{_SIM.dt:g}", "open-loop batch RK4 step (closed loop: the control period)",
        unit="s"),
    Key("substeps", "whole number >= 1", str(_SIM.substeps),
        "closed-loop batch: RK4 steps per control period"),
    Key("backend", "string", _SIM.backend, "batch backend", choices=batch.BACKENDS),
    Key("chunk_size", "whole number >= 1", str(_SIM.chunk_size),
        "cases per work unit and per resumable chunk"),
)

RANDOM_TABLE: tuple[Key, ...] = (
    Key("seed", "whole number >= 0", doc="seed of numpy's default_rng; the same file gives the same samples",
        required=True),
    Key("samples", "whole number >= 1", doc="number of samples", required=True),
    Key("vary", "mapping", doc="varied key -> distribution, or `{relative: DIST}` (base value * (1 + draw)); "
        "drawn in key order"),
    Key("relative_errors", "mapping", doc="one error size per sample, every listed key off by it (below)"),
)

RELATIVE_ERRORS_TABLE: tuple[Key, ...] = (
    Key("size", "distribution", doc="the error size of each sample (column `error_size`)", required=True),
    Key("keys", "list of keys", doc="each becomes base * (1 + size * U(-1, 1)) (columns `rel.<key>`); "
        "each a number in the base case", required=True),
)

SUCCESS_TABLE: tuple[Key, ...] = (
    Key("metric", "metric name", doc="a metric column of the sweep", required=True),
    Key("below", "number", doc="passed when metric < below; without it the metric must be boolean"),
)

TOP_KEYS = names(TOP_TABLE)
SIMULATION_KEYS = names(SIMULATION_TABLE)
RANDOM_KEYS = names(RANDOM_TABLE)
RELATIVE_ERRORS_KEYS = names(RELATIVE_ERRORS_TABLE)
SUCCESS_KEYS = names(SUCCESS_TABLE)

#: The sweep file's sections, as ``docs/formats.md`` lists them.
SWEEP_SECTIONS: tuple[Section, ...] = (
    Section("Top level", "", TOP_TABLE),
    Section("simulation", "simulation", SIMULATION_TABLE),
    Section("grid axis: a range", "grid.<key>", RANGE_KEYS_TABLE,
            "An axis is a list of values (`[-1, 0, 1]`; for `model` and `controller.model` model names, "
            "for `integration.method` method names), a linear range or a log range."),
    Section("grid axis: a log range", "grid.<key>", LOG_KEYS_TABLE),
    Section("random", "random", RANDOM_TABLE),
    Section("distribution", "random.vary.<key>", DISTRIBUTION_TABLE,
            "Exactly one key; `{relative: DIST}` draws a relative change of the base value instead (a "
            "number: not a null such as an unset torque_limit). A name (`model`, `controller.model`, "
            "`integration.method`) is not drawn: a grid varies it over a list."),
    Section("random.relative_errors", "random.relative_errors", RELATIVE_ERRORS_TABLE),
    Section("success (as a mapping)", "success", SUCCESS_TABLE),
    Section("report", "report", REPORT_TABLE),
    *(Section(f"report.{name} entries", f"report.{name}[i]", keys) for name, keys in REPORT_TABLES.items()),
)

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
    if key in ("tau1", "tau2") and base.options is not None and base.kind == "open_loop":
        return "the base case's torques are profiles of time (a constant tau1, tau2 cannot be varied)"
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




def metric_names(base: Case, path: str) -> tuple[str, ...]:
    """The metric columns a sweep of this case and path writes (besides inputs and ``passed``)."""
    finals = tuple(f"final_{s}" for s in STATE_LABELS) + ("failed",)
    return kind_of(base).sweep_metric_names(path) + finals


def _any_keys(node: Node) -> tuple[str, ...]:
    """Every key of a mapping whose keys are free (varied keys, checked one by one)."""
    return tuple(node.value) if isinstance(node.value, dict) else ()


def _load_base_into(top: dict[str, Node], folder: Path, problems: Problems) -> tuple[Case | None, str, Path]:
    """The base case named by ``base:`` and ``case:``; the base scenario's problems, if any, are
    added as its own lines after one line naming the sweep key that pointed there."""
    base_file = read_string(top["base"], problems) if "base" in top else None
    case_id = read_name(top["case"], problems) if "case" in top else None
    base_path = folder / (base_file or "")
    if base_file is None or case_id is None:
        return None, "", base_path
    try:
        base, base_text = _load_base(base_path, case_id)
    except InputError as err:
        lines = str(err).splitlines()
        count = f"{len(lines)} problem{'s' if len(lines) != 1 else ''}"
        problems.add(top["base"], "base", f"the base scenario {base_file} does not load ({count}, below)")
        problems.extend(lines)
        return None, "", base_path
    except KeyError as err:
        problems.add(top["case"], "case", err.args[0])
        return None, "", base_path
    if not kind_of(base).sweepable:
        problems.add(top["case"], "case", f"case {case_id!r} is a {base.kind} case; a sweep's base case "
                     "must be one of twbr's own models (open_loop or closed_loop)")
        return None, "", base_path
    return base, base_text, base_path


def parse_sweep(text: str, source: str, folder: Path) -> SweepSpec:
    """Validate a sweep file's text and draw its samples; raise :class:`InputError` listing every
    problem, one ``FILE:LINE: key.path: message`` line each."""
    root = compose(text, source)
    problems = Problems(source)
    marker = scenario_marker(root)
    if marker is not None:  # one line, not one for each of its keys (params: unknown key, ...)
        problems.add(marker, "", "this is a scenario file (cases:, no base:, grid: or random:), not a "
                     "sweep file: run it with twbr run")
        problems.raise_if_any()
    top = read_mapping(root, problems, TOP_KEYS, required_names(TOP_TABLE))
    if top is None:
        problems.raise_if_any()
    assert top is not None
    name = read_name(top["name"], problems, names_folder=True) if "name" in top else None
    title = read_string(top["title"], problems) if "title" in top else None
    description = read_string(top["description"], problems) if "description" in top else None
    base, base_text, base_path = _load_base_into(top, folder, problems)
    case_id = top["case"].value if "case" in top else ""

    sim_nodes: dict[str, Node] = {}
    sim_kw: dict[str, Any] = {}
    if "simulation" in top:
        sim_nodes = read_mapping(top["simulation"], problems, SIMULATION_KEYS) or {}
        for key, child in sim_nodes.items():
            if key == "path":
                value: Any = read_string(child, problems, choices=PATHS)
            elif key == "backend":
                value = read_string(child, problems, choices=batch.BACKENDS)
            elif key in ("t_end", "dt"):
                value = read_number(child, problems, positive=True)
            elif key in ("substeps", "chunk_size"):
                value = read_int(child, problems)
            else:
                continue
            if value is not None:
                sim_kw[key] = value
    simulation = Simulation(**sim_kw)

    samples: dict[str, np.ndarray] = {}
    varied: list[str] = []
    key_nodes: dict[str, Node] = {}  # varied key -> the node that varies it
    columns: set[str] = set()  # the varied columns; left empty if a varied key is wrong (no cascade)
    grid_shape = None
    has_grid, has_random = "grid" in top, "random" in top
    if has_grid and has_random:
        problems.add(top["random"], "random", "give exactly one of grid or random, not both")
    elif not has_grid and not has_random:
        problems.add(root, "", "give exactly one of grid or random (neither is given)")

    def key_ok(key: str, node: Node) -> bool:
        if base is None:
            return True
        why = check_key(key, base)
        if why:
            problems.add(node, node.path, why)
        return why is None

    if has_grid:
        grid = read_mapping(top["grid"], problems, _any_keys(top["grid"]))
        if grid is not None and not grid:
            problems.add(top["grid"], "grid", "must name at least one key to vary")
        axes: list[list[Any]] = []
        for key, spec in (grid or {}).items():
            if key_ok(key, spec):
                vals = _parse_values(key, spec, problems)
                if vals is not None:
                    axes.append(vals)
                    varied.append(key)
                    key_nodes[key] = spec
        if axes and grid is not None and len(axes) == len(grid) and check_sweep(
                problems, math.prod(len(a) for a in axes), top["grid"], "grid"):
            columns.update(varied)
            grid_shape = tuple(len(a) for a in axes)
            combos = list(itertools.product(*axes))
            for j, key in enumerate(varied):
                col = [c[j] for c in combos]
                samples[key] = np.array(col, dtype=object if isinstance(col[0], str) else float)
    if has_random:
        _parse_random(top["random"], problems, base, key_ok, samples, varied, key_nodes, columns)

    success = ("balanced", None)
    success_node: Node | None = None
    if "success" in top:
        s_node = top["success"]
        if isinstance(s_node.value, str):
            success, success_node = (s_node.value, None), s_node
        else:
            sm = read_mapping(s_node, problems, SUCCESS_KEYS, required_names(SUCCESS_TABLE))
            if sm is not None:
                threshold = read_number(sm["below"], problems) if "below" in sm else None
                metric = read_string(sm["metric"], problems) if "metric" in sm else None
                if metric is not None:
                    success, success_node = (metric, threshold), sm["metric"]

    report, entry_nodes = parse_report(top.get("report"), problems, columns)

    if base is not None:
        metrics = set(metric_names(base, simulation.path))
        known = metrics | {"passed"}
        if success[0] not in metrics:
            one_of = ", ".join(sorted(metrics))
            if success_node is None:
                problems.add(None, "success",
                             f"missing: the default metric 'balanced' is not one of {one_of}")
            elif success[0] == "passed":
                problems.add(success_node, success_node.path,
                             f"'passed' is the column success sets; name a metric (one of {one_of})")
            else:
                problems.add(success_node, success_node.path,
                             f"unknown metric {success[0]!r} (one of {one_of})")
        elif success[1] is None and success[0] not in FLAG_METRICS:  # (without below: a yes/no metric)
            flags = ", ".join(c for c in FLAG_METRICS if c in metrics)
            problems.add(success_node, success_node.path if success_node is not None else "success",
                         f"{success[0]!r} is not a yes/no metric ({flags}); for a number give "
                         f"{{metric: {success[0]}, below: VALUE}}")
        check_figure_values(report, entry_nodes, known, columns, problems)
        check_numeric_figures(report, entry_nodes, samples, problems)
        _check_periods(base, simulation, samples, problems, top, sim_nodes, key_nodes)
        _check_work(base, simulation, samples, problems, top, sim_nodes)
        _check_values(base, samples, varied, problems, key_nodes, top)
    if simulation.path == "batch":
        for k in varied:
            if k.startswith("integration."):
                why = "the batch path steps at a fixed dt; set its span with simulation.t_end"
                if "path" in sim_nodes:
                    problems.add(sim_nodes["path"], "simulation.path",
                                 f"{k} varies only with path: single ({why})")
                else:
                    node = key_nodes[k]
                    problems.add(node, node.path,
                                 f"varies only with simulation.path: single (the default is batch: {why})")
                break
    compare = _parse_compare(top, folder, problems, samples) if "compare" in top else None
    problems.raise_if_any()
    assert base is not None and name is not None
    return SweepSpec(
        compare=compare,
        name=name, title=title or name, description=description or "",
        base_path=base_path, case_id=case_id, base=base, simulation=simulation, samples=samples,
        varied=tuple(varied), grid_shape=grid_shape, success=success, report=report,
        text=text, base_text=base_text, source=source,
    )


def _parse_random(node: Node, problems: Problems, base: Case | None, key_ok: Any,
                  samples: dict[str, np.ndarray], varied: list[str], key_nodes: dict[str, Node],
                  columns: set[str]) -> None:
    """The ``random:`` section: validate it all, then draw (seeded) in file order: each ``vary``
    key, then the error size and each ``relative_errors`` key."""
    rnd = read_mapping(node, problems, RANDOM_KEYS, required_names(RANDOM_TABLE))
    if rnd is None:
        return
    seed = read_int(rnd["seed"], problems, minimum=0) if "seed" in rnd else None
    n = read_int(rnd["samples"], problems) if "samples" in rnd else None
    if n is not None and not check_sweep(problems, n, rnd["samples"], rnd["samples"].path):
        n = None
    plan: list[tuple[str, tuple[str, float, float], bool]] = []  # key, distribution, relative
    ok = True

    def drawable(key: str, at: Node, relative: bool) -> bool:
        why = _draw_problem(key, base, relative) if base is not None else None
        if why:
            problems.add(at, at.path, why)
        return why is None

    given = 0
    names_of: list[str] = []  # the columns this section makes
    if "vary" in rnd:
        vary = read_mapping(rnd["vary"], problems, _any_keys(rnd["vary"])) or {}
        given += len(vary)
        for key, spec in vary.items():
            if not key_ok(key, spec):
                ok = False
                continue
            relative = isinstance(spec.value, dict) and "relative" in spec.value
            if relative:
                read_mapping(spec, problems, ("relative",))
                dist = _parse_dist(spec.value["relative"], problems)
            else:
                dist = _parse_dist(spec, problems)
            if dist is None or not drawable(key, spec, relative):
                ok = False
                continue
            plan.append((key, dist, relative))
            key_nodes.setdefault(key, spec)
            varied.append(key)
            names_of.extend((f"rel.{key}", key) if relative else (key,))
    size = None
    error_keys: list[str] = []
    if "relative_errors" in rnd:
        rel = read_mapping(rnd["relative_errors"], problems, RELATIVE_ERRORS_KEYS,
                           required_names(RELATIVE_ERRORS_TABLE)) or {}
        size = _parse_dist(rel["size"], problems) if "size" in rel else None
        ok &= size is not None
        items = read_list(rel["keys"], problems, what="a non-empty list of keys") if "keys" in rel else None
        given += len(items or [])
        for item in items or []:
            key = read_string(item, problems)
            if key is not None and key_ok(key, item) and drawable(key, item, True):
                error_keys.append(key)
                key_nodes.setdefault(key, item)
            else:
                ok = False
        names_of.append("error_size")
        for key in error_keys:
            varied.append(key)
            names_of.extend((f"rel.{key}", key))
    if ok:
        columns.update(names_of)
    if not given and ("vary" in rnd or "relative_errors" in rnd or not problems.lines):
        problems.add(node, "random", "nothing to vary (give vary or relative_errors)")
    if seed is None or n is None or base is None or not ok:
        return
    rng = np.random.default_rng(seed)
    for key, dist, relative in plan:
        draw = _draw(rng, dist, n)
        if relative:
            samples[f"rel.{key}"] = draw
            samples[key] = float(base_value(key, base)) * (1.0 + draw)
        else:
            samples[key] = draw
    if size is not None:
        sizes = _draw(rng, size, n)
        samples["error_size"] = sizes
        for key in error_keys:
            draw = sizes * rng.uniform(-1.0, 1.0, n)
            samples[f"rel.{key}"] = draw
            samples[key] = float(base_value(key, base)) * (1.0 + draw)


def _draw_problem(key: str, base: Case, relative: bool) -> str | None:
    """Why random draws cannot set ``key`` of ``base`` (None if they can): a name (a model, a
    method) is no number to draw, and a relative change needs a number in the base case to
    change (a torque limit or boundary layer of null has none). Each was a TypeError or
    ValueError of the drawing, an internal error, before."""
    value = base_value(key, base)
    if isinstance(value, str):
        return (f"{key} is a name ({value!r} in the base case), not a number: random draws cannot set "
                "it (a grid varies it over a list of names)")
    if relative and value is None:
        return (f"the base case's {key} is null: there is no value to change by a relative amount "
                f"(draw its values instead, e.g. random.vary: {{{key}: {{uniform: [LOW, HIGH]}}}})")
    return None


def _check_periods(base: Case, sim: Simulation, samples: dict[str, np.ndarray], problems: Problems,
                   top: dict[str, Node], sim_nodes: dict[str, Node], key_nodes: dict[str, Node]) -> None:
    """The span (and output interval) must be whole numbers of the step / control period."""
    explicit = sim.t_end is not None
    t_end = sim.t_end if explicit else base.settings.t_end
    what = "t_end" if explicit else "the base case's integration.t_end"
    for path, message in kind_of(base).sweep_period_problems(base, sim.path, t_end, sim.dt, samples):
        if path is None and explicit:
            node, where = sim_nodes["t_end"], "simulation.t_end"
        elif path in key_nodes:
            node = key_nodes[path]
            where = node.path
        else:
            node, where = top["base"], "base"
        problems.add(node, where, message.replace("{what}", what))


#: A varied column of more values than this is checked at its extremes only (:func:`_check_values`).
_CHECK_EVERY_VALUE = 64


def _check_values(base: Case, samples: dict[str, np.ndarray], varied: list[str], problems: Problems,
                  key_nodes: dict[str, Node], top: dict[str, Node]) -> None:
    """Each varied key's values, set on the base case alone, as the case's own constructors take
    them: a value they refuse (a mass that is not positive, a torque limit or a boundary layer of
    0) is an error of this file, at its key, not a failed sweep later. A column of up to
    :data:`_CHECK_EVERY_VALUE` values (a grid's) is checked value by value, a longer one (random
    samples) at its least and greatest value: every such check is a bound."""
    for key in varied:
        column = samples.get(key)
        if column is None or column.dtype == object:  # (models: names, checked as they are read)
            continue
        values = np.unique(column) if column.size <= _CHECK_EVERY_VALUE else (column.min(), column.max())
        for value in values:
            try:
                apply_values(base, {key: float(value)})
            except ValueError as err:
                node = key_nodes.get(key, top.get("grid", top.get("random")))
                problems.add(node, node.path if key in key_nodes else key, str(err))
                break


def _check_work(base: Case, sim: Simulation, samples: dict[str, np.ndarray], problems: Problems,
                top: dict[str, Node], sim_nodes: dict[str, Node]) -> None:
    """The RK4 steps the batch path will take, per sample and in all (single-path samples are
    each held to the base case's own bounds)."""
    if sim.path != "batch" or not samples:
        return
    n = len(next(iter(samples.values())))
    t_end = sim.t_end if sim.t_end is not None else base.settings.t_end
    steps = sweep_steps_of(base, t_end, sim.dt, sim.substeps, samples)
    order = ("substeps", "t_end", "dt") if sim.substeps > 1 else ("t_end", "dt", "substeps")
    given = [key for key in order if key in sim_nodes]
    if given:
        node, path = sim_nodes[given[0]], f"simulation.{given[0]}"
    else:
        path = "grid" if "grid" in top else "random"
        node = top[path]
    closed = getattr(base.controller, "rate_hz", None) is not None
    how = (f"t_end {t_end:g} s * rate_hz * substeps {sim.substeps}" if closed
           else f"t_end {t_end:g} s / dt {sim.dt:g} s")
    check_sweep_steps(problems, n, steps, node, path, how)


def _parse_compare(top: dict[str, Node], folder: Path, problems: Problems,
                   samples: dict[str, np.ndarray]) -> SweepSpec | None:
    """The sweep named by ``compare:``: it must load, not compare in turn, and draw the same samples."""
    node = top["compare"]
    file = read_string(node, problems)
    if file is None:
        return None
    try:
        text = read_file(folder / file, "sweep file")
        root = compose(text, str(folder / file)).value
        if isinstance(root, dict) and "compare" in root:
            problems.add(node, "compare", f"{file} has a compare: of its own (one level only)")
            return None
        other = parse_sweep(text, str(folder / file), (folder / file).parent)
    except InputError as err:
        lines = str(err).splitlines()
        problems.add(node, "compare", f"the compared sweep {file} does not load ({len(lines)} problem"
                                      f"{'s' if len(lines) != 1 else ''}, below)")
        problems.extend(lines)
        return None
    if samples and (set(other.samples) != set(samples) or any(
            not np.array_equal(other.samples[k], samples[k]) for k in samples)):
        problems.add(node, "compare", f"{file} does not draw the same samples as this sweep "
                                      f"(its columns: {', '.join(other.samples)})")
        return None
    if "name" in top and other.name == top["name"].value:
        problems.add(node, "compare", f"{file} has this sweep's name {other.name!r}: their folders "
                                      "would collide")
        return None
    return other


def load_sweep(path: Path | str, force: bool | None = None) -> SweepSpec:
    """Read, validate and sample a sweep file (a missing file or a folder is one clear line);
    ``force`` lifts the soft bounds of :mod:`twbr_cli.schema.limits` (``None``: the caller's)."""
    if force is not None:
        with forced(force):
            return load_sweep(path)
    path = Path(path)
    return parse_sweep(read_file(path, "sweep file"), str(path), path.parent)
