"""The one state layout of twbr, named once and read everywhere (CSV, plots, schema).

=========  ======  =========================================================
name       unit    meaning
=========  ======  =========================================================
x          m       axle midpoint, inertial X_0 coordinate
y          m       axle midpoint, inertial Y_0 coordinate
theta      rad     heading from the X_0 axis, positive counter-clockwise seen
                   from above (not wrapped)
gamma      rad     chassis tilt from the upward vertical, positive when the
                   centre of mass moves forward; 0 upright, pi hanging down
                   (not wrapped)
u          m/s     forward speed of the axle midpoint (xdot = u cos theta)
theta_dot  rad/s   yaw rate
gamma_dot  rad/s   tilt rate
=========  ======  =========================================================

Arrays of states are component-first: a state is shape ``(7,)`` and a batch of
``N`` states is ``(7, N)``, so ``state[Idx.u]`` is the forward speed of every case.
"""

from __future__ import annotations

from enum import IntEnum


class Idx(IntEnum):
    """Index of each component in a state vector."""

    x = 0
    y = 1
    theta = 2
    gamma = 3
    u = 4
    theta_dot = 5
    gamma_dot = 6


STATE_LABELS: tuple[str, ...] = tuple(i.name for i in Idx)

STATE_UNITS: dict[str, str] = {
    "x": "m", "y": "m", "theta": "rad", "gamma": "rad",
    "u": "m/s", "theta_dot": "rad/s", "gamma_dot": "rad/s",
}

#: Pretty (LaTeX for matplotlib) names of the state components.
STATE_TEX: dict[str, str] = {
    "x": r"$x$", "y": r"$y$", "theta": r"$\theta$", "gamma": r"$\gamma$",
    "u": r"$u$", "theta_dot": r"$\dot\theta$", "gamma_dot": r"$\dot\gamma$",
}

N_STATE = len(Idx)
