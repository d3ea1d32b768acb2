"""Shared test factories: random states and parameters over the ranges a test asks for, and
scenario or sweep files written into the test's own temporary folder.

Factories are fixtures (``make_states``, ``make_params``, ``write_file``) so a test names what
it builds; each takes its generator or seed explicitly, so every test stays reproducible.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from twbr_cli.dynamics.params import PARAM_KEYS, RobotParams
from twbr_cli.dynamics.state import N_STATE, Idx

#: Default ranges of :func:`random_states` (uniform), by state component [SI units, rad].
STATE_RANGES: dict[str, tuple[float, float]] = {
    "x": (-5.0, 5.0), "y": (-5.0, 5.0), "theta": (-10.0, 10.0), "gamma": (-2 * np.pi, 2 * np.pi),
    "u": (-5.0, 5.0), "theta_dot": (-4.0, 4.0), "gamma_dot": (-8.0, 8.0),
}


def random_states(rng: np.random.Generator, n: int, **ranges: tuple[float, float]) -> np.ndarray:
    """A batch ``(7, n)`` of states, each component uniform over its range (``STATE_RANGES``,
    overridden by keyword; a range ``(0, 0)`` fixes the component at zero)."""
    spans = {**STATE_RANGES, **ranges}
    x = np.empty((N_STATE, n))
    for i in Idx:
        lo, hi = spans[i.name]
        x[i] = rng.uniform(lo, hi, n) if hi > lo else lo
    return x


def random_params(rng: np.random.Generator, n: int, spread: tuple[float, float] = (0.5, 1.5),
                  base: RobotParams | None = None) -> RobotParams:
    """Parameters ``(n,)`` each scaled by a factor uniform over ``spread`` around ``base``
    (Table 5 by default), drawn in :data:`PARAM_KEYS` order."""
    base = base if base is not None else RobotParams.table5()
    return base.replace(**{k: getattr(base, k) * rng.uniform(*spread, n) for k in PARAM_KEYS})


@pytest.fixture
def make_states() -> Callable[..., np.ndarray]:
    return random_states


@pytest.fixture
def make_params() -> Callable[..., RobotParams]:
    return random_params


@pytest.fixture
def write_file(tmp_path: Path) -> Callable[[str, str], Path]:
    """``write_file(name, text)``: a file of the test's temporary folder (a scenario, a sweep)."""

    def write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return path

    return write
