"""The naive loops a user would write with numpy and scipy, as the benchmarks' yardsticks.

Both use twbr's own model (``dynamics.models.rhs``) and controller (``config.compute`` /
``config.advance``), one case at a time, with no batching and no compilation:

- :func:`closed_loop_rk4`: the digital closed loop with one classical RK4 step of numpy
  arithmetic per control period (torque held);
- :func:`closed_loop_solve_ivp`: the same with one ``scipy.integrate.solve_ivp`` (DOP853) call
  per control period;
- :func:`open_loop_solve_ivp`: one ``solve_ivp`` over the span, the free response.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from twbr_cli.dynamics import models


def closed_loop_rk4(x0: np.ndarray, params, config, t_end: float) -> np.ndarray:
    """Final state after ``t_end`` of the sampled loop, RK4 at the control period."""
    dt = 1.0 / config.rate_hz
    x = np.array(x0, float)
    z = config.initial_state(x)
    for _ in range(int(round(t_end / dt))):
        out = config.compute(x, z)
        tau = (float(out.tau1), float(out.tau2))
        z = config.advance(x, z, out)
        k1 = models.rhs(0.0, x, params, tau, "MM")
        k2 = models.rhs(0.0, x + 0.5 * dt * k1, params, tau, "MM")
        k3 = models.rhs(0.0, x + 0.5 * dt * k2, params, tau, "MM")
        k4 = models.rhs(0.0, x + dt * k3, params, tau, "MM")
        x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def closed_loop_solve_ivp(x0: np.ndarray, params, config, t_end: float, rtol=1e-8, atol=1e-10) -> np.ndarray:
    """The same loop with one DOP853 solve per control period."""
    dt = 1.0 / config.rate_hz
    x = np.array(x0, float)
    z = config.initial_state(x)
    for _ in range(int(round(t_end / dt))):
        out = config.compute(x, z)
        tau = (float(out.tau1), float(out.tau2))
        z = config.advance(x, z, out)
        sol = solve_ivp(models.rhs, (0.0, dt), x, method="DOP853", rtol=rtol, atol=atol,
                        args=(params, tau, "MM"))
        x = sol.y[:, -1]
    return x


def open_loop_solve_ivp(x0: np.ndarray, params, t_end: float, rtol=1e-10, atol=1e-10) -> np.ndarray:
    sol = solve_ivp(models.rhs, (0.0, t_end), np.array(x0, float), method="DOP853", rtol=rtol, atol=atol,
                    args=(params, (0.0, 0.0), "MM"))
    return sol.y[:, -1]
