"""Transcriptions, not derivations: :mod:`twbr_cli.dynamics.models`' docstring and the paper as printed.

:func:`models_doc_equations` (the ``M``, ``f`` that twbr's models document), :func:`eq14_printed`
(eq. 14a-c), :func:`appendix2_printed` (Appendix 2, with ``A_u = 3 m_w + m_ch``) and
:func:`eq40_printed` (the zero dynamics, eq. 40); the tests hold them against the derivation.
"""

from __future__ import annotations

from typing import Any

from ..dynamics.params import PARAM_KEYS
from ._sympy import sm
from .robot import _acc_syms, symbols


def models_doc_equations() -> tuple[Any, Any]:
    """A sympy transcription of the mass matrix and forcing in :mod:`twbr_cli.models`' docstring.

    ``f`` carries the factor ``c`` of the modified term (``c = 1`` MM, ``c = 0`` CM).
    """
    s = symbols()
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = (s[k] for k in PARAM_KEYS)
    ga, u, thd, gd, tau1, tau2, c = (
        s[k] for k in ("gamma", "u", "theta_dot", "gamma_dot", "tau1", "tau2", "c"))
    A = I_yy + m_ch * h**2
    K = I_xx + m_ch * h**2 - I_zz
    B = m_ch * h * sm.cos(ga)
    M_u = m_ch + 2 * m_w + 2 * I_1w / r_w**2
    J = 2 * I_2w + 2 * m_w * l**2 + 2 * I_1w * l**2 / r_w**2 + (I_xx + m_ch * h**2) * sm.sin(ga) ** 2 \
        + I_zz * sm.cos(ga) ** 2
    M = sm.Matrix([[M_u, 0, B], [0, J, 0], [B, 0, A]])
    f = sm.Matrix([
        m_ch * h * sm.sin(ga) * (gd**2 + thd**2) + (tau1 + tau2) / r_w,
        -K * sm.sin(2 * ga) * gd * thd - c * m_ch * h * sm.sin(ga) * thd * u + l * (tau2 - tau1) / r_w,
        K / 2 * sm.sin(2 * ga) * thd**2 + m_ch * g * h * sm.sin(ga) - (tau1 + tau2),
    ])
    return M, f


def eq14_printed() -> list[Any]:
    """Eq. (14a-c) (= eq. 29) as printed, each as ``lhs - rhs`` in plain symbols."""
    s = symbols()
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = (s[k] for k in PARAM_KEYS)
    ga, u, thd, gd, tau1, tau2 = (s[k] for k in ("gamma", "u", "theta_dot", "gamma_dot", "tau1", "tau2"))
    ud, thdd, gdd = _acc_syms()
    sg, cg = sm.sin(ga), sm.cos(ga)
    a = (3 * m_w + m_ch) * ud + h * m_ch * (gdd * cg - gd**2 * sg - thd**2 * sg) - (tau1 + tau2) / r_w
    b = (2 * (m_w * l**2 + I_2w) + I_xx * sg**2 + m_ch * h**2 * sg**2 + I_zz * cg**2 + m_w * l**2) * thdd \
        + (m_ch * h**2 + I_xx - I_zz) * sm.sin(2 * ga) * thd * gd + m_ch * h * sg * thd * u \
        - (-l / r_w * tau1 + l / r_w * tau2)
    c = (I_yy + m_ch * h**2) * gdd + m_ch * h * cg * ud - sm.Rational(1, 2) * (I_xx + m_ch * h**2 - I_zz) \
        * sm.sin(2 * ga) * thd**2 - m_ch * g * h * sg - (-tau1 - tau2)
    return [a, b, c]


def appendix2_printed() -> dict[str, Any]:
    """Appendix 2 as printed (with ``A_u = 3 m_w + m_ch``), in plain symbols."""
    s = symbols()
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = (s[k] for k in PARAM_KEYS)
    ga = s["gamma"]
    A_u = 3 * m_w + m_ch
    B_u = h * m_ch * sm.cos(ga)
    C_u = -h * m_ch * sm.sin(ga)
    A_g = I_yy + m_ch * h**2
    B_g = h * m_ch * sm.cos(ga)
    C_g = -sm.Rational(1, 2) * (I_xx + m_ch * h**2 - I_zz) * sm.sin(2 * ga)
    D_g = -h * m_ch * sm.sin(ga)
    A_th = 2 * (m_w * l**2 + I_2w) + I_xx * sm.sin(ga) ** 2 + m_ch * h**2 * sm.sin(ga) ** 2 \
        + I_zz * sm.cos(ga) ** 2 + m_w * l**2
    B_th = -m_ch * h * sm.sin(ga)
    C_th = -(m_ch * h**2 + I_xx - I_zz) * sm.sin(2 * ga)
    D_th = 1 / r_w
    den = A_u * A_g - B_u * B_g
    return {
        "Lambda_u": (-B_u * C_g - A_g * C_u) / den,
        "Psi_u": -C_u * A_g / den,
        "X_u": (A_g / r_w + B_u) / den,
        "Phi_u": B_u * D_g / den,
        "Lambda_gamma": (-C_g * A_u + B_u * C_u) / den,
        "Psi_gamma": B_g * C_u / den,
        "X_gamma": (-B_g / r_w - A_u) / den,
        "Phi_gamma": -A_u * D_g / den,
        "Lambda_theta": B_th / A_th,
        "Psi_theta": C_th / A_th,
        "X_theta": D_th / A_th,
        "_C_u_over_A_gamma": C_u / A_g,
    }


def eq40_printed() -> dict[str, Any]:
    """Eq. (40) as printed, from the printed Appendix 2 coefficients: ``{ZD_*: expr}``.

    ``gamma_ddot = (Lambda_gamma - X_gamma Lambda_u / X_u) thetadot^2 - (C_u / A_gamma) g
    + (X_gamma / X_u) u_dot_d``: no ``gammadot^2`` term.
    """
    p = appendix2_printed()
    return {
        "ZD_theta2": p["Lambda_gamma"] - p["X_gamma"] * p["Lambda_u"] / p["X_u"],
        "ZD_gamma2": sm.Integer(0),
        "ZD_g": -p["_C_u_over_A_gamma"],
        "ZD_udot": p["X_gamma"] / p["X_u"],
    }
