r"""Compiled (numba) kernels of :mod:`twbr_cli.sim.batch`.

A second transcription of :func:`twbr_cli.dynamics.models.rhs` (and, for the closed loop, of
``control.control_step``), written for speed: one case at a time, the state in scalars,
``sin(2 gamma)`` as ``2 sin cos``. ``tests/test_batch.py`` holds every function here to the
numpy originals at random states to ``1e-12``; change one side and that test fails.

The sweeps run the closed loop through :mod:`.sweep_kernels`, which steps blocks of cases in
SIMD lanes with these same primitives: their ``*_sc`` forms take the sines and cosines as
arguments (from :func:`.vec_math.sincos` there, from ``math.sin``/``math.cos`` here), and
``_control_sc`` is written with selects instead of branches. :func:`closed_loop` (one case at
a time) is the reference the lanes kernel is tested against.

Cost of one right-hand side (:func:`_deriv`): 4 transcendental calls (sin and cos of gamma
and theta), 2 divisions (the reciprocals of ``det = M_u A - B^2`` and of ``J``; multiplying by
them instead of dividing three times measured ~8 % faster in CPU time) and about 50
multiply/adds; one RK4 step is 4 of them plus ~40 flops of stage combination (8 components,
work integral included). One controller sample probes the model 7 times at one tilt: the
probes share sin/cos, ``B``, ``J`` and both reciprocals, so it costs 2 transcendental calls,
2 divisions, 3 more for the coefficients' ratios, and ~250 flops.

Plant constants per case (:func:`plant_constants`), derived from the 11 parameters in
``PARAM_KEYS`` order: ``M_u, A_gamma, K_gamma, J_0, m_ch h, m_ch g h, I_xx + m_ch h^2, I_zz,
r_w, l``.
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit

N_CONST = 10


@njit(cache=True, inline="always")
def _constants(P, k):
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = (
        P[0, k], P[1, k], P[2, k], P[3, k], P[4, k], P[5, k], P[6, k], P[7, k], P[8, k], P[9, k], P[10, k],
    )
    M_u = m_ch + 2.0 * m_w + 2.0 * I_1w / r_w**2
    A = I_yy + m_ch * h**2
    K = I_xx + m_ch * h**2 - I_zz
    J0 = 2.0 * I_2w + 2.0 * m_w * l**2 + 2.0 * I_1w * l**2 / r_w**2
    return M_u, A, K, J0, m_ch * h, m_ch * g * h, I_xx + m_ch * h**2, I_zz, r_w, l


@njit(cache=True)
def plant_constants(P):
    """``(10, N)`` plant constants of every case (see the module docstring)."""
    N = P.shape[1]
    out = np.empty((N_CONST, N))
    for k in range(N):
        cs = _constants(P, k)
        for i in range(N_CONST):
            out[i, k] = cs[i]
    return out


@njit(cache=True, inline="always")
def _speeds(sg, cg, u, thd, gd, cst, c, tau1, tau2):
    """``(udot, thddot, gddot)`` as :func:`models.speed_derivatives`, given sin/cos of gamma."""
    M_u, A, K, J0, mh, mgh, Ixh, Izz, r_w, l = cst
    B = mh * cg
    J = J0 + Ixh * sg * sg + Izz * cg * cg
    sin2 = 2.0 * sg * cg
    tv = tau1 + tau2
    mhs = mh * sg
    f_u = mhs * (gd * gd + thd * thd) + tv / r_w
    f_th = -K * sin2 * gd * thd - c * mhs * thd * u + l * (tau2 - tau1) / r_w
    f_g = 0.5 * K * sin2 * thd * thd + mgh * sg - tv
    inv_det = 1.0 / (M_u * A - B * B)  # one division, shared (and by the controller's probes)
    return (A * f_u - B * f_g) * inv_det, f_th * (1.0 / J), (M_u * f_g - B * f_u) * inv_det


@njit(cache=True, inline="always")
def _deriv(th, g, u, thd, gd, cst, c, tau1, tau2):
    """Derivative of ``(x, y, theta, gamma, u, thetadot, gammadot, W)``; ``W`` the motors' work."""
    return _deriv_sc(math.sin(g), math.cos(g), math.sin(th), math.cos(th), u, thd, gd, cst, c, tau1, tau2)


@njit(cache=True, inline="always")
def _deriv_sc(sg, cg, sth, cth, u, thd, gd, cst, c, tau1, tau2):
    """:func:`_deriv` given ``sin, cos`` of gamma (``sg, cg``) and of theta (``sth, cth``)."""
    ud, thdd, gdd = _speeds(sg, cg, u, thd, gd, cst, c, tau1, tau2)
    r_w, l = cst[8], cst[9]
    power = tau1 * ((u - l * thd) / r_w - gd) + tau2 * ((u + l * thd) / r_w - gd)
    return u * cth, u * sth, thd, gd, ud, thdd, gdd, power


@njit(cache=True, inline="always")
def _energy(g, u, thd, gd, cst):
    """``T + U`` as :func:`models.total_energy`."""
    return _energy_sc(math.sin(g), math.cos(g), u, thd, gd, cst)


@njit(cache=True, inline="always")
def _energy_sc(sg, cg, u, thd, gd, cst):
    """:func:`_energy` given ``sin, cos`` of gamma."""
    M_u, A, K, J0, mh, mgh, Ixh, Izz, r_w, l = cst
    J = J0 + Ixh * sg * sg + Izz * cg * cg
    return 0.5 * M_u * u * u + mh * cg * u * gd + 0.5 * A * gd * gd + 0.5 * J * thd * thd + mgh * (1.0 + cg)


@njit(cache=True, inline="always")
def _rk4(x, y, th, g, u, thd, gd, w, h, cst, c, tau1, tau2):
    """One RK4 step of the 8 integrated quantities, torque held."""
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


@njit(cache=True)
def deriv_batch(X, P, C, T1, T2):
    """State derivatives ``(7, N)`` of a batch: the compiled twin of :func:`models.rhs`."""
    N = X.shape[1]
    out = np.empty((7, N))
    for k in range(N):
        cst = _constants(P, k)
        r = _deriv(X[2, k], X[3, k], X[4, k], X[5, k], X[6, k], cst, C[k], T1[k], T2[k])
        for i in range(7):
            out[i, k] = r[i]
    return out


@njit(cache=True)
def energy_batch(X, P):
    """Total energy ``(N,)`` of a batch: the compiled twin of :func:`models.total_energy`."""
    N = X.shape[1]
    out = np.empty(N)
    for k in range(N):
        out[k] = _energy(X[3, k], X[4, k], X[5, k], X[6, k], _constants(P, k))
    return out


@njit(cache=True)
def open_loop(X0, P, C, T1, T2, h, n):
    """``n`` RK4 steps of ``h`` for every case; returns final states, ``E0``, max ``|E - E0|`` (the
    energy's change: the motors' work ``W`` with torques) and max ``|E - E0 - W|`` (the
    work-energy residual: zero up to the integration error for MM), over the steps."""
    N = X0.shape[1]
    final = np.empty((7, N))
    e0 = np.empty(N)
    drift = np.zeros(N)
    residual = np.zeros(N)
    for k in range(N):
        cst = _constants(P, k)
        x, y, th, g, u, thd, gd = X0[0, k], X0[1, k], X0[2, k], X0[3, k], X0[4, k], X0[5, k], X0[6, k]
        w = 0.0
        E0 = _energy(g, u, thd, gd, cst)
        e0[k] = E0
        worst = 0.0
        worst_w = 0.0
        for _ in range(n):
            x, y, th, g, u, thd, gd, w = _rk4(x, y, th, g, u, thd, gd, w, h, cst, C[k], T1[k], T2[k])
            change = _energy(g, u, thd, gd, cst) - E0
            d, dw = abs(change), abs(change - w)
            if d > worst:
                worst = d
            if dw > worst_w:
                worst_w = dw
            if not math.isfinite(dw):
                worst = math.nan
                worst_w = math.nan
                break
        drift[k] = worst
        residual[k] = worst_w
        final[0, k], final[1, k], final[2, k], final[3, k] = x, y, th, g
        final[4, k], final[5, k], final[6, k] = u, thd, gd
    return final, e0, drift, residual


# ------------------------------------------------------------------------------ closed loop
# A transcription of control.control_law / advance_controller_state (see control.py for the
# derivation); the eq. (30) coefficients are probed from _speeds exactly as
# models.control_affine_terms probes models.speed_derivatives.


@njit(cache=True, inline="always")
def _switch(s, phi):
    if phi > 0.0:
        v = s / phi
        return min(1.0, max(-1.0, v))
    if s > 0.0:
        return 1.0
    if s < 0.0:
        return -1.0
    return 0.0 * s  # NaN stays NaN, as np.sign


@njit(cache=True, inline="always")
def _switch_select(s, phi):
    """:func:`_switch` as arithmetic selects (no branch, no division by a zero ``phi``): same values."""
    sat = min(1.0, max(-1.0, s / (phi if phi > 0.0 else 1.0)))
    sgn = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0 * s)
    return sat if phi > 0.0 else sgn


@njit(cache=True, inline="always")
def _control(th, g, u, thd, gd, xi, xi_d, u_d, th_d, cst, c, grav, G, k, thd_ref, g_ref, phi, limit):
    """``(tau1, tau2, udot_d, s1, s2, s3)`` as :func:`control.control_law` (controller constants ``cst``)."""
    return _control_sc(math.sin(g), math.cos(g), th, g, u, thd, gd, xi, xi_d, u_d, th_d, cst, c, grav,
                       G, k, thd_ref, g_ref, phi, limit)


@njit(cache=True, inline="always")
def _control_sc(sg, cg, th, g, u, thd, gd, xi, xi_d, u_d, th_d, cst, c, grav, G, k, thd_ref, g_ref, phi,
                limit):
    """:func:`_control` given ``sin, cos`` of gamma; written without branches (selects), so a loop
    over cases that calls it vectorises."""
    ud0, _a, gdd0 = _speeds(sg, cg, 0.0, 0.0, 0.0, cst, c, 0.0, 0.0)
    ud_th, _a, gdd_th = _speeds(sg, cg, 0.0, 1.0, 0.0, cst, c, 0.0, 0.0)
    ud_gd, _a, gdd_gd = _speeds(sg, cg, 0.0, 0.0, 1.0, cst, c, 0.0, 0.0)
    ud_tv, _a, gdd_tv = _speeds(sg, cg, 0.0, 0.0, 0.0, cst, c, 0.5, 0.5)
    _a, thdd_u, _b = _speeds(sg, cg, 1.0, 1.0, 0.0, cst, c, 0.0, 0.0)
    _a, thdd_g, _b = _speeds(sg, cg, 0.0, 1.0, 1.0, cst, c, 0.0, 0.0)
    _a, thdd_tw, _b = _speeds(sg, cg, 0.0, 0.0, 0.0, cst, c, 0.5, -0.5)
    L_u, P_u, X_u, F_u = ud_th - ud0, ud_gd - ud0, ud_tv - ud0, ud0 / grav
    L_g, P_g, X_g, F_g = gdd_th - gdd0, gdd_gd - gdd0, gdd_tv - gdd0, gdd0 / grav
    L_t, P_t, X_t = thdd_u, thdd_g, thdd_tw
    b = X_g / X_u
    a_th = L_g - b * L_u
    a_gd = P_g - b * P_u
    a_g = F_g - b * F_u
    k1, k2, k3, k4, k5, k6 = G[0, k], G[1, k], G[2, k], G[3, k], G[4, k], G[5, k]
    c1, c2, c3 = G[6, k], G[7, k], G[8, k]
    e1 = th - th_d
    e2 = thd - thd_ref
    e3 = xi - xi_d
    e4 = u - u_d
    e5 = g - g_ref
    e6 = gd
    s1 = e4 + c1 * e3
    s2 = e6 + c2 * e5
    s3 = e2 + c3 * e1
    udot_d = (-a_th * thd**2 - a_gd * gd**2 - a_g * grav + 0.0 - c2 * e6
              - k3 * _switch_select(s2, phi) - k4 * s2) / b
    tau_v = (-L_u * thd**2 - P_u * gd**2 - F_u * grav + udot_d - c1 * e4
             - k1 * _switch_select(s1, phi) - k2 * s1) / X_u
    tau_w = (-L_t * thd * u - P_t * gd * thd + 0.0 - c3 * e2 - k5 * _switch_select(s3, phi) - k6 * s3) / X_t
    tau1 = 0.5 * (tau_v + tau_w)
    tau2 = 0.5 * (tau_v - tau_w)
    clip = limit < math.inf
    tau1 = min(limit, max(-limit, tau1)) if clip else tau1
    tau2 = min(limit, max(-limit, tau2)) if clip else tau2
    return tau1, tau2, udot_d, s1, s2, s3


@njit(cache=True)
def control_batch(X, Z, Pc, Cc, G, thd_ref, g_ref, phi, limit):
    """``(6, N)``: tau1, tau2, udot_d, s1, s2, s3 of :func:`_control` for a batch (testing twin)."""
    N = X.shape[1]
    out = np.empty((6, N))
    for k in range(N):
        cst = _constants(Pc, k)
        r = _control(X[2, k], X[3, k], X[4, k], X[5, k], X[6, k], Z[0, k], Z[1, k], Z[2, k], Z[3, k],
                     cst, Cc[k], Pc[7, k], G, k, thd_ref[k], g_ref[k], phi[k], limit[k])
        for i in range(6):
            out[i, k] = r[i]
    return out


# ------------------------------------------------------------------------------ LQR
# A transcription of control.lqr.control_law: tau = -K e, e = (xi - xi_d, theta - theta_d, gamma,
# u - u_d, thetadot - thetadot_d, gammadot); K is passed flattened row-major, (12, N).


@njit(cache=True, inline="always")
def _lqr(th, g, u, thd, gd, xi, xi_d, u_d, th_d, Kg, k, thd_ref, limit):
    """``(tau1, tau2, udot_d, s1, s2, s3)`` as :func:`control.lqr.control_law` (s: NaN, udot_d: 0)."""
    e0 = xi - xi_d
    e1 = th - th_d
    e2 = g
    e3 = u - u_d
    e4 = thd - thd_ref
    e5 = gd
    tau1 = -(Kg[0, k] * e0 + Kg[1, k] * e1 + Kg[2, k] * e2 + Kg[3, k] * e3 + Kg[4, k] * e4 + Kg[5, k] * e5)
    tau2 = -(Kg[6, k] * e0 + Kg[7, k] * e1 + Kg[8, k] * e2 + Kg[9, k] * e3 + Kg[10, k] * e4 + Kg[11, k] * e5)
    if limit < math.inf:
        tau1 = min(limit, max(-limit, tau1))
        tau2 = min(limit, max(-limit, tau2))
    return tau1, tau2, 0.0, math.nan, math.nan, math.nan


@njit(cache=True)
def lqr_control_batch(X, Z, Kg, thd_ref, limit):
    """``(6, N)``: tau1, tau2, udot_d, s1, s2, s3 of :func:`_lqr` for a batch (testing twin)."""
    N = X.shape[1]
    out = np.empty((6, N))
    for k in range(N):
        r = _lqr(X[2, k], X[3, k], X[4, k], X[5, k], X[6, k], Z[0, k], Z[1, k], Z[2, k], Z[3, k],
                 Kg, k, thd_ref[k], limit[k])
        for i in range(6):
            out[i, k] = r[i]
    return out


#: Control laws of :func:`closed_loop` (its ``law`` argument).
LAW_SLIDING_MODE = 0
LAW_LQR = 1

#: Rows of the metric array closed_loop returns (batch.KERNEL_METRICS order).
N_CL_METRICS = 12


@njit(cache=True)
def closed_loop(X0, P, C, Pc, Cc, G, thd_ref, g_ref, phi, limit, dts, t_end, substeps,
                balance_tol, track_from, window, law, Kg, u_ref):
    """Digital closed loop of every case: control at each sample, ``substeps`` RK4 steps between.

    ``law`` picks the controller: :data:`LAW_SLIDING_MODE` (``Pc, Cc, G, g_ref, phi``) or
    :data:`LAW_LQR` (gains ``Kg (12, N)``, reference speed ``u_ref (N,)``); the loop, the
    reference states and the metrics are the same code for both.

    Returns the final states ``(7, N)`` and the metrics ``(12, N)`` in the order of
    ``batch.KERNEL_METRICS``, measured at every control sample; ``|gamma|`` is also kept at the
    sample ``window`` seconds before the end (``control.prior_index``).
    """
    N = X0.shape[1]
    final = np.empty((7, N))
    M = np.empty((N_CL_METRICS, N))
    for k in range(N):
        cst = _constants(P, k)
        cstc = _constants(Pc, k)
        grav = Pc[7, k]
        dt = dts[k]
        n = int(round(t_end / dt))
        h = dt / substeps
        x, y, th, g, u, thd, gd = X0[0, k], X0[1, k], X0[2, k], X0[3, k], X0[4, k], X0[5, k], X0[6, k]
        w = 0.0
        xi, xi_d, u_d, th_d = 0.0, 0.0, u, th
        if law == LAW_LQR:
            u_d = u_ref[k]
        E0 = _energy(g, u, thd, gd, cst)
        peak1 = 0.0
        peak2 = 0.0
        tv = 0.0
        p1 = 0.0
        p2 = 0.0
        last_out = -1
        err_max = 0.0
        err_sq = 0.0
        n_err = 0
        resid = 0.0
        head = 0.0
        th0 = th
        gmax = 0.0
        j_prior = max(n - int(round(window / dt)), 0)
        g_prior = 0.0
        ok = True
        for j in range(n + 1):
            t = j * dt
            if law == LAW_LQR:
                tau1, tau2, udot_d, s1, s2, s3 = _lqr(th, g, u, thd, gd, xi, xi_d, u_d, th_d, Kg, k,
                                                      thd_ref[k], limit[k])
            else:
                tau1, tau2, udot_d, s1, s2, s3 = _control(
                    th, g, u, thd, gd, xi, xi_d, u_d, th_d, cstc, Cc[k], grav, G, k, thd_ref[k], g_ref[k],
                    phi[k], limit[k],
                )
            if j < n:
                peak1 = max(peak1, abs(tau1))
                peak2 = max(peak2, abs(tau2))
                if j > 0:
                    tv += abs(tau1 - p1) + abs(tau2 - p2)
                p1 = tau1
                p2 = tau2
            if not abs(g) < balance_tol:
                last_out = j
            if t >= track_from - 1e-12:
                e = thd - thd_ref[k]
                err_max = max(err_max, abs(e))
                err_sq += e * e
                n_err += 1
            resid = max(resid, abs(_energy(g, u, thd, gd, cst) - E0 - w))
            head = max(head, abs(th - (th0 + thd_ref[k] * t)))
            gmax = max(gmax, abs(g))
            if j == j_prior:
                g_prior = abs(g)
            if j == n:
                break
            xi, xi_d, u_d, th_d = xi + dt * u, xi_d + dt * u_d, u_d + dt * udot_d, th_d + dt * thd_ref[k]
            for _ in range(substeps):
                x, y, th, g, u, thd, gd, w = _rk4(x, y, th, g, u, thd, gd, w, h, cst, C[k], tau1, tau2)
            if not (math.isfinite(g) and math.isfinite(u) and math.isfinite(thd) and math.isfinite(gd)
                    and math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
                ok = False
                break
        final[0, k], final[1, k], final[2, k], final[3, k] = x, y, th, g
        final[4, k], final[5, k], final[6, k] = u, thd, gd
        if not ok:
            for i in range(N_CL_METRICS):
                M[i, k] = math.nan
            M[8, k] = 0.0
            continue
        M[0, k] = abs(g)
        if last_out == n:
            M[1, k] = math.nan
        else:
            M[1, k] = (last_out + 1) * dt
        M[2, k] = err_max if n_err else math.nan
        M[3, k] = math.sqrt(err_sq / n_err) if n_err else math.nan
        M[4, k] = peak1
        M[5, k] = peak2
        M[6, k] = tv / (n * dt)
        M[7, k] = resid
        M[8, k] = 1.0 if abs(g) < balance_tol else 0.0
        M[9, k] = head
        M[10, k] = gmax
        M[11, k] = g_prior
    return final, M
