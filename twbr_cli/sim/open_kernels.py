r"""Compiled (numba) right-hand side and torque profiles of the open loop.

The njit twins of :func:`twbr_cli.sim.open_loop.scalar_rhs` and of the profiles' scalar
``at`` (:mod:`twbr_cli.dynamics.torques`), for the compiled DOP853 of
:mod:`twbr_cli.sim.dop853`. Each is written in the same arithmetic order as its original
(``scalar_rhs`` computes ``sin(2 gamma)`` directly and divides by ``det`` and ``J``, unlike
the sweep's :mod:`twbr_cli.sim.batch_kernels`, which multiplies by reciprocals), so that a step
of the compiled integrator sees the same numbers as a step of ``solve_ivp`` with the Python
right-hand side; ``tests/test_dop853.py`` holds both to their originals at random states and
times.

Packing (:func:`pack_constants`, :func:`pack_drive`):

- ``cst``: ``c, M_u, A_gamma, K_gamma, J_0, I_xx + m_ch h^2, I_zz, m_ch h, m_ch g h, r_w, l``
  (``c`` the coupling: 1 for MM, 0 for CM; SI units as in :mod:`twbr_cli.dynamics.params`);
- a drive as ``kinds`` (2,) int (one of the ``KIND_*`` codes per motor), ``pars`` (2, 4)
  float (sine: amplitude, frequency [Hz], phase [rad], offset; step: at [s], before, after;
  ramp: start [s], end [s], from, to; constant: value) and, for tables, ``tab_t`` / ``tab_v``
  (both motors' points, concatenated) with ``tab_off`` (3,): motor ``i``'s points are
  ``tab_off[i]:tab_off[i + 1]``. Torques in N m.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics import models
from ..dynamics.params import RobotParams
from ..dynamics.torques import Constant, Drive, Ramp, Sine, Step, Table, TorqueProfile
from .jit import njit

KIND_CONSTANT, KIND_SINE, KIND_STEP, KIND_RAMP, KIND_TABLE = 0, 1, 2, 3, 4
N_STATE = 7


def pack_constants(params: RobotParams, model: models.Model) -> np.ndarray:
    """``cst`` of a model and scalar parameters (see the module docstring), as ``scalar_rhs``
    computes them."""
    p = params
    m_ch, h, g = float(p.m_ch), float(p.h), float(p.g)
    return np.array([float(models._coupling(model)), float(p.M_u), float(p.A_gamma), float(p.K_gamma),
                     float(p.J_0), float(p.I_xx) + m_ch * h * h, float(p.I_zz), m_ch * h, m_ch * g * h,
                     float(p.r_w), float(p.l)])


_Row = tuple[int, list[float], tuple[float, ...], tuple[float, ...]]


def _profile_row(profile: TorqueProfile) -> _Row | None:
    # exact classes only: a subclass may redefine at() or __call__ (the scipy path runs it)
    if type(profile) is Constant:
        return KIND_CONSTANT, [float(profile.value), 0.0, 0.0, 0.0], (), ()
    if type(profile) is Sine:
        return KIND_SINE, [float(profile.amplitude), float(profile.frequency), float(profile.phase),
                           float(profile.offset)], (), ()
    if type(profile) is Step:
        return KIND_STEP, [float(profile.at_time), float(profile.before), float(profile.after), 0.0], (), ()
    if type(profile) is Ramp:
        return KIND_RAMP, [float(profile.start), float(profile.end), float(profile.start_value),
                           float(profile.end_value)], (), ()
    if type(profile) is Table:
        return KIND_TABLE, [0.0] * 4, tuple(map(float, profile.times)), tuple(map(float, profile.values))
    return None


def pack_drive(drive: Drive) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """``(kinds, pars, tab_t, tab_v, tab_off)`` of a drive, or ``None`` when a torque is not one
    of the five profile kinds of :mod:`twbr_cli.dynamics.torques` (the caller then uses scipy)."""
    rows = [_profile_row(drive.tau1), _profile_row(drive.tau2)]
    if rows[0] is None or rows[1] is None:
        return None
    kinds = np.array([r[0] for r in rows], dtype=np.int64)
    pars = np.array([r[1] for r in rows], dtype=float)
    tab_t = np.array([*rows[0][2], *rows[1][2]], dtype=float)
    tab_v = np.array([*rows[0][3], *rows[1][3]], dtype=float)
    tab_off = np.array([0, len(rows[0][2]), len(rows[0][2]) + len(rows[1][2])], dtype=np.int64)
    return kinds, pars, tab_t, tab_v, tab_off


@njit(cache=True, error_model="numpy")
def _table_at(t, ts, vs):
    """:meth:`Table.at`: clamped, bisection, ``v_lo + (v_hi - v_lo) (t - t_lo) / (t_hi - t_lo)``."""
    n = ts.shape[0]
    if t <= ts[0]:
        return vs[0]
    if t >= ts[n - 1]:
        return vs[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if ts[mid] <= t:
            lo = mid
        else:
            hi = mid
    return vs[lo] + (vs[hi] - vs[lo]) * (t - ts[lo]) / (ts[hi] - ts[lo])


@njit(cache=True, error_model="numpy")
def torque_at(i, t, kinds, pars, tab_t, tab_v, tab_off):
    """Motor ``i``'s torque at ``t`` as the profile's scalar ``at``."""
    k = kinds[i]
    if k == KIND_CONSTANT:
        return pars[i, 0]
    if k == KIND_SINE:
        return pars[i, 0] * math.sin(2.0 * math.pi * pars[i, 1] * t + pars[i, 2]) + pars[i, 3]
    if k == KIND_STEP:
        return pars[i, 1] if t < pars[i, 0] else pars[i, 2]
    if k == KIND_RAMP:
        start, end, v0, v1 = pars[i, 0], pars[i, 1], pars[i, 2], pars[i, 3]
        if t <= start:
            return v0
        if t >= end:
            return v1
        slope = (v1 - v0) / (end - start)
        return v0 + slope * (t - start)
    a, b = tab_off[i], tab_off[i + 1]
    return _table_at(t, tab_t[a:b], tab_v[a:b])


@njit(cache=True, error_model="numpy")
def rhs(t, x, out, cst, kinds, pars, tab_t, tab_v, tab_off):
    """``out = f(t, x)`` as :func:`twbr_cli.sim.open_loop.scalar_rhs` with a drive, term by term."""
    c, M_u, A, K, J_0, I_sin, I_cos, mh, mgh, r_w, l = (
        cst[0], cst[1], cst[2], cst[3], cst[4], cst[5], cst[6], cst[7], cst[8], cst[9], cst[10])
    t1 = torque_at(0, t, kinds, pars, tab_t, tab_v, tab_off)
    t2 = torque_at(1, t, kinds, pars, tab_t, tab_v, tab_off)
    tv = t1 + t2
    f_u_tau = tv / r_w
    f_th_tau = l * (t2 - t1) / r_w
    th, ga, u, thd, gd = x[2], x[3], x[4], x[5], x[6]
    s = math.sin(ga)
    co = math.cos(ga)
    sin2 = math.sin(2.0 * ga)
    ct = math.cos(th)
    st = math.sin(th)
    B = mh * co
    J = J_0 + I_sin * s * s + I_cos * co * co
    mhs = mh * s
    f_u = mhs * (gd * gd + thd * thd) + f_u_tau
    f_th = -K * sin2 * gd * thd - c * mhs * thd * u + f_th_tau
    f_g = 0.5 * K * sin2 * thd * thd + mgh * s - tv
    det = M_u * A - B * B
    out[0] = u * ct
    out[1] = u * st
    out[2] = thd
    out[3] = gd
    out[4] = (A * f_u - B * f_g) / det
    out[5] = f_th / J
    out[6] = (M_u * f_g - B * f_u) / det


@njit(cache=True, error_model="numpy")
def rhs_many(T, X, cst, kinds, pars, tab_t, tab_v, tab_off):
    """:func:`rhs` at each ``(T[k], X[:, k])``, ``(7, n)`` (for the tests)."""
    out = np.empty_like(X)
    buf = np.empty(N_STATE)
    for k in range(T.shape[0]):
        rhs(T[k], X[:, k].copy(), buf, cst, kinds, pars, tab_t, tab_v, tab_off)
        out[:, k] = buf
    return out
