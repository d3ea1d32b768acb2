"""The ``report:`` section of a sweep file: the figures ``index.html`` draws, the keys each
takes, and how they are read and checked against the sweep's columns and metrics
(:mod:`twbr_cli.config.sweep` reads the rest of the file)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..schema.located import Node, Problems, read_bool, read_int, read_mapping, read_string
from ..schema.reference import Key, names, required_names

#: What a figure entry of each ``report:`` list takes (a column is a varied key, ``rel.<key>``,
#: ``error_size``; a metric is one of the sweep's metric columns or ``passed``).
REPORT_TABLES: dict[str, tuple[Key, ...]] = {
    "heatmaps": (
        Key("x", "column", doc="varied column on the horizontal axis", required=True),
        Key("y", "column", doc="varied column on the vertical axis", required=True),
        Key("value", "metric or numeric column", doc="coloured value (binned cells show the median)",
            required=True),
        Key("bins", "whole number >= 1", "grid: every value; random: 25", "bins per axis"),
    ),
    "success": (
        Key("x", "column", doc="success rate against this column", required=True),
        Key("bins", "whole number >= 1", "10", "bins along x"),
    ),
    "curves": (
        Key("x", "numeric column", doc="horizontal axis", required=True),
        Key("y", "metric or numeric column", doc="vertical axis", required=True),
        Key("group", "column", doc="one line per value of this column (a column of names, too)"),
        Key("logx", "boolean", "false", "logarithmic x axis"),
        Key("logy", "boolean", "false", "logarithmic y axis"),
    ),
    "scatter": (
        Key("x", "numeric column", doc="horizontal axis", required=True),
        Key("y", "metric or numeric column", doc="vertical axis", required=True),
        Key("logy", "boolean", "false", "logarithmic y axis"),
    ),
}

#: The figure keys that take numbers only: a column of names (``model``, ``controller.model``,
#: ``integration.method``) may be a heatmap's axis, a success figure's x or a curve's group,
#: but a map cannot colour by it nor a curve or scatter plot put it on an axis.
NUMERIC_FIGURE_KEYS: dict[str, tuple[str, ...]] = {"heatmaps": ("value",), "curves": ("x", "y"),
                                                   "scatter": ("x", "y")}

#: Why a figure of each section cannot take a column of names where it needs numbers.
_NEEDS_NUMBERS = {
    "heatmaps": "a map colours numbers (a column of names goes on x or y)",
    "curves": "a curve needs numbers on both axes (group: {column} draws a line per name)",
    "scatter": "a scatter plot needs numbers on both axes (a heatmap takes names on x or y)",
}

REPORT_TABLE: tuple[Key, ...] = tuple(
    Key(section, "list of mappings", doc=f"`{section}` figures (keys below)") for section in REPORT_TABLES)

REPORT_KEYS = names(REPORT_TABLE)

#: The figures of a sweep by section, each a mapping of its keys' values (``SweepSpec.report``).
Figures = dict[str, list[dict[str, Any]]]
#: The located nodes of each figure's keys, parallel to :data:`Figures` (for the lines of problems).
FigureNodes = dict[str, list[dict[str, Node]]]


def parse_report(node: Node | None, problems: Problems, columns: set[str]) -> tuple[Figures, FigureNodes]:
    """The ``report:`` mapping (``node``; None when the file has none): every figure's keys read,
    its axes checked against the varied ``columns`` (none checked when that set is empty: a
    varied key was wrong, and every axis would only repeat it)."""
    report: Figures = {section: [] for section in REPORT_KEYS}
    entry_nodes: FigureNodes = {section: [] for section in REPORT_KEYS}
    rep = read_mapping(node, problems, REPORT_KEYS) if node is not None else None
    for section, entries in (rep or {}).items():
        if section not in REPORT_TABLES:
            continue
        if not isinstance(entries.value, list):
            problems.add(entries, entries.path, "must be a list of figures, e.g. [{x: KEY, ...}]")
            continue
        table = REPORT_TABLES[section]
        for item in entries.value:
            e = read_mapping(item, problems, names(table), required_names(table))
            if e is None:
                continue
            entry: dict[str, Any] = {}
            for key, child in e.items():
                if key == "bins":
                    value = read_int(child, problems)
                elif key in ("logx", "logy"):
                    value = read_bool(child, problems)
                elif key in names(table):
                    value = read_string(child, problems)
                else:
                    continue
                if value is not None:
                    entry[key] = value
            for key in ("x",) + (("y",) if section == "heatmaps" else ()) + ("group",):
                if key in entry and columns and entry[key] not in columns:
                    known = ", ".join(sorted(columns))
                    problems.add(e[key], e[key].path, f"{entry[key]!r} is not a varied column ({known})")
            report[section].append(entry)
            entry_nodes[section].append(e)
    return report, entry_nodes


def check_figure_values(report: Figures, entry_nodes: FigureNodes, known: set[str], columns: set[str],
                        problems: Problems) -> None:
    """Each figure's plotted value names a metric (of ``known``: the sweep's and ``passed``) or a
    varied column."""
    for section, key in (("heatmaps", "value"), ("curves", "y"), ("scatter", "y")):
        for entry, e in zip(report[section], entry_nodes[section]):
            if key in entry and entry[key] not in known and entry[key] not in columns:
                problems.add(e[key], e[key].path, f"unknown metric {entry[key]!r}")


def check_numeric_figures(report: Figures, entry_nodes: FigureNodes, samples: dict[str, np.ndarray],
                          problems: Problems) -> None:
    """A figure key of :data:`NUMERIC_FIGURE_KEYS` that names a column of names (``samples``:
    the sweep's varied columns) is this file's error, at its line: it was a ValueError once
    every sample had run."""
    text = {k: v for k, v in samples.items() if v.dtype == object}
    for section, keys in NUMERIC_FIGURE_KEYS.items():
        for entry, e in zip(report[section], entry_nodes[section]):
            for key in keys:
                column = entry.get(key)
                if column in text:
                    values = ", ".join(sorted(set(text[column].tolist())))
                    why = _NEEDS_NUMBERS[section].format(column=column)
                    problems.add(e[key], e[key].path,
                                 f"{column!r} holds names ({values}), not numbers: {why}")
