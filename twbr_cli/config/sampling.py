"""Sweep sampling: grid axes (lists, ranges, log ranges) and seeded random draws.

The values are read through the located-YAML layer (:mod:`twbr_cli.schema.located`), so a
problem names its file line and key path (``grid.initial_state.gamma.num``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..dynamics import models
from ..schema import limits
from ..schema.located import (
    Node,
    Problems,
    describe,
    read_int,
    read_list,
    read_mapping,
    read_number,
    read_string,
)
from ..schema.reference import Key, names
from ..sim.settings import SOLVER_METHODS

#: A grid axis given as a linear range (``{start, stop, num}``).
RANGE_KEYS_TABLE: tuple[Key, ...] = (
    Key("start", "number", doc="first value", required=True),
    Key("stop", "number", doc="last value (included)", required=True),
    Key("num", "whole number >= 1", doc="number of values (numpy.linspace)", required=True),
)

#: A grid axis given as a logarithmic range (``{log: [lo, hi], num}``).
LOG_KEYS_TABLE: tuple[Key, ...] = (
    Key("log", "[low, high]", doc="positive ends, both included", required=True),
    Key("num", "whole number >= 1", doc="number of values (numpy.logspace)", required=True),
)

#: A random distribution (exactly one key); a ``random.vary`` entry may also be ``{relative: DIST}``.
DISTRIBUTION_TABLE: tuple[Key, ...] = (
    Key("uniform", "[low, high]", doc="uniform on [low, high]; low <= high"),
    Key("normal", "[mean, sd]", doc="normal; sd >= 0"),
    Key("loguniform", "[low, high]", doc="log-uniform on [low, high]; 0 < low < high"),
)

RANGE_KEYS = names(RANGE_KEYS_TABLE)
LOG_KEYS = names(LOG_KEYS_TABLE)
DISTRIBUTIONS = names(DISTRIBUTION_TABLE)


def _parse_values(key: str, node: Node, problems: Problems) -> list[Any] | None:
    """The values of one grid axis (``key`` is the varied key, ``node`` its spec)."""
    path = node.path
    if key in ("model", "controller.model"):
        items = read_list(node, problems, what="a list of models (modified, conventional)")
        if items is None:
            return None
        out = []
        for item in items:
            try:
                out.append(models.as_model(item.value).value)
            except ValueError:
                problems.add(item, item.path, f"unknown model {item.value!r} (modified | conventional)")
        return out
    if key == "integration.method":
        items = read_list(node, problems, what=f"a list of methods among {', '.join(SOLVER_METHODS)}")
        if items is None:
            return None
        methods = [read_string(item, problems, choices=SOLVER_METHODS) for item in items]
        return None if any(m is None for m in methods) else methods
    if isinstance(node.value, list):
        items = read_list(node, problems, what="a non-empty list of numbers")
        if items is None:
            return None
        vals = [read_number(item, problems) for item in items]
        return None if any(v is None for v in vals) else vals
    if not isinstance(node.value, dict):
        problems.add(node, path, "must be a list, a range {start, stop, num} or {log: [low, high], num}, "
                     f"got {describe(node.value)}")
        return None
    m = node.value
    if "log" in m:
        read_mapping(node, problems, LOG_KEYS, required=("num",))
        lo_hi = read_list(m["log"], problems, length=2, what="[low, high]")
        num = _axis_num(m["num"], problems) if "num" in m else None
        if lo_hi is None:
            return None
        lo, hi = (read_number(v, problems, positive=True) for v in lo_hi)
        if lo is None or hi is None or num is None:
            return None
        return list(np.logspace(math.log10(lo), math.log10(hi), num))
    read_mapping(node, problems, RANGE_KEYS)
    for k in RANGE_KEYS:
        if k not in m:
            problems.add(node, f"{path}.{k}",
                         "missing (a range needs start, stop, num; or a list; or log: [lo, hi], num)")
    if not all(k in m for k in RANGE_KEYS):
        return None
    a, b = read_number(m["start"], problems), read_number(m["stop"], problems)
    num = _axis_num(m["num"], problems)
    if a is None or b is None or num is None:
        return None
    return list(np.linspace(a, b, num))


def _axis_num(node: Node, problems: Problems) -> int | None:
    """``num`` of a range, within the ``axis_values`` bound (checked before numpy allocates it)."""
    num = read_int(node, problems)
    why = limits.exceeds("axis_values", num) if num is not None else None
    if why:
        problems.add(node, node.path, why)
        return None
    return num


def _parse_dist(node: Node, problems: Problems) -> tuple[str, float, float] | None:
    """A distribution ``{uniform | normal | loguniform: [a, b]}``; None if wrong (reported)."""
    m = read_mapping(node, problems, DISTRIBUTIONS)
    if m is None:
        return None
    kinds = [k for k in DISTRIBUTIONS if k in m]
    if len(kinds) != 1:
        problems.add(node, node.path, f"must have exactly one of {', '.join(DISTRIBUTIONS)}")
        return None
    kind = kinds[0]
    args = read_list(m[kind], problems, length=2, what="two numbers [a, b]")
    if args is None:
        return None
    a, b = (read_number(v, problems) for v in args)
    if a is None or b is None:
        return None
    where = m[kind]
    if kind == "loguniform" and not (0 < a < b):
        problems.add(where, where.path, "loguniform needs 0 < low < high")
        return None
    if kind != "normal" and not a <= b:
        problems.add(where, where.path, "low must not exceed high")
        return None
    if kind == "normal" and b < 0:
        problems.add(where, where.path, "the standard deviation must not be negative")
        return None
    return kind, a, b


def _draw(rng: np.random.Generator, dist: tuple[str, float, float], n: int) -> np.ndarray:
    kind, a, b = dist
    if kind == "uniform":
        return rng.uniform(a, b, n)
    if kind == "normal":
        return rng.normal(a, b, n)
    return np.exp(rng.uniform(math.log(a), math.log(b), n))
