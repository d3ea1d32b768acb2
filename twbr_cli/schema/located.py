"""The located-YAML layer every input file goes through (scenario and sweep files alike).

A file is composed with ``yaml.SafeLoader`` (no arbitrary tags) into :class:`Node` values that
keep their file line and key path, so every problem is reported as
``FILE:LINE: key.path: what is wrong``. Readers (``read_*``) check one value each and add a
problem to a :class:`Problems` instead of raising, so one pass reports every problem at once;
:meth:`Problems.raise_if_any` raises them together as one :class:`InputError` (exit 2).
Duplicate keys are refused; an empty file, a folder or a missing file is one clear line.

Numbers may be short arithmetic strings over ``pi`` (``"pi/2"``, ``"-3*pi/4"``, ``"1e-8"``),
evaluated by a tiny AST walker (:func:`eval_expression`; never ``eval``).
"""

from __future__ import annotations

import ast
import math
import operator
import re
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError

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


class Node:
    """A YAML value with the file line of its node (1-based) and its key path."""

    __slots__ = ("value", "line", "path")

    def __init__(self, value: Any, line: int, path: str) -> None:
        self.value = value  # dict[str, Node] | list[Node] | scalar
        self.line = line
        self.path = path


class Problems:
    """Collects one line per problem: ``FILE:LINE: key.path: message``."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: list[str] = []

    def add(self, node_or_line: Node | int | None, path: str, message: str) -> None:
        line = node_or_line.line if isinstance(node_or_line, Node) else node_or_line
        where = f"{self.source}:{line}" if line else self.source
        text = f"{where}: {path}: {message}" if path else f"{where}: {message}"
        # A shared section (the top-level controller:) is parsed once per case that uses it;
        # its problem is still one line.
        if text not in self.lines:
            self.lines.append(text)

    def extend(self, lines: list[str]) -> None:
        """Add lines already in the ``FILE:LINE: key.path: message`` form (another file's)."""
        for text in lines:
            if text not in self.lines:
                self.lines.append(text)

    def raise_if_any(self) -> None:
        if self.lines:
            raise InputError(self.lines)


def join(path: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


_COLLECTION_TAGS = {yaml.MappingNode: "tag:yaml.org,2002:map", yaml.SequenceNode: "tag:yaml.org,2002:seq"}


def _locate(node: yaml.Node, path: str, problems: Problems, constructor: yaml.SafeLoader,
            line: int | None = None) -> Node:
    """Convert a composed node, keeping lines; ``line`` is the line of the key that holds it."""
    line = line or node.start_mark.line + 1
    expected_tag = _COLLECTION_TAGS.get(type(node))
    if expected_tag is not None and node.tag != expected_tag:
        problems.add(line, path, f"unsupported YAML tag {node.tag}")
        return Node(None, line, path)
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Node] = {}
        for key_node, value_node in node.value:
            key = constructor.construct_object(key_node) if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                problems.add(key_node.start_mark.line + 1, path, f"keys must be strings, got {key!r}")
                continue
            child = join(path, key)
            if key in out:
                problems.add(key_node.start_mark.line + 1, child, "duplicate key")
                continue
            out[key] = _locate(value_node, child, problems, constructor, key_node.start_mark.line + 1)
        return Node(out, line, path)
    if isinstance(node, yaml.SequenceNode):
        items = [_locate(n, join(path, i), problems, constructor) for i, n in enumerate(node.value)]
        return Node(items, line, path)
    return Node(constructor.construct_object(node), line, path)


def compose(text: str, source: str) -> Node:
    problems = Problems(source)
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


def read_mapping(node: Node, problems: Problems, allowed: set[str] | tuple[str, ...],
             required: tuple[str, ...] = ()) -> dict[str, Node] | None:
    """The node's mapping, after reporting unknown and missing keys; None if not a mapping."""
    if not isinstance(node.value, dict):
        problems.add(node, node.path, f"must be a mapping, got {describe(node.value)}")
        return None
    for key, child in node.value.items():
        if key not in allowed:
            hint = ", ".join(sorted(allowed))
            problems.add(child, child.path, f"unknown key (allowed: {hint})")
    for key in required:
        if key not in node.value:
            problems.add(node, join(node.path, key), "missing")
    return node.value


def describe(value: Any) -> str:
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


def read_number(
    node: Node, problems: Problems, positive: bool = False, allow_inf: bool = False
) -> float | None:
    value = node.value
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        problems.add(node, node.path, f"must be a number, got {describe(value)}")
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


def read_string(node: Node, problems: Problems, pattern: re.Pattern[str] | None = None,
            choices: tuple[str, ...] | None = None) -> str | None:
    if not isinstance(node.value, str):
        problems.add(node, node.path, f"must be a string, got {describe(node.value)}")
        return None
    if pattern is not None and not pattern.match(node.value):
        problems.add(node, node.path, f"must match {pattern.pattern}, got {node.value!r}")
        return None
    if choices is not None and node.value not in choices:
        problems.add(node, node.path, f"must be one of {', '.join(choices)}, got {node.value!r}")
        return None
    return node.value


def read_int(node: Node, problems: Problems, minimum: int = 1) -> int | None:
    """A whole number (not a boolean, not a float) of at least ``minimum``."""
    value = node.value
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        what = "a positive whole number" if minimum == 1 else f"a whole number >= {minimum}"
        problems.add(node, node.path, f"must be {what}, got {describe(value)}")
        return None
    return value


def read_list(node: Node, problems: Problems, length: int | None = None,
              what: str = "a non-empty list") -> list[Node] | None:
    """The node's items if it is a non-empty list (of ``length`` items, if given)."""
    items = node.value
    if not isinstance(items, list) or not items or (length is not None and len(items) != length):
        got = f"a list of {len(items)} items" if isinstance(items, list) else describe(items)
        problems.add(node, node.path, f"must be {what}, got {got}")
        return None
    return items


def read_bool(node: Node, problems: Problems) -> bool | None:
    if not isinstance(node.value, bool):
        problems.add(node, node.path, f"must be true or false, got {describe(node.value)}")
        return None
    return node.value


def read_file(path: Path | str, what: str = "scenario file") -> str:
    """The text of an input file; a missing file, a folder or unreadable bytes is one line."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a {what}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
