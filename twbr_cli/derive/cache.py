"""The cache of the slow derivations (Kane, Lagrange, energies, Appendix 2: ~9 s; the
Newton-Euler contact forces: ~8 s).

:func:`_derived` returns everything derived, as a dict of sympy expressions, computed once per
process and kept as ``srepr`` text in ``$XDG_CACHE_HOME/twbr/derive-<key>.txt`` (default
``~/.cache/twbr``); ``<key>`` hashes the source of every module of :mod:`twbr_cli.derive`,
the sympy version and :data:`PARAM_KEYS`, so a stale cache cannot be read, and a corrupt one
is rebuilt. ``TWBR_NO_CACHE=1`` bypasses it. :func:`_stored` does the same for any other
named derivation (``contact-<key>.txt``: :func:`twbr_cli.derive.contact_forces`).

Processes that need a derivation at the same time (the test suite's workers, parallel runs)
compute it once: the first takes a lock on ``<name>-<key>.lock`` and writes the cache, the
others wait for the lock and read it.
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ..dynamics.params import PARAM_KEYS
from ._sympy import _require_sympy, sm, sympy_module
from .coefficients import _affine_from, _zero_dynamics_from, modified_term_of
from .kane import derive_kane
from .lagrange import derive_lagrange, lagrangian
from .robot import admissible_motions, build_robot


def _source() -> bytes:
    """The source of every module of the package, in file-name order: what the cache key hashes."""
    return b"".join(path.read_bytes() for path in sorted(Path(__file__).parent.glob("*.py")))


def _cache_path(name: str = "derive") -> Path:
    src = _source()
    key = hashlib.sha256(src + sm.__version__.encode() + repr(PARAM_KEYS).encode()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "twbr"
    return base / f"{name}-{key}.txt"


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` + ``.lock`` (POSIX ``flock``; elsewhere, or when the
    folder cannot be written, no lock: each process then computes for itself)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fh = open(path.with_suffix(".lock"), "a")  # noqa: SIM115 - closed below
    except OSError:
        yield
        return
    try:
        fcntl.flock(fh, fcntl.LOCK_EX)
        yield
    finally:
        fh.close()  # closing releases the lock


def _compute_derived() -> dict[str, Any]:
    robot = build_robot()
    M, f = derive_kane(robot)
    Ml, fl = derive_lagrange(robot)
    _, T, U = lagrangian(robot)
    S = admissible_motions(robot)
    u, v, wth, wg, w1, w2 = robot.speeds
    qd_sub = dict(zip(robot.qd, S * sm.Matrix([u, wth, wg])))
    T_red = sm.simplify(robot.to_plain(T.subs(qd_sub)))
    out: dict[str, Any] = {"kane_M": M, "kane_f": f, "lagrange_M": Ml, "lagrange_f": fl,
                           "T": T_red, "U": sm.simplify(robot.to_plain(U))}
    mod = modified_term_of(f)
    for key, ff in (("modified", f), ("conventional", f - sm.Matrix([0, -mod, 0]))):
        out[f"affine_{key}"] = _affine_from(M, ff)
        out[f"zero_{key}"] = _zero_dynamics_from(out[f"affine_{key}"])
    return out


def _serialise(d: dict[str, Any]) -> str:
    return repr({k: (sm.srepr(v) if not isinstance(v, dict) else {kk: sm.srepr(vv) for kk, vv in v.items()})
                 for k, v in d.items()})


def _deserialise(text: str) -> dict[str, Any]:
    raw = ast.literal_eval(text)
    ns = {k: v for k, v in vars(sympy_module()).items()}
    ns.update({"Symbol": sm.Symbol, "Integer": sm.Integer, "Rational": sm.Rational})

    def load(s: str) -> Any:
        return eval(s, ns)  # noqa: S307 - our own srepr, written by this module

    return {k: (load(v) if isinstance(v, str) else {kk: load(vv) for kk, vv in v.items()})
            for k, v in raw.items()}


def _read(path: Path) -> dict[str, Any] | None:
    if path.is_file():
        try:
            return _deserialise(path.read_text())
        except Exception:  # a corrupt cache is rebuilt, never trusted
            pass
    return None


def _stored(name: str, compute: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """``compute()`` (a dict of sympy expressions, or of such dicts), from the cache file
    ``<name>-<key>.txt`` when this exact source wrote it, else computed and written there."""
    _require_sympy()
    if os.environ.get("TWBR_NO_CACHE"):
        return compute()
    path = _cache_path(name)
    d = _read(path)
    if d is not None:
        return d
    with _locked(path):
        d = _read(path)  # another process may have written it while this one waited
        if d is not None:
            return d
        d = compute()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{name}-", suffix=".tmp")
            with os.fdopen(fd, "w") as fh:
                fh.write(_serialise(d))
            os.replace(tmp, path)
        except OSError:
            pass
    return d


@functools.cache
def _derived() -> dict[str, Any]:
    """Everything derived, from the cache when it was written by this exact source."""
    return _stored("derive", _compute_derived)
