"""The cache of the slow derivations (Kane, Lagrange, energies, Appendix 2: ~9 s).

:func:`_derived` returns everything derived, as a dict of sympy expressions, computed once per
process and kept as ``srepr`` text in ``$XDG_CACHE_HOME/twbr/derive-<key>.txt`` (default
``~/.cache/twbr``); ``<key>`` hashes the source of every module of :mod:`twbr_cli.derive`,
the sympy version and :data:`PARAM_KEYS`, so a stale cache cannot be read, and a corrupt one
is rebuilt. ``TWBR_NO_CACHE=1`` bypasses it.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os
import tempfile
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


def _cache_path() -> Path:
    src = _source()
    key = hashlib.sha256(src + sm.__version__.encode() + repr(PARAM_KEYS).encode()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "twbr"
    return base / f"derive-{key}.txt"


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


@functools.cache
def _derived() -> dict[str, Any]:
    """Everything derived, from the cache when it was written by this exact source."""
    _require_sympy()
    use_cache = not os.environ.get("TWBR_NO_CACHE")
    path = _cache_path()
    if use_cache and path.is_file():
        try:
            return _deserialise(path.read_text())
        except Exception:  # a corrupt cache is rebuilt, never trusted
            pass
    d = _compute_derived()
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".derive-", suffix=".tmp")
            with os.fdopen(fd, "w") as fh:
                fh.write(_serialise(d))
            os.replace(tmp, path)
        except OSError:
            pass
    return d
