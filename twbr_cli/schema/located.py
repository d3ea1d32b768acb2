"""The located-YAML layer every input file goes through (scenario and sweep files alike).

A file is composed with ``yaml.SafeLoader`` (no arbitrary tags) into :class:`Node` values that
keep their file line and key path, so every problem is reported as
``FILE:LINE: key.path: what is wrong``. Readers (``read_*``) check one value each and add a
problem to a :class:`Problems` instead of raising, so one pass reports every problem at once;
:meth:`Problems.raise_if_any` raises them together as one :class:`InputError` (exit 2).
Duplicate keys are refused; an empty file, a folder or a missing file is one clear line.

Before any work the file is held to :mod:`twbr_cli.schema.limits`: only a regular file is
opened (a FIFO, a device or a folder is refused after ``os.stat``, never read), its size is
bounded, NUL bytes and other control characters are refused with their line, and while
composing the nesting depth, the number of values with every alias expanded (a "billion
laughs" bomb is refused before it is expanded) and the length of each number are bounded.

Numbers may be short arithmetic strings over ``pi`` (``"pi/2"``, ``"-3*pi/4"``, ``"1e-8"``),
evaluated by a tiny AST walker (:func:`eval_expression`; never ``eval``).
"""

from __future__ import annotations

import ast
import math
import operator
import os
import re
import stat
import unicodedata
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError
from . import limits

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
_NUMBER_TAGS = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")

#: What YAML refuses to read (PyYAML's reader: any character but tab, newline, carriage return,
#: the printable ones, NEL and the rest of Unicode but surrogates and U+FFFE/U+FFFF).
_NON_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD\U00010000-\U0010FFFF]")

_CONTROL_NAMES = {"\x00": "NUL", "\x1b": "ESC", "\x7f": "DEL"}


def _check_characters(text: str, problems: Problems) -> None:
    """One line for the first character a YAML file may not hold (a NUL byte, a control code)."""
    bad = _NON_PRINTABLE.search(text)
    if bad is None:
        return
    char = bad.group()
    line = text.count("\n", 0, bad.start()) + 1
    column = bad.start() - (text.rfind("\n", 0, bad.start()) + 1) + 1
    name = _CONTROL_NAMES.get(char) or unicodedata.name(char, "a control character")
    problems.add(line, "", f"column {column}: character U+{ord(char):04X} ({name}) is not allowed in a "
                 "YAML file (a text file holds no NUL bytes or control characters but tab and newline)")


class _BoundedLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses nesting deeper than the ``depth`` limit while composing
    (PyYAML composes recursively: 10,000 nested lists would end in a RecursionError)."""

    depth = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        self.depth += 1
        try:
            if self.depth > limits.LIMITS["depth"].hard and not self.check_event(yaml.AliasEvent):
                mark = self.peek_event().start_mark
                raise _TooDeep(mark)
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


class _TooDeep(Exception):
    def __init__(self, mark: Any) -> None:
        super().__init__()
        self.mark = mark


class _Recursive(Exception):
    def __init__(self, node: yaml.Node) -> None:
        super().__init__()
        self.node = node


def expanded_size(root: yaml.Node) -> int:
    """How many values the composed tree holds with every alias expanded (each use counted
    again), without expanding it: sizes are memoised per node, so a "billion laughs" bomb
    of a few lines is measured in a few steps. A node that contains itself raises _Recursive."""
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()

    def size(node: yaml.Node) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in open_nodes:
            raise _Recursive(node)
        open_nodes.add(key)
        if isinstance(node, yaml.MappingNode):
            total = 1 + sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            total = 1 + sum(size(v) for v in node.value)
        else:
            total = 1
        open_nodes.discard(key)
        sizes[key] = total
        return total

    return size(root)  # recursion depth is bounded by the depth limit, checked while composing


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
            key = _scalar(key_node, path, problems, constructor) if isinstance(key_node, yaml.ScalarNode) \
                else None
            if not isinstance(key, str):
                problems.add(key_node.start_mark.line + 1, path, f"keys must be strings, got {describe(key)}")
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
    return Node(_scalar(node, path, problems, constructor, line), line, path)


def _scalar(node: yaml.Node, path: str, problems: Problems, constructor: yaml.SafeLoader,
            line: int | None = None) -> Any:
    """A scalar's value; a number literal longer than the ``number_chars`` limit is refused
    before it is converted (Python refuses int() of 4,300+ digits; 400 digits overflow a float)."""
    limit = limits.LIMITS["number_chars"].hard
    if node.tag in _NUMBER_TAGS and len(node.value) > limit:
        problems.add(line or node.start_mark.line + 1, path,
                     f"a number of {len(node.value)} characters (at most {limit:g}; "
                     "no float holds more than 17 significant digits)")
        return None
    return constructor.construct_object(node)


def compose(text: str, source: str) -> Node:
    """The located tree of ``text``; every problem (characters, YAML syntax, limits) is one
    ``FILE:LINE: key.path: message`` line of an :class:`InputError`."""
    problems = Problems(source)
    _check_characters(text, problems)
    problems.raise_if_any()
    loader = _BoundedLoader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            problems.add(1, "", "the file is empty")
            problems.raise_if_any()
        count = expanded_size(root)
        why = limits.exceeds("nodes", count, verb="holds")
        if why:
            problems.add(1, "", why)
            problems.raise_if_any()
        located = _locate(root, "", problems, loader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        reason = getattr(err, "problem", None) or str(err).splitlines()[0]
        problems.add(mark.line + 1 if mark else None, "", f"not valid YAML: {reason}")
        problems.raise_if_any()
        raise  # unreachable
    except _TooDeep as err:
        problems.add(err.mark.line + 1, "", f"nested deeper than {limits.LIMITS['depth'].hard:g} levels "
                     "of mappings and lists")
        problems.raise_if_any()
        raise  # unreachable
    except _Recursive as err:
        problems.add(err.node.start_mark.line + 1, "", "an alias refers to the mapping or list that holds it "
                     "(a recursive structure)")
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
        if not node.path:  # the whole file: say what it is, never quote it (it may be any file)
            what = "a list" if isinstance(node.value, list) else "a single value"
            problems.add(node, "", f"must be a mapping, got {what} (a twbr file is a mapping of keys, "
                         "name: ...; is this the right file?)")
        else:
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
        return f"a string ({value!r})" if len(value) <= 40 and value.isprintable() else \
            f"a string of {len(value)} characters"
    text = repr(value)
    return f"{type(value).__name__} ({text if len(text) <= 40 else text[:37] + '...'})"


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
    try:
        value = float(value)
    except OverflowError:
        problems.add(node, node.path, "must be finite: the number is too large for a float")
        return None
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


def _kind_of_file(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def read_file(path: Path | str, what: str = "scenario file") -> str:
    """The text of an input file; a missing file, a folder, a FIFO or a device, a file past the
    ``file_bytes`` limit or bytes that are not UTF-8 is one line (nothing is read from a file
    that is not regular: ``os.stat`` first, then an ``O_NONBLOCK`` open checked again by
    ``fstat``, so a FIFO swapped in cannot block). An empty path is named as empty (``Path("")``
    would be ``.``, a folder the caller never named)."""
    if isinstance(path, str) and not path:
        raise InputError(f"'': an empty path, not a {what}")
    path = Path(path)
    try:
        st = os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        raise InputError(f"{path}: no such file") from None
    except (OSError, ValueError) as err:  # ValueError: a NUL in the path
        raise InputError(f"{path}: cannot read: {getattr(err, 'strerror', None) or err}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{path}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{path}: is {_kind_of_file(st.st_mode)}, not a {what}: give a regular file")
    _check_size(path, st.st_size)
    hard = int(limits.LIMITS["file_bytes"].hard or 0)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb") as fh:
            st = os.fstat(fh.fileno())
            if not stat.S_ISREG(st.st_mode):
                raise InputError(f"{path}: is {_kind_of_file(st.st_mode)}, not a {what}: give a regular file")
            data = fh.read(hard + 1)
    except OSError as err:
        raise InputError(f"{path}: cannot read: {err.strerror or err}") from None
    _check_size(path, len(data))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        raise InputError(f"{path}:{line}: not UTF-8 text (byte 0x{data[err.start]:02x}); "
                         f"a {what} is a UTF-8 text file") from None


def _check_size(path: Path, size: int) -> None:
    why = limits.exceeds("file_bytes", size, verb="is")
    if why:
        raise InputError(f"{path}: the file {why}")
