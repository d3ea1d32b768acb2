"""What every integration shares: the settings, the trajectory record and the error policy.

A solver failure or a non-finite state raises :class:`SimulationError` naming the case
and the time: a trajectory is never silently short.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import RobotParams

SOLVER_METHODS: tuple[str, ...] = ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA")


class SimulationError(RuntimeError):
    """The integrator failed or the state left the finite numbers.

    ``t_fail`` is the time of the failure [s] (``None``: unknown); ``samples`` the output
    samples ``(t, states)`` before it, all finite (``None``: not known here);
    ``trajectory`` the run up to the failure as a :class:`Trajectory` when the simulator
    could build one (the runner then reports the case as failed and keeps the rest).
    """

    def __init__(self, message: str, t_fail: float | None = None,
                 samples: tuple[np.ndarray, np.ndarray] | None = None,
                 trajectory: Trajectory | None = None) -> None:
        super().__init__(message)
        self.t_fail = t_fail
        self.samples = samples
        self.trajectory = trajectory
        self.solution: object = None  # the integrator's partial solution, if any


@dataclass(frozen=True)
class IntegrationSettings:
    """How to integrate a case.

    Parameters
    ----------
    t_end : float
        Final time [s] (the run starts at 0).
    sample_dt : float
        Interval of the output samples [s]; the integrator's own steps are independent.
    method : str
        A ``solve_ivp`` method (DOP853 by default).
    rtol, atol : float
        Relative and absolute tolerances of the integrator.
    max_step : float
        Largest step the integrator may take [s] (``inf``: no limit).
    """

    t_end: float = 100.0
    sample_dt: float = 0.01
    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-10
    max_step: float = math.inf

    def __post_init__(self) -> None:
        if self.method not in SOLVER_METHODS:
            raise ValueError(f"method must be one of {', '.join(SOLVER_METHODS)}, got {self.method!r}")
        for key in ("t_end", "sample_dt", "rtol", "atol", "max_step"):
            value = getattr(self, key)
            if not (value > 0):
                raise ValueError(f"{key} must be positive, got {value!r}")
        if not self.rtol < 1:  # scipy accepts it; the integrator then fails, or takes any step
            raise ValueError(f"rtol must be below 1 (a relative error of 100 % or more), got {self.rtol!r}")
        if self.sample_dt > self.t_end:
            raise ValueError(f"sample_dt ({self.sample_dt}) must not exceed t_end ({self.t_end})")

    def sample_times(self) -> np.ndarray:
        """Output times ``0, sample_dt, ..., t_end`` (``t_end`` always included)."""
        n = int(math.floor(self.t_end / self.sample_dt + 1e-9))
        t = np.arange(n + 1) * self.sample_dt
        if self.t_end - t[-1] > 1e-9 * self.t_end:
            t = np.append(t, self.t_end)
        return t


@dataclass
class Trajectory:
    """A simulated response: sample times, states, and (closed loop) inputs.

    ``states`` is ``(7, n)``, component first (see :mod:`twbr_cli.dynamics.state`); energies are
    computed on demand from the same mass matrix as the equations.
    """

    t: np.ndarray
    states: np.ndarray
    model: Model
    params: RobotParams
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    nfev: int = 0

    @property
    def kinetic(self) -> np.ndarray:
        return models.kinetic_energy(self.states, self.params)

    @property
    def potential(self) -> np.ndarray:
        return models.potential_energy(self.states, self.params)

    @property
    def energy(self) -> np.ndarray:
        return self.kinetic + self.potential

    @property
    def final_state(self) -> np.ndarray:
        return self.states[:, -1]


def check_finite(label: str, t: np.ndarray, states: np.ndarray) -> None:
    """Raise :class:`SimulationError` at the first sample whose state is not finite
    (its ``samples`` are the ones before it)."""
    bad = ~np.all(np.isfinite(states), axis=0)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise SimulationError(f"case {label!r}: state became non-finite at t = {t[k]:.6g} s",
                              t_fail=float(t[k]), samples=(t[:k], states[:, :k]))
