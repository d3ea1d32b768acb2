"""The ground's forces on the wheels along a motion, by Newton-Euler on the bodies of Sect. 2.1.

:func:`contact_forces` (~8 s) is computed once and kept on disk beside the other derivations
(:func:`twbr_cli.derive.cache._stored`, ``contact-<key>.txt``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from ..dynamics.params import PARAM_KEYS, RobotParams
from ._sympy import sm
from .cache import _stored
from .coefficients import _solve_accelerations, modified_term_of
from .derived import equations
from .robot import _STATE_ARGS, Robot, build_robot, symbols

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
    d = _stored("contact", _compute_contact_forces)
    return d["forces"], d["residuals"]


def _compute_contact_forces() -> dict[str, dict[str, Any]]:
    """:func:`contact_forces`, computed (Newton-Euler in sympy), as ``{"forces", "residuals"}``."""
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
    return {"forces": forces, "residuals": residuals}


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
