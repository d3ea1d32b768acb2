"""Algebra on a derived ``M vdot = f``: the modified term, the accelerations, Appendix 2's
control-affine coefficients of eq. (30) and the zero dynamics (eq. 40).

These functions take ``(M, f)`` and do not read the cache; :mod:`.cache` uses them to build
it and :mod:`.derived` reads their results from it.
"""

from __future__ import annotations

from typing import Any

from ._sympy import sm
from .robot import symbols


def modified_term_of(f: Any) -> Any:
    """The modified term in a derived forcing ``f``: minus the part of ``f_theta`` holding ``u``.

    Kane's and Lagrange's ``f_theta`` contain ``-m_ch h sin(gamma) thetadot u``; this returns
    ``m_ch h sin(gamma) thetadot u`` (the paper's sign, on the left-hand side of eq. 14b).
    """
    s = symbols()
    f_th = sm.expand(f[1])
    return -sm.simplify(sum(t for t in sm.Add.make_args(f_th) if t.has(s["u"])))


AFFINE_NAMES: tuple[str, ...] = (
    "Lambda_u", "Psi_u", "X_u", "Phi_u",
    "Lambda_gamma", "Psi_gamma", "X_gamma", "Phi_gamma",
    "Lambda_theta", "Psi_theta", "X_theta",
)

#: Coefficients of the zero dynamics (tau_v eliminated between eq. 30a and 30b, udot = u_dot_d):
#: ``gamma_ddot = ZD_theta2 thetadot^2 + ZD_gamma2 gammadot^2 + ZD_g g + ZD_udot u_dot_d``.
ZERO_DYNAMICS_NAMES: tuple[str, ...] = ("ZD_theta2", "ZD_gamma2", "ZD_g", "ZD_udot")


def _solve_accelerations(M: Any, f: Any) -> tuple[Any, Any, Any]:
    """``(udot, thetaddot, gammaddot) = M^-1 f`` (block-diagonal M), simplified."""
    det = M[0, 0] * M[2, 2] - M[0, 2] * M[2, 0]
    ud = (M[2, 2] * f[0] - M[0, 2] * f[2]) / det
    gdd = (M[0, 0] * f[2] - M[2, 0] * f[0]) / det
    thdd = f[1] / M[1, 1]
    return ud, thdd, gdd


def _tidy(expr: Any) -> Any:
    """One rational function over a common denominator (``cancel``; 6x cheaper than ``simplify``)."""
    return sm.factor_terms(sm.cancel(expr))


def _affine_from(M: Any, f: Any) -> dict[str, Any]:
    s = symbols()
    ud, thdd, gdd = _solve_accelerations(M, f)
    thd, gd, u, tau1, g = s["theta_dot"], s["gamma_dot"], s["u"], s["tau1"], s["g"]
    out = {}
    for key, e in (("u", ud), ("gamma", gdd)):
        out[f"Lambda_{key}"] = _tidy(sm.diff(e, thd, 2) / 2)
        out[f"Psi_{key}"] = _tidy(sm.diff(e, gd, 2) / 2)
        out[f"X_{key}"] = _tidy(sm.diff(e, tau1))
        out[f"Phi_{key}"] = _tidy(sm.diff(e, g))
    out["Lambda_theta"] = _tidy(sm.diff(thdd, u, thd))
    out["Psi_theta"] = _tidy(sm.diff(thdd, gd, thd))
    out["X_theta"] = _tidy(sm.diff(thdd, tau1))
    return {k: out[k] for k in AFFINE_NAMES}


def _zero_dynamics_from(affine: dict[str, Any]) -> dict[str, Any]:
    """Eliminate ``tau_v`` between (30a) and (30b) with ``udot = u_dot_d``.

    From (30a), ``tau_v = (u_dot_d - Lambda_u thd^2 - Psi_u gd^2 - Phi_u g) / X_u``; put into
    (30b): each term of (30b) loses ``X_gamma / X_u`` times its (30a) partner.
    ``tests/test_derive.py::test_zero_dynamics`` redoes the elimination with ``sympy.solve``.
    """
    ratio = affine["X_gamma"] / affine["X_u"]
    return {
        "ZD_theta2": _tidy(affine["Lambda_gamma"] - ratio * affine["Lambda_u"]),
        "ZD_gamma2": _tidy(affine["Psi_gamma"] - ratio * affine["Psi_u"]),
        "ZD_g": _tidy(affine["Phi_gamma"] - ratio * affine["Phi_u"]),
        "ZD_udot": _tidy(ratio),
    }
