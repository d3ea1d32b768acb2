"""Flops and sine-cosine pairs per RK4 step of the sweep kernel, counted by running its code.

Run with ``NUMBA_DISABLE_JIT=1`` (``benchmarks/run.py`` does): the kernel's functions are then
plain Python, and one control sample (:func:`sweep_kernels._sample`) plus one RK4 step
(:func:`sweep_kernels._rk4_lanes`) are executed on a lane buffer of :class:`Counted` numbers,
a float that counts every add/subtract, multiply and divide done with it (``x**2`` as one
multiply; negation, ``abs``, ``min``/``max``, comparisons and selects are not counted: they are
not floating-point arithmetic in the roofline sense). :func:`vec_math.sincos` calls are counted
as well, and its own arithmetic is part of the flops. Prints one JSON line, per lane (case).
"""

from __future__ import annotations

import json
import os
import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

OPS: Counter = Counter()  # operations as written
CSE: Counter = Counter()  # distinct operations (same operation on the same operands counted once)
_SEEN: dict = {}


def _key(x):
    return id(x) if isinstance(x, Counted) else ("c", float(x))


class Counted(float):
    """A float that counts the arithmetic done with it; a repeated operation on the same operands
    returns the first result (value numbering, as LLVM's common-subexpression elimination)."""

    def _op(self, kind, a, b, fn):
        OPS[kind] += 1
        key = (kind, _key(a), _key(b))
        if key in _SEEN:
            return _SEEN[key][0]
        CSE[kind] += 1
        r = Counted(fn(float(a), float(b)))
        _SEEN[key] = (r, a, b)  # keeps the operands alive, so their ids stay theirs
        return r

    def __add__(self, o): return self._op("add", self, o, float.__add__)
    def __radd__(self, o): return self._op("add", o, self, float.__add__)
    def __sub__(self, o): return self._op("add", self, o, float.__sub__)
    def __rsub__(self, o): return self._op("add", o, self, float.__sub__)
    def __mul__(self, o): return self._op("mul", self, o, float.__mul__)
    def __rmul__(self, o): return self._op("mul", o, self, float.__mul__)
    def __truediv__(self, o): return self._op("div", self, o, float.__truediv__)
    def __rtruediv__(self, o): return self._op("div", o, self, float.__truediv__)
    def __pow__(self, o): return self._op("mul", self, o, float.__pow__)
    def __neg__(self): return Counted(-float(self))
    def __abs__(self): return Counted(abs(float(self)))


def main() -> None:
    assert os.environ.get("NUMBA_DISABLE_JIT") == "1", "run with NUMBA_DISABLE_JIT=1"
    from twbr_cli.control import sliding_mode
    from twbr_cli.dynamics.params import RobotParams
    from twbr_cli.sim import batch, sweep_kernels, vec_math

    calls = Counter()
    plain = vec_math.sincos

    def counted_sincos(x):
        calls["sincos"] += 1
        return plain(x)

    sweep_kernels.sincos = counted_sincos  # the name the kernel calls (plain Python without the JIT)
    L = sweep_kernels.LANES
    p = RobotParams.eq14()
    cfg = sliding_mode.ControllerConfig(model="MM", params=p)
    x0 = np.zeros((7, L))
    x0[3] = np.linspace(-1.0, 1.0, L)
    x0[6] = np.linspace(0.5, -0.5, L)
    args = batch.closed_loop_kernel_args(np.ones(L), p, x0, cfg, 1.0, 1)
    S = np.zeros(sweep_kernels.N_ROWS * L)
    sweep_kernels._load_block(S, 0, L, *args[:10], args[17], args[18], args[16])
    S = np.array([Counted(v) for v in S], dtype=object)
    dt = args[10]
    result = {}
    h = Counted(dt)
    for name, fn in (("sample", lambda: sweep_kernels._sample(S, 0, 1, 10, h, h, 0.01, 0.0)),
                     ("rk4", lambda: sweep_kernels._rk4_lanes(S, h, True))):
        OPS.clear()
        CSE.clear()
        _SEEN.clear()
        calls.clear()
        fn()
        result[name] = {"written": {k: v / L for k, v in OPS.items()},
                        "distinct": {k: v / L for k, v in CSE.items()}, "sincos": calls["sincos"] / L}
    OPS.clear()
    CSE.clear()
    _SEEN.clear()
    plain(Counted(0.3))
    result["one_sincos"] = dict(CSE)
    result["lanes"] = L
    print(json.dumps(result))


if __name__ == "__main__":
    main()
