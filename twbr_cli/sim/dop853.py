r"""A compiled DOP853 for the open loop: scipy's ``solve_ivp(method="DOP853")``, ported to numba.

What ``solve_ivp`` does with :class:`scipy.integrate.DOP853`, step for step, with the model's
right-hand side (:func:`twbr_cli.sim.open_kernels.rhs`) compiled in, so that no step pays
Python's per-call overhead (~10 us a right-hand side, 12 of them a step). The port keeps:

- the coefficients: scipy's own arrays (``scipy.integrate._ivp.dop853_coefficients``: the
  Dormand-Prince 8(5,3) tableau ``A, B, C``, the error weights ``E3, E5``, the dense-output
  matrix ``D``), passed in at each call (not frozen into the compiled code);
- the initial step (``common.select_initial_step``, Hairer-Norsett-Wanner II.4, with the error
  estimator's order 7), the step-size control (safety 0.9, factors clipped to [0.2, 10], no
  growth right after a rejection, ``max_step``, the minimum step ``10 ulp(t)``) and the
  error norm ``|h| ||err5||^2 / sqrt(n (||err5||^2 + 0.01 ||err3||^2))`` on the scale
  ``atol + max(|y|, |y_new|) rtol``;
- the dense output of order 7 (3 extra stages, ``F = [dy, h f_old - dy, 2 dy - h (f + f_old),
  h D K]`` evaluated as scipy's nested product), its use for the output samples (every sample
  in ``(t_old, t]`` from the step's interpolant, the first step also ``t_0``) and the count
  of right-hand-side evaluations (``nfev``);
- every step's interpolant, kept (:class:`Dense`) for the motors' work, which
  :func:`twbr_cli.sim.open_loop.motor_work` integrates as it does on scipy's ``sol.sol``.

Sums over stages are ``np.dot`` as in scipy: numba hands them to BLAS as numpy does (the same
OpenBLAS kernels, whose order of summation and fused multiply-adds are their own: plain loops
differ from them in the last bit, and over 10^4 steps such bits flip a few accept/reject
decisions). ``tests/test_dop853.py`` holds the two paths to each other and
``benchmarks/bench_open_loop.py`` measures how close they stay over the shipped scenarios.
"""

from __future__ import annotations

import math

import numpy as np

from . import dop853_tableau as _coef
from .jit import njit
from .open_kernels import N_STATE, pack_constants, pack_drive, rhs  # noqa: F401 (re-exported)

N_STAGES = _coef.N_STAGES  # 12
N_STAGES_EXTENDED = _coef.N_STAGES_EXTENDED  # 16
INTERPOLATOR_POWER = _coef.INTERPOLATOR_POWER  # 7

#: scipy's tableau (:mod:`.dop853_tableau`), as contiguous float arrays (arguments of the kernel).
COEFFICIENTS = tuple(np.ascontiguousarray(a, dtype=float) for a in
                     (_coef.A, _coef.B, _coef.C, _coef.E3, _coef.E5, _coef.D))

SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
ERROR_EXPONENT = -1.0 / (7 + 1)  # -1 / (error estimator order + 1)

#: ``status`` of :func:`piece`: finished, or the step became smaller than 10 ulp of t.
OK, TOO_SMALL_STEP = 0, 1


@njit(cache=True, inline="always")
def _pymin(a, b):
    """Python's ``min(a, b)`` (the first unless the second is smaller: NaN-order kept)."""
    return b if b < a else a


@njit(cache=True, inline="always")
def _pymax(a, b):
    """Python's ``max(a, b)``."""
    return b if b > a else a


@njit(cache=True, error_model="numpy")
def _rms(x):
    """``common.norm``: ``||x|| / sqrt(n)``, ``||x||`` as ``np.linalg.norm`` (``sqrt(x . x)``)."""
    return math.sqrt(np.dot(x, x)) / x.shape[0] ** 0.5


@njit(cache=True, error_model="numpy")
def _initial_step(t0, y0, f0, t_bound, max_step, rtol, atol, f1, cst, kinds, pars, tab_t, tab_v, tab_off):
    """``common.select_initial_step`` (direction +1, order 7); evaluates ``f1`` once."""
    n = y0.shape[0]
    interval_length = abs(t_bound - t0)
    if interval_length == 0.0:
        return 0.0
    scale = np.empty(n)
    tmp = np.empty(n)
    for i in range(n):
        scale[i] = atol + abs(y0[i]) * rtol
    for i in range(n):
        tmp[i] = y0[i] / scale[i]
    d0 = _rms(tmp)
    for i in range(n):
        tmp[i] = f0[i] / scale[i]
    d1 = _rms(tmp)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = _pymin(h0, interval_length)
    y1 = np.empty(n)
    for i in range(n):
        y1[i] = y0[i] + h0 * 1.0 * f0[i]
    rhs(t0 + h0 * 1.0, y1, f1, cst, kinds, pars, tab_t, tab_v, tab_off)
    for i in range(n):
        tmp[i] = (f1[i] - f0[i]) / scale[i]
    d2 = _rms(tmp) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = _pymax(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / _pymax(d1, d2)) ** (1.0 / (7 + 1))
    return _pymin(_pymin(_pymin(100 * h0, h1), interval_length), max_step)


@njit(cache=True, error_model="numpy")
def _dense_eval(tq, t_old, hd, y_old, F, out):
    """``Dop853DenseOutput`` at one time: ``out = y(tq)`` (scipy's nested product)."""
    n = y_old.shape[0]
    x = (tq - t_old) / hd
    for j in range(n):
        out[j] = 0.0
    for i in range(INTERPOLATOR_POWER):
        fi = INTERPOLATOR_POWER - 1 - i
        for j in range(n):
            out[j] += F[fi, j]
        if i % 2 == 0:
            for j in range(n):
                out[j] *= x
        else:
            for j in range(n):
                out[j] *= 1 - x
    for j in range(n):
        out[j] += y_old[j]


@njit(cache=True, error_model="numpy")
def piece(t0, t_bound, y0, t_eval, rtol, atol, max_step, dense, A, B, C, E3, E5, D,
          cst, kinds, pars, tab_t, tab_v, tab_off):
    """``solve_ivp(DOP853)`` from ``(t0, y0)`` to ``t_bound`` sampled at ``t_eval`` (sorted,
    inside ``[t0, t_bound]``); with ``dense`` every step's interpolant is kept.

    Returns ``(ys (n_eval, 7), ts, Fs, y_olds, nfev, status, t, n_done)``: the samples (NaN
    after a failure); with ``dense`` the step boundaries ``ts`` (``t0`` first), each step's
    interpolant ``Fs[k]`` (7, 7) and start ``y_olds[k]`` (what :func:`dense_at` evaluates; empty
    without ``dense``); the right-hand-side evaluations as scipy counts them; :data:`OK` or
    :data:`TOO_SMALL_STEP`; the time reached and the number of samples written.
    """
    n = N_STATE
    n_eval = t_eval.shape[0]
    ys = np.full((n_eval, n), np.nan)
    K = np.empty((N_STAGES_EXTENDED, n))
    F = np.empty((INTERPOLATOR_POWER, n))
    f = np.empty(n)
    f_new = np.empty(n)
    y = y0.copy()
    y_new = np.empty(n)
    y_old = np.empty(n)
    ytmp = np.empty(n)
    err5 = np.empty(n)
    err3 = np.empty(n)
    buf = np.empty(n)
    cap = 1024 if dense else 0
    ts = np.empty(cap + 1)
    Fs = np.empty((cap, INTERPOLATOR_POWER, n))
    y_olds = np.empty((cap, n))
    ts[0] = t0
    n_steps = 0

    rhs(t0, y, f, cst, kinds, pars, tab_t, tab_v, tab_off)
    h_abs_state = _initial_step(t0, y, f, t_bound, max_step, rtol, atol, f_new, cst, kinds, pars,
                                tab_t, tab_v, tab_off)
    nfev = 2
    t = t0
    i_eval = 0
    while True:
        # ---- RungeKutta._step_impl
        min_step = 10 * abs(np.nextafter(t, np.inf) - t)
        if h_abs_state > max_step:
            h_abs = max_step
        elif h_abs_state < min_step:
            h_abs = min_step
        else:
            h_abs = h_abs_state
        step_rejected = False
        while True:
            if h_abs < min_step:
                return ys, ts[:n_steps + 1], Fs[:n_steps], y_olds[:n_steps], nfev, TOO_SMALL_STEP, t, i_eval
            h = h_abs
            t_new = t + h
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            # rk_step (np.dot: numba hands it to BLAS, as numpy does: the same sums)
            for j in range(n):
                K[0, j] = f[j]
            for s in range(1, N_STAGES):
                dy = np.dot(K[:s].T, A[s, :s])
                for j in range(n):
                    ytmp[j] = y[j] + dy[j] * h
                rhs(t + C[s] * h, ytmp, K[s], cst, kinds, pars, tab_t, tab_v, tab_off)
            acc_b = np.dot(K[:N_STAGES].T, B)
            for j in range(n):
                y_new[j] = y[j] + h * acc_b[j]
            rhs(t + h, y_new, f_new, cst, kinds, pars, tab_t, tab_v, tab_off)
            for j in range(n):
                K[N_STAGES, j] = f_new[j]
            nfev += N_STAGES
            # DOP853._estimate_error_norm
            e5 = np.dot(K[:N_STAGES + 1].T, E5)
            e3 = np.dot(K[:N_STAGES + 1].T, E3)
            for j in range(n):
                sc = atol + max(abs(y[j]), abs(y_new[j])) * rtol
                if math.isnan(y[j]) or math.isnan(y_new[j]):
                    sc = math.nan  # np.maximum propagates NaN
                err5[j] = e5[j] / sc
                err3[j] = e3[j] / sc
            n5 = _norm2(err5)
            n3 = _norm2(err3)
            if n5 == 0 and n3 == 0:
                error_norm = 0.0
            else:
                error_norm = abs(h) * n5 / math.sqrt((n5 + 0.01 * n3) * n)
            if error_norm < 1:
                if error_norm == 0:
                    factor = MAX_FACTOR
                else:
                    factor = _pymin(MAX_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT)
                if step_rejected:
                    factor = _pymin(1.0, factor)
                h_abs *= factor
                break
            h_abs *= _pymax(MIN_FACTOR, SAFETY * error_norm ** ERROR_EXPONENT)
            step_rejected = True
        t_old = t
        for j in range(n):
            y_old[j] = y[j]
            y[j] = y_new[j]
            f[j] = f_new[j]  # K[0] keeps f_old for the dense output
        t = t_new
        h_abs_state = h_abs
        # ---- samples in (t_old, t] (the first step also t0), and the step's interpolant
        j_end = i_eval
        while j_end < n_eval and t_eval[j_end] <= t:
            j_end += 1
        if dense or j_end > i_eval:
            _dense_coefficients(t_old, h, y_old, y, f, K, A, C, D, F, ytmp, cst, kinds, pars, tab_t,
                                tab_v, tab_off)
            nfev += N_STAGES_EXTENDED - N_STAGES - 1
            hd = t - t_old
            for k in range(i_eval, j_end):
                _dense_eval(t_eval[k], t_old, hd, y_old, F, buf)
                for j in range(n):
                    ys[k, j] = buf[j]
            if dense:
                if n_steps == cap:
                    cap *= 2
                    ts2 = np.empty(cap + 1)
                    Fs2 = np.empty((cap, INTERPOLATOR_POWER, n))
                    y2 = np.empty((cap, n))
                    ts2[:n_steps + 1] = ts[:n_steps + 1]
                    Fs2[:n_steps] = Fs[:n_steps]
                    y2[:n_steps] = y_olds[:n_steps]
                    ts, Fs, y_olds = ts2, Fs2, y2
                Fs[n_steps] = F
                y_olds[n_steps] = y_old
                n_steps += 1
                ts[n_steps] = t
        i_eval = j_end
        if t - t_bound >= 0:
            return ys, ts[:n_steps + 1], Fs[:n_steps], y_olds[:n_steps], nfev, OK, t, i_eval


@njit(cache=True, error_model="numpy")
def _norm2(x):
    """``np.linalg.norm(x) ** 2``: the square of the rounded ``sqrt(x . x)``, as scipy."""
    r = math.sqrt(np.dot(x, x))
    return r * r


@njit(cache=True, error_model="numpy")
def _dense_coefficients(t_old, h, y_old, y, f, K, A, C, D, F, ytmp, cst, kinds, pars, tab_t, tab_v,
                        tab_off):
    """``DOP853._dense_output_impl``: the 3 extra stages into ``K[13:16]``, then ``F``."""
    n = y_old.shape[0]
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        dy = np.dot(K[:s].T, A[s, :s])
        for j in range(n):
            ytmp[j] = y_old[j] + dy[j] * h
        rhs(t_old + C[s] * h, ytmp, K[s], cst, kinds, pars, tab_t, tab_v, tab_off)
    DK = np.dot(D, K)
    for j in range(n):
        f_old = K[0, j]
        dy = y[j] - y_old[j]
        F[0, j] = dy
        F[1, j] = h * f_old - dy
        F[2, j] = 2 * dy - h * (f[j] + f_old)
        for r in range(INTERPOLATOR_POWER - 3):
            F[3 + r, j] = h * DK[r, j]


@njit(cache=True, error_model="numpy")
def dense_at(tq, ts, Fs, y_olds):
    """``OdeSolution(ts, interpolants)(tq)``, ``(7, n)``: each time on the step ``searchsorted``
    (side left) puts it in, clipped to the first and last."""
    n_seg = Fs.shape[0]
    out = np.empty((N_STATE, tq.shape[0]))
    buf = np.empty(N_STATE)
    for k in range(tq.shape[0]):
        seg = np.searchsorted(ts, tq[k]) - 1
        seg = min(max(seg, 0), n_seg - 1)
        _dense_eval(tq[k], ts[seg], ts[seg + 1] - ts[seg], y_olds[seg], Fs[seg], buf)
        out[:, k] = buf
    return out


class Dense:
    """A run's interpolants as :func:`twbr_cli.sim.open_loop.motor_work` reads ``sol.sol``: the
    step boundaries ``ts`` and ``dense(t)`` (7, n)."""

    def __init__(self, ts: np.ndarray, Fs: np.ndarray, y_olds: np.ndarray) -> None:
        self.ts, self._Fs, self._y_olds = ts, Fs, y_olds

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return dense_at(np.ascontiguousarray(t, dtype=float), self.ts, self._Fs, self._y_olds)


def integrate_piece(cst: np.ndarray, drive: tuple[np.ndarray, ...], x0: np.ndarray, t0: float, t1: float,
                    t_eval: np.ndarray, rtol: float, atol: float, max_step: float,
                    dense: bool) -> tuple[np.ndarray, Dense | None, int, int, float, int]:
    """:func:`piece` with the packed model (``open_kernels.pack_constants``, ``pack_drive``);
    returns ``(ys (7, n_eval), interpolants or None, nfev, status, t reached, samples written)``."""
    A, B, C, E3, E5, D = COEFFICIENTS
    ys, ts, Fs, y_olds, nfev, status, t, done = piece(
        float(t0), float(t1), np.ascontiguousarray(x0, dtype=float),
        np.ascontiguousarray(t_eval, dtype=float), float(rtol), float(atol), float(max_step), bool(dense),
        A, B, C, E3, E5, D, cst, *drive)
    return ys.T, Dense(ts, Fs, y_olds) if dense else None, int(nfev), int(status), float(t), int(done)
