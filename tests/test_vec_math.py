"""The vectorisable sine/cosine held to the C library (numba's math.sin/math.cos call libm)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from twbr_cli.sim.vec_math import SINCOS_MAX, sincos


def _loop(x):
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.size):
        s[i], c[i] = sincos(x[i])
    return s, c


_ours = njit(cache=True)(_loop)
#: as the sweep kernels compile it: multiply-adds may be fused (one rounding)
_ours_fused = njit(cache=True, fastmath={"contract"})(_loop)


@njit(cache=True)
def _libm(x):
    s = np.empty_like(x)
    c = np.empty_like(x)
    for i in range(x.size):
        s[i] = math.sin(x[i])
        c[i] = math.cos(x[i])
    return s, c


def _ulps(got: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Error in units of the last place of the C library's result."""
    return np.abs(got - want) / np.spacing(np.abs(want))


@pytest.mark.parametrize("fused", [False, True])
@pytest.mark.parametrize("lo, hi", [(0.0, math.pi / 4), (math.pi / 4, 10.0), (10.0, 1e3), (1e3, SINCOS_MAX)])
def test_sincos_within_an_ulp_or_two_of_libm(lo: float, hi: float, fused: bool) -> None:
    """Over the valid range (both signs): at most 2 ulp (measured: 1 ulp, 2 for sine at a few large
    arguments whose result is small), and bit-identical for most arguments (measured 84-92 %)."""
    rng = np.random.default_rng(int(hi))
    x = rng.uniform(lo, hi, 200_000) * rng.choice([-1.0, 1.0], 200_000)
    s, c = (_ours_fused if fused else _ours)(x)
    rs, rc = _libm(x)
    assert _ulps(s, rs).max() <= 2.0
    assert _ulps(c, rc).max() <= 2.0
    assert np.mean(s == rs) > 0.8 and np.mean(c == rc) > 0.8


@pytest.mark.parametrize("fused", [False, True])
def test_sincos_near_multiples_of_half_pi(fused: bool) -> None:
    """The hard arguments of the range reduction: the doubles nearest k pi/2, where the reduced
    argument is tiny and every bit of pi/2 counts (relative accuracy of sin there, or cos)."""
    k = np.unique(np.concatenate([np.arange(1, 2000), np.geomspace(2000, 2**20 - 1, 3000).round()]))
    x = np.concatenate([k * (math.pi / 2), -k * (math.pi / 2)])
    x = x[np.abs(x) <= SINCOS_MAX]
    s, c = (_ours_fused if fused else _ours)(x)
    rs, rc = _libm(x)
    assert _ulps(s, rs).max() <= 2.0
    assert _ulps(c, rc).max() <= 2.0


def test_sincos_special_values() -> None:
    x = np.array([0.0, -0.0, 5e-324, -1e-300, math.inf, -math.inf, math.nan])
    s, c = _ours(x)
    assert np.array_equal(s[:4], x[:4]) and np.array_equal(np.signbit(s[:4]), np.signbit(x[:4]))
    assert np.all(c[:4] == 1.0)
    assert np.all(np.isnan(s[4:])) and np.all(np.isnan(c[4:]))


def test_sincos_is_not_a_sine_beyond_its_range() -> None:
    """Beyond SINCOS_MAX the reduction is no longer exact and the result is wrong (here unbounded):
    why the kernels that call it check the range and use the C library beyond it."""
    x = np.array([1e22])
    s, c = _ours(x)
    assert not (abs(s[0] - math.sin(1e22)) < 1e-3)
