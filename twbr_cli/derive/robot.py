"""The multibody model of Sect. 2.1: plain symbols, the :class:`Robot`, its constraints.

:func:`symbols` holds the plain sympy symbols of the reduced equations (parameters, state,
accelerations, torques); :class:`Robot` builds the paper's frames, points and bodies with
:mod:`sympy.physics.mechanics` (see :mod:`twbr_cli.derive` for the frames); the rolling
constraints are the wheels' contact-point velocities (:func:`contact_constraints`), compared
with Table 1 (:func:`table1_constraints`), and :func:`admissible_motions` is the ``S(q)`` of
``qdot = S (u, thetadot, gammadot)``.
"""

from __future__ import annotations

import functools
from typing import Any

from ..dynamics.models import as_model
from ..dynamics.params import PARAM_KEYS
from ._sympy import _require_sympy, me, sm

#: Argument order of the lambdified derived functions (then :data:`PARAM_KEYS`).
_STATE_ARGS = ("gamma", "u", "theta_dot", "gamma_dot", "tau1", "tau2", "c")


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


def _model_key(model: Any) -> str:
    return as_model(model).value
