"""``DIR/index.html``: one page listing every study and sweep in a reports folder.

Every writer that puts a report into ``DIR`` (``twbr run``, ``twbr sweep``,
``twbr reproduce-paper``) refreshes the index afterwards, so each page's link back to
``../index.html`` always lands and the index lists whatever the folder holds: the entries the
caller knows (``reproduce-paper``'s, failed studies included), then every other
``DIR/<name>/summary.json``, studies and sweeps told apart by their keys. The paper ledger is
the one given, else ``DIR/ledger.json`` when a ``reproduce-paper`` left one there.

``DIR/index.html`` (and ``DIR/ledger.json``) are replaced only when twbr wrote them
(:func:`check_index`: the page's ``<meta name="generator" content="twbr">``, or an older
twbr's title; the ledger's keys); any other file of that name is an :class:`InputError`
found before any work. Hidden folders (twbr's temporary ones among them) are not listed.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..records import IndexEntry
from ..report.index import render_index
from .files import check_output_file, write_text

#: How twbr's index page is recognised: its generator tag, or the title older twbr versions
#: wrote (before the tag).
_INDEX_SIGNS = ('<meta name="generator" content="twbr">', "<title>twbr · the paper, reproduced</title>")


def _ours(path: Path, is_ours: Any) -> bool:
    try:
        with open(path, "rb") as f:
            head = f.read(1 << 16)
    except OSError:
        return False
    return bool(is_ours(head.decode("utf-8", errors="replace")))


def _is_index(text: str) -> bool:
    return any(sign in text[:4096] for sign in _INDEX_SIGNS)


def _is_ledger(text: str) -> bool:
    head = text.lstrip()[:200]
    return head.startswith("{") and '"schema"' in head and '"claims"' in head


def check_index(out: Path | str, ledger: bool = False) -> None:
    """Raise :class:`InputError` unless ``out/index.html`` (and with ``ledger``,
    ``out/ledger.json``) is absent or a regular file twbr wrote."""
    out = Path(out)
    files = [("index.html", _is_index)] + ([("ledger.json", _is_ledger)] if ledger else [])
    for name, is_ours in files:
        path = out / name
        if not out.is_dir():
            return  # nothing there yet (output_folder says when ``out`` is not a folder)
        check_output_file(path, "--out")
        if path.is_file() and not path.is_symlink() and not _ours(path, is_ours):
            raise InputError(f"--out: {path}: exists and is not a file twbr wrote; twbr replaces only "
                             "its own: move it away or choose another --out")


def entry_from_summary(folder: Path) -> IndexEntry | None:
    """The index line of one report folder (``None``: not a twbr report, or unreadable)."""
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict) or not (folder / "index.html").is_file():
        return None
    href = f"{folder.name}/index.html"
    if "sweep" in summary:
        n, ok = int(summary.get("samples", 0)), int(summary.get("passed", 0))
        return IndexEntry(name=str(summary["sweep"]), title=str(summary.get("title", summary["sweep"])),
                          href=href, passed=True, kind="sweep",
                          detail=f"{ok} of {n} samples pass ({summary.get('success', {}).get('metric', '')})")
    if "scenario" in summary:
        cases = {cid: bool(c.get("passed", False)) for cid, c in summary.get("cases", {}).items()}
        checked = any(c.get("checks") for c in summary.get("cases", {}).values() if isinstance(c, dict))
        return IndexEntry(name=str(summary["scenario"]), title=str(summary.get("title", summary["scenario"])),
                          href=href, passed=bool(summary.get("passed", False)), cases=cases, checked=checked)
    return None


def index_entries(out: Path | str, known: Sequence[IndexEntry] = ()) -> list[IndexEntry]:
    """``known`` first, then every other report folder of ``out`` by name."""
    out = Path(out)
    entries = list(known)
    names = {e.name for e in entries}
    for folder in sorted(p for p in out.iterdir() if p.is_dir() and not p.name.startswith(".")) \
            if out.is_dir() else []:
        e = entry_from_summary(folder)
        if e is not None and e.name not in names:
            entries.append(e)
            names.add(e.name)
    return entries


def write_index(out: Path | str, known: Sequence[IndexEntry] = (),
                ledger: dict[str, Any] | None = None) -> Path:
    """Write ``out/index.html`` (atomically) and return its path."""
    out = Path(out)
    if ledger is None and (out / "ledger.json").is_file():
        try:
            ledger = json.loads((out / "ledger.json").read_text(encoding="utf-8"))
        except ValueError:
            ledger = None
    check_index(out)
    path = out / "index.html"
    write_text(path, render_index(index_entries(out, known), ledger))
    return path
