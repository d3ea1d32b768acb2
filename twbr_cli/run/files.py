"""The one way twbr writes its outputs: into a temporary sibling, then moved into place.

Policy (one for every output): folders and files get the permissions the umask gives (as
``mkdir`` and ``open`` would), and the previous output survives any failure or interruption
before the final rename; a replaced folder is set aside first and removed only after the
new one is in place.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _new_temp_dir(parent: Path, name: str) -> Path:
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.tmp-", dir=parent))
    os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes it private; an output folder is not
    return tmp


@contextlib.contextmanager
def atomic_folder(final: Path | str) -> Iterator[Path]:
    """Yield a temporary folder beside ``final``; on success it replaces ``final``.

    On any exception (KeyboardInterrupt included) the temporary folder is removed and
    ``final`` is left as it was.
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_temp_dir(final.parent, final.name)
    try:
        yield tmp
        _replace_dir(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _replace_dir(new: Path, final: Path) -> None:
    """Move ``new`` to ``final``; an existing ``final`` is set aside first and removed after."""
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{final.name}.old-", dir=final.parent))
        os.rmdir(old)
        os.replace(final, old)
    try:
        os.replace(new, final)
    except BaseException:
        if old is not None:
            os.replace(old, final)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def atomic_write(path: Path | str, write: Callable[[Path], Any]) -> None:
    """Call ``write(tmp)`` on a temporary sibling of ``path``, then rename it to ``path``."""
    path = Path(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; an output file is not
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: Path | str, text: str) -> None:
    """``text`` to ``path`` (UTF-8), atomically."""
    atomic_write(path, lambda p: p.write_text(text, encoding="utf-8"))


def json_safe(value: Any) -> Any:
    """``value`` for strict JSON: a non-finite float at any depth becomes null (a tilt that never
    settles, a run that diverged), and in a mapping the reason goes beside it as
    ``"<key>_reason"`` (kept if the mapping already gives one, e.g. ``E0 = 0``)."""
    if isinstance(value, dict):
        out = {k: json_safe(v) for k, v in value.items()}
        for k, v in value.items():
            if _non_finite(v) and isinstance(k, str) and f"{k}_reason" not in value:
                out[f"{k}_reason"] = f"not a finite number ({float(v)})"
        return out
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if _non_finite(value):
        return None
    return value


def _non_finite(value: Any) -> bool:
    return isinstance(value, (float, np.floating)) and not np.isfinite(value)


def strict_json(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`json_safe` (value) with ``allow_nan=False``: always valid JSON."""
    return json.dumps(json_safe(value), allow_nan=False, **kwargs)
