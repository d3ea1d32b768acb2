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
- the motors' work of :func:`twbr_cli.sim.open_loop.motor_work`: 6-point Gauss-Legendre on
  every sub-interval of the grid of steps and samples, on the step's interpolant, summed in
  order.

Sums over stages are plain loops in stage order; numpy hands its ``dot`` to BLAS, whose
order of summation (and use of fused multiply-adds) is its own, so a step may differ from
scipy's in the last bits and the step sizes drift apart at that level:
``tests/test_dop853.py`` holds the two to each other and ``benchmarks/bench_open_loop.py``
measures how close they stay over the shipped scenarios.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.integrate._ivp import dop853_coefficients as _coef

from .open_kernels import N_STATE, motor_power, pack_constants, pack_drive, rhs  # noqa: F401 (re-exported)

N_STAGES = _coef.N_STAGES  # 12
N_STAGES_EXTENDED = _coef.N_STAGES_EXTENDED  # 16
INTERPOLATOR_POWER = _coef.INTERPOLATOR_POWER  # 7

#: scipy's tableau, as contiguous float arrays (arguments of the kernel).
COEFFICIENTS = tuple(np.ascontiguousarray(a, dtype=float) for a in
                     (_coef.A, _coef.B, _coef.C, _coef.E3, _coef.E5, _coef.D))

#: Gauss-Legendre nodes and weights on [-1, 1] of the motor-work quadrature (as motor_work's).
GL_X, GL_W = np.polynomial.legendre.leggauss(6)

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
    """``common.norm``: ``||x|| / sqrt(n)``."""
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    return math.sqrt(s) / x.shape[0] ** 0.5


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
def _gauss(a, b, t_old, hd, y_old, F, buf, gl_x, gl_w, cst, kinds, pars, tab_t, tab_v, tab_off):
    """``(sum_j P(node_j) w_j) * half`` on ``[a, b]``: motor_work's term of one sub-interval."""
    half = 0.5 * (b - a)
    mid = 0.5 * (a + b)
    s = 0.0
    for j in range(gl_x.shape[0]):
        node = mid + half * gl_x[j]
        _dense_eval(node, t_old, hd, y_old, F, buf)
        s += motor_power(node, buf, cst, kinds, pars, tab_t, tab_v, tab_off) * gl_w[j]
    return s * half


@njit(cache=True, error_model="numpy")
def piece(t0, t_bound, y0, t_eval, rtol, atol, max_step, dense, w0, A, B, C, E3, E5, D,
          gl_x, gl_w, cst, kinds, pars, tab_t, tab_v, tab_off):
    """``solve_ivp(DOP853)`` from ``(t0, y0)`` to ``t_bound`` sampled at ``t_eval`` (sorted,
    inside ``[t0, t_bound]``), and with ``dense`` the motors' work ``w0 + W`` at the samples.

    Returns ``(ys (n_eval, 7), work (n_eval,), nfev, status, t, n_done)``: the samples (NaN
    after a failure), the work (NaN without ``dense``), the right-hand-side evaluations as
    scipy counts them, :data:`OK` or :data:`TOO_SMALL_STEP`, the time reached and the number of
    samples written.
    """
    n = N_STATE
    n_eval = t_eval.shape[0]
    ys = np.full((n_eval, n), np.nan)
    work = np.full(n_eval, np.nan)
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

    rhs(t0, y, f, cst, kinds, pars, tab_t, tab_v, tab_off)
    h_abs_state = _initial_step(t0, y, f, t_bound, max_step, rtol, atol, f_new, cst, kinds, pars,
                                tab_t, tab_v, tab_off)
    nfev = 2
    t = t0
    i_eval = 0
    S = 0.0  # motor_work's running sum of the sub-intervals' terms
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
                return ys, work, nfev, TOO_SMALL_STEP, t, i_eval
            h = h_abs
            t_new = t + h
            if t_new - t_bound > 0:
                t_new = t_bound
            h = t_new - t
            h_abs = abs(h)
            # rk_step
            for j in range(n):
                K[0, j] = f[j]
            for s in range(1, N_STAGES):
                for j in range(n):
                    acc = 0.0
                    for m in range(s):
                        acc += K[m, j] * A[s, m]
                    ytmp[j] = y[j] + acc * h
                rhs(t + C[s] * h, ytmp, K[s], cst, kinds, pars, tab_t, tab_v, tab_off)
            for j in range(n):
                acc = 0.0
                for m in range(N_STAGES):
                    acc += K[m, j] * B[m]
                y_new[j] = y[j] + h * acc
            rhs(t + h, y_new, f_new, cst, kinds, pars, tab_t, tab_v, tab_off)
            for j in range(n):
                K[N_STAGES, j] = f_new[j]
            nfev += N_STAGES
            # DOP853._estimate_error_norm
            for j in range(n):
                sc = atol + max(abs(y[j]), abs(y_new[j])) * rtol
                if math.isnan(y[j]) or math.isnan(y_new[j]):
                    sc = math.nan  # np.maximum propagates NaN
                a5 = 0.0
                a3 = 0.0
                for m in range(N_STAGES + 1):
                    a5 += K[m, j] * E5[m]
                    a3 += K[m, j] * E3[m]
                err5[j] = a5 / sc
                err3[j] = a3 / sc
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
                prev = t_old
                for k in range(i_eval, j_end):
                    tk = t_eval[k]
                    if tk <= t_old:
                        work[k] = w0 + S
                    elif tk < t:
                        S += _gauss(prev, tk, t_old, hd, y_old, F, buf, gl_x, gl_w, cst, kinds, pars,
                                    tab_t, tab_v, tab_off)
                        work[k] = w0 + S
                        prev = tk
                S += _gauss(prev, t, t_old, hd, y_old, F, buf, gl_x, gl_w, cst, kinds, pars, tab_t,
                            tab_v, tab_off)
                for k in range(i_eval, j_end):
                    if t_eval[k] == t:
                        work[k] = w0 + S
        i_eval = j_end
        if t - t_bound >= 0:
            return ys, work, nfev, OK, t, i_eval


@njit(cache=True, error_model="numpy")
def _norm2(x):
    """``np.linalg.norm(x) ** 2`` (the square of the rounded square root, as scipy)."""
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    r = math.sqrt(s)
    return r * r


@njit(cache=True, error_model="numpy")
def _dense_coefficients(t_old, h, y_old, y, f, K, A, C, D, F, ytmp, cst, kinds, pars, tab_t, tab_v,
                        tab_off):
    """``DOP853._dense_output_impl``: the 3 extra stages into ``K[13:16]``, then ``F``."""
    n = y_old.shape[0]
    for s in range(N_STAGES + 1, N_STAGES_EXTENDED):
        for j in range(n):
            acc = 0.0
            for m in range(s):
                acc += K[m, j] * A[s, m]
            ytmp[j] = y_old[j] + acc * h
        rhs(t_old + C[s] * h, ytmp, K[s], cst, kinds, pars, tab_t, tab_v, tab_off)
    for j in range(n):
        f_old = K[0, j]
        dy = y[j] - y_old[j]
        F[0, j] = dy
        F[1, j] = h * f_old - dy
        F[2, j] = 2 * dy - h * (f[j] + f_old)
        for r in range(INTERPOLATOR_POWER - 3):
            acc = 0.0
            for m in range(N_STAGES_EXTENDED):
                acc += D[r, m] * K[m, j]
            F[3 + r, j] = h * acc


def integrate_piece(cst: np.ndarray, drive: tuple[np.ndarray, ...], x0: np.ndarray, t0: float, t1: float,
                    t_eval: np.ndarray, rtol: float, atol: float, max_step: float, dense: bool,
                    w0: float) -> tuple[np.ndarray, np.ndarray, int, int, float, int]:
    """:func:`piece` with the packed model (``open_kernels.pack_constants``, ``pack_drive``);
    returns ``(ys (7, n_eval), work, nfev, status, t reached, samples written)``."""
    A, B, C, E3, E5, D = COEFFICIENTS
    ys, work, nfev, status, t, done = piece(
        float(t0), float(t1), np.ascontiguousarray(x0, dtype=float),
        np.ascontiguousarray(t_eval, dtype=float), float(rtol), float(atol), float(max_step), bool(dense),
        float(w0), A, B, C, E3, E5, D, GL_X, GL_W, cst, *drive)
    return ys.T, work, int(nfev), int(status), float(t), int(done)
