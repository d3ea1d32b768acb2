r"""A sine and cosine that LLVM can vectorise, for the compiled sweep kernels.

numba lowers ``math.sin``/``math.cos`` to calls into the C library; without Intel's SVML (the
llvmlite wheels on PyPI carry none) a loop that calls them is not vectorised, and in the sweep's
RK4 step they are most of the time. :func:`sincos` is straight-line arithmetic (no call, no
branch, no table), so a loop over cases that calls it is vectorised across the cases.

Method (the one of FreeBSD's ``msun``, whose constants these are):

1. **Range reduction (Cody-Waite, three steps).** ``n = rint(x 2/pi)`` by the round-to-nearest
   trick ``(x 2/pi + 1.5 2^52) - 1.5 2^52``; then ``x - n pi/2`` as a double-double
   ``(r, rr)``, ``pi/2`` split into ``pio2_1 + pio2_2 + pio2_3 + pio2_3t`` of which the first three
   carry 33 bits, so ``n pio2_i`` is exact for ``|n| < 2^20``. FreeBSD's ``__ieee754_rem_pio2``
   takes the second and third step only when the first cancelled; here they are always taken
   (no branch; where the first step did not cancel they only add precision the result does not
   need).
2. **Polynomials.** ``sin`` and ``cos`` of ``r + rr`` on ``|r| <= pi/4`` by FreeBSD's minimax
   kernels ``__kernel_sin`` (degree 13, the tail ``rr`` as a first-order correction) and the
   branch-free ``__kernel_cos`` (degree 14); both from the one reduction.
3. **Quadrant.** ``n mod 4`` picks ``(+-sin, +-cos)`` by arithmetic select (computed in floating
   point, so a NaN argument selects nothing undefined).

Validity: ``|x| <= SINCOS_MAX = 2^20 pi/2`` (about 1.65e6), where ``tests/test_vec_math.py``
holds both to the C library within 2 ulp, compiled plain and with FMA contraction (measured:
1 ulp, 2 for the sine at a few large arguments with a small result; bit-identical for 84-92 %
of arguments; absolute error below 1.2e-16). Beyond it ``n pio2_1`` is no longer exact and the
result is wrong, not merely less accurate (``sincos(1e22)`` is of order 1e71; no error is
raised): callers check ``abs(x) <= SINCOS_MAX`` and use ``math.sin``/``math.cos`` where it fails
(the sweep kernels do, outside their vector loops). ``inf`` and NaN give NaN, as the C library
does; ``+-0`` keeps its sign.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit

#: Largest ``|x|`` for which :func:`sincos` is held to the C library (``2^20 pi/2``).
SINCOS_MAX = 1048576.0 * (math.pi / 2.0)

# The constants and the two kernels are fdlibm's (FreeBSD msun, e_rem_pio2.c, k_sin.c, k_cos.c):
#   Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
#   Developed at SunPro, a Sun Microsystems, Inc. business.
#   Permission to use, copy, modify, and distribute this software is freely granted,
#   provided that this notice is preserved.
_INV_PIO2 = 6.36619772367581382433e-01  # 2/pi
_ROUND = 6755399441055744.0  # 1.5 2^52: (y + _ROUND) - _ROUND rounds y to the nearest integer
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11  # pi/2 - _PIO2_1
_PIO2_2 = 6.07710050630396597660e-11  # second 33 bits of pi/2
_PIO2_2T = 2.02226624879595063154e-21  # pi/2 - (_PIO2_1 + _PIO2_2)
_PIO2_3 = 2.02226624871116645580e-21  # third 33 bits of pi/2
_PIO2_3T = 8.47842766036889956997e-32  # pi/2 - (_PIO2_1 + _PIO2_2 + _PIO2_3)

# __kernel_sin: sin(r) ~ r + S1 r^3 + ... + S6 r^13 on |r| <= pi/4
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
# __kernel_cos: cos(r) ~ 1 - r^2/2 + C1 r^4 + ... + C6 r^14 on |r| <= pi/4
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11


@njit(cache=True, inline="always")
def sincos(x):
    """``(sin x, cos x)``, within 1 ulp of the C library for ``|x| <= SINCOS_MAX``; no branch."""
    fn = (x * _INV_PIO2 + _ROUND) - _ROUND
    # x - fn pi/2 as r + rr (FreeBSD e_rem_pio2.c, medium arguments, all three steps)
    r = x - fn * _PIO2_1  # exact (Sterbenz), n pio2_1 being exact
    t = r  # the first step's tail n pio2_1t = n (pio2_2 + pio2_2t) is taken by the next two
    w = fn * _PIO2_2
    r = t - w
    w = fn * _PIO2_2T - ((t - r) - w)
    t = r
    w = fn * _PIO2_3
    r = t - w
    w = fn * _PIO2_3T - ((t - r) - w)
    y0 = r - w
    y1 = (r - y0) - w
    z = y0 * y0
    # __kernel_sin(y0, y1, 1)
    v = z * y0
    p = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    s = y0 - ((z * (0.5 * y1 - v * p) - y1) - v * _S1)
    # __kernel_cos(y0, y1)
    w2 = z * z
    q = z * (_C1 + z * (_C2 + z * _C3)) + w2 * w2 * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w1 = 1.0 - hz
    c = w1 + (((1.0 - w1) - hz) + (z * q - y0 * y1))
    # quadrant n mod 4, in floating point
    m = fn - 4.0 * np.floor(fn * 0.25)
    odd = (m == 1.0) | (m == 3.0)
    sa = c if odd else s
    ca = s if odd else c
    sn = -sa if (m == 2.0) | (m == 3.0) else sa
    cn = -ca if (m == 1.0) | (m == 2.0) else ca
    return sn, cn
