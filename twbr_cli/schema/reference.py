"""Declared key tables of the input files, and their Markdown rendering.

Each validator declares the keys it accepts as a tuple of :class:`Key` next to its code and
derives its allowed-key tuple from it (:func:`names`), so the format reference
(``docs/formats.md``, written by ``python -m twbr_cli.config.formats``) cannot list a key
the validator refuses nor miss one it accepts. This module only describes and renders; the
tables themselves live with the code that reads them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Key:
    """One key of a mapping: its name, value type, default (``""``: none), meaning."""

    name: str
    type: str
    default: str = ""
    doc: str = ""
    required: bool = False
    choices: tuple[str, ...] = ()
    unit: str = ""


@dataclass(frozen=True)
class Section:
    """One mapping of a file: a title, its key path (``cases[i].controller``), its keys."""

    title: str
    path: str
    keys: tuple[Key, ...]
    doc: str = ""


def names(keys: Iterable[Key]) -> tuple[str, ...]:
    """The key names of a table, in table order (a validator's allowed keys)."""
    return tuple(k.name for k in keys)


def required_names(keys: Iterable[Key]) -> tuple[str, ...]:
    """The names of the required keys of a table."""
    return tuple(k.name for k in keys if k.required)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _default(text: str) -> str:
    """A value as code (``1000``, ``rk4``); prose (``the name``) as it is; none as ``-``."""
    if not text:
        return "-"
    return text if " " in text else f"`{text}`"


def _type(key: Key) -> str:
    text = key.type
    if key.choices:
        text += ": " + " | ".join(f"`{c}`" for c in key.choices)
    if key.unit:
        text += f" [{key.unit}]"
    return text


def render_section(section: Section, level: int = 3) -> str:
    """One section as a Markdown heading, its note and a key table."""
    lines = [f"{'#' * level} {section.title}", ""]
    if section.path:
        lines += [f"Key path: `{section.path}`", ""]
    if section.doc:
        lines += [section.doc, ""]
    lines += ["| Key | Type | Default | Meaning |", "| --- | --- | --- | --- |"]
    for key in section.keys:
        default = "required" if key.required else _default(key.default)
        lines.append(f"| `{key.name}` | {_cell(_type(key))} | {_cell(default)} | {_cell(key.doc)} |")
    return "\n".join(lines) + "\n"


def render_document(title: str, intro: str, parts: Iterable[tuple[str, str, Iterable[Section]]]) -> str:
    """A whole reference: ``parts`` are ``(heading, note, sections)``, one per file kind."""
    out = [f"# {title}", "", intro.strip(), ""]
    for heading, note, sections in parts:
        out += [f"## {heading}", ""]
        if note:
            out += [note.strip(), ""]
        for section in sections:
            out.append(render_section(section))
    return "\n".join(out).rstrip() + "\n"
