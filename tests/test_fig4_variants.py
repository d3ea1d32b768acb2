"""docs/fig4_variants.py: the triangle-ness measure, and which variant draws Fig. 4's triangles.

The paper (Sect. 2.4) says MM's path from Table 6 "is similar to congruent rotated equilateral
triangles" while CM "moves on a circle". The measure counts corners per turn of heading from
the radius of curvature ``rho(phi) = ds/dphi`` of the drawn path; it is checked first on
synthetic paths whose ``rho(phi)`` is known, then on the runs (errata ``fig4-triangle-path``).
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from twbr_cli.dynamics.params import RobotParams
from twbr_cli.dynamics.state import Idx

_PATH = Path(__file__).resolve().parents[1] / "docs" / "fig4_variants.py"
_spec = importlib.util.spec_from_file_location("fig4_variants", _PATH)
fig4 = importlib.util.module_from_spec(_spec)
sys.modules["fig4_variants"] = fig4
_spec.loader.exec_module(fig4)


def _path_from_rho(rho, turns: float = 10.0, n: int = 40000) -> tuple[np.ndarray, np.ndarray]:
    """A path whose radius of curvature at heading phi is ``rho(phi)`` (x' = rho cos phi, ...)."""
    phi = np.linspace(0.0, 2 * math.pi * turns, n)
    r = rho(phi)
    dphi = phi[1] - phi[0]
    x = np.concatenate([[0.0], np.cumsum(r[:-1] * np.cos(phi[:-1]) * dphi)])
    y = np.concatenate([[0.0], np.cumsum(r[:-1] * np.sin(phi[:-1]) * dphi)])
    return x, y


def test_circle_has_no_corners() -> None:
    x, y = _path_from_rho(lambda phi: 2.0 + 0.0 * phi)
    shape = fig4.path_shape(x, y)
    assert shape.turns == pytest.approx(10.0, abs=0.01)
    assert shape.depth < 0.02  # the step function s(phi) of a sampled path, on 64 cells per turn
    assert shape.tri < 1e-3


@pytest.mark.parametrize("corners", [3.0, 3.1, 4.0])
def test_rounded_polygon_corner_count(corners: float) -> None:
    # rho = 1 + a cos(k phi): k corners per turn (rotating when k is not an integer), depth a/sqrt 2.
    a = 0.8
    x, y = _path_from_rho(lambda phi: 1.0 + a * np.cos(corners * phi), turns=20.0)
    shape = fig4.path_shape(x, y)
    assert shape.f_peak == pytest.approx(corners, abs=0.06)
    assert shape.depth == pytest.approx(a / math.sqrt(2), rel=0.03)
    if corners < 3.5:
        assert shape.P3 > 0.9 and shape.tri > 0.5
    else:
        assert shape.P3 < 0.01 and shape.tri < 0.01


def test_clockwise_path_is_mirrored() -> None:
    x, y = _path_from_rho(lambda phi: 1.0 + 0.5 * np.cos(3.0 * phi))
    assert fig4.path_shape(x, -y).f_peak == pytest.approx(3.0, abs=0.06)


def _shape(params: RobotParams, coupling: float = 1.0) -> fig4.Shape:
    _, states = fig4.run(fig4.Variant("t", "t", coupling=coupling, params=params))
    return fig4.path_shape(states[Idx.x], states[Idx.y])


def test_table5_h_gives_four_corners_h025_gives_triangles() -> None:
    """Table 5 (h = 0.2 m): about 4.1 corners per turn; h = 0.25 m: 3.1 (rotated triangles)."""
    eq14 = RobotParams.eq14()
    mm = _shape(eq14)
    mm_h = _shape(eq14.replace(h=0.25))
    cm_h = _shape(eq14.replace(h=0.25), coupling=0.0)
    assert mm.f_peak == pytest.approx(4.14, abs=0.05)
    assert mm.P3 < 1e-3 and mm.tri < 1e-3
    assert mm_h.f_peak == pytest.approx(3.10, abs=0.05)
    assert mm_h.P3 > 0.3 and mm_h.tri > 0.5
    # CM at h = 0.25 m stays a near circle: weak, fast ripple only.
    assert cm_h.depth < 0.3 and cm_h.f_peak > 10.0 and cm_h.tri < 1e-3
