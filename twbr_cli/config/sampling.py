"""Sweep sampling: grid axes (lists, ranges, log ranges) and seeded random draws."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import yaml

from ..dynamics import models
from ..errors import InputError
from ..schema.located import eval_expression
from ..sim.settings import SOLVER_METHODS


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



DISTRIBUTIONS = ("uniform", "normal", "loguniform")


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
