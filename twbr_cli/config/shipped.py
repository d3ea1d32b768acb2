"""The scenarios twbr ships: where they are, what they are, and copying one out to edit.

The repository's ``scenarios/`` folder is their one source. A wheel carries them as package
data in ``twbr_cli/scenarios/`` (``setup.py`` copies the folder there at build time); a source
checkout or an editable install reads ``scenarios/`` next to the package. :func:`shipped_dir`
returns whichever exists, so ``twbr reproduce-paper`` and ``twbr scenarios`` work from any
folder and from a wheel.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..errors import InputError

_PACKAGE = Path(__file__).resolve().parents[1]

#: Where the scenarios are: package data of a wheel install first, then the source checkout.
CANDIDATES: tuple[Path, ...] = (_PACKAGE / "scenarios", _PACKAGE.parent / "scenarios")

#: Keys whose string values name a file next to the scenario (a sweep's ``base`` and
#: ``compare``, a ``csv`` table).
FILE_KEYS: tuple[str, ...] = ("base", "compare", "csv")


def shipped_dir() -> Path:
    """The folder of the shipped scenarios (:data:`CANDIDATES`, the first that holds YAML files)."""
    for folder in CANDIDATES:
        if folder.is_dir() and any(folder.glob("*.yaml")):
            return folder
    raise InputError("no shipped scenarios found (looked in "
                     + ", ".join(str(c) for c in CANDIDATES) + "); pass --scenarios DIR")


@dataclass(frozen=True)
class ShippedScenario:
    """One shipped file: its ``name``, ``title``, kind of study and path."""

    name: str
    title: str
    kind: str  #: its cases' kinds ("open loop", "closed loop", "mujoco and open loop", ...) or "sweep"
    file: Path


def _kind(data: dict[str, Any]) -> str:
    if "base" in data:  # only sweep files name a base scenario
        return "sweep"
    kinds = sorted({str(c.get("kind") or ("mujoco" if str(c.get("model", "")).strip().lower() == "mujoco"
                                          else "open_loop"))
                    for c in data.get("cases") or [] if isinstance(c, dict)})
    return " and ".join(k.replace("_", " ") for k in kinds) or "scenario"


def _read(path: Path) -> dict[str, Any]:
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    return data if isinstance(data, dict) else {}


def shipped_scenarios(folder: Path | None = None) -> list[ShippedScenario]:
    """Every shipped YAML file, sorted by name."""
    folder = shipped_dir() if folder is None else folder
    out = []
    for path in sorted(folder.glob("*.yaml")):
        data = _read(path)
        name = str(data.get("name", path.stem))
        out.append(ShippedScenario(name=name, title=" ".join(str(data.get("title", name)).split()),
                                   kind=_kind(data), file=path))
    return sorted(out, key=lambda s: s.name)


def _referenced(data: Any, folder: Path) -> list[Path]:
    """Files the YAML tree names under :data:`FILE_KEYS` that exist in ``folder`` (relative paths)."""
    found: list[Path] = []
    if isinstance(data, dict):
        for key, value in data.items():
            if key in FILE_KEYS and isinstance(value, str) and (folder / value).is_file():
                found.append(Path(value))
            else:
                found.extend(_referenced(value, folder))
    elif isinstance(data, list):
        for item in data:
            found.extend(_referenced(item, folder))
    return found


def copy_scenario(name: str, dest: Path | str, force: bool = False, folder: Path | None = None) -> list[Path]:
    """Copy the shipped scenario ``name`` (its ``name:`` or file name) into ``dest``.

    The files it refers to come along (a sweep's base scenario, a torque table's CSV), at the
    same relative paths, so the copy runs as it is. Refuses (:class:`InputError`, nothing
    written) when ``name`` is unknown or a target exists, unless ``force``; a target that is a
    symlink (even one to nowhere) or not a file (a folder) is refused even with ``force``: the
    copy would write through it, outside ``dest``, or stop halfway. Returns the paths written.
    """
    folder = shipped_dir() if folder is None else folder
    rows = shipped_scenarios(folder)
    match = [r for r in rows if name in (r.name, r.file.name, r.file.stem)]
    if not match:
        raise InputError(f"no shipped scenario {name!r}; `twbr scenarios` lists them: "
                         + ", ".join(r.name for r in rows))
    src = match[0].file
    todo: list[Path] = [Path(src.name)]
    queue = [src]
    while queue:  # a sweep's base may itself name files
        current = queue.pop()
        for rel in _referenced(_read(current) if current.suffix == ".yaml" else {}, current.parent):
            rel = (current.parent / rel).resolve().relative_to(folder.resolve())
            if rel not in todo:
                todo.append(rel)
                queue.append(folder / rel)
    dest = Path(dest)
    targets = [dest / rel for rel in todo]
    refused = [f"{t}: a symlink (to {os.readlink(t)}); not written through, whatever --force says"
               for t in targets if t.is_symlink()]
    refused += [f"{t}: exists and is not a file; not replaced, whatever --force says"
                for t in targets if not t.is_symlink() and t.exists() and not t.is_file()]
    if not force:
        refused += [f"{t}: exists; pass --force to overwrite" for t in targets
                    if t.is_file() and not t.is_symlink()]
    if refused:
        raise InputError(refused)
    for rel, target in zip(todo, targets):
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(folder / rel, target)
    return targets
