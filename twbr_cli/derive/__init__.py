r"""Symbolic derivation of the equations of motion, by Kane's and by Lagrange's method.

The robot is built from the paper's kinematics (Sect. 2.1, Appendix 1) with
:mod:`sympy.physics.mechanics`:

- ``N`` is the inertial frame ``X_0 Y_0 Z_0``; ``F1`` (``X_1 Y_1 Z_1``, eq. 47) is ``N`` turned by
  ``theta`` about ``Z_0``, with origin ``O`` at ``(x, y, r_w)``, the axle midpoint;
- ``C`` (``X_2ch Y_2ch Z_2ch`` = ``X_3ch ...`` directions, eq. 48) is ``F1`` turned by ``gamma`` about
  ``Y_1``; the chassis centre of mass ``G`` is ``h`` along ``Z_3ch`` from ``O`` (eq. 49);
- wheel ``i`` is a disc centred ``+l Y_1`` (wheel 1, left) or ``-l Y_1`` (wheel 2, right) from ``O``,
  its frame ``W_i`` turned by ``phi_i`` about ``Y_1`` (positive ``phi_i``: rolling forward);
  spin inertia ``I_1w`` about the axle, ``I_2w`` about any diameter;
- loads: gravity on the three bodies; motor torque ``tau_i Y_1`` on wheel ``i`` and its
  reaction ``-(tau1 + tau2) Y_1`` on the chassis.

The no-slip constraints (eq. 8) are not typed in: they are the velocity of each wheel's
material point at the ground contact, set to zero (:func:`contact_constraints`), and
:func:`table1_constraints` checks them against the paper's Table 1.

Kane's method uses the speeds ``(u, v, omega_theta, omega_gamma, omega_1, omega_2)`` with
``xdot = u cos(theta) - v sin(theta)``, ``ydot = u sin(theta) + v cos(theta)``; the rolling
constraints make ``(v, omega_1, omega_2)`` dependent speeds. Lagrange's method uses the six
coordinates ``(x, y, theta, gamma, phi1, phi2)``, ``L = T - U`` and one multiplier per
constraint (eq. 9, with the ``f_ij`` of Table 1, the multipliers signed as in eq. 9); its six
equations are projected on the admissible motions ``qdot = S(q) (u, thetadot, gammadot)``,
which removes the multipliers. Both end in ``M(gamma) vdot = f`` over
``v = (u, thetadot, gammadot)``, the canonical form of :mod:`twbr_cli.models`.

Everything slow (the two derivations, the simplifications, Appendix 2: ~9 s) is cached as
``srepr`` text in ``$XDG_CACHE_HOME/twbr`` (default ``~/.cache/twbr``), in a file whose
name holds a hash of this module's source and the sympy version, so a stale cache cannot
be read (a corrupt one is rebuilt). Set ``TWBR_NO_CACHE=1`` to bypass it. The cache holds
the derived expressions only; ``tests/test_derive.py`` also redoes both derivations from
scratch and compares them with it.

Public functions: :func:`derive_kane`, :func:`derive_lagrange` (``-> (M, f)``),
:func:`equations` (cached, MM or CM), :func:`appendix2_coefficients` /
:func:`appendix2_numeric` (eq. 30 and the zero dynamics), :func:`energy_rate_identity`,
:func:`contact_forces` / :func:`contact_forces_numeric` (the ground's forces on the wheels,
Newton-Euler; in process memory only, ~8 s), :func:`check_models` and :func:`render_equations`
(``twbr derive``).

This module needs sympy (the ``derive`` extra: ``pip install twbr[derive]``); the rest of
twbr does not import it.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics import models
from ..dynamics.models import as_model
from ..dynamics.params import PARAM_KEYS, RobotParams
from ..dynamics.state import Idx
from ..errors import InputError, TwbrError

try:  # sympy is the optional extra ``derive``
    import sympy as sm
    import sympy.physics.mechanics as me
except ImportError:  # pragma: no cover - exercised only without sympy
    sm = None
    me = None

#: ``twbr derive --check`` passes when the largest relative residual is below this.
CHECK_TOLERANCE = 1e-10


class SympyMissing(TwbrError):
    """sympy is not installed: the derivation needs the ``derive`` extra."""

    exit_code = 1


def _require_sympy() -> None:
    if sm is None:
        raise SympyMissing("twbr derive needs sympy: install it with  pip install 'twbr[derive]'")


# --------------------------------------------------------------------------------------------
# Symbols
# --------------------------------------------------------------------------------------------


@functools.cache
def symbols() -> dict[str, Any]:
    """Plain sympy symbols of the reduced equations.

    Keys: the parameter names of :data:`twbr_cli.params.PARAM_KEYS` (positive symbols),
    ``gamma, u, theta_dot, gamma_dot`` (the state), ``u_dot, theta_ddot, gamma_ddot``
    (the accelerations), ``tau1, tau2`` (motor torques [N m]), ``c`` (the factor of the
    modified term: 1 for MM, 0 for CM), ``u_dot_d`` (desired acceleration of eq. 40).
    """
    _require_sympy()
    out: dict[str, Any] = {k: sm.Symbol(k, positive=True) for k in PARAM_KEYS}
    for name in ("gamma", "u", "theta_dot", "gamma_dot", "u_dot", "theta_ddot", "gamma_ddot",
                 "tau1", "tau2", "c", "u_dot_d"):
        out[name] = sm.Symbol(name, real=True)
    return out


def _speeds_syms() -> tuple[Any, Any, Any]:
    s = symbols()
    return s["u"], s["theta_dot"], s["gamma_dot"]


def _acc_syms() -> tuple[Any, Any, Any]:
    s = symbols()
    return s["u_dot"], s["theta_ddot"], s["gamma_ddot"]


# --------------------------------------------------------------------------------------------
# The multibody model (Sect. 2.1)
# --------------------------------------------------------------------------------------------


class Robot:
    """The robot built from the paper's frames: bodies, loads, coordinates and speeds.

    Attributes are sympy.physics.mechanics objects: frames ``N, F1, C, W1, W2``, points
    ``O`` (axle midpoint), ``G`` (chassis centre of mass), ``c1, c2`` (wheel centres),
    ``k1, k2`` (wheel material points at the contact), bodies ``chassis, wheel1, wheel2``,
    ``q`` (coordinates), ``qd`` (their derivatives), Kane's speeds ``speeds`` and
    ``kd_eqs``, gravity and torque ``loads``.
    """

    def __init__(self) -> None:
        _require_sympy()
        s = symbols()
        m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = (s[k] for k in PARAM_KEYS)
        tau1, tau2 = s["tau1"], s["tau2"]
        x, y, th, ga, p1, p2 = me.dynamicsymbols("x y theta gamma phi1 phi2")
        u, v, wth, wg, w1, w2 = me.dynamicsymbols("u v omega_theta omega_gamma omega_1 omega_2")
        self.q = [x, y, th, ga, p1, p2]
        self.qd = [q.diff(me.dynamicsymbols._t) for q in self.q]
        self.speeds = [u, v, wth, wg, w1, w2]
        N = me.ReferenceFrame("N")
        F1 = N.orientnew("F1", "Axis", (th, N.z))  # eq. (47)
        C = F1.orientnew("C", "Axis", (ga, F1.y))  # eq. (48)
        W1 = F1.orientnew("W1", "Axis", (p1, F1.y))
        W2 = F1.orientnew("W2", "Axis", (p2, F1.y))
        No = me.Point("N_o")
        No.set_vel(N, 0)
        O = No.locatenew("O", x * N.x + y * N.y + r_w * N.z)
        O.set_vel(N, O.pos_from(No).dt(N))
        G = O.locatenew("G", h * C.z)  # eq. (49)
        G.v2pt_theory(O, N, C)
        c1 = O.locatenew("c1", l * F1.y)
        c1.v2pt_theory(O, N, F1)
        c2 = O.locatenew("c2", -l * F1.y)
        c2.v2pt_theory(O, N, F1)
        k1 = c1.locatenew("k1", -r_w * N.z)
        k1.v2pt_theory(c1, N, W1)
        k2 = c2.locatenew("k2", -r_w * N.z)
        k2.v2pt_theory(c2, N, W2)
        self.N, self.F1, self.C, self.W1, self.W2 = N, F1, C, W1, W2
        self.No, self.O, self.G, self.c1, self.c2, self.k1, self.k2 = No, O, G, c1, c2, k1, k2
        self.chassis = me.RigidBody("chassis", G, C, m_ch, (me.inertia(C, I_xx, I_yy, I_zz), G))
        self.wheel1 = me.RigidBody("wheel1", c1, W1, m_w, (me.inertia(W1, I_2w, I_1w, I_2w), c1))
        self.wheel2 = me.RigidBody("wheel2", c2, W2, m_w, (me.inertia(W2, I_2w, I_1w, I_2w), c2))
        self.bodies = [self.chassis, self.wheel1, self.wheel2]
        self.gravity = [(G, -m_ch * g * N.z), (c1, -m_w * g * N.z), (c2, -m_w * g * N.z)]
        self.torques = [(W1, tau1 * F1.y), (W2, tau2 * F1.y), (C, -(tau1 + tau2) * F1.y)]
        self.kd_eqs = [
            self.qd[0] - (u * sm.cos(th) - v * sm.sin(th)),
            self.qd[1] - (u * sm.sin(th) + v * sm.cos(th)),
            self.qd[2] - wth,
            self.qd[3] - wg,
            self.qd[4] - w1,
            self.qd[5] - w2,
        ]
        self.qd_to_speeds = sm.solve(self.kd_eqs, self.qd, dict=True)[0]

    def to_plain(self, expr: Any) -> Any:
        """Replace the time functions ``gamma(t), u(t), omega_theta(t), ...`` (and their
        derivatives) by the plain symbols of :func:`symbols`."""
        s = symbols()
        t = me.dynamicsymbols._t
        u, v, wth, wg, w1, w2 = self.speeds
        ga = self.q[3]
        rep = {
            u.diff(t): s["u_dot"], wth.diff(t): s["theta_ddot"], wg.diff(t): s["gamma_ddot"],
            ga.diff(t, 2): s["gamma_ddot"], self.q[2].diff(t, 2): s["theta_ddot"],
            ga.diff(t): s["gamma_dot"], self.q[2].diff(t): s["theta_dot"],
            u: s["u"], wth: s["theta_dot"], wg: s["gamma_dot"], ga: s["gamma"],
        }
        return sm.sympify(expr).subs(rep)


@functools.cache
def build_robot() -> Robot:
    """The robot of Sect. 2.1 (built once per process)."""
    return Robot()


def contact_constraints(robot: Robot | None = None) -> dict[str, Any]:
    """Velocities of the wheels' material points at the ground, in ``F1``, in Kane's speeds.

    Returns ``{"k1_x", "k1_y", "k1_z", "k2_x", "k2_y", "k2_z"}``. No slip (eq. 8) sets them
    to zero: ``k1_y = k2_y = v`` (no side slip, the same for both wheels), ``k1_z = k2_z = 0``
    identically, ``k1_x = u - l omega_theta - r_w omega_1`` and
    ``k2_x = u + l omega_theta - r_w omega_2``.
    """
    robot = robot or build_robot()
    out = {}
    for name, point in (("k1", robot.k1), ("k2", robot.k2)):
        vel = point.vel(robot.N).subs(robot.qd_to_speeds).express(robot.F1)
        for axis, unit in (("x", robot.F1.x), ("y", robot.F1.y), ("z", robot.F1.z)):
            out[f"{name}_{axis}"] = sm.simplify(vel.dot(unit))
    return out


def table1_constraints(robot: Robot | None = None) -> Any:
    """The paper's Table 1: ``f_ij`` as a 6x3 matrix over ``(x, y, theta, phi1, phi2, gamma)``.

    The constraints are ``sum_i f_ij qdot_i = 0`` (eq. 10) for ``j = 1, 2, 3``.
    """
    _require_sympy()
    robot = robot or build_robot()
    s = symbols()
    th = robot.q[2]
    l, r_w = s["l"], s["r_w"]
    return sm.Matrix([
        [-sm.sin(th), -sm.cos(th), -sm.cos(th)],
        [sm.cos(th), -sm.sin(th), -sm.sin(th)],
        [0, l, -l],
        [0, r_w, 0],
        [0, 0, r_w],
        [0, 0, 0],
    ])


#: Table 1's coordinate order, as indices into ``Robot.q = (x, y, theta, gamma, phi1, phi2)``.
TABLE1_ORDER = (0, 1, 2, 4, 5, 3)


def table1_qdot_constraints(robot: Robot | None = None) -> list[Any]:
    """Table 1's three constraints ``sum_i f_ij qdot_i`` (eq. 10), in Robot.q's derivatives."""
    robot = robot or build_robot()
    f = table1_constraints(robot)
    qd = [robot.qd[i] for i in TABLE1_ORDER]
    return [sum(f[i, j] * qd[i] for i in range(6)) for j in range(3)]


def admissible_motions(robot: Robot | None = None) -> Any:
    """``S(q)`` with ``qdot = S (u, thetadot, gammadot)``, the motions eq. (8) allows, 6x3."""
    _require_sympy()
    robot = robot or build_robot()
    s = symbols()
    th = robot.q[2]
    r_w, l = s["r_w"], s["l"]
    return sm.Matrix([
        [sm.cos(th), 0, 0],
        [sm.sin(th), 0, 0],
        [0, 1, 0],
        [0, 0, 1],
        [1 / r_w, -l / r_w, 0],
        [1 / r_w, l / r_w, 0],
    ])


# --------------------------------------------------------------------------------------------
# The two derivations
# --------------------------------------------------------------------------------------------


def derive_kane(robot: Robot | None = None) -> tuple[Any, Any]:
    """Kane's equations with the rolling constraints as velocity constraints.

    Returns
    -------
    M, f : sympy.Matrix
        3x3 and 3x1, ``M vdot = f`` over ``v = (u, thetadot, gammadot)`` in plain symbols;
        the dependent accelerations (``omega_1dot``, ...) are eliminated with the
        differentiated constraints and the dependent speeds replaced by their values.
    """
    robot = robot or build_robot()
    u, v, wth, wg, w1, w2 = robot.speeds
    cons = contact_constraints(robot)
    vc = [cons["k1_x"], cons["k1_y"], cons["k2_x"]]
    km = me.KanesMethod(
        robot.N, q_ind=robot.q, u_ind=[u, wth, wg], kd_eqs=robot.kd_eqs,
        u_dependent=[v, w1, w2], velocity_constraints=vc,
    )
    km.kanes_equations(robot.bodies, robot.gravity + robot.torques)
    Mfull, ffull = km.mass_matrix, km.forcing  # rows: 3 dynamic + 3 differentiated constraints
    n = 3
    M_d_i, M_d_d = Mfull[:n, :n], Mfull[:n, n:]
    M_c_i, M_c_d = Mfull[n:, :n], Mfull[n:, n:]
    f_d, f_c = ffull[:n, :], ffull[n:, :]
    # udep_dot = M_c_d^-1 (f_c - M_c_i uind_dot)
    inv = M_c_d.inv()
    M = M_d_i - M_d_d * inv * M_c_i
    f = f_d - M_d_d * inv * f_c
    dep = sm.solve(vc, [v, w1, w2], dict=True)[0]
    M = M.subs(dep).applyfunc(lambda e: sm.simplify(robot.to_plain(e)))
    f = f.subs(dep).applyfunc(lambda e: sm.simplify(robot.to_plain(e)))
    return M, f


def lagrangian(robot: Robot | None = None) -> tuple[Any, Any, Any]:
    """``(L, T, U)`` in the coordinates and their derivatives.

    ``T`` is the bodies' kinetic energy (compare eq. 11) and ``U`` their gravitational
    potential energy from the geometry (eq. 12 up to a constant).
    """
    robot = robot or build_robot()
    T = me.kinetic_energy(robot.N, *robot.bodies)
    # sum of weight x height over the bodies: m_ch g (r_w + h cos gamma) + 2 m_w g r_w
    U = sm.simplify(sum(force.dot(-robot.N.z) * point.pos_from(robot.No).dot(robot.N.z)
                        for point, force in robot.gravity))
    return T - U, T, U


def derive_lagrange_full(robot: Robot | None = None) -> tuple[Any, Any, Any]:
    """Lagrange's equations with multipliers (eq. 9), one per Table 1 constraint.

    Returns
    -------
    eom : sympy.Matrix
        The six equations ``d/dt dL/dqdot - dL/dq - Q - sum_j lambda_j f_ij = 0`` in the
        order of ``Robot.q`` ``(x, y, theta, gamma, phi1, phi2)``.
    lam : sympy.Matrix
        The multipliers ``(lambda_1, lambda_2, lambda_3)``, signed as in eq. (9).
    lm : LagrangesMethod
    """
    robot = robot or build_robot()
    L, _, _ = lagrangian(robot)
    # LagrangesMethod writes ... = Q - (d coneq/d qdot)^T lambda; give it -f so that
    # the multipliers enter as + sum_j lambda_j f_ij, as in eq. (9).
    coneqs = [-c for c in table1_qdot_constraints(robot)]
    lm = me.LagrangesMethod(L, robot.q, forcelist=robot.torques, frame=robot.N, nonhol_coneqs=coneqs)
    eom = lm.form_lagranges_equations()
    return eom, lm.lam_vec, lm


def derive_lagrange(robot: Robot | None = None) -> tuple[Any, Any]:
    """Lagrange's equations reduced to the speeds ``(u, thetadot, gammadot)``.

    The six equations with multipliers (:func:`derive_lagrange_full`) are projected with
    ``S^T`` (:func:`admissible_motions`); ``S^T`` times the constraint matrix is zero, so the
    multipliers drop out, and ``qddot = S vdot + Sdot v``.

    Returns
    -------
    M, f : sympy.Matrix
        3x3 and 3x1, ``M vdot = f``, plain symbols.
    """
    robot = robot or build_robot()
    eom, lam, lm = derive_lagrange_full(robot)
    t = me.dynamicsymbols._t
    S = admissible_motions(robot)
    u, v, wth, wg, w1, w2 = robot.speeds
    vvec = sm.Matrix([u, wth, wg])
    qdd = S * vvec.diff(t) + S.diff(t) * vvec
    qd_sub = dict(zip(robot.qd, S * vvec))
    qdd_sub = dict(zip([q.diff(t, 2) for q in robot.q], qdd))
    eom_r = (S.T * eom).subs(qdd_sub).subs(qd_sub).subs(qd_sub)
    if any(sm.simplify(e.diff(lmb)) != 0 for e in eom_r for lmb in lam):
        raise AssertionError("multipliers did not drop out of the projected Lagrange equations")
    eom_r = eom_r.subs(dict.fromkeys(lam, 0))
    acc = list(_acc_syms())
    eom_p = eom_r.applyfunc(robot.to_plain)
    M = eom_p.jacobian(acc).applyfunc(sm.simplify)
    f = (-eom_p.subs(dict.fromkeys(acc, 0))).applyfunc(sm.simplify)
    return M, f


# --------------------------------------------------------------------------------------------
# Transcriptions: models.py's docstring and the paper as printed
# --------------------------------------------------------------------------------------------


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


def modified_term_of(f: Any) -> Any:
    """The modified term in a derived forcing ``f``: minus the part of ``f_theta`` holding ``u``.

    Kane's and Lagrange's ``f_theta`` contain ``-m_ch h sin(gamma) thetadot u``; this returns
    ``m_ch h sin(gamma) thetadot u`` (the paper's sign, on the left-hand side of eq. 14b).
    """
    s = symbols()
    f_th = sm.expand(f[1])
    return -sm.simplify(sum(t for t in sm.Add.make_args(f_th) if t.has(s["u"])))


def _model_key(model: Any) -> str:
    return as_model(model).value


# --------------------------------------------------------------------------------------------
# Appendix 2: the control-affine coefficients of eq. (30), and the zero dynamics (eq. 40)
# --------------------------------------------------------------------------------------------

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


# --------------------------------------------------------------------------------------------
# Energy
# --------------------------------------------------------------------------------------------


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


# --------------------------------------------------------------------------------------------
# Ground contact forces (Newton-Euler on the bodies of Sect. 2.1)
# --------------------------------------------------------------------------------------------

#: The contact-force unknowns, in :class:`twbr_cli.models.ContactForces` order.
CONTACT_NAMES: tuple[str, ...] = ("N1", "N2", "F_x1", "F_x2", "F_y")


def _along_motion(robot: Robot, expr: Any) -> Any:
    """``expr`` (a sympy expression or vector in ``qdot``) with Kane's speeds put in and the
    rolling constraints applied (``v = 0``, ``r_w omega_i = u -+ l omega_theta``)."""
    s = symbols()
    u, v, wth, wg, w1, w2 = robot.speeds
    dep = {v: 0, w1: (u - s["l"] * wth) / s["r_w"], w2: (u + s["l"] * wth) / s["r_w"]}
    return expr.subs(robot.qd_to_speeds).subs(dep)


@functools.cache
def contact_forces() -> tuple[dict[str, Any], dict[str, Any]]:
    r"""The ground's forces on the wheels along a motion, by Newton-Euler (sympy).

    Each wheel ``i`` gets an unknown force ``F_xi F1.x + F_yi F1.y + N_i F1.z`` at its contact
    point ``k_i`` (the lowest point of the disc). The accelerations of the bodies' mass centres
    and the rates of their angular momenta come from :class:`Robot`'s kinematics along a
    motion that keeps the rolling constraints (eq. 8), in terms of the state
    ``(gamma, u, thetadot, gammadot)`` and the accelerations ``(udot, thetaddot, gammaddot)``.
    Eight equations:

    - the whole robot's momentum, ``sum_b m_b a_b = F_1 + F_2 + gravity`` (3);
    - the whole robot's moment about the axle midpoint ``O``,
      ``sum_b (r_b - r_O) x m_b a_b + dH_b/dt = sum (r - r_O) x F`` (3); the motor torques are
      internal and cancel;
    - each wheel about its axle (``F1.y``): the joint carries no moment along its axis, so
      ``dH_wi/dt . y = tau_i + ((k_i - c_i) x F_i) . y`` (2).

    Only ``F_y1 + F_y2`` enters (the lateral split is statically indeterminate; checked here),
    so there are five unknowns. Four of the equations (vertical and lateral momentum, the roll
    moment, the two wheel spins: five in all) give them; the remaining three (forward momentum,
    pitch and yaw moments) are the equations of motion: they vanish for MM's accelerations
    (``tests/test_contact.py``), and for CM the yaw residual is the missing modified term.

    Returns
    -------
    forces : dict
        ``{name: expr}`` for :data:`CONTACT_NAMES` [N], in the plain symbols of
        :func:`symbols` (state, accelerations ``u_dot, theta_ddot, gamma_ddot``, torques).
    residuals : dict
        ``{"forward", "pitch", "yaw"}``: the three other equations, ``kinetic - external``
        with these forces put in (zero along a physical motion).
    """
    robot = build_robot()
    s = symbols()
    F1, N = robot.F1, robot.N
    Nf1, Nf2, Fx1, Fx2, Fy1, Fy2 = sm.symbols("N1 N2 F_x1 F_x2 F_y1 F_y2", real=True)
    F_y = sm.Symbol("F_y", real=True)
    contact = [(robot.k1, Fx1 * F1.x + Fy1 * F1.y + Nf1 * F1.z),
               (robot.k2, Fx2 * F1.x + Fy2 * F1.y + Nf2 * F1.z)]
    external = robot.gravity + contact

    def rate(vec: Any) -> Any:
        """d/dt in N of a vector along the motion, constraints applied again afterwards."""
        return _along_motion(robot, _along_motion(robot, vec).dt(N))

    kinetic_p = 0 * N.x
    kinetic_h = 0 * N.x
    for body in robot.bodies:
        acc = rate(body.masscenter.vel(N))
        kinetic_p += body.mass * acc
        kinetic_h += body.masscenter.pos_from(robot.O).cross(body.mass * acc)
        kinetic_h += rate(body.angular_momentum(body.masscenter, N))
    ext_p = sum((force for _, force in external), 0 * N.x)
    ext_h = sum((point.pos_from(robot.O).cross(force) for point, force in external), 0 * N.x)
    res_p, res_h = kinetic_p - ext_p, kinetic_h - ext_h

    def comp(vec: Any, axis: Any) -> Any:
        return sm.expand(robot.to_plain(vec.express(F1).dot(axis)))

    spins = []
    for wheel, (point, force), tau in ((robot.wheel1, contact[0], s["tau1"]),
                                       (robot.wheel2, contact[1], s["tau2"])):
        hdot = rate(wheel.angular_momentum(wheel.masscenter, N))
        moment = point.pos_from(wheel.masscenter).cross(force)
        spins.append(comp(hdot, F1.y) - tau - comp(moment, F1.y))
    split = {Fy1: F_y - Fy2}
    eqs = [comp(res_p, F1.z), comp(res_p, F1.y), comp(res_h, F1.x), *spins]
    eqs = [sm.expand(e.subs(split)) for e in eqs]
    others = {"forward": comp(res_p, F1.x), "pitch": comp(res_h, F1.y), "yaw": comp(res_h, F1.z)}
    others = {k: sm.expand(e.subs(split)) for k, e in others.items()}
    if any(e.has(Fy2) for e in [*eqs, *others.values()]):
        raise AssertionError("the lateral split F_y1 - F_y2 entered the Newton-Euler equations")
    unknowns = [Nf1, Nf2, Fx1, Fx2, F_y]
    sol = sm.solve(eqs, unknowns, dict=True)[0]
    forces = {name: sm.simplify(sol[sym]) for name, sym in zip(CONTACT_NAMES, unknowns)}
    residuals = {k: sm.simplify(e.subs(sol)) for k, e in others.items()}
    return forces, residuals


@functools.cache
def contact_forces_numeric() -> Callable[..., dict[str, np.ndarray]]:
    """A numpy version of :func:`contact_forces` with the model's accelerations put in.

    Returns ``fun(gamma, u, theta_dot, gamma_dot, tau1, tau2, c, p) -> {name: value}``:
    the accelerations are ``M^-1 f`` of the *derived* equations (:func:`equations`, with the
    modified term times ``c``), so the chain is symbolic from the bodies to the numbers.
    """
    forces, _ = contact_forces()
    s = symbols()
    M, f = equations("modified")
    f = f + sm.Matrix([0, (1 - s["c"]) * modified_term_of(f), 0])  # c = 0: CM
    ud, thdd, gdd = _solve_accelerations(M, f)
    acc = {s["u_dot"]: ud, s["theta_ddot"]: thdd, s["gamma_ddot"]: gdd}
    names = _STATE_ARGS + PARAM_KEYS
    funs = {k: sm.lambdify([s[n] for n in names], e.subs(acc), "numpy") for k, e in forces.items()}

    def evaluate(gamma: Any, u: Any, theta_dot: Any, gamma_dot: Any, tau1: Any, tau2: Any, c: Any,
                 p: RobotParams) -> dict[str, np.ndarray]:
        args = (gamma, u, theta_dot, gamma_dot, tau1, tau2, c, *(getattr(p, k) for k in PARAM_KEYS))
        return {k: np.asarray(fn(*args), dtype=float) + 0.0 * np.asarray(gamma) for k, fn in funs.items()}

    return evaluate


# --------------------------------------------------------------------------------------------
# The cache
# --------------------------------------------------------------------------------------------


def _cache_path() -> Path:
    src = Path(__file__).read_bytes()
    key = hashlib.sha256(src + sm.__version__.encode() + repr(PARAM_KEYS).encode()).hexdigest()[:16]
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "twbr"
    return base / f"derive-{key}.txt"


def _compute_derived() -> dict[str, Any]:
    robot = build_robot()
    M, f = derive_kane(robot)
    Ml, fl = derive_lagrange(robot)
    _, T, U = lagrangian(robot)
    S = admissible_motions(robot)
    u, v, wth, wg, w1, w2 = robot.speeds
    qd_sub = dict(zip(robot.qd, S * sm.Matrix([u, wth, wg])))
    T_red = sm.simplify(robot.to_plain(T.subs(qd_sub)))
    out: dict[str, Any] = {"kane_M": M, "kane_f": f, "lagrange_M": Ml, "lagrange_f": fl,
                           "T": T_red, "U": sm.simplify(robot.to_plain(U))}
    mod = modified_term_of(f)
    for key, ff in (("modified", f), ("conventional", f - sm.Matrix([0, -mod, 0]))):
        out[f"affine_{key}"] = _affine_from(M, ff)
        out[f"zero_{key}"] = _zero_dynamics_from(out[f"affine_{key}"])
    return out


def _serialise(d: dict[str, Any]) -> str:
    return repr({k: (sm.srepr(v) if not isinstance(v, dict) else {kk: sm.srepr(vv) for kk, vv in v.items()})
                 for k, v in d.items()})


def _deserialise(text: str) -> dict[str, Any]:
    import ast

    raw = ast.literal_eval(text)
    ns = {k: v for k, v in vars(sm).items()}
    ns.update({"Symbol": sm.Symbol, "Integer": sm.Integer, "Rational": sm.Rational})

    def load(s: str) -> Any:
        return eval(s, ns)  # noqa: S307 - our own srepr, written by this module

    return {k: (load(v) if isinstance(v, str) else {kk: load(vv) for kk, vv in v.items()})
            for k, v in raw.items()}


@functools.cache
def _derived() -> dict[str, Any]:
    """Everything derived, from the cache when it was written by this exact source."""
    _require_sympy()
    use_cache = not os.environ.get("TWBR_NO_CACHE")
    path = _cache_path()
    if use_cache and path.is_file():
        try:
            return _deserialise(path.read_text())
        except Exception:  # a corrupt cache is rebuilt, never trusted
            pass
    d = _compute_derived()
    if use_cache:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".derive-", suffix=".tmp")
            with os.fdopen(fd, "w") as fh:
                fh.write(_serialise(d))
            os.replace(tmp, path)
        except OSError:
            pass
    return d


# --------------------------------------------------------------------------------------------
# Numeric versions and the check against twbr's models
# --------------------------------------------------------------------------------------------

_STATE_ARGS = ("gamma", "u", "theta_dot", "gamma_dot", "tau1", "tau2", "c")


def _lambdify(expr: Any, names: tuple[str, ...]) -> Callable[..., Any]:
    s = symbols()
    return sm.lambdify([s[n] for n in names], expr, modules="numpy")


@functools.cache
def _numeric_affine(model: str) -> dict[str, Callable[..., Any]]:
    coeffs = appendix2_coefficients(model)
    names = ("gamma",) + PARAM_KEYS
    return {k: _lambdify(v, names) for k, v in coeffs.items()}


def _lambdify_matrix(mat: Any, names: tuple[str, ...]) -> Callable[..., np.ndarray]:
    """Lambdify every entry of ``mat``; the result stacks them, broadcast, as ``mat.shape + (...)``."""
    rows, cols = mat.shape
    fns = [_lambdify(mat[i, j], names) for i in range(rows) for j in range(cols)]

    def evaluate(*args: Any) -> np.ndarray:
        shape = np.broadcast(*[np.asarray(a) for a in args]).shape
        vals = [np.broadcast_to(np.asarray(fn(*args), dtype=float), shape) for fn in fns]
        return np.array(vals).reshape((rows, cols) + shape)

    return evaluate


@functools.cache
def _numeric_equations(method: str) -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """Lambdified ``(M, f, f_scale)`` of the derived equations with the factor ``c`` kept.

    ``f_scale`` is the sum of the absolute values of ``f``'s terms, the scale of its rounding.
    """
    d = _derived()
    M, f = d[f"{method}_M"], d[f"{method}_f"]
    s = symbols()
    mod = modified_term_of(f)
    f_c = f + sm.Matrix([0, (1 - s["c"]) * mod, 0])
    scale = sm.Matrix([sum(sm.Abs(t) for t in sm.Add.make_args(sm.expand(e))) for e in f_c])
    names = _STATE_ARGS + PARAM_KEYS
    return _lambdify_matrix(M, names), _lambdify_matrix(f_c, names), _lambdify_matrix(scale, names)


def _random_cases(n: int, rng: np.random.Generator) -> tuple[np.ndarray, RobotParams, np.ndarray, np.ndarray]:
    """Random states (7, n), parameter sets (Table 5 scaled by 0.5..2 per field), torques."""
    base = RobotParams.table5()
    p = RobotParams(**{k: getattr(base, k) * rng.uniform(0.5, 2.0, n) for k in PARAM_KEYS})
    state = np.zeros((7, n))
    state[0:3] = rng.normal(0.0, 3.0, (3, n))
    state[3] = rng.uniform(-np.pi, np.pi, n)
    state[4] = rng.normal(0.0, 3.0, n)
    state[5] = rng.normal(0.0, 2.0, n)
    state[6] = rng.normal(0.0, 3.0, n)
    tau1 = rng.normal(0.0, 5.0, n)
    tau2 = rng.normal(0.0, 5.0, n)
    return state, p, tau1, tau2


def _terms_scale(expr: Any) -> Any:
    """Sum of the absolute values of ``expr``'s terms: the scale of its rounding error."""
    return sum(sm.Abs(t) for t in sm.Add.make_args(sm.expand(expr)))


@functools.cache
def _numeric_energy() -> dict[str, Callable[..., Any]]:
    """Lambdified derived energies (and their scales), arguments ``_STATE_ARGS + PARAM_KEYS``.

    ``U0`` is the derived potential energy minus its value hanging straight down
    (``gamma = pi``), the zero of eq. (12); ``dE_c`` is ``dE/dt`` along the derived flow
    with the factor ``c`` of the modified term.
    """
    s = symbols()
    T, U, _ = _derived_energy()
    U0 = U - U.subs(s["gamma"], sm.pi)
    dE_mm = _energy_rate_expr("modified")
    dE_cm = _energy_rate_expr("conventional")
    dE_c = s["c"] * dE_mm + (1 - s["c"]) * dE_cm
    names = _STATE_ARGS + PARAM_KEYS
    exprs = {"T": T, "T_scale": _terms_scale(T), "U0": U0, "U0_scale": _terms_scale(U) + _terms_scale(U0),
             "dE": dE_c, "dE_scale": s["c"] * _terms_scale(dE_mm) + (1 - s["c"]) * _terms_scale(dE_cm)}
    return {k: _lambdify(v, names) for k, v in exprs.items()}


def check_residuals(samples: int = 2000, seed: int = 0) -> dict[str, float]:
    """Largest relative residual of each comparison between the derivation and twbr's models.

    At ``samples`` random states, torques and parameter sets (Table 5 with every field scaled
    by a factor in 0.5..2), for MM and CM and for both Kane's and Lagrange's equations,
    compares (each residual relative to the scale of the quantity it measures):

    - ``mass_matrix``: ``models.mass_matrix`` with the derived ``M`` (per row, relative to its
      largest entry);
    - ``forcing``: ``models.forcing`` with the derived ``f`` (relative to the sum of ``|terms|``);
    - ``speed_derivatives``: the derived equations' residual ``M vdot_model - f`` relative to
      ``sum_j |M_ij vdot_j| + sum |terms of f_i|``;
    - ``control_affine_terms``: ``models.control_affine_terms`` with :func:`appendix2_numeric`,
      per equation of (30): ``|dcoef_k factor_k| / sum_j |coef_j factor_j|`` with the factors
      ``(thetadot^2, gammadot^2, tau_v, g)`` or ``(thetadot u, gammadot thetadot, tau_w)``;
    - ``energy``: ``models.kinetic_energy``, ``potential_energy`` and ``energy_rate`` with the
      derived ``T``, ``U`` (zero hanging down) and ``dE/dt`` along the derived flow.

    Returns
    -------
    dict
        ``{comparison: largest residual}`` for the five comparisons above.
    """
    _require_sympy()

    rng = np.random.default_rng(seed)
    state, p, tau1, tau2 = _random_cases(samples, rng)
    ga, u, thd, gd = state[Idx.gamma], state[Idx.u], state[Idx.theta_dot], state[Idx.gamma_dot]
    pargs = [np.asarray(getattr(p, k), dtype=float) for k in PARAM_KEYS]
    shape = (samples,)
    keys = ("mass_matrix", "forcing", "speed_derivatives", "control_affine_terms", "energy")
    worst = dict.fromkeys(keys, 0.0)

    def record(key: str, residual: np.ndarray) -> None:
        worst[key] = max(worst[key], float(np.max(residual)))

    energy = _numeric_energy()
    for model in (models.Model.MODIFIED, models.Model.CONVENTIONAL):
        c = np.full(shape, model.coupling)
        args = [ga, u, thd, gd, tau1, tau2, c] + pargs
        M_ref = models.mass_matrix(state, p)
        f_ref = np.array(models.forcing(state, p, tau1, tau2, model))
        vdot = np.array(models.speed_derivatives(state, p, tau1, tau2, model))
        for method in ("kane", "lagrange"):
            fM, ff, fs = _numeric_equations(method)
            M = fM(*args)
            f = ff(*args)[:, 0]
            scale = fs(*args)[:, 0]
            rowmax = np.max(np.abs(M), axis=1)
            record("mass_matrix", np.abs(M - M_ref) / rowmax[:, None, :])
            record("forcing", np.abs(f - f_ref) / scale)
            Mv = np.einsum("ijn,jn->in", M, vdot)
            Mv_scale = np.einsum("ijn,jn->in", np.abs(M), np.abs(vdot))
            record("speed_derivatives", np.abs(Mv - f) / (Mv_scale + scale))
        ref = models.control_affine_terms(ga, p, model)
        der = appendix2_numeric(ga, p, model)
        tv, tw = tau1 + tau2, tau1 - tau2
        groups = (
            (("Lambda_u", thd**2), ("Psi_u", gd**2), ("X_u", tv), ("Phi_u", p.g)),
            (("Lambda_gamma", thd**2), ("Psi_gamma", gd**2), ("X_gamma", tv), ("Phi_gamma", p.g)),
            (("Lambda_theta", thd * u), ("Psi_theta", gd * thd), ("X_theta", tw)),
        )
        for group in groups:
            denom = sum(np.abs(der[k] * fac) for k, fac in group)
            for k, fac in group:
                record("control_affine_terms", np.abs((ref[k] - der[k]) * fac) / denom)
        ev = {k: np.broadcast_to(fn(*args), shape) for k, fn in energy.items()}
        record("energy", np.abs(models.kinetic_energy(state, p) - ev["T"]) / ev["T_scale"])
        record("energy", np.abs(models.potential_energy(state, p) - ev["U0"]) / ev["U0_scale"])
        record("energy", np.abs(models.energy_rate(state, p, tau1, tau2, model) - ev["dE"]) / ev["dE_scale"])
    return worst


def check_models(samples: int = 2000, seed: int = 0) -> float:
    """The largest of :func:`check_residuals`: what ``twbr derive --check`` prints last."""
    return max(check_residuals(samples, seed).values())


# --------------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------------

_PRETTY = {"theta_dot": r"\dot\theta", "gamma_dot": r"\dot\gamma", "u_dot": r"\dot u",
           "theta_ddot": r"\ddot\theta", "gamma_ddot": r"\ddot\gamma", "gamma": r"\gamma",
           "theta": r"\theta", "tau1": r"\tau_1", "tau2": r"\tau_2", "m_ch": r"m_{ch}", "m_w": r"m_w",
           "I_xx": r"I_{xx}", "I_yy": r"I_{yy}", "I_zz": r"I_{zz}", "I_1w": r"I_{1w}", "I_2w": r"I_{2w}",
           "r_w": r"r_w"}


def _paper_form(coef: Any) -> Any:
    """A mass-matrix entry grouped as the paper writes it: ``I_zz cos^2`` rather than
    ``I_zz - I_zz sin^2``, then collected in ``sin^2(gamma)`` (the value is unchanged)."""
    s = symbols()
    sin2 = sm.sin(s["gamma"]) ** 2
    e = sm.expand(coef)
    if (-s["I_zz"] * sin2) in sm.Add.make_args(e) and s["I_zz"] in sm.Add.make_args(e):
        e = e + s["I_zz"] * sin2 - s["I_zz"] + s["I_zz"] * sm.cos(s["gamma"]) ** 2
    return sm.collect(e, sin2)


def equation_terms(model: str = "modified") -> list[dict[str, Any]]:
    """The three derived equations in the form of eq. (14): ``lhs terms = rhs``.

    Returns
    -------
    list of dict
        One per equation (u, theta, gamma), with ``"lhs"`` (list of ``(term, is_modified)``:
        the acceleration terms ``M_ij a_j`` first, then the velocity and gravity terms
        ``-f_i`` at zero torque) and ``"rhs"`` (the torque terms of ``f_i``).
    """
    s = symbols()
    M, f = equations(model)
    acc = _acc_syms()
    mod = modified_term_of(_derived()["kane_f"])
    out = []
    for i in range(3):
        lhs: list[tuple[Any, bool]] = []
        for j in range(3):
            if M[i, j] != 0:
                lhs.append((_paper_form(M[i, j]) * acc[j], False))
        f0 = sm.expand(f[i].subs({s["tau1"]: 0, s["tau2"]: 0}))
        rest = -f0
        if i == 1 and rest.has(s["u"]):
            rest = sm.expand(rest - mod)
        for term in sm.Add.make_args(sm.collect(rest, [s["theta_dot"], s["gamma_dot"]])):
            if term != 0:
                lhs.append((sm.factor_terms(sm.trigsimp(term)), False))
        if i == 1 and _model_key(model) == "modified":
            lhs.append((mod, True))
        rhs = sm.expand(f[i] - f[i].subs({s["tau1"]: 0, s["tau2"]: 0}))
        out.append({"lhs": lhs, "rhs": rhs})
    return out


def render_equations(fmt: str = "text", model: str = "modified") -> str:
    """The derived equations of motion as text, Markdown or LaTeX, the modified term marked.

    Parameters
    ----------
    fmt : "text", "markdown" or "latex"
    model : "modified" or "conventional"
    """
    fmt = fmt.strip().lower()
    if fmt not in ("text", "markdown", "latex"):
        raise InputError(f"--format: expected text, markdown or latex, got {fmt!r}")
    _require_sympy()
    try:
        model = _model_key(model)
    except ValueError:
        raise InputError(f"--model: expected modified (MM) or conventional (CM), got {model!r}") from None
    s = symbols()
    eqs = equation_terms(model)
    names = ("longitudinal (14a)", "yaw (14b)", "tilt (14c)")
    latex_names = {s[k]: sm.Symbol(v) for k, v in _PRETTY.items() if k in s}

    def tex(e: Any) -> str:
        return sm.latex(e.subs(latex_names))

    def txt(e: Any) -> str:
        return sm.sstr(e)

    def join(parts: list[str]) -> str:
        out = parts[0]
        for part in parts[1:]:
            out += f" - {part[1:].lstrip()}" if part.startswith("-") else f" + {part}"
        return out

    note_i1w = ("with a general wheel spin inertia I_1w; eq. (14) as printed is the case "
                "I_1w = m_w r_w^2/2 (then m_ch + 2 m_w + 2 I_1w/r_w^2 = m_ch + 3 m_w)")
    lines: list[str] = []
    if fmt == "text":
        lines.append(f"Equations of motion ({_model_key(model)} model), derived by Kane = Lagrange,")
        lines.append(note_i1w + ".")
        lines.append("[[ ... ]] marks the modified term m_ch h sin(gamma) thetadot u (absent in CM).")
        lines.append("")
        for name, eq in zip(names, eqs):
            lhs = " + ".join(f"[[ {txt(t)} ]]" if m else f"({txt(t)})" for t, m in eq["lhs"])
            lines.append(f"{name}:")
            lines.append(f"    {lhs}")
            lines.append(f"    = {txt(eq['rhs'])}")
            lines.append("")
    elif fmt == "markdown":
        lines.append(f"## Equations of motion ({_model_key(model)} model)")
        lines.append("")
        lines.append(f"Derived by Kane's and Lagrange's methods (identical), {note_i1w}. "
                     "The **modified term** is boxed.")
        lines.append("")
        for name, eq in zip(names, eqs):
            lhs = join([rf"\boxed{{{tex(t)}}}" if m else tex(t) for t, m in eq["lhs"]])
            lines.append(f"**{name}**")
            lines.append("")
            lines.append(f"$$ {lhs} = {tex(eq['rhs'])} $$")
            lines.append("")
    else:
        lines.append(f"% Equations of motion ({_model_key(model)} model), Kane = Lagrange; {note_i1w}.")
        lines.append(r"% \underbrace marks the modified term.")
        lines.append(r"\begin{align}")
        rows = []
        for eq in eqs:
            lhs = join([rf"\underbrace{{{tex(t)}}}_{{\text{{modified term}}}}" if m else tex(t)
                        for t, m in eq["lhs"]])
            rows.append(f"  {lhs} &= {tex(eq['rhs'])}")
        lines.append(" \\\\\n".join(rows))
        lines.append(r"\end{align}")
    return "\n".join(lines).rstrip() + "\n"
