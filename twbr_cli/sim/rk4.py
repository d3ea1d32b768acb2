"""The classical fourth-order Runge-Kutta step, written once for every fixed-step integration
in numpy (the closed loop's plant between control samples, the numpy batch backend)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def rk4_step(fun: Callable[[np.ndarray], np.ndarray], y: np.ndarray, h: float) -> np.ndarray:
    """``y`` advanced by one step ``h`` of ``y' = fun(y)`` (autonomous: the torques are held)."""
    k1 = fun(y)
    k2 = fun(y + 0.5 * h * k1)
    k3 = fun(y + 0.5 * h * k2)
    k4 = fun(y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
