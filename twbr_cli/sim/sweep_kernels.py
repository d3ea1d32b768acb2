r"""The closed-loop batch kernel in lanes: :data:`LANES` cases stepped together, vectorised across them.

:func:`twbr_cli.sim.batch_kernels.closed_loop` runs one case at a time through its whole time span;
its loop body is a long dependency chain with calls to the C library's ``sin``/``cos`` in it,
so nothing is vectorised. :func:`closed_loop_lanes` computes the same thing (the same
primitives: ``_speeds``, ``_deriv_sc``, ``_energy_sc``, ``_control_sc``, ``_lqr``, in the same
order of operations) with the *case loop innermost*: a block of :data:`LANES` cases advances
one RK4 stage at a time, each stage a loop over the lanes that LLVM turns into SIMD
instructions (AVX-512 or AVX2: 8 or 4 cases per instruction). What makes the lane loops
vectorisable:

- **Structure of arrays in one flat buffer.** Every per-case quantity (state, stage slopes,
  sums, constants, gains, running metrics) is a row of :data:`LANES` doubles at a
  compile-time offset of one buffer, so LLVM proves the rows disjoint (no alias checks) and
  loads and stores them as whole vectors.
- **No calls, no branches** in a lane loop: sine and cosine are :func:`.vec_math.sincos`
  (a polynomial, one range reduction for both), the sign / boundary-layer switch and the
  torque clip are selects (``_switch_select``), and the per-case control flow of the scalar
  kernel (stop at the first non-finite state) is a mask: a lane whose state leaves the
  finite numbers is recorded then (its final state, as the scalar kernel keeps it) and
  ignored after, and the block stops when every lane has.
- **IEEE division** (``error_model="numpy"``): numba's default checks every divisor for zero
  to raise ``ZeroDivisionError``, a branch per division; here a zero divisor gives inf/NaN,
  which the finite check turns into a diverged case (the scalar kernel would raise).
- **Fewer transcendentals, exactly**: ``sin/cos(gamma)`` at a control sample serve the
  controller, the energy metric and the first RK4 stage (the same argument), so one RK4 step
  with one substep costs 8 sine-cosine pairs (4 of gamma, 4 of theta), not 10 as in the scalar
  kernel.

No ``fastmath`` at all, not even ``contract`` (FMA fusion, ~15 % faster here), so that a
sweep's results do not depend on how the kernel was compiled. With ``contract``, which
multiply LLVM fuses into an add depends on what it sees at once: compiled fresh, the helpers
below are inlined into the caller and a stage's stored slopes forwarded to the next stage, so
an add of two products fuses one of them; loaded from numba's cache, each helper is its own
object code and the fusions differ. The same sweep then gave other numbers on its first run
after install than on every later one (sgn chatter amplifies the last bit; sweep-roa: 8217 of
10,000 rows). In IEEE arithmetic every operation rounds the same wherever it is compiled
(``tests/test_sweep_kernels.py`` runs a sweep compiled fresh and one loaded from the cache and
compares the bytes). Not ``nnan``/``ninf`` either, which would let LLVM delete the finite
checks that detect divergence, nor ``reassoc``, which would reorder the sums the tests hold to
the numpy originals (vectorising across cases needs it not: no lane loop is a reduction).

Arguments beyond :data:`.vec_math.SINCOS_MAX` (a case whose tilt or heading has run away
past 1.6e6 rad): the sine and cosine of that stage are recomputed with ``math.sin``/``math.cos``
in a scalar pass over the block, so results do not depend on the polynomial's range.

The result equals :func:`~twbr_cli.sim.batch_kernels.closed_loop`'s to rounding: the order of
operations is the same, and they differ where :func:`.vec_math.sincos` and the C library differ
(by an ulp, in some 15 % of arguments). ``tests/test_sweep_kernels.py`` holds the two to
each other; a loop that chatters (sgn) amplifies such last-bit differences as it would a 1-ulp
change of its initial state, so there the test is the one a sweep reports, the outcome.
"""

from __future__ import annotations

import math

import numpy as np

from .batch_kernels import (
    LAW_LQR,
    N_CL_METRICS,
    _constants,
    _control_sc,
    _deriv_sc,
    _energy_sc,
    _lqr,
)
from .jit import njit
from .vec_math import SINCOS_MAX, sincos

#: Cases stepped together (a multiple of the widest vector, 8 doubles; 16 measured fastest on
#: this project's AVX-512 machine: two vectors in flight hide the latency of the long chains).
LANES = 16

# Rows of the lane buffer (each LANES doubles). State and work, then the controller's state:
_X, _Y, _TH, _G, _U, _THD, _GD, _W = range(8)
_XI, _XID, _UD, _THR = range(8, 12)
# one RK4 stage: its slope K (8 rows), the running sum of slopes (8 rows), sin/cos (4 rows)
_K = 12
_SUM = 20
_SG, _CG, _STH, _CTH = range(28, 32)
# torques and the desired acceleration held over the sample
_T1, _T2, _UDD = range(32, 35)
# plant constants (10) and coupling; controller constants (10), coupling, gravity, gains (9),
# references; LQR gains (12) and reference speed
_CST = 35
_CPL = 45
_CSTC = 46
_CPLC = 56
_GRAV = 57
_GAIN = 58
_THDREF, _GREF, _PHI, _LIM = range(67, 71)
_KG = 71
_UREF = 83
# running metrics (as closed_loop's locals), the mask of lanes still finite
(_PEAK1, _PEAK2, _TV, _P1, _P2, _LAST, _EMAX, _ESQ, _RES, _HEAD, _TH0, _GMAX, _GPRI, _E0,
 _ALIVE) = range(84, 99)
N_ROWS = 99
L = LANES


@njit(cache=True, inline="always")
def _cst(S, base, i):
    return (S[(base + 0) * L + i], S[(base + 1) * L + i], S[(base + 2) * L + i], S[(base + 3) * L + i],
            S[(base + 4) * L + i], S[(base + 5) * L + i], S[(base + 6) * L + i], S[(base + 7) * L + i],
            S[(base + 8) * L + i], S[(base + 9) * L + i])


@njit(cache=True, error_model="numpy", inline="always")
def _load_block(S, k0, nb, X0, P, C, Pc, Cc, G, thd_ref, g_ref, phi, limit, Kg, u_ref, law):
    """Fill the buffer with cases ``k0 .. k0 + nb - 1``; spare lanes repeat the last case."""
    for i in range(L):
        k = k0 + min(i, nb - 1)
        for r in range(7):
            S[r * L + i] = X0[r, k]
        S[_W * L + i] = 0.0
        cst = _constants(P, k)
        cstc = _constants(Pc, k)
        for r in range(10):
            S[(_CST + r) * L + i] = cst[r]
            S[(_CSTC + r) * L + i] = cstc[r]
        S[_CPL * L + i] = C[k]
        S[_CPLC * L + i] = Cc[k]
        S[_GRAV * L + i] = Pc[7, k]
        for r in range(9):
            S[(_GAIN + r) * L + i] = G[r, k]
        for r in range(12):
            S[(_KG + r) * L + i] = Kg[r, k]
        S[_THDREF * L + i] = thd_ref[k]
        S[_GREF * L + i] = g_ref[k]
        S[_PHI * L + i] = phi[k]
        S[_LIM * L + i] = limit[k]
        S[_UREF * L + i] = u_ref[k]
        S[_XI * L + i] = 0.0
        S[_XID * L + i] = 0.0
        S[_UD * L + i] = u_ref[k] if law == LAW_LQR else X0[4, k]
        S[_THR * L + i] = X0[2, k]
        for r in range(_PEAK1, _ALIVE):
            S[r * L + i] = 0.0
        S[_LAST * L + i] = -1.0
        S[_TH0 * L + i] = X0[2, k]
        S[_ALIVE * L + i] = 1.0
        S[_E0 * L + i] = _energy_sc(math.sin(X0[3, k]), math.cos(X0[3, k]), X0[4, k], X0[5, k], X0[6, k], cst)


@njit(cache=True, error_model="numpy")  # not inlined: 5 calls, compiled once
def _sincos_rows(S, hh, gamma, theta):
    """``sin, cos`` of a stage's gamma and theta, ``S[_G] + hh S[_K + 3]`` and ``S[_TH] + hh S[_K + 2]``,
    into rows ``_SG, _CG`` (if ``gamma``) and ``_STH, _CTH`` (if ``theta``): the vector pass, then
    the C library for any lane beyond :data:`SINCOS_MAX` (a scalar pass, taken only then).

    Every row index is a constant (a runtime row would defeat the vectoriser's alias analysis)."""
    big = 0
    if gamma:
        for i in range(L):
            a = S[_G * L + i] if hh == 0.0 else S[_G * L + i] + hh * S[(_K + 3) * L + i]
            s, c = sincos(a)
            S[_SG * L + i] = s
            S[_CG * L + i] = c
            big += abs(a) > SINCOS_MAX
    if theta:
        for i in range(L):
            a = S[_TH * L + i] if hh == 0.0 else S[_TH * L + i] + hh * S[(_K + 2) * L + i]
            s, c = sincos(a)
            S[_STH * L + i] = s
            S[_CTH * L + i] = c
            big += abs(a) > SINCOS_MAX
    if big:
        for i in range(L):
            a = S[_G * L + i] if hh == 0.0 else S[_G * L + i] + hh * S[(_K + 3) * L + i]
            if gamma and not abs(a) <= SINCOS_MAX:
                S[_SG * L + i] = math.sin(a)
                S[_CG * L + i] = math.cos(a)
            a = S[_TH * L + i] if hh == 0.0 else S[_TH * L + i] + hh * S[(_K + 2) * L + i]
            if theta and not abs(a) <= SINCOS_MAX:
                S[_STH * L + i] = math.sin(a)
                S[_CTH * L + i] = math.cos(a)


@njit(cache=True, error_model="numpy")
def _stage(S, hh, first, weight):
    """One RK4 stage of every lane: the slope at ``state + hh K`` (``K`` the previous stage's slope;
    ``hh`` is 0 for the first stage) into ``K``, and ``SUM = K`` (``first``) or ``SUM += weight K``.
    ``sin, cos`` of the stage's gamma and theta must be in rows ``_SG.._CTH``."""
    for i in range(L):
        if hh == 0.0:  # (theta and gamma enter through their sines and cosines only)
            u, thd, gd = S[_U * L + i], S[_THD * L + i], S[_GD * L + i]
        else:
            u = S[_U * L + i] + hh * S[(_K + 4) * L + i]
            thd = S[_THD * L + i] + hh * S[(_K + 5) * L + i]
            gd = S[_GD * L + i] + hh * S[(_K + 6) * L + i]
        d = _deriv_sc(S[_SG * L + i], S[_CG * L + i], S[_STH * L + i], S[_CTH * L + i], u, thd, gd,
                      _cst(S, _CST, i), S[_CPL * L + i], S[_T1 * L + i], S[_T2 * L + i])
        for r in range(8):
            S[(_K + r) * L + i] = d[r]
        if first:
            for r in range(8):
                S[(_SUM + r) * L + i] = d[r]
        else:
            for r in range(8):
                S[(_SUM + r) * L + i] = S[(_SUM + r) * L + i] + weight * d[r]


@njit(cache=True, error_model="numpy")
def _rk4_lanes(S, h, shared_sincos_gamma):
    """One RK4 step of every lane (torques held); returns how many live lanes left the finite numbers.

    ``shared_sincos_gamma``: rows ``_SG, _CG`` already hold ``sin, cos`` of the current gamma."""
    hh = 0.5 * h
    _sincos_rows(S, 0.0, not shared_sincos_gamma, True)
    _stage(S, 0.0, True, 1.0)
    _sincos_rows(S, hh, True, True)
    _stage(S, hh, False, 2.0)
    _sincos_rows(S, hh, True, True)
    _stage(S, hh, False, 2.0)
    _sincos_rows(S, h, True, True)
    _stage(S, h, False, 1.0)
    s6 = h / 6.0
    bad = 0
    for i in range(L):
        fin = True
        for r in range(8):
            v = S[r * L + i] + s6 * S[(_SUM + r) * L + i]
            S[r * L + i] = v
            if r < 7:
                fin = fin & (abs(v) < math.inf)
        bad += (S[_ALIVE * L + i] == 1.0) & (not fin)
    return bad


@njit(cache=True, error_model="numpy")
def _sample(S, law, j, n, t, dt, balance_tol, track_from):
    """The controller at a control sample (sin/cos of gamma into rows ``_SG, _CG``, shared with the
    first RK4 stage) and the running metrics, as in ``closed_loop``'s loop body."""
    _sincos_rows(S, 0.0, True, False)
    S2 = S.reshape((N_ROWS, L))  # rows of gains as the (rows, cases) arrays _control_sc / _lqr take
    if law == LAW_LQR:
        Kg = S2[_KG:_KG + 12]
        for i in range(L):
            tau1, tau2, udot_d, _s1, _s2, _s3 = _lqr(
                S[_TH * L + i], S[_G * L + i], S[_U * L + i], S[_THD * L + i], S[_GD * L + i],
                S[_XI * L + i], S[_XID * L + i], S[_UD * L + i], S[_THR * L + i], Kg, i, S[_THDREF * L + i],
                S[_LIM * L + i])
            S[_T1 * L + i] = tau1
            S[_T2 * L + i] = tau2
            S[_UDD * L + i] = udot_d
    else:
        G = S2[_GAIN:_GAIN + 9]
        for i in range(L):
            tau1, tau2, udot_d, _s1, _s2, _s3 = _control_sc(
                S[_SG * L + i], S[_CG * L + i], S[_TH * L + i], S[_G * L + i], S[_U * L + i],
                S[_THD * L + i], S[_GD * L + i], S[_XI * L + i], S[_XID * L + i], S[_UD * L + i],
                S[_THR * L + i], _cst(S, _CSTC, i), S[_CPLC * L + i], S[_GRAV * L + i], G, i,
                S[_THDREF * L + i], S[_GREF * L + i], S[_PHI * L + i], S[_LIM * L + i])
            S[_T1 * L + i] = tau1
            S[_T2 * L + i] = tau2
            S[_UDD * L + i] = udot_d
    track = t >= track_from - 1e-12
    counted = j < n
    for i in range(L):
        th, g, u = S[_TH * L + i], S[_G * L + i], S[_U * L + i]
        thd, gd, w = S[_THD * L + i], S[_GD * L + i], S[_W * L + i]
        tau1, tau2 = S[_T1 * L + i], S[_T2 * L + i]
        thd_ref = S[_THDREF * L + i]
        if counted:
            S[_PEAK1 * L + i] = max(S[_PEAK1 * L + i], abs(tau1))
            S[_PEAK2 * L + i] = max(S[_PEAK2 * L + i], abs(tau2))
            if j > 0:
                S[_TV * L + i] = S[_TV * L + i] + (abs(tau1 - S[_P1 * L + i]) + abs(tau2 - S[_P2 * L + i]))
            S[_P1 * L + i] = tau1
            S[_P2 * L + i] = tau2
        S[_LAST * L + i] = S[_LAST * L + i] if abs(g) < balance_tol else float(j)
        if track:
            e = thd - thd_ref
            S[_EMAX * L + i] = max(S[_EMAX * L + i], abs(e))
            S[_ESQ * L + i] = S[_ESQ * L + i] + e * e
        energy = _energy_sc(S[_SG * L + i], S[_CG * L + i], u, thd, gd, _cst(S, _CST, i))
        S[_RES * L + i] = max(S[_RES * L + i], abs(energy - S[_E0 * L + i] - w))
        S[_HEAD * L + i] = max(S[_HEAD * L + i], abs(th - (S[_TH0 * L + i] + thd_ref * t)))
        S[_GMAX * L + i] = max(S[_GMAX * L + i], abs(g))
        # the controller's state for the next sample (closed_loop advances it before the plant)
        u_d = S[_UD * L + i]
        S[_XI * L + i] = S[_XI * L + i] + dt * u
        S[_XID * L + i] = S[_XID * L + i] + dt * u_d
        S[_UD * L + i] = u_d + dt * S[_UDD * L + i]
        S[_THR * L + i] = S[_THR * L + i] + dt * thd_ref


@njit(cache=True, error_model="numpy")
def closed_loop_lanes(X0, P, C, Pc, Cc, G, thd_ref, g_ref, phi, limit, dt, t_end, substeps,
                      balance_tol, track_from, window, law, Kg, u_ref):
    """:func:`twbr_cli.sim.batch_kernels.closed_loop` with the cases in lanes (see the module docstring).

    The arguments are ``closed_loop``'s but ``dt``: one control period [s] for every case. Returns
    the same ``(final (7, N), metrics (12, N))``.
    """
    N = X0.shape[1]
    final = np.empty((7, N))
    M = np.empty((N_CL_METRICS, N))
    n = int(round(t_end / dt))
    h = dt / substeps
    j_prior = max(n - int(round(window / dt)), 0)
    S = np.zeros(N_ROWS * L)
    for k0 in range(0, N, L):
        nb = min(L, N - k0)
        _load_block(S, k0, nb, X0, P, C, Pc, Cc, G, thd_ref, g_ref, phi, limit, Kg, u_ref, law)
        live = nb
        n_err = 0
        for j in range(n + 1):
            t = j * dt
            n_err += t >= track_from - 1e-12
            _sample(S, law, j, n, t, dt, balance_tol, track_from)
            if j == j_prior:
                for i in range(L):
                    S[_GPRI * L + i] = abs(S[_G * L + i])
            if j == n:
                break
            bad = 0
            for m in range(substeps):
                bad += _rk4_lanes(S, h, m == 0)
            if bad:
                live -= _retire(S, nb, k0, final, M)
                if live == 0:
                    break
        _store_block(S, nb, k0, n, n_err, dt, balance_tol, final, M)
    return final, M


@njit(cache=True, error_model="numpy")
def _retire(S, nb, k0, final, M):
    """Lanes whose state just left the finite numbers: keep that state as final, NaN metrics, as
    ``closed_loop`` does when it stops a case; returns how many real cases were retired."""
    gone = 0
    for i in range(L):
        if S[_ALIVE * L + i] != 1.0:
            continue
        fin = True
        for r in range(7):
            fin = fin and abs(S[r * L + i]) < math.inf
        if fin:
            continue
        S[_ALIVE * L + i] = 0.0
        if i < nb:
            gone += 1
            for r in range(7):
                final[r, k0 + i] = S[r * L + i]
            for r in range(N_CL_METRICS):
                M[r, k0 + i] = math.nan
            M[8, k0 + i] = 0.0
    return gone


@njit(cache=True, error_model="numpy")
def _store_block(S, nb, k0, n, n_err, dt, balance_tol, final, M):
    """Final states and metrics of the block's live cases (``closed_loop``'s epilogue)."""
    for i in range(nb):
        if S[_ALIVE * L + i] != 1.0:
            continue
        k = k0 + i
        for r in range(7):
            final[r, k] = S[r * L + i]
        g = S[_G * L + i]
        M[0, k] = abs(g)
        last_out = S[_LAST * L + i]
        M[1, k] = math.nan if last_out == n else (last_out + 1.0) * dt
        M[9, k] = S[_HEAD * L + i]
        M[4, k] = S[_PEAK1 * L + i]
        M[5, k] = S[_PEAK2 * L + i]
        M[6, k] = S[_TV * L + i] / (n * dt)
        M[7, k] = S[_RES * L + i]
        M[8, k] = 1.0 if abs(g) < balance_tol else 0.0
        M[10, k] = S[_GMAX * L + i]
        M[11, k] = S[_GPRI * L + i]
        M[2, k] = S[_EMAX * L + i] if n_err else math.nan
        M[3, k] = math.sqrt(S[_ESQ * L + i] / n_err) if n_err else math.nan
