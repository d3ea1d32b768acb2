r"""Compiled (numba) kernel of one closed-loop case: :func:`twbr_cli.sim.closed_loop.simulate_closed_loop`
without the Python interpreter between the operations.

Same scheme, same controllers, same records as the numpy loop of :mod:`.closed_loop`: the
controller (sliding mode with ``sgn``, a boundary layer and the per-wheel limit, or LQR) at
every control sample, the torques held over ``substeps`` classical RK4 steps of the plant with
the motors' work ``W`` integrated alongside, and at every output sample the state, the torques,
the sliding variables, the controller states and ``W``, with the envelopes and full-rate
summaries the numpy loop keeps.

Why a transcription of its own rather than the sweep kernels' (:mod:`.batch_kernels`): those
are written for speed (``sin 2 gamma`` as ``2 sin cos``, reciprocals multiplied), so they agree
with ``models.py`` to ``1e-12`` per call, and the ``sgn`` of a sliding variable that chatters
about zero amplifies such differences into a flipped torque. This kernel performs the numpy
reference's floating-point operations in the numpy reference's order
(:func:`models.speed_derivatives` with :func:`models.forcing`, :func:`models.motor_power`,
:func:`rk4_step`, the seven probes of :func:`models.control_affine_terms`,
:func:`control.sliding_mode.control_law`, :func:`control.lqr.control_law`, whose ``K @ e`` is
the same BLAS ``dgemv`` through ``np.dot``), with libm's sine and cosine as numpy's, and no
``fastmath``: a case gives the numpy loop's numbers bit for bit. ``tests/test_case_kernels.py``
holds it to the numpy loop over the paper's 30 s runs (sgn, boundary layer, LQR, the limit).

Plant and controller constants (:func:`model_constants`, SI units, from ``RobotParams``'s own
properties so the rounding is the reference's): ``M_u, A_gamma, K_gamma, J_0, m_ch h,
m_ch g h, I_xx + m_ch h^2, I_zz, r_w, l, g`` and the number 2 (the exponent of :func:`_sq`).
Sign conventions and state order are ``dynamics.state``'s: ``(x, y, theta, gamma, u,
theta_dot, gamma_dot)``, torques in N m, ``W`` in J.
"""

from __future__ import annotations

import math

import numpy as np

from ..dynamics.params import RobotParams
from .jit import njit

#: Laws of :func:`closed_loop_case` (its ``law`` argument).
LAW_SLIDING_MODE = 0
LAW_LQR = 1

#: Rows of the record array :func:`closed_loop_case` returns, at the output samples.
RECORD_LABELS: tuple[str, ...] = (
    "tau1", "tau2", "s1", "s2", "s3", "tau_v", "tau_w", "udot_d", "work", "xi", "xi_d", "u_d", "theta_d",
)
#: Series whose envelope (``_lo``, ``_hi``) rows follow the records, lo then hi for each.
ENVELOPE_LABELS: tuple[str, ...] = ("tau1", "tau2", "s1", "s2", "s3")
#: The full-rate summaries, in the order of the summary array.
SUMMARY_LABELS: tuple[str, ...] = ("peak_abs_tau1", "peak_abs_tau2", "torque_total_variation",
                                   "torque_effort", "abs_work")

N_REC = len(RECORD_LABELS)
N_ENV = len(ENVELOPE_LABELS)


def model_constants(p: RobotParams) -> np.ndarray:
    """The 11 constants the kernel needs of one parameter set (module docstring), as the
    numpy reference computes them (Python floats, the same expressions)."""
    return np.array([
        float(p.M_u), float(p.A_gamma), float(p.K_gamma), float(p.J_0), float(p.m_ch * p.h),
        float(p.m_ch * p.g * p.h), float(p.I_xx + p.m_ch * p.h**2), float(p.I_zz), float(p.r_w),
        float(p.l), float(p.g), 2.0,
    ])


@njit
def _sq(v, cst):
    """``v**2`` as numpy computes it for a scalar: libm's ``pow(v, 2.0)``, which differs from
    ``v * v`` in the last bit for about 1 value in 1000. The exponent comes from ``cst`` at run
    time: a literal ``2.0`` lets the compiler rewrite the call as ``v * v``."""
    return math.pow(v, cst[11])


@njit
def _trig(g, cst):
    """What the equations need of the tilt: ``sin, cos, sin 2g, sin^2, cos^2``."""
    s = math.sin(g)
    co = math.cos(g)
    return s, co, math.sin(2.0 * g), _sq(s, cst), _sq(co, cst)


@njit
def _speeds(tr, u, thd, gd, thd_sq, gd_sq, cst, c, tau1, tau2):
    """``(udot, thddot, gddot)``: :func:`models.speed_derivatives` operation for operation
    (``tr`` from :func:`_trig`, ``thd_sq, gd_sq`` the squared rates)."""
    M_u, A, K, J0, mh, mgh, Ixh, Izz, r_w, l = (
        cst[0], cst[1], cst[2], cst[3], cst[4], cst[5], cst[6], cst[7], cst[8], cst[9],
    )
    s, co, sin2, s_sq, c_sq = tr
    B = mh * co  # mass_matrix_entries
    J = J0 + Ixh * s_sq + Izz * c_sq
    mhs = mh * s  # forcing
    tau_v = tau1 + tau2
    f_u = mhs * (gd_sq + thd_sq) + tau_v / r_w
    f_th = -K * sin2 * gd * thd - c * mhs * thd * u + l * (tau2 - tau1) / r_w
    f_g = 0.5 * K * sin2 * thd_sq + mgh * s - tau_v
    det = M_u * A - B * B
    return (A * f_u - B * f_g) / det, f_th / J, (M_u * f_g - B * f_u) / det


@njit
def _deriv(th, g, u, thd, gd, cst, c, tau1, tau2):
    """Derivative of ``(x, y, theta, gamma, u, thetadot, gammadot, W)``: ``models.rhs`` and
    ``models.motor_power``."""
    ud, thdd, gdd = _speeds(_trig(g, cst), u, thd, gd, _sq(thd, cst), _sq(gd, cst), cst, c, tau1, tau2)
    r_w, l = cst[8], cst[9]
    w1 = (u - l * thd) / r_w
    w2 = (u + l * thd) / r_w
    power = tau1 * (w1 - gd) + tau2 * (w2 - gd)
    return u * math.cos(th), u * math.sin(th), thd, gd, ud, thdd, gdd, power


@njit
def _rk4(x, y, th, g, u, thd, gd, w, h, cst, c, tau1, tau2):
    """One step of :func:`rk4_step` over the 8 integrated quantities, torques held."""
    a0, a1, a2, a3, a4, a5, a6, a7 = _deriv(th, g, u, thd, gd, cst, c, tau1, tau2)
    hh = 0.5 * h
    b0, b1, b2, b3, b4, b5, b6, b7 = _deriv(
        th + hh * a2, g + hh * a3, u + hh * a4, thd + hh * a5, gd + hh * a6, cst, c, tau1, tau2
    )
    c0, c1, c2, c3, c4, c5, c6, c7 = _deriv(
        th + hh * b2, g + hh * b3, u + hh * b4, thd + hh * b5, gd + hh * b6, cst, c, tau1, tau2
    )
    d0, d1, d2, d3, d4, d5, d6, d7 = _deriv(
        th + h * c2, g + h * c3, u + h * c4, thd + h * c5, gd + h * c6, cst, c, tau1, tau2
    )
    s = h / 6.0
    return (
        x + s * (a0 + 2.0 * b0 + 2.0 * c0 + d0),
        y + s * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
        th + s * (a2 + 2.0 * b2 + 2.0 * c2 + d2),
        g + s * (a3 + 2.0 * b3 + 2.0 * c3 + d3),
        u + s * (a4 + 2.0 * b4 + 2.0 * c4 + d4),
        thd + s * (a5 + 2.0 * b5 + 2.0 * c5 + d5),
        gd + s * (a6 + 2.0 * b6 + 2.0 * c6 + d6),
        w + s * (a7 + 2.0 * b7 + 2.0 * c7 + d7),
    )


@njit
def _switch(s, phi):
    """``np.sign(s)`` (``phi = 0``) or ``np.clip(s / phi, -1, 1)``; NaN stays NaN in both."""
    if phi > 0.0:
        v = s / phi
        if v != v:
            return v
        return min(1.0, max(-1.0, v))
    if s > 0.0:
        return 1.0
    if s < 0.0:
        return -1.0
    return 0.0 * s


@njit
def _clip(v, limit):
    """``np.clip(v, -limit, limit)`` (NaN stays NaN)."""
    if v != v:
        return v
    return min(limit, max(-limit, v))


@njit
def _sliding_mode(th, g, u, thd, gd, xi, xi_d, u_d, th_d, cst, c, G, thd_ref, g_ref, phi, limit):
    """``(tau1, tau2, tau_v, tau_w, s1, s2, s3, udot_d)``: ``control.sliding_mode.control_law``
    with the coefficients probed as ``models.control_affine_terms`` probes them."""
    tr = _trig(g, cst)  # the probes' unit rates square exactly: 0**2 = 0, 1**2 = 1
    ud0, _a, gdd0 = _speeds(tr, 0.0, 0.0, 0.0, 0.0, 0.0, cst, c, 0.0, 0.0)
    ud_th, _a, gdd_th = _speeds(tr, 0.0, 1.0, 0.0, 1.0, 0.0, cst, c, 0.0, 0.0)
    ud_gd, _a, gdd_gd = _speeds(tr, 0.0, 0.0, 1.0, 0.0, 1.0, cst, c, 0.0, 0.0)
    ud_tv, _a, gdd_tv = _speeds(tr, 0.0, 0.0, 0.0, 0.0, 0.0, cst, c, 0.5, 0.5)
    _a, thdd_u, _b = _speeds(tr, 1.0, 1.0, 0.0, 1.0, 0.0, cst, c, 0.0, 0.0)
    _a, thdd_g, _b = _speeds(tr, 0.0, 1.0, 1.0, 1.0, 1.0, cst, c, 0.0, 0.0)
    _a, thdd_tw, _b = _speeds(tr, 0.0, 0.0, 0.0, 0.0, 0.0, cst, c, 0.5, -0.5)
    grav = cst[10]
    L_u, P_u, X_u, F_u = ud_th - ud0, ud_gd - ud0, ud_tv - ud0, ud0 / grav
    L_g, P_g, X_g, F_g = gdd_th - gdd0, gdd_gd - gdd0, gdd_tv - gdd0, gdd0 / grav
    b = X_g / X_u  # zero_dynamics_terms
    a_th = L_g - b * L_u
    a_gd = P_g - b * P_u
    a_g = F_g - b * F_u
    k1, k2, k3, k4, k5, k6, c1, c2, c3 = G[0], G[1], G[2], G[3], G[4], G[5], G[6], G[7], G[8]
    e1 = th - th_d
    e2 = thd - thd_ref
    e3 = xi - xi_d
    e4 = u - u_d
    e5 = g - g_ref
    e6 = gd
    s1 = e4 + c1 * e3
    s2 = e6 + c2 * e5
    s3 = e2 + c3 * e1
    thd_sq = _sq(thd, cst)
    gd_sq = _sq(gd, cst)
    udot_d = (-a_th * thd_sq - a_gd * gd_sq - a_g * grav + 0.0 - c2 * e6
              - k3 * _switch(s2, phi) - k4 * s2) / b
    tau_v = (-L_u * thd_sq - P_u * gd_sq - F_u * grav + udot_d - c1 * e4
             - k1 * _switch(s1, phi) - k2 * s1) / X_u
    tau_w = (-thdd_u * thd * u - thdd_g * gd * thd + 0.0 - c3 * e2
             - k5 * _switch(s3, phi) - k6 * s3) / thdd_tw
    tau1 = 0.5 * (tau_v + tau_w)
    tau2 = 0.5 * (tau_v - tau_w)
    if limit < math.inf:
        tau1 = _clip(tau1, limit)
        tau2 = _clip(tau2, limit)
    return tau1, tau2, tau_v, tau_w, s1, s2, s3, udot_d


@njit
def _lqr(th, g, u, thd, gd, xi, xi_d, u_d, th_d, K, thd_ref, limit):
    """``(tau1, tau2, tau_v, tau_w, s1, s2, s3, udot_d)``: ``control.lqr.control_law``
    (``K (2, 6)``; the sliding variables NaN, ``udot_d = 0``)."""
    e = np.empty(6)
    e[0] = xi - xi_d
    e[1] = th - th_d
    e[2] = g + 0.0 * u
    e[3] = u - u_d
    e[4] = thd - thd_ref
    e[5] = gd + 0.0 * u
    tau = np.dot(K, e)  # BLAS dgemv, as numpy's K @ e
    tau1c = -tau[0]
    tau2c = -tau[1]
    tau1, tau2 = tau1c, tau2c
    if limit < math.inf:
        tau1 = _clip(tau1, limit)
        tau2 = _clip(tau2, limit)
    return tau1, tau2, tau1c + tau2c, tau1c - tau2c, math.nan, math.nan, math.nan, 0.0 * tau1c


@njit
def _low(a, b):
    if b != b:  # as sim.closed_loop._low: a NaN series stays NaN
        return b
    return b if b < a else a  # Python's min(a, b)


@njit
def _high(a, b):
    if b != b:
        return b
    return b if b > a else a  # Python's max(a, b)


@njit
def closed_loop_case(x0, z0, pc, cp, law, kc, ck, G, K, thd_ref, g_ref, phi, limit, dt, n_ctrl, out_idx,
                     substeps):
    """The digital closed loop of one case, as ``simulate_closed_loop(..., integrator="rk4")``.

    Parameters
    ----------
    x0 : (7,) initial state; z0 : (4,) initial controller state (``xi, xi_d, u_d, theta_d``).
    pc, cp : plant constants (:func:`model_constants`) and coupling factor (1 MM, 0 CM).
    law : :data:`LAW_SLIDING_MODE` or :data:`LAW_LQR`.
    kc, ck : the controller's own constants and coupling (sliding mode).
    G : (9,) gains ``k1..k6, c1..c3`` (sliding mode); K : (2, 6) gain (LQR).
    thd_ref, g_ref : references [rad/s, rad]; phi : boundary layer (0: sgn); limit : per-wheel
    torque bound [N m] (``inf``: none). dt : control period [s]; n_ctrl : control samples;
    out_idx : (n_out,) sample index of each output time; substeps : RK4 steps per period.

    Returns
    -------
    states (7, n_out), records (N_REC + 2 N_ENV, n_out) in :data:`RECORD_LABELS` order then
    ``lo, hi`` of each of :data:`ENVELOPE_LABELS`, summaries (5,) in :data:`SUMMARY_LABELS`
    order, the number of output samples recorded, and the control sample after whose plant
    step the state became non-finite (-1: none; the run stops there).
    """
    n_out = out_idx.size
    states = np.empty((7, n_out))
    rec = np.empty((N_REC + 2 * N_ENV, n_out))
    summ = np.zeros(5)
    x, y, th, g, u, thd, gd = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5], x0[6]
    xi, xi_d, u_d, th_d = z0[0], z0[1], z0[2], z0[3]
    w = 0.0
    h = dt / substeps
    peak1 = 0.0
    peak2 = 0.0
    tv = 0.0
    effort = 0.0
    abs_work = 0.0
    p1 = 0.0
    p2 = 0.0
    lo = np.full(N_ENV, math.inf)
    hi = np.full(N_ENV, -math.inf)
    vals = np.empty(N_ENV)
    j = 0
    fail = -1
    for k in range(n_ctrl + 1):
        if law == LAW_LQR:
            tau1, tau2, tau_v, tau_w, s1, s2, s3, udot_d = _lqr(th, g, u, thd, gd, xi, xi_d, u_d, th_d, K,
                                                                thd_ref, limit)
        else:
            tau1, tau2, tau_v, tau_w, s1, s2, s3, udot_d = _sliding_mode(
                th, g, u, thd, gd, xi, xi_d, u_d, th_d, kc, ck, G, thd_ref, g_ref, phi, limit)
        vals[0], vals[1], vals[2], vals[3], vals[4] = tau1, tau2, s1, s2, s3
        for i in range(N_ENV):
            lo[i] = _low(lo[i], vals[i])
            hi[i] = _high(hi[i], vals[i])
        if k < n_ctrl:
            peak1 = max(peak1, abs(tau1))
            peak2 = max(peak2, abs(tau2))
            if k > 0:
                tv += abs(tau1 - p1) + abs(tau2 - p2)
            p1 = tau1
            p2 = tau2
            effort += (tau1 * tau1 + tau2 * tau2) * dt
        if j < n_out and out_idx[j] == k:
            states[0, j], states[1, j], states[2, j], states[3, j] = x, y, th, g
            states[4, j], states[5, j], states[6, j] = u, thd, gd
            rec[0, j], rec[1, j], rec[2, j], rec[3, j], rec[4, j] = tau1, tau2, s1, s2, s3
            rec[5, j], rec[6, j], rec[7, j], rec[8, j] = tau_v, tau_w, udot_d, w
            rec[9, j], rec[10, j], rec[11, j], rec[12, j] = xi, xi_d, u_d, th_d
            for i in range(N_ENV):
                rec[N_REC + 2 * i, j] = lo[i]
                rec[N_REC + 2 * i + 1, j] = hi[i]
                lo[i] = vals[i]  # the next envelope starts at this sample
                hi[i] = vals[i]
            j += 1
        if k == n_ctrl:
            break
        # control.sliding_mode.advance_controller_state (LQR: udot_d = 0)
        xi, xi_d, u_d, th_d = xi + dt * u, xi_d + dt * u_d, u_d + dt * udot_d, th_d + dt * thd_ref
        w_before = w
        for _ in range(substeps):
            x, y, th, g, u, thd, gd, w = _rk4(x, y, th, g, u, thd, gd, w, h, pc, cp, tau1, tau2)
        abs_work += abs(w - w_before)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th) and math.isfinite(g)
                and math.isfinite(u) and math.isfinite(thd) and math.isfinite(gd)):
            fail = k
            break
    summ[0], summ[1], summ[2], summ[3], summ[4] = peak1, peak2, tv, effort, abs_work
    return states, rec, summ, j, fail
