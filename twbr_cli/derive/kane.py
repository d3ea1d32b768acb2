"""Kane's method: the equations of motion with the rolling constraints as velocity constraints."""

from __future__ import annotations

from typing import Any

from ._sympy import me, sm
from .robot import Robot, build_robot, contact_constraints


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
