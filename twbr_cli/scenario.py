"""Scenario files: one YAML file is one study (parameters, initial state, integration, cases).

Format (every key is checked; unknown keys, wrong types and missing fields are errors)::

    name: paper-open-loop            # [A-Za-z0-9_.-]+, names the report folder
    title: ...                       # optional, one line
    description: ...                 # optional
    params:                          # the paper's symbols (Table 5), SI units
      base: table5                   # optional: table5 (default) or eq14 (I_1w = m_w r_w^2/2)
      m_ch: 3.99                     # any of PARAM_KEYS, overriding the base
    initial_state:                   # every state component, SI units, radians
      {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
    integration:                     # all optional; defaults of IntegrationSettings
      {t_end: 100, sample_dt: 0.01, method: DOP853, rtol: 1.0e-10, atol: 1.0e-10, max_step: .inf}
    paper:                           # optional: numbers the paper prints, compared in the report
      {initial_kinetic: 57.57, initial_potential: 9.78, initial_total: 67.35}
    cases:
      - id: MM                       # [A-Za-z0-9_.-]+, unique; names trajectory-<id>.csv
        kind: open_loop              # optional: open_loop (default) | closed_loop (below)
        model: modified              # modified | conventional (MM | CM)
        params: {h: 0.25}            # optional per-case overrides
        initial_state: {u: 2}        # optional per-case overrides
        integration: {rtol: 1.0e-8}  # optional per-case overrides
        tau: [0, 0]                  # optional constant torques (tau1, tau2) [N m]
        expect: conserved            # optional: conserved | not-conserved
        tolerance: 1.0e-8            # with expect: bound on max |E - E0| / |E0| (relative)

A closed-loop case (the sliding-mode controller of :mod:`twbr_cli.control` on the plant
``model``) takes ``controller`` and ``checks`` instead of ``tau`` / ``expect``; an optional
top-level ``controller:`` section holds defaults that each case's ``controller:`` overrides
key by key (``gains`` merge gain by gain)::

    controller:                      # optional defaults (Sect. 3.4 values shown)
      model: modified                # the controller's own model: modified | conventional
      params: {h: 0.22}              # the controller's parameters: overrides of the plant's
      gains: {k1: 2, k2: 4, k3: 0.4, k4: 0.2, k5: 0.4, k6: 0.2, c1: 0.4, c2: 0.4, c3: 0.4}
      rate_hz: 1000                  # control rate, zero-order hold
      boundary_layer: null           # null: sgn as printed; phi > 0: sat(s/phi)
      torque_limit: null             # per-wheel |tau_i| bound [N m]; null: none
      theta_dot_d: 1                 # reference yaw rate [rad/s]
      gamma_d: 0                     # reference tilt [rad]
      plant_integrator: rk4          # plant between samples: rk4 | solve_ivp (integration.*)
      substeps: 1                    # RK4 steps per control period
    cases:
      - id: MM-controller
        kind: closed_loop
        model: modified              # the plant
        controller: {model: modified}
        checks:                      # optional; each one declared is checked (exit 1 if not)
          balanced: true             # |gamma(t_end)| < 0.01 rad expected (or false)
          tracks: true               # max |thetadot - thetadot_d| after 5 s < tracking_tolerance
          tracking_tolerance: 0.1    # [rad/s]
          work_energy_tolerance: 1.0e-6   # bound on max |E - E0 - W| [J]

``integration.t_end`` and ``sample_dt`` must be whole numbers of control periods.

Numbers may be written as YAML numbers or as short arithmetic strings over ``pi``
(``"pi/2"``, ``"-pi/10"``, ``"3*pi/4"``, ``"1e-8"``), evaluated by a tiny AST walker
(numbers, ``pi``, ``+ - * /``, unary minus, parentheses; never ``eval``).

Loading composes the YAML with ``yaml.SafeLoader`` (no arbitrary tags) and keeps every
node's line, so each problem is reported as ``FILE:LINE: key.path: what is wrong``;
all problems are collected and raised together as one :class:`InputError`.

Extending: a case kind is one entry of :data:`CASE_KINDS` (its extra keys and a parser);
a top-level section is one entry of :data:`SECTIONS`. :class:`Case` carries a free
``controller`` slot for kinds that need one.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import operator
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import InputError
from .models import Model
from .params import PARAM_KEYS, RobotParams
from .simulate import SOLVER_METHODS, IntegrationSettings
from .state import STATE_LABELS

NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")

#: Paper parameter sets a scenario may start from (``params.base``).
PARAM_BASES: dict[str, Callable[[], RobotParams]] = {
    "table5": RobotParams.table5,
    "eq14": RobotParams.eq14,
}

#: Strictly positive physical parameters: every key in Table 5 (masses, inertias, lengths, g).
POSITIVE_PARAMS: frozenset[str] = frozenset(PARAM_KEYS)

MODEL_NAMES: dict[str, Model] = {
    "modified": Model.MODIFIED, "mm": Model.MODIFIED,
    "conventional": Model.CONVENTIONAL, "cm": Model.CONVENTIONAL,
}

EXPECTATIONS: tuple[str, ...] = ("conserved", "not-conserved")

PAPER_KEYS: tuple[str, ...] = ("initial_kinetic", "initial_potential", "initial_total")


# --------------------------------------------------------------------------- expressions

_BINOPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_NAMES = {"pi": math.pi}


def eval_expression(text: str) -> float:
    """Value of a short arithmetic string such as ``"pi/2"`` or ``"-3*pi/4"``.

    Only numbers, the name ``pi``, ``+ - * /``, unary signs and parentheses are allowed;
    anything else raises ``ValueError``. No ``eval``: the parsed tree is walked here.
    """
    if len(text) > 100:
        raise ValueError("expression longer than 100 characters")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise ValueError(f"not an arithmetic expression: {text!r}") from None

    def walk(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant) and type(node.value) in (int, float):
            return float(node.value)
        if isinstance(node, ast.Name) and node.id in _NAMES:
            return _NAMES[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            left, right = walk(node.left), walk(node.right)
            if isinstance(node.op, ast.Div) and right == 0:
                raise ValueError(f"division by zero in {text!r}")
            return _BINOPS[type(node.op)](left, right)
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            return _UNARY[type(node.op)](walk(node.operand))
        raise ValueError(f"only numbers, pi, + - * / and parentheses are allowed, got {text!r}")

    value = walk(tree)
    if not math.isfinite(value):
        raise ValueError(f"{text!r} is not finite")
    return value


# --------------------------------------------------------------------------- located YAML


class _Node:
    """A YAML value with the file line of its node (1-based) and its key path."""

    __slots__ = ("value", "line", "path")

    def __init__(self, value: Any, line: int, path: str) -> None:
        self.value = value  # dict[str, _Node] | list[_Node] | scalar
        self.line = line
        self.path = path


class _Problems:
    """Collects one line per problem: ``FILE:LINE: key.path: message``."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: list[str] = []

    def add(self, node_or_line: _Node | int | None, path: str, message: str) -> None:
        line = node_or_line.line if isinstance(node_or_line, _Node) else node_or_line
        where = f"{self.source}:{line}" if line else self.source
        text = f"{where}: {path}: {message}" if path else f"{where}: {message}"
        # A shared section (the top-level controller:) is parsed once per case that uses it;
        # its problem is still one line.
        if text not in self.lines:
            self.lines.append(text)

    def raise_if_any(self) -> None:
        if self.lines:
            raise InputError(self.lines)


def _join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


_COLLECTION_TAGS = {yaml.MappingNode: "tag:yaml.org,2002:map", yaml.SequenceNode: "tag:yaml.org,2002:seq"}


def _locate(node: yaml.Node, path: str, problems: _Problems, constructor: yaml.SafeLoader,
            line: int | None = None) -> _Node:
    """Convert a composed node, keeping lines; ``line`` is the line of the key that holds it."""
    line = line or node.start_mark.line + 1
    expected_tag = _COLLECTION_TAGS.get(type(node))
    if expected_tag is not None and node.tag != expected_tag:
        problems.add(line, path, f"unsupported YAML tag {node.tag}")
        return _Node(None, line, path)
    if isinstance(node, yaml.MappingNode):
        out: dict[str, _Node] = {}
        for key_node, value_node in node.value:
            key = constructor.construct_object(key_node) if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                problems.add(key_node.start_mark.line + 1, path, f"keys must be strings, got {key!r}")
                continue
            child = _join(path, key)
            if key in out:
                problems.add(key_node.start_mark.line + 1, child, "duplicate key")
                continue
            out[key] = _locate(value_node, child, problems, constructor, key_node.start_mark.line + 1)
        return _Node(out, line, path)
    if isinstance(node, yaml.SequenceNode):
        items = [_locate(n, _join(path, i), problems, constructor) for i, n in enumerate(node.value)]
        return _Node(items, line, path)
    return _Node(constructor.construct_object(node), line, path)


def _compose(text: str, source: str) -> _Node:
    problems = _Problems(source)
    loader = yaml.SafeLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            problems.add(1, "", "the file is empty")
            problems.raise_if_any()
        located = _locate(root, "", problems, loader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        reason = getattr(err, "problem", None) or str(err).splitlines()[0]
        problems.add(mark.line + 1 if mark else None, "", f"not valid YAML: {reason}")
        problems.raise_if_any()
        raise  # unreachable
    finally:
        loader.dispose()
    problems.raise_if_any()
    return located


# --------------------------------------------------------------------------- field readers


def _mapping(node: _Node, problems: _Problems, allowed: set[str] | tuple[str, ...],
             required: tuple[str, ...] = ()) -> dict[str, _Node] | None:
    """The node's mapping, after reporting unknown and missing keys; None if not a mapping."""
    if not isinstance(node.value, dict):
        problems.add(node, node.path, f"must be a mapping, got {_kind(node.value)}")
        return None
    for key, child in node.value.items():
        if key not in allowed:
            hint = ", ".join(sorted(allowed))
            problems.add(child, child.path, f"unknown key (allowed: {hint})")
    for key in required:
        if key not in node.value:
            problems.add(node, _join(node.path, key), "missing")
    return node.value


def _kind(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, str):
        return f"a string ({value!r})"
    return f"{type(value).__name__} ({value!r})"


def _number(
    node: _Node, problems: _Problems, positive: bool = False, allow_inf: bool = False
) -> float | None:
    value = node.value
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        problems.add(node, node.path, f"must be a number, got {_kind(value)}")
        return None
    if isinstance(value, str):
        try:
            value = eval_expression(value)
        except ValueError as err:
            problems.add(node, node.path, f"must be a number or an expression like pi/2: {err}")
            return None
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not (allow_inf and value > 0)):
        problems.add(node, node.path, f"must be finite, got {value}")
        return None
    if positive and not value > 0:
        problems.add(node, node.path, f"must be positive, got {value:g}")
        return None
    return value


def _string(node: _Node, problems: _Problems, pattern: re.Pattern[str] | None = None,
            choices: tuple[str, ...] | None = None) -> str | None:
    if not isinstance(node.value, str):
        problems.add(node, node.path, f"must be a string, got {_kind(node.value)}")
        return None
    if pattern is not None and not pattern.match(node.value):
        problems.add(node, node.path, f"must match {pattern.pattern}, got {node.value!r}")
        return None
    if choices is not None and node.value not in choices:
        problems.add(node, node.path, f"must be one of {', '.join(choices)}, got {node.value!r}")
        return None
    return node.value


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class Expectation:
    """A declared energy check: ``max |E - E0| / |E0|`` against ``tolerance``.

    ``conserved`` passes when the relative drift is at most ``tolerance``;
    ``not-conserved`` passes when it exceeds ``tolerance``.
    """

    kind: str
    tolerance: float

    def check(self, max_rel_drift: float) -> tuple[bool, str]:
        """``(passed, one-line explanation)``."""
        if self.kind == "conserved":
            ok = max_rel_drift <= self.tolerance
            rel = "<=" if ok else ">"
            return ok, (f"energy conserved: max relative drift {max_rel_drift:.3e} {rel} "
                        f"tolerance {self.tolerance:.1e}")
        ok = max_rel_drift > self.tolerance
        rel = ">" if ok else "<="
        return ok, (f"energy not conserved: max relative drift {max_rel_drift:.3e} {rel} "
                    f"threshold {self.tolerance:.1e}")


@dataclass(frozen=True)
class Case:
    """One run of a scenario.

    ``kind`` selects the parser here and the runner in :mod:`twbr_cli.runner`;
    ``controller`` holds a kind's controller configuration (``None`` in open loop).
    """

    id: str
    kind: str
    model: Model
    params: RobotParams
    x0: np.ndarray
    settings: IntegrationSettings
    tau: tuple[float, float] = (0.0, 0.0)
    expect: Expectation | None = None
    controller: Any = None
    closed_loop: Any = None  # ClosedLoopOptions of a closed_loop case
    line: int = 0


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario file."""

    name: str
    title: str
    description: str
    params: RobotParams
    param_base: str
    x0: np.ndarray
    settings: IntegrationSettings
    cases: tuple[Case, ...]
    paper: dict[str, float] = field(default_factory=dict)
    sections: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    text: str = ""


# --------------------------------------------------------------------------- sections


def _parse_params(node: _Node, problems: _Problems, base: RobotParams | None,
                  allow_base: bool) -> tuple[RobotParams | None, str]:
    allowed = set(PARAM_KEYS) | ({"base"} if allow_base else set())
    mapping = _mapping(node, problems, allowed)
    if mapping is None:
        return None, ""
    base_name = "table5"
    if "base" in mapping and allow_base:
        base_name = _string(mapping["base"], problems, choices=tuple(PARAM_BASES)) or "table5"
    start = base if base is not None else PARAM_BASES[base_name]()
    changes: dict[str, float] = {}
    for key in PARAM_KEYS:
        if key in mapping:
            value = _number(mapping[key], problems, positive=key in POSITIVE_PARAMS)
            if value is not None:
                changes[key] = value
    try:
        params = start.replace(**changes)
        if allow_base and base_name == "eq14" and "I_1w" not in changes:
            params = params.with_disc_wheels()  # eq. (14)'s I_1w = m_w r_w^2/2 of *these* m_w, r_w
        return params, base_name
    except ValueError as err:  # pragma: no cover - every check above is stricter
        problems.add(node, node.path, str(err))
        return None, base_name


def _parse_state(node: _Node, problems: _Problems, base: np.ndarray | None) -> np.ndarray | None:
    required = () if base is not None else STATE_LABELS
    mapping = _mapping(node, problems, STATE_LABELS, required)
    if mapping is None:
        return None
    x0 = np.array(base, dtype=float) if base is not None else np.full(len(STATE_LABELS), np.nan)
    ok = True
    for i, key in enumerate(STATE_LABELS):
        if key in mapping:
            value = _number(mapping[key], problems)
            if value is None:
                ok = False
            else:
                x0[i] = value
        elif base is None:
            ok = False
    return x0 if ok else None


_SETTING_KEYS = ("t_end", "sample_dt", "method", "rtol", "atol", "max_step")


def _parse_settings(node: _Node | None, problems: _Problems,
                    base: IntegrationSettings | None = None) -> IntegrationSettings | None:
    """Integration settings; keys not given keep ``base``'s values (the defaults if None)."""
    base = base if base is not None else IntegrationSettings()
    if node is None:
        return base
    mapping = _mapping(node, problems, _SETTING_KEYS)
    if mapping is None:
        return None
    kwargs: dict[str, Any] = {}
    ok = True
    for key in _SETTING_KEYS:
        if key not in mapping:
            continue
        if key == "method":
            value = _string(mapping[key], problems, choices=SOLVER_METHODS)
        else:
            value = _number(mapping[key], problems, positive=True, allow_inf=key == "max_step")
        ok &= value is not None
        kwargs[key] = value
    if not ok:
        return None
    try:
        return dataclasses.replace(base, **kwargs)
    except ValueError as err:
        problems.add(node, node.path, str(err))
        return None


def _parse_paper(node: _Node, problems: _Problems) -> dict[str, float]:
    mapping = _mapping(node, problems, PAPER_KEYS)
    out: dict[str, float] = {}
    for key, child in (mapping or {}).items():
        if key in PAPER_KEYS:
            value = _number(child, problems)
            if value is not None:
                out[key] = value
    return out


# --------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class CaseContext:
    """What a case parser gets: the scenario-level values it may override."""

    params: RobotParams | None
    x0: np.ndarray | None
    settings: IntegrationSettings | None
    sections: dict[str, Any]


#: Keys every case kind accepts.
COMMON_CASE_KEYS: tuple[str, ...] = (
    "id", "kind", "model", "params", "initial_state", "integration", "expect", "tolerance",
)


def _parse_common(mapping: dict[str, _Node], node: _Node, problems: _Problems,
                  ctx: CaseContext) -> dict[str, Any] | None:
    """The keys shared by all kinds; None when something is wrong (already reported)."""
    ok = True
    case_id = _string(mapping["id"], problems, pattern=NAME_RE) if "id" in mapping else None
    ok &= case_id is not None
    model = None
    if "model" in mapping:
        name = _string(mapping["model"], problems)
        if name is not None:
            model = MODEL_NAMES.get(name.lower())
            if model is None:
                problems.add(mapping["model"], mapping["model"].path,
                             f"must be modified or conventional (MM, CM), got {name!r}")
    ok &= model is not None
    params = ctx.params
    if "params" in mapping and ctx.params is not None:
        params, _ = _parse_params(mapping["params"], problems, ctx.params, allow_base=False)
    ok &= params is not None
    x0 = ctx.x0
    if "initial_state" in mapping and ctx.x0 is not None:
        x0 = _parse_state(mapping["initial_state"], problems, ctx.x0)
    ok &= x0 is not None
    settings = ctx.settings
    if "integration" in mapping and ctx.settings is not None:
        settings = _parse_settings(mapping["integration"], problems, ctx.settings)
    ok &= settings is not None
    expect = None
    if "expect" in mapping:
        kind = _string(mapping["expect"], problems, choices=EXPECTATIONS)
        if "tolerance" not in mapping:
            problems.add(node, _join(node.path, "tolerance"), "missing (expect needs a relative tolerance)")
            ok = False
        else:
            tol = _number(mapping["tolerance"], problems, positive=True)
            if kind is not None and tol is not None:
                expect = Expectation(kind, tol)
            else:
                ok = False
    elif "tolerance" in mapping:
        problems.add(mapping["tolerance"], mapping["tolerance"].path, "tolerance without expect")
        ok = False
    if not ok or ctx.settings is None:
        return None
    return {"id": case_id, "model": model, "params": params, "x0": x0, "settings": settings,
            "expect": expect}


def _parse_open_loop(
    mapping: dict[str, _Node], node: _Node, problems: _Problems, ctx: CaseContext
) -> Case | None:
    common = _parse_common(mapping, node, problems, ctx)
    tau = (0.0, 0.0)
    if "tau" in mapping:
        t_node = mapping["tau"]
        if not isinstance(t_node.value, list) or len(t_node.value) != 2:
            problems.add(t_node, t_node.path,
                         f"must be a list [tau1, tau2] in N m, got {_kind(t_node.value)}")
            return None
        values = [_number(v, problems) for v in t_node.value]
        if any(v is None for v in values):
            return None
        tau = (values[0], values[1])
    if common is None:
        return None
    return Case(kind="open_loop", tau=tau, line=node.line, **common)


# --------------------------------------------------------------------------- closed loop

#: Keys of a ``controller:`` mapping (top-level defaults and per-case overrides).
CONTROLLER_KEYS: tuple[str, ...] = (
    "model", "params", "gains", "rate_hz", "boundary_layer", "torque_limit", "theta_dot_d", "gamma_d",
    "plant_integrator", "substeps",
)
PLANT_INTEGRATORS: tuple[str, ...] = ("rk4", "solve_ivp")
CLOSED_LOOP_CHECK_KEYS: tuple[str, ...] = (
    "balanced", "tracks", "tracking_tolerance", "work_energy_tolerance")


@dataclass(frozen=True)
class ClosedLoopChecks:
    """Declared checks of a closed-loop case (``None``: not checked).

    ``balanced``: whether ``|gamma(t_end)| < 0.01 rad`` is expected; ``tracks``: whether
    ``max |thetadot - thetadot_d|`` after 5 s is expected below ``tracking_tolerance`` [rad/s];
    ``work_energy_tolerance``: bound on ``max |E - E0 - W|`` [J].
    """

    balanced: bool | None = None
    tracks: bool | None = None
    tracking_tolerance: float = 0.1
    work_energy_tolerance: float | None = None

    def check(self, metrics: dict[str, Any]) -> list[tuple[bool, str]]:
        """``[(passed, one-line explanation)]`` for each declared check."""
        out: list[tuple[bool, str]] = []
        if self.balanced is not None:
            ok = bool(metrics["balanced"]) == self.balanced
            out.append((ok, f"balanced expected {self.balanced}: "
                            f"final |gamma| = {metrics['final_abs_gamma']:.2e} rad"))
        if self.tracks is not None:
            err = metrics["max_abs_theta_dot_error"]
            tracked = bool(err < self.tracking_tolerance)
            rel = "<" if tracked else ">="
            out.append((tracked == self.tracks, f"tracks expected {self.tracks}: "
                        f"max |thetadot - thetadot_d| after 5 s "
                        f"= {err:.3g} rad/s {rel} {self.tracking_tolerance:g}"))
        if self.work_energy_tolerance is not None:
            res = metrics["work_energy_residual"]
            ok = bool(res <= self.work_energy_tolerance)
            rel = "<=" if ok else ">"
            out.append((ok, f"work-energy residual {res:.2e} J {rel} {self.work_energy_tolerance:.1e} J"))
        return out


@dataclass(frozen=True)
class ClosedLoopOptions:
    """What a closed-loop case carries beyond its controller (:attr:`Case.closed_loop`)."""

    checks: ClosedLoopChecks = field(default_factory=ClosedLoopChecks)
    plant_integrator: str = "rk4"  # the plant between samples: rk4 | solve_ivp
    substeps: int = 1              # RK4 steps per control period


def _bool(node: _Node, problems: _Problems) -> bool | None:
    if not isinstance(node.value, bool):
        problems.add(node, node.path, f"must be true or false, got {_kind(node.value)}")
        return None
    return node.value


def _parse_controller_mapping(node: _Node, problems: _Problems) -> dict[str, Any] | None:
    """A ``controller:`` mapping as raw validated values (merged later: case over top level)."""
    from .control import GAIN_KEYS

    mapping = _mapping(node, problems, CONTROLLER_KEYS)
    if mapping is None:
        return None
    out: dict[str, Any] = {}
    ok = True
    for key, child in mapping.items():
        if key == "model":
            name = _string(child, problems)
            model = MODEL_NAMES.get(name.lower()) if name is not None else None
            if name is not None and model is None:
                problems.add(child, child.path, f"must be modified or conventional (MM, CM), got {name!r}")
            ok &= model is not None
            out[key] = model
        elif key == "params":
            out[key] = child  # parsed against the case's plant parameters
        elif key == "gains":
            gains = _mapping(child, problems, GAIN_KEYS)
            if gains is None:
                ok = False
                continue
            values = {k: _number(v, problems) for k, v in gains.items() if k in GAIN_KEYS}
            for k, v in values.items():
                if v is not None and v < 0:
                    problems.add(gains[k], gains[k].path, f"must be non-negative, got {v:g}")
                    values[k] = None
            ok &= all(v is not None for v in values.values())
            out[key] = values
        elif key in ("boundary_layer", "torque_limit"):
            out[key] = None if child.value is None else _number(child, problems, positive=True)
            ok &= child.value is None or out[key] is not None
        elif key == "rate_hz":
            out[key] = _number(child, problems, positive=True)
            ok &= out[key] is not None
        elif key in ("theta_dot_d", "gamma_d"):
            out[key] = _number(child, problems)
            ok &= out[key] is not None
        elif key == "plant_integrator":
            out[key] = _string(child, problems, choices=PLANT_INTEGRATORS)
            ok &= out[key] is not None
        elif key == "substeps":
            value = child.value
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                problems.add(child, child.path, f"must be a positive whole number, got {_kind(value)}")
                ok = False
            out[key] = value
    return out if ok else None


def _parse_controller_section(node: _Node, problems: _Problems) -> dict[str, Any] | None:
    return _parse_controller_mapping(node, problems)


def _parse_closed_loop_checks(node: _Node, problems: _Problems) -> ClosedLoopChecks | None:
    mapping = _mapping(node, problems, CLOSED_LOOP_CHECK_KEYS)
    if mapping is None:
        return None
    kwargs: dict[str, Any] = {}
    ok = True
    for key, child in mapping.items():
        if key in ("balanced", "tracks"):
            kwargs[key] = _bool(child, problems)
        elif key in ("tracking_tolerance", "work_energy_tolerance"):
            kwargs[key] = _number(child, problems, positive=True)
        else:
            continue
        ok &= kwargs[key] is not None
    return ClosedLoopChecks(**kwargs) if ok else None


def _parse_closed_loop(
    mapping: dict[str, _Node], node: _Node, problems: _Problems, ctx: CaseContext
) -> Case | None:
    """A ``kind: closed_loop`` case: ``model`` is the plant's; ``controller`` merges over the
    top-level ``controller:`` section; ``checks`` declares what the run must show."""
    from .control import TRACKING_FROM, ControllerConfig, Gains, control_grid

    for key in ("expect", "tolerance"):
        if key in mapping:
            problems.add(mapping[key], mapping[key].path,
                         "open-loop energy check; a closed-loop case declares checks: {balanced, tracks, "
                         "tracking_tolerance, work_energy_tolerance}")
    shared = {k: v for k, v in mapping.items() if k not in ("expect", "tolerance")}
    common = _parse_common(shared, node, problems, ctx)
    top = ctx.sections.get("controller", {})
    case_ctl = _parse_controller_mapping(mapping["controller"], problems) if "controller" in mapping else {}
    checks = ClosedLoopChecks()
    if "checks" in mapping:
        checks = _parse_closed_loop_checks(mapping["checks"], problems)
    if top is None or case_ctl is None or checks is None or common is None:
        return None
    if checks.tracks is not None and common["settings"].t_end <= TRACKING_FROM:
        problems.add(mapping["checks"], _join(mapping["checks"].path, "tracks"),
                     f"tracking is measured after {TRACKING_FROM:g} s: "
                     f"needs integration.t_end > {TRACKING_FROM:g}")
        return None
    merged = {**top, **case_ctl}
    merged["gains"] = {**top.get("gains", {}), **case_ctl.get("gains", {})}
    if merged.get("model") is None:
        problems.add(node, _join(node.path, "controller.model"),
                     "missing (the controller's model: modified or conventional; here or in the "
                     "top-level controller:)")
        return None
    ctl_params = common["params"]
    for source in (top, case_ctl):  # top-level controller params first, then the case's
        if "params" in source:
            ctl_params, _ = _parse_params(source["params"], problems, ctl_params, allow_base=False)
            if ctl_params is None:
                return None
    kwargs = {k: merged[k] for k in ("rate_hz", "boundary_layer", "torque_limit", "theta_dot_d", "gamma_d")
              if k in merged}
    try:
        config = ControllerConfig(model=merged["model"], params=ctl_params, gains=Gains(**merged["gains"]),
                                  **kwargs)
        control_grid(common["settings"], config)
    except ValueError as err:
        problems.add(node, node.path, str(err))
        return None
    options = ClosedLoopOptions(checks=checks, plant_integrator=merged.get("plant_integrator", "rk4"),
                                substeps=int(merged.get("substeps", 1)))
    return Case(kind="closed_loop", controller=config, closed_loop=options,
                line=node.line, **common)


@dataclass(frozen=True)
class CaseKind:
    """A kind of case: the keys it adds to :data:`COMMON_CASE_KEYS` and its parser."""

    extra_keys: tuple[str, ...]
    parse: Callable[[dict[str, _Node], _Node, _Problems, CaseContext], Case | None]


#: Case kinds by their ``kind:`` value; the first is the default.
CASE_KINDS: dict[str, CaseKind] = {
    "open_loop": CaseKind(extra_keys=("tau",), parse=_parse_open_loop),
    "closed_loop": CaseKind(extra_keys=("controller", "checks"), parse=_parse_closed_loop),
}

#: Optional top-level sections beyond the built-in ones: ``{key: parser(node, problems)}``;
#: their parsed values reach every case parser in ``CaseContext.sections``.
SECTIONS: dict[str, Callable[[_Node, _Problems], Any]] = {"controller": _parse_controller_section}

_TOP_KEYS = ("name", "title", "description", "params", "initial_state", "integration", "paper", "cases")
_TOP_REQUIRED = ("name", "params", "initial_state", "cases")


def _parse_case(node: _Node, problems: _Problems, ctx: CaseContext) -> Case | None:
    if not isinstance(node.value, dict):
        problems.add(node, node.path, f"must be a mapping, got {_kind(node.value)}")
        return None
    kind_name = next(iter(CASE_KINDS))
    if "kind" in node.value:
        kind_name = _string(node.value["kind"], problems, choices=tuple(CASE_KINDS))
        if kind_name is None:
            return None
    kind = CASE_KINDS[kind_name]
    mapping = _mapping(node, problems, COMMON_CASE_KEYS + kind.extra_keys, required=("id", "model"))
    if mapping is None:
        return None
    return kind.parse(mapping, node, problems, ctx)


def parse_scenario(text: str, source: str = "<scenario>") -> Scenario:
    """Validate scenario text; raise :class:`InputError` listing every problem.

    Parameters
    ----------
    text : str
        The YAML text.
    source : str
        Name used in the messages (usually the file path).
    """
    root = _compose(text, source)
    problems = _Problems(source)
    top = _mapping(root, problems, _TOP_KEYS + tuple(SECTIONS), _TOP_REQUIRED)
    if top is None:
        problems.raise_if_any()
    assert top is not None
    name = _string(top["name"], problems, pattern=NAME_RE) if "name" in top else None
    title = _string(top["title"], problems) if "title" in top else None
    description = _string(top["description"], problems) if "description" in top else None
    params, base = (None, "")
    if "params" in top:
        params, base = _parse_params(top["params"], problems, None, allow_base=True)
    x0 = _parse_state(top["initial_state"], problems, None) if "initial_state" in top else None
    settings = _parse_settings(top.get("integration"), problems)
    paper = _parse_paper(top["paper"], problems) if "paper" in top else {}
    sections = {key: parse(top[key], problems) for key, parse in SECTIONS.items() if key in top}
    ctx = CaseContext(params=params, x0=x0, settings=settings, sections=sections)

    cases: list[Case] = []
    if "cases" in top:
        c_node = top["cases"]
        if not isinstance(c_node.value, list) or not c_node.value:
            problems.add(c_node, c_node.path, f"must be a non-empty list of cases, got {_kind(c_node.value)}")
        else:
            seen: dict[str, int] = {}
            for item in c_node.value:
                case = _parse_case(item, problems, ctx)
                if case is None:
                    continue
                if case.id in seen:
                    problems.add(item, _join(item.path, "id"),
                                 f"duplicate case id {case.id!r} (first on line {seen[case.id]})")
                    continue
                seen[case.id] = item.line
                cases.append(case)
    problems.raise_if_any()
    assert name is not None and params is not None and x0 is not None and settings is not None
    return Scenario(
        name=name, title=title or name, description=description or "", params=params, param_base=base,
        x0=x0, settings=settings, cases=tuple(cases), paper=paper, sections=sections,
        source=source, text=text,
    )


def load_scenario(path: Path | str) -> Scenario:
    """Read and validate a scenario file (see the module docstring for the format)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a scenario file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
    return parse_scenario(text, str(path))
