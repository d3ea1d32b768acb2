r"""Equations of motion of the two-wheeled robot: modified (MM) and conventional (CM).

Both models share one canonical form (as in sympy.physics.mechanics / PyDy),

.. math::  \dot q = G(q)\,v, \qquad M(q)\,\dot v = f(q, v, \tau),

with coordinates ``q = (x, y, theta, gamma)``, speeds ``v = (u, theta_dot, gamma_dot)``
and kinematics ``xdot = u cos(theta)``, ``ydot = u sin(theta)``. The state layout and its
sign conventions are in :mod:`twbr_cli.dynamics.state`: ``theta`` counter-clockwise from above,
``gamma`` the tilt from the *upward* vertical, positive forward; wheel 1 is the left
wheel (at ``+l`` along the axle), ``r_w phi1dot = u - l thetadot``,
``r_w phi2dot = u + l thetadot`` (paper eq. 8). Motor torque ``tau_i`` [N m] acts on
wheel ``i`` and, reacting, on the chassis: its virtual work is ``tau_i (dphi_i - dgamma)``.

Mass matrix (``A = I_yy + m_ch h^2``, ``K = I_xx + m_ch h^2 - I_zz``, ``B = m_ch h cos g``)::

    M = [[M_u, 0,    B],        M_u  = m_ch + 2 m_w + 2 I_1w / r_w^2
         [0,   J(g), 0],        J(g) = 2 I_2w + 2 m_w l^2 + 2 I_1w l^2 / r_w^2
         [B,   0,    A]]               + (I_xx + m_ch h^2) sin^2 g + I_zz cos^2 g

Forcing::

    f_u  = m_ch h sin(g) (gdot^2 + thdot^2) + (tau1 + tau2) / r_w
    f_th = -K sin(2g) gdot thdot - c * m_ch h sin(g) thdot u + l (tau2 - tau1) / r_w
    f_g  = K/2 sin(2g) thdot^2 + m_ch g h sin(g) - (tau1 + tau2)

with ``c = 1`` in the modified model (paper eq. 14/29) and ``c = 0`` in the conventional
one: the term ``m_ch h thetadot u sin(gamma)`` is the paper's "modified term".
Eq. (14) as printed is the case ``I_1w = m_w r_w^2 / 2`` (then ``M_u = m_ch + 3 m_w`` and
``J`` holds ``3 m_w l^2``). The derivation is in :mod:`twbr_cli.derive` (Kane and Lagrange,
sympy) and ``tests/test_derive.py`` holds these functions to it.

Energy: ``T = 1/2 v^T M v`` (eq. 11 under the rolling constraints) and
``U = m_ch g h (1 + cos g)`` (eq. 12, zero with the chassis straight down). With zero torque
``dE/dt = 0`` in MM and ``dE/dt = m_ch h sin(g) thdot^2 u`` in CM; with torques, MM has
``dE/dt = tau1 (phi1dot - gdot) + tau2 (phi2dot - gdot)``.

Every function broadcasts: a state may be ``(7,)`` or ``(7, N)`` (component first) and
parameters may be arrays of shape ``(N,)``. This module imports numpy only.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import numpy as np

from .params import RobotParams
from .state import Idx


class Model(str, Enum):
    """Which equations of motion: the paper's modified model or the conventional one."""

    MODIFIED = "modified"
    CONVENTIONAL = "conventional"

    @property
    def coupling(self) -> float:
        """Factor ``c`` of the modified term ``m_ch h sin(g) thdot u`` in the yaw equation."""
        return 1.0 if self is Model.MODIFIED else 0.0

    @property
    def short(self) -> str:
        """The paper's abbreviation, MM or CM."""
        return "MM" if self is Model.MODIFIED else "CM"


def as_model(model: Model | str) -> Model:
    """``Model`` from a model or its name (``"modified"`` / ``"conventional"``, MM / CM)."""
    if isinstance(model, Model):
        return model
    aliases = {"mm": Model.MODIFIED, "cm": Model.CONVENTIONAL}
    key = str(model).strip().lower()
    if key in aliases:
        return aliases[key]
    return Model(key)


def _coupling(model: Model | str | float | np.ndarray) -> Any:
    if isinstance(model, (Model, str)):
        return as_model(model).coupling
    return model  # a number or an array of 0/1 factors, for mixed batches


def mass_matrix_entries(gamma: Any, p: RobotParams) -> tuple[Any, Any, Any, Any]:
    """Non-zero entries of ``M``: ``(M_u, B, J, A)`` with ``M[0,2] = M[2,0] = B``.

    Parameters
    ----------
    gamma : float or ndarray
        Chassis tilt [rad].
    p : RobotParams

    Returns
    -------
    M_u [kg], B = m_ch h cos(gamma) [kg m], J(gamma) [kg m^2], A = I_yy + m_ch h^2 [kg m^2]
    """
    s, c = np.sin(gamma), np.cos(gamma)
    B = p.m_ch * p.h * c
    J = p.J_0 + (p.I_xx + p.m_ch * p.h**2) * s**2 + p.I_zz * c**2
    M_u = p.M_u + 0.0 * gamma
    A = p.A_gamma + 0.0 * gamma
    return M_u, B, J, A


def mass_matrix(state: np.ndarray, p: RobotParams) -> np.ndarray:
    """The 3x3 mass matrix over the speeds ``(u, theta_dot, gamma_dot)``, shape ``(3, 3, ...)``."""
    M_u, B, J, A = mass_matrix_entries(np.asarray(state)[Idx.gamma], p)
    zero = 0.0 * B
    return np.array([[M_u, zero, B], [zero, J, zero], [B, zero, A]])


def forcing(
    state: np.ndarray,
    p: RobotParams,
    tau1: Any = 0.0,
    tau2: Any = 0.0,
    model: Model | str | float = Model.MODIFIED,
) -> tuple[Any, Any, Any]:
    """Right-hand side ``f = (f_u, f_theta, f_gamma)`` of ``M vdot = f`` [N, N m, N m]."""
    g_ = state[Idx.gamma]
    u, thd, gd = state[Idx.u], state[Idx.theta_dot], state[Idx.gamma_dot]
    s = np.sin(g_)
    mhs = p.m_ch * p.h * s
    K = p.K_gamma
    sin2 = np.sin(2.0 * g_)
    tau_v = tau1 + tau2
    f_u = mhs * (gd**2 + thd**2) + tau_v / p.r_w
    f_th = -K * sin2 * gd * thd - _coupling(model) * mhs * thd * u + p.l * (tau2 - tau1) / p.r_w
    f_g = 0.5 * K * sin2 * thd**2 + p.m_ch * p.g * p.h * s - tau_v
    return f_u, f_th, f_g


def speed_derivatives(
    state: np.ndarray,
    p: RobotParams,
    tau1: Any = 0.0,
    tau2: Any = 0.0,
    model: Model | str | float = Model.MODIFIED,
) -> tuple[Any, Any, Any]:
    """``(udot, theta_ddot, gamma_ddot)``: ``M^-1 f``, solved in closed form.

    ``M`` is block diagonal: yaw alone, and the 2x2 (u, gamma) block with determinant
    ``M_u A - B^2 > 0`` (positive definite for positive parameters).
    """
    M_u, B, J, A = mass_matrix_entries(state[Idx.gamma], p)
    f_u, f_th, f_g = forcing(state, p, tau1, tau2, model)
    det = M_u * A - B * B
    udot = (A * f_u - B * f_g) / det
    gdd = (M_u * f_g - B * f_u) / det
    thdd = f_th / J
    return udot, thdd, gdd


def rhs(
    t: float,
    state: np.ndarray,
    p: RobotParams,
    tau: tuple[Any, Any] = (0.0, 0.0),
    model: Model | str | float = Model.MODIFIED,
) -> np.ndarray:
    """State derivative ``d(state)/dt``, same shape as ``state``.

    A pure function ``rhs(t, x, params, tau)`` for ``solve_ivp``; ``tau = (tau1, tau2)``
    is held constant over the call (zero-order hold in closed loop).
    """
    state = np.asarray(state, dtype=float)
    udot, thdd, gdd = speed_derivatives(state, p, tau[0], tau[1], model)
    th = state[Idx.theta]
    u = state[Idx.u]
    return np.array([
        u * np.cos(th),
        u * np.sin(th),
        state[Idx.theta_dot],
        state[Idx.gamma_dot],
        udot,
        thdd,
        gdd,
    ])


def kinetic_energy(state: np.ndarray, p: RobotParams) -> Any:
    """``T = 1/2 v^T M v`` [J], from the same mass matrix as the equations."""
    M_u, B, J, A = mass_matrix_entries(state[Idx.gamma], p)
    u, thd, gd = state[Idx.u], state[Idx.theta_dot], state[Idx.gamma_dot]
    return 0.5 * M_u * u**2 + B * u * gd + 0.5 * A * gd**2 + 0.5 * J * thd**2


def potential_energy(state: np.ndarray, p: RobotParams) -> Any:
    """``U = m_ch g h (1 + cos gamma)`` [J] (eq. 12): zero with the chassis straight down."""
    return p.m_ch * p.g * p.h * (1.0 + np.cos(state[Idx.gamma]))


def total_energy(state: np.ndarray, p: RobotParams) -> Any:
    """``E = T + U`` [J]."""
    return kinetic_energy(state, p) + potential_energy(state, p)


def modified_term(state: np.ndarray, p: RobotParams) -> Any:
    """The paper's modified term ``m_ch h sin(gamma) thetadot u`` [N m]."""
    return p.m_ch * p.h * np.sin(state[Idx.gamma]) * state[Idx.theta_dot] * state[Idx.u]


def wheel_rates(state: np.ndarray, p: RobotParams) -> tuple[Any, Any]:
    """``(phi1dot, phi2dot)`` [rad/s] from the rolling constraints (eq. 8)."""
    u, thd = state[Idx.u], state[Idx.theta_dot]
    return (u - p.l * thd) / p.r_w, (u + p.l * thd) / p.r_w


def motor_power(state: np.ndarray, p: RobotParams, tau1: Any, tau2: Any) -> Any:
    """Power the motors put in [W]: ``tau1 (phi1dot - gdot) + tau2 (phi2dot - gdot)``."""
    w1, w2 = wheel_rates(state, p)
    gd = state[Idx.gamma_dot]
    return tau1 * (w1 - gd) + tau2 * (w2 - gd)


def energy_rate(
    state: np.ndarray,
    p: RobotParams,
    tau1: Any = 0.0,
    tau2: Any = 0.0,
    model: Model | str | float = Model.MODIFIED,
) -> Any:
    """``dE/dt`` [W] along the model's own flow, computed from the model (not a formula).

    Used by the tests against the identities ``motor_power`` (MM) and
    ``motor_power + m_ch h sin(g) thdot^2 u`` (CM).
    """
    M_u, B, J, A = mass_matrix_entries(state[Idx.gamma], p)
    udot, thdd, gdd = speed_derivatives(state, p, tau1, tau2, model)
    u, thd, gd = state[Idx.u], state[Idx.theta_dot], state[Idx.gamma_dot]
    g_ = state[Idx.gamma]
    # dT/dt = v^T M vdot + 1/2 v^T (dM/dt) v, with dB/dt = -m h sin g gd, dJ/dt = K sin 2g gd.
    vMvdot = u * (M_u * udot + B * gdd) + thd * J * thdd + gd * (B * udot + A * gdd)
    half_vMdotv = -p.m_ch * p.h * np.sin(g_) * gd * u * gd + 0.5 * p.K_gamma * np.sin(2 * g_) * gd * thd**2
    dU = -p.m_ch * p.g * p.h * np.sin(g_) * gd
    return vMvdot + half_vMdotv + dU


#: Names of the control-affine coefficients of eq. (30), in the paper's notation.
AFFINE_TERMS: tuple[str, ...] = (
    "Lambda_u", "Psi_u", "X_u", "Phi_u",
    "Lambda_gamma", "Psi_gamma", "X_gamma", "Phi_gamma",
    "Lambda_theta", "Psi_theta", "X_theta",
)


def control_affine_terms(
    gamma: Any, p: RobotParams, model: Model | str | float = Model.MODIFIED
) -> dict[str, Any]:
    r"""Coefficients of the paper's control-affine form (eq. 30), from this model itself.

    .. math::
        \dot u = \Lambda_u \dot\theta^2 + \Psi_u \dot\gamma^2 + X_u \tau_v + \Phi_u g \\
        \ddot\gamma = \Lambda_\gamma \dot\theta^2 + \Psi_\gamma \dot\gamma^2 + X_\gamma \tau_v
                      + \Phi_\gamma g \\
        \ddot\theta = \Lambda_\theta \dot\theta u + \Psi_\theta \dot\gamma \dot\theta + X_\theta \tau_w

    with ``tau_v = tau1 + tau2`` and ``tau_w = tau1 - tau2`` (the paper's definitions).

    No formula is copied from Appendix 2: each coefficient is read off
    :func:`speed_derivatives` by probing the equations with unit speeds and torques at the
    given tilt. The equations are affine in ``(thdot^2, gdot^2, tau_v, g)`` for fixed
    ``gamma`` (and the yaw equation in ``thdot u``, ``gdot thdot``, ``tau_w``), so the probes
    are exact to rounding and stay consistent with whatever :func:`forcing` says; a CM
    controller gets ``Lambda_theta = 0`` because its model lacks the modified term.
    ``tests/test_derive.py`` checks them against the symbolic derivation.

    Returns
    -------
    dict
        ``{name: value}`` for the names in :data:`AFFINE_TERMS`, broadcast like ``gamma``.
    """
    gamma = np.asarray(gamma, dtype=float)
    zero = np.zeros_like(gamma)
    one = np.ones_like(gamma)

    def probe(u: Any = zero, thd: Any = zero, gd: Any = zero, tau1: Any = zero, tau2: Any = zero):
        state = np.array([zero, zero, zero, gamma, u, thd, gd])
        return speed_derivatives(state, p, tau1, tau2, model)

    ud0, _, gdd0 = probe()  # gravity alone: Phi g
    ud_th, _, gdd_th = probe(thd=one)
    ud_gd, _, gdd_gd = probe(gd=one)
    ud_tv, _, gdd_tv = probe(tau1=0.5 * one, tau2=0.5 * one)
    _, thdd_u, _ = probe(u=one, thd=one)
    _, thdd_g, _ = probe(thd=one, gd=one)
    _, thdd_tw, _ = probe(tau1=0.5 * one, tau2=-0.5 * one)
    return {
        "Lambda_u": ud_th - ud0,
        "Psi_u": ud_gd - ud0,
        "X_u": ud_tv - ud0,
        "Phi_u": ud0 / p.g,
        "Lambda_gamma": gdd_th - gdd0,
        "Psi_gamma": gdd_gd - gdd0,
        "X_gamma": gdd_tv - gdd0,
        "Phi_gamma": gdd0 / p.g,
        "Lambda_theta": thdd_u,
        "Psi_theta": thdd_g,
        "X_theta": thdd_tw,
    }
