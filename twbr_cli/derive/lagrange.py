"""Lagrange's method: ``L = T - U``, one multiplier per Table 1 constraint (eq. 9), and the
projection on the admissible motions that removes the multipliers."""

from __future__ import annotations

from typing import Any

from ._sympy import me, sm
from .robot import Robot, _acc_syms, admissible_motions, build_robot, table1_qdot_constraints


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
