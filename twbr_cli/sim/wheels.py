"""Wheel angles ``phi1, phi2`` along a run, from the rolling constraints (paper eq. 8).

Convention (the one the models use, :mod:`twbr_cli.dynamics.models`):

- ``phi_i`` [rad] is the **absolute** rotation of wheel ``i`` about the axle, measured against
  the ground frame (not against the chassis); the motor's angle relative to the chassis is
  ``phi_i - gamma`` (the motor torque's virtual work is ``tau_i (dphi_i - dgamma)``).
- Positive ``phi_i`` rolls the wheel forward (along the heading): ``r_w phi1dot = u - l thetadot``
  (wheel 1, left), ``r_w phi2dot = u + l thetadot`` (wheel 2, right)
  (:func:`twbr_cli.dynamics.models.wheel_rates`).
- ``phi_i(t_0) = 0``, not wrapped.

The angles are not states of the integrated ODE (adding them would change the solver's
adaptive steps, hence every shipped number): they are the quadrature of the wheel rates over
the output samples, by the antiderivative of the cubic spline through the rates (fourth
order in the sample spacing; exact for rates cubic in time, so exact for a robot rolling
at constant speed or spinning at a constant rate). ``tests/test_wheels.py`` holds them to
``phi = (x - x0) / r_w`` for rolling straight ahead and to ``phi1 = -phi2 = -l theta / r_w``
for a spin in place.
"""

from __future__ import annotations

import numpy as np

from ..dynamics.models import wheel_rates
from ..dynamics.params import RobotParams

#: Trajectory CSV columns these angles fill, appended after every other column.
WHEEL_COLUMNS: tuple[str, ...] = ("phi1", "phi2")


def wheel_angles(t: np.ndarray, states: np.ndarray, params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """``(phi1, phi2)`` [rad] at the samples ``t`` of ``states`` (shape ``(7, N)``); zero at ``t[0]``."""
    t = np.asarray(t, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):  # a run that left the numbers stays NaN
        rates = wheel_rates(states, params)
    out = []
    for w in rates:
        w = np.broadcast_to(np.asarray(w, dtype=float), t.shape)
        if t.size < 2:
            out.append(np.zeros_like(t))
            continue
        if t.size < 4 or not np.all(np.isfinite(w)):
            # Too few points for a spline, or a run that left the finite numbers: trapezoids.
            with np.errstate(invalid="ignore", over="ignore"):
                steps = 0.5 * (w[1:] + w[:-1]) * np.diff(t)
                out.append(np.concatenate([[0.0], np.cumsum(steps)]))
            continue
        from scipy.interpolate import CubicSpline  # here: importing it costs ~0.5 s

        anti = CubicSpline(t, w, bc_type="not-a-knot").antiderivative()
        out.append(anti(t) - anti(t[0]))
    return out[0], out[1]
