"""Integration of the open-loop models with ``scipy.integrate.solve_ivp``.

A solver failure or a non-finite state raises :class:`SimulationError` naming the case
and the time: a trajectory is never silently short.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from . import models
from .models import Model
from .params import PARAM_KEYS, RobotParams
from .state import N_STATE

SOLVER_METHODS: tuple[str, ...] = ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA")


class SimulationError(RuntimeError):
    """The integrator failed or the state left the finite numbers."""


@dataclass(frozen=True)
class IntegrationSettings:
    """How to integrate a case.

    Parameters
    ----------
    t_end : float
        Final time [s] (the run starts at 0).
    sample_dt : float
        Interval of the output samples [s]; the integrator's own steps are independent.
    method : str
        A ``solve_ivp`` method (DOP853 by default).
    rtol, atol : float
        Relative and absolute tolerances of the integrator.
    max_step : float
        Largest step the integrator may take [s] (``inf``: no limit).
    """

    t_end: float = 100.0
    sample_dt: float = 0.01
    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-10
    max_step: float = math.inf

    def __post_init__(self) -> None:
        if self.method not in SOLVER_METHODS:
            raise ValueError(f"method must be one of {', '.join(SOLVER_METHODS)}, got {self.method!r}")
        for key in ("t_end", "sample_dt", "rtol", "atol", "max_step"):
            value = getattr(self, key)
            if not (value > 0):
                raise ValueError(f"{key} must be positive, got {value!r}")
        if self.sample_dt > self.t_end:
            raise ValueError(f"sample_dt ({self.sample_dt}) must not exceed t_end ({self.t_end})")

    def sample_times(self) -> np.ndarray:
        """Output times ``0, sample_dt, ..., t_end`` (``t_end`` always included)."""
        n = int(math.floor(self.t_end / self.sample_dt + 1e-9))
        t = np.arange(n + 1) * self.sample_dt
        if self.t_end - t[-1] > 1e-9 * self.t_end:
            t = np.append(t, self.t_end)
        return t


@dataclass
class Trajectory:
    """A simulated response: sample times, states, and (closed loop) inputs.

    ``states`` is ``(7, n)``, component first (see :mod:`twbr_cli.state`); energies are
    computed on demand from the same mass matrix as the equations.
    """

    t: np.ndarray
    states: np.ndarray
    model: Model
    params: RobotParams
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    nfev: int = 0

    @property
    def kinetic(self) -> np.ndarray:
        return models.kinetic_energy(self.states, self.params)

    @property
    def potential(self) -> np.ndarray:
        return models.potential_energy(self.states, self.params)

    @property
    def energy(self) -> np.ndarray:
        return self.kinetic + self.potential

    @property
    def final_state(self) -> np.ndarray:
        return self.states[:, -1]


def check_finite(label: str, t: np.ndarray, states: np.ndarray) -> None:
    """Raise :class:`SimulationError` at the first sample whose state is not finite."""
    bad = ~np.all(np.isfinite(states), axis=0)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise SimulationError(f"case {label!r}: state became non-finite at t = {t[k]:.6g} s")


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

    The same equations as :func:`twbr_cli.models.forcing` and
    :func:`twbr_cli.models.speed_derivatives`, term by term, with every parameter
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
        Initial state in the layout of :mod:`twbr_cli.state`.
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
