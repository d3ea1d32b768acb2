r"""The ground's contact forces on the wheels along a motion (Newton-Euler).

Sign conventions as in :mod:`twbr_cli.dynamics.models`: components in the heading frame
``F1`` (``x`` forward, ``y`` left towards wheel 1, ``z`` up); normal forces positive up.
The derivation is :func:`twbr_cli.derive.contact_forces` (sympy) and
``tests/test_contact.py`` holds :func:`wheel_contact_forces` to it. numpy only.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .models import Model, speed_derivatives
from .params import RobotParams
from .state import Idx


class ContactForces(NamedTuple):
    """Ground forces on the wheels [N], components in the heading frame ``F1``.

    ``F1`` is the inertial frame turned by ``theta``: ``x`` forward (the heading), ``y`` to
    the left (along the axle, towards wheel 1), ``z`` up. Each force acts on the wheel at
    its contact point (the lowest point of the disc). ``N1 > 0`` pushes wheel 1 up; a
    negative normal force is a pull the ground cannot give: the wheel would lift.
    """

    N1: Any  #: normal force on wheel 1 (left, at ``+l``), positive up
    N2: Any  #: normal force on wheel 2 (right, at ``-l``), positive up
    F_x1: Any  #: longitudinal friction on wheel 1, positive forward
    F_x2: Any  #: longitudinal friction on wheel 2, positive forward
    F_y: Any  #: lateral friction on both wheels together, positive left (the split is
    #: statically indeterminate: the rigid axle carries any difference)


def wheel_contact_forces(
    state: np.ndarray,
    p: RobotParams,
    tau1: Any = 0.0,
    tau2: Any = 0.0,
    model: Model | str | float = Model.MODIFIED,
) -> ContactForces:
    r"""The ground's contact forces on the wheels along a motion of the model [N].

    Newton-Euler on the whole robot (chassis and two wheels, external loads: gravity and
    the two contact forces; motor torques are internal) and on each wheel about its axle:

    - vertical momentum:  ``N1 + N2 = (m_ch + 2 m_w) g + m_ch a_Gz``;
    - lateral momentum:   ``F_y = m_ch a_Gy + 2 m_w u thdot``;
    - roll moment about the axle midpoint ``O`` (along ``F1.x``):
      ``l (N1 - N2) + r_w F_y = -m_ch h cos(g) a_Gy + Hdot_ch,x - 2 I_1w thdot u / r_w``;
    - wheel ``i`` spin about its axle: ``I_1w phi_i_ddot = tau_i - r_w F_xi``,

    where ``a_G`` is the chassis centre of mass acceleration (``F1`` components)::

        a_Gx = udot + h (gddot cos g - gdot^2 sin g) - h thdot^2 sin g
        a_Gy = u thdot + 2 h thdot gdot cos g + h thddot sin g
        a_Gz = -h (gddot sin g + gdot^2 cos g)

    ``Hdot_ch,x`` is the roll component of the rate of the chassis' angular momentum about
    its centre of mass (Euler's equations in the chassis frame, projected on ``F1.x``) and
    ``-2 I_1w thdot u / r_w`` the wheels' gyroscopic part. The accelerations
    ``(udot, thddot, gddot)`` are the model's own (:func:`speed_derivatives`). The other
    three Newton-Euler equations (forward momentum, pitch and yaw moments) are the
    equations of motion themselves: MM satisfies them, so these forces are *the* contact
    forces of the MM motion. CM is not the equations of a physical system (its yaw moment
    misses ``m_ch h sin(g) thdot u``); for CM the forces are *defined* by the same four
    equations evaluated with CM's accelerations. The derivation is
    :func:`twbr_cli.derive.contact_forces` (sympy, from the bodies of Sect. 2.1) and
    ``tests/test_contact.py`` holds this function to it.

    Parameters
    ----------
    state : ndarray, shape (7,) or (7, N)
        State(s), component first (:mod:`twbr_cli.dynamics.state`).
    p : RobotParams
    tau1, tau2 : float or ndarray
        Motor torques [N m] (as in :func:`forcing`).
    model : Model, str or factor
        Whose accelerations.

    Returns
    -------
    ContactForces
        ``(N1, N2, F_x1, F_x2, F_y)`` [N], each broadcast like ``state[0]``.
    """
    state = np.asarray(state, dtype=float)
    udot, thdd, gdd = speed_derivatives(state, p, tau1, tau2, model)
    g_ = state[Idx.gamma]
    u, thd, gd = state[Idx.u], state[Idx.theta_dot], state[Idx.gamma_dot]
    s, c = np.sin(g_), np.cos(g_)
    a_Gy = u * thd + 2.0 * p.h * thd * gd * c + p.h * thdd * s
    a_Gz = -p.h * (gdd * s + gd**2 * c)
    # Chassis angular velocity in its own axes (X_3ch, Y_3ch, Z_3ch), its rate, Euler's equations.
    w1, w2, w3 = -thd * s, gd, thd * c
    # (the Y_3ch component, about the axle, does not enter the roll balance below)
    w1d, w3d = -thdd * s - thd * gd * c, thdd * c - thd * gd * s
    H1 = p.I_xx * w1d - (p.I_yy - p.I_zz) * w2 * w3
    H3 = p.I_zz * w3d - (p.I_xx - p.I_yy) * w1 * w2
    Hdot_x = c * H1 + s * H3  # F1.x = cos(g) X_3ch + sin(g) Z_3ch
    F_y = p.m_ch * a_Gy + 2.0 * p.m_w * u * thd
    n_sum = (p.m_ch + 2.0 * p.m_w) * p.g + p.m_ch * a_Gz
    n_diff = (-p.m_ch * p.h * c * a_Gy + Hdot_x - 2.0 * p.I_1w * thd * u / p.r_w - p.r_w * F_y) / p.l
    phi1dd, phi2dd = (udot - p.l * thdd) / p.r_w, (udot + p.l * thdd) / p.r_w
    F_x1 = (tau1 - p.I_1w * phi1dd) / p.r_w
    F_x2 = (tau2 - p.I_1w * phi2dd) / p.r_w
    return ContactForces(0.5 * (n_sum + n_diff), 0.5 * (n_sum - n_diff), F_x1 + 0.0 * u, F_x2 + 0.0 * u, F_y)
