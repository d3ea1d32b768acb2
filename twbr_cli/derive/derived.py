"""The derived results, read from the cache: the equations of motion (MM or CM), Appendix 2's
coefficients (symbolic and numeric) and the energy-rate identity."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from ..dynamics.params import PARAM_KEYS, RobotParams
from ._sympy import sm
from .cache import _derived
from .coefficients import ZERO_DYNAMICS_NAMES, modified_term_of
from .robot import _model_key, _speeds_syms, symbols


def equations(model: str = "modified", disc_wheels: bool = False) -> tuple[Any, Any]:
    """The derived ``(M, f)`` (Kane's, cached), for MM or CM.

    CM is the derived system without the modified term ``m_ch h sin(gamma) thetadot u``
    in the yaw equation (the part of ``f_theta`` that holds ``u``).
    ``disc_wheels=True`` substitutes ``I_1w = m_w r_w^2 / 2`` (eq. 14's convention).
    """
    d = _derived()
    M, f = d["kane_M"], d["kane_f"]
    s = symbols()
    mod = modified_term_of(f)
    if _model_key(model) == "conventional":
        f = f - sm.Matrix([0, -mod, 0])
    if disc_wheels:
        sub = {s["I_1w"]: s["m_w"] * s["r_w"] ** 2 / 2}
        M, f = M.subs(sub).applyfunc(sm.simplify), f.subs(sub)
    return M, f


def appendix2_coefficients(model: str = "modified", disc_wheels: bool = False) -> dict[str, Any]:
    """Appendix 2's coefficients of eq. (30) and the zero-dynamics terms, from the derivation.

    Parameters
    ----------
    model : "modified" or "conventional"
        CM lacks the modified term, so its ``Lambda_theta`` is 0.
    disc_wheels : bool
        Substitute ``I_1w = m_w r_w^2 / 2`` (the convention of eq. 14 and Appendix 2's
        ``A_u = 3 m_w + m_ch``).

    Returns
    -------
    dict
        ``{name: sympy expression}`` in the symbols of :func:`symbols` (``gamma`` and the
        parameters), for the names in :data:`AFFINE_NAMES` and :data:`ZERO_DYNAMICS_NAMES`,
        with ``tau_v = tau1 + tau2``, ``tau_w = tau1 - tau2`` (Sect. 3).
    """
    d = _derived()
    key = _model_key(model)
    out = dict(d[f"affine_{key}"])
    out.update({k: d[f"zero_{key}"][k] for k in ZERO_DYNAMICS_NAMES})
    if disc_wheels:
        s = symbols()
        sub = {s["I_1w"]: s["m_w"] * s["r_w"] ** 2 / 2}
        out = {k: sm.simplify(v.subs(sub)) for k, v in out.items()}
    return out


def appendix2_numeric(gamma: Any, p: RobotParams, model: str = "modified") -> dict[str, Any]:
    """Numeric values of :func:`appendix2_coefficients` (lambdified, broadcasting).

    Parameters
    ----------
    gamma : float or ndarray
        Chassis tilt [rad].
    p : RobotParams
        Fields may be arrays broadcasting with ``gamma``.
    model : "modified" or "conventional"

    Returns
    -------
    dict
        ``{name: ndarray}`` for :data:`AFFINE_NAMES` and :data:`ZERO_DYNAMICS_NAMES`.
    """
    funcs = _numeric_affine(_model_key(model))
    args = [np.asarray(gamma, dtype=float)] + [np.asarray(getattr(p, k), dtype=float) for k in PARAM_KEYS]
    shape = np.broadcast(*args).shape
    return {k: np.broadcast_to(fn(*args), shape) * 1.0 for k, fn in funcs.items()}


def energy_rate_identity(model: str = "modified") -> tuple[Any, Any]:
    """``(dE/dt, motor power)`` along the derived flow, both in plain symbols.

    ``E = 1/2 v^T M v + U`` with ``M`` and ``U`` from the derivation; along ``M vdot = f``,
    ``dE/dt = v^T f + 1/2 v^T (dM/dgamma gammadot) v + dU/dgamma gammadot``. The motor power
    is ``tau1 (phi1dot - gammadot) + tau2 (phi2dot - gammadot)`` with ``phi_i`` from eq. (8).
    """
    s = symbols()
    u, thd, gd = _speeds_syms()
    w1 = (u - s["l"] * thd) / s["r_w"]
    w2 = (u + s["l"] * thd) / s["r_w"]
    power = s["tau1"] * (w1 - gd) + s["tau2"] * (w2 - gd)
    return sm.simplify(_energy_rate_expr(model)), power


def _energy_rate_expr(model: str) -> Any:
    """``dE/dt`` along the derived flow, unsimplified (see :func:`energy_rate_identity`)."""
    s = symbols()
    M, f = equations(model)
    _, _, U = _derived_energy()
    u, thd, gd = _speeds_syms()
    ga = s["gamma"]
    vvec = sm.Matrix([u, thd, gd])
    return (vvec.T * f)[0] + (vvec.T * M.diff(ga) * vvec)[0] * gd / 2 + sm.diff(U, ga) * gd


def _derived_energy() -> tuple[Any, Any, Any]:
    """``(T, U, U)`` in plain symbols, with the constraints applied (cached)."""
    d = _derived()
    return d["T"], d["U"], d["U"]


def _lambdify(expr: Any, names: tuple[str, ...]) -> Callable[..., Any]:
    s = symbols()
    return sm.lambdify([s[n] for n in names], expr, modules="numpy")


@functools.cache
def _numeric_affine(model: str) -> dict[str, Callable[..., Any]]:
    coeffs = appendix2_coefficients(model)
    names = ("gamma",) + PARAM_KEYS
    return {k: _lambdify(v, names) for k, v in coeffs.items()}
