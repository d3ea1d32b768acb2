"""Open-loop integration of the models with ``scipy.integrate.solve_ivp``.

The right-hand side is :func:`twbr_cli.dynamics.models.rhs`; torques are constant over a run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import PARAM_KEYS, RobotParams
from ..dynamics.state import N_STATE
from .settings import IntegrationSettings, SimulationError, Trajectory, check_finite


def integrate(
    fun: Callable[[float, np.ndarray], np.ndarray],
    x0: np.ndarray,
    settings: IntegrationSettings,
    label: str,
    t_span: tuple[float, float] | None = None,
    t_eval: np.ndarray | None = None,
) -> Any:
    """``solve_ivp`` with twbr's error policy; returns the scipy solution object."""
    t0, t1 = t_span if t_span is not None else (0.0, settings.t_end)
    with np.errstate(all="ignore"):
        sol = solve_ivp(
            fun,
            (t0, t1),
            np.asarray(x0, dtype=float),
            method=settings.method,
            t_eval=t_eval,
            rtol=settings.rtol,
            atol=settings.atol,
            max_step=settings.max_step,
        )
    if not sol.success:
        t_fail = sol.t[-1] if sol.t.size else t0
        raise SimulationError(
            f"case {label!r}: integrator {settings.method} failed at t = {t_fail:.6g} s: {sol.message}"
        )
    check_finite(label, sol.t, sol.y)
    return sol


def scalar_rhs(
    params: RobotParams, tau: tuple[float, float] = (0.0, 0.0), model: Model | str | float = Model.MODIFIED
) -> Callable[[float, np.ndarray], np.ndarray]:
    """``models.rhs`` for one state and scalar parameters, with ``math`` instead of numpy.

    The same equations as :func:`twbr_cli.dynamics.models.forcing` and
    :func:`twbr_cli.dynamics.models.speed_derivatives`, term by term, with every parameter
    combination computed once: a ``solve_ivp`` call evaluates the right-hand side ~10^5
    times, and numpy's per-call overhead on 7-element arrays dominates it.
    ``tests/test_models.py::test_scalar_rhs_equals_models_rhs`` holds it to ``models.rhs``.
    """
    p = params
    c = float(models._coupling(model))
    m_ch, h, g, r_w, l = (float(v) for v in (p.m_ch, p.h, p.g, p.r_w, p.l))
    M_u, A, K, J_0 = float(p.M_u), float(p.A_gamma), float(p.K_gamma), float(p.J_0)
    I_sin, I_cos = float(p.I_xx) + m_ch * h * h, float(p.I_zz)
    mh, mgh = m_ch * h, m_ch * g * h
    tau_v = float(tau[0]) + float(tau[1])
    f_u_tau, f_th_tau = tau_v / r_w, l * (float(tau[1]) - float(tau[0])) / r_w
    sin, cos = math.sin, math.cos

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        _, _, th, ga, u, thd, gd = x.tolist()
        try:
            s, co, sin2, ct, st = sin(ga), cos(ga), sin(2.0 * ga), cos(th), sin(th)
        except ValueError:  # math.sin(inf): hand the integrator a NaN, as numpy would
            return np.full(7, math.nan)
        B = mh * co
        J = J_0 + I_sin * s * s + I_cos * co * co
        mhs = mh * s
        f_u = mhs * (gd * gd + thd * thd) + f_u_tau
        f_th = -K * sin2 * gd * thd - c * mhs * thd * u + f_th_tau
        f_g = 0.5 * K * sin2 * thd * thd + mgh * s - tau_v
        det = M_u * A - B * B
        return np.array(
            [u * ct, u * st, thd, gd, (A * f_u - B * f_g) / det, f_th / J, (M_u * f_g - B * f_u) / det]
        )

    return fun


def simulate_open_loop(
    model: Model | str,
    params: RobotParams,
    x0: np.ndarray,
    settings: IntegrationSettings = IntegrationSettings(),
    tau: tuple[float, float] = (0.0, 0.0),
    label: str = "case",
) -> Trajectory:
    """Free (or constant-torque) response of one model from ``x0``.

    Parameters
    ----------
    model : Model or str
        ``"modified"`` or ``"conventional"``.
    params : RobotParams
    x0 : array, shape (7,)
        Initial state in the layout of :mod:`twbr_cli.dynamics.state`.
    settings : IntegrationSettings
    tau : (float, float)
        Constant motor torques ``(tau1, tau2)`` [N m]; zero for the paper's free response.
    label : str
        Case name used in error messages.
    """
    model = models.as_model(model)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (N_STATE,):
        raise ValueError(f"x0 must have shape ({N_STATE},), got {x0.shape}")
    check_finite(label, np.zeros(1), x0[:, None])
    t_eval = settings.sample_times()
    coupling = model.coupling

    if all(np.ndim(getattr(params, k)) == 0 for k in PARAM_KEYS):
        fun = scalar_rhs(params, tau, coupling)
    else:

        def fun(t: float, x: np.ndarray) -> np.ndarray:
            return models.rhs(t, x, params, tau, coupling)

    sol = integrate(fun, x0, settings, label, t_eval=t_eval)
    if sol.t.size != t_eval.size:
        raise SimulationError(
            f"case {label!r}: integrator stopped at t = {sol.t[-1]:.6g} s of {settings.t_end:.6g} s"
        )
    return Trajectory(t=sol.t, states=sol.y, model=model, params=params, nfev=int(sol.nfev))
