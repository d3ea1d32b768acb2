"""The corner count of a drawn path: how close is it to Fig. 4's "rotated equilateral triangles"?

Along the polyline through the path samples, the heading ``phi`` of each segment and the arc
length ``s`` give the radius of curvature as a function of heading, ``rho(phi) = ds/dphi``
(``u / thetadot`` for a densely sampled path). A circle has constant ``rho``; rounded
equilateral triangles have ``rho`` peaking three times per turn of heading. :func:`path_shape`
resamples ``rho`` on a uniform heading grid and reports its spectrum in corners per turn:
``depth = std(rho)/mean(rho)``, ``f_peak`` (the dominant frequency), ``P3`` (the share of the
fluctuation power in 2.5-3.5 corners per turn) and ``tri = depth * P3``.

Used by the paper ledger (:mod:`twbr_cli.analysis.ledger`) and by ``docs/fig4_variants.py``; checked on
synthetic paths of known ``rho(phi)`` in ``tests/test_fig4_variants.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: A circle's radius of curvature barely varies: ``depth = std(rho)/mean(rho)`` below this.
CIRCLE_DEPTH = 0.3


@dataclass(frozen=True)
class Shape:
    """The triangle-ness of a drawn path (see the module docstring)."""

    turns: float  #: total heading change of the drawn path [turns]
    depth: float  #: std(rho) / mean(rho)
    f_peak: float  #: dominant frequency of rho(phi) [corners per turn]
    P3: float  #: share of rho's fluctuation power in 2.5-3.5 corners per turn

    @property
    def tri(self) -> float:
        """The score ``depth * P3``."""
        return self.depth * self.P3 if self.P3 > 0 else 0.0


def path_shape(x: np.ndarray, y: np.ndarray, per_turn: int = 64) -> Shape:
    """Triangle-ness of the polyline through ``(x, y)``.

    Parameters
    ----------
    x, y : ndarray, shape (n,)
        Path samples [m], in drawing order.
    per_turn : int
        Cells per turn of the uniform heading grid ``rho`` is averaged on (64 resolves up to
        32 corners per turn and smooths the step function ``s(phi)`` of a sampled path).

    Returns
    -------
    Shape
        The heading ``phi`` of the polyline should be monotonic (the robot turns one way): a
        heading that turns back is held at its running maximum. A path turning less than two
        turns gets ``depth = f_peak = nan`` and ``P3 = 0``.
    """
    dx, dy = np.diff(x), np.diff(y)
    ds = np.hypot(dx, dy)
    keep = ds > 0
    dx, dy, ds = dx[keep], dy[keep], ds[keep]
    if ds.size == 0:  # the robot did not move (or the run stopped at its first sample)
        return Shape(turns=0.0, depth=math.nan, f_peak=math.nan, P3=0.0)
    phi = np.unwrap(np.arctan2(dy, dx))
    if phi[-1] < phi[0]:  # turning clockwise: mirror
        phi = -phi
    # s(phi): arc length drawn up to heading phi. Each segment adds its length at its heading;
    # the corners between segments turn the heading at no length.
    phi_mono = np.maximum.accumulate(phi)
    s_cum = np.cumsum(ds)
    turns = (phi_mono[-1] - phi_mono[0]) / (2 * math.pi)
    if turns < 2.0:  # too little heading for a spectrum in corners per turn
        return Shape(turns=float(turns), depth=math.nan, f_peak=math.nan, P3=0.0)
    grid = np.linspace(phi_mono[0], phi_mono[-1], int(turns * per_turn) + 1)
    # Arc length at heading <= grid value (step function, right-continuous).
    idx = np.searchsorted(phi_mono, grid, side="right") - 1
    s_grid = np.where(idx >= 0, s_cum[np.clip(idx, 0, None)], 0.0)
    rho = np.diff(s_grid) / np.diff(grid)  # ds/dphi on the grid
    mean = float(rho.mean())
    fluct = rho - mean
    depth = float(fluct.std() / mean) if mean > 0 else math.nan
    spec = np.abs(np.fft.rfft(fluct * np.hanning(fluct.size))) ** 2
    freq = np.fft.rfftfreq(fluct.size, d=(grid[1] - grid[0]) / (2 * math.pi))  # cycles per turn
    band = (freq > 0.5) & (freq < 50.0)
    total = spec[band].sum()
    f_peak = float(freq[band][np.argmax(spec[band])]) if total > 0 else math.nan
    in3 = (freq >= 2.5) & (freq <= 3.5)
    P3 = float(spec[in3].sum() / total) if total > 0 else 0.0
    return Shape(turns=float(turns), depth=depth, f_peak=f_peak, P3=P3)


#: Forward speeds [m/s] below which a sign change of ``u`` is rounding, not a reversal (a
#: robot at rest has u of order 1e-18 m/s, of either sign), and the distance [m] a path must
#: leave its start by to be a path at all.
SPEED_FLOOR = 1e-9
STILL_M = 1e-9


def reversals(u: np.ndarray) -> int:
    """How often the forward speed ``u`` changes sign (speeds within :data:`SPEED_FLOOR` of zero
    skipped): each is a cusp of the drawn path, where the robot stops and backs along its heading."""
    signs = np.sign(u[np.abs(u) > SPEED_FLOOR])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def path_words(x: np.ndarray, y: np.ndarray, u: np.ndarray) -> str:
    """What the drawn path is, in words a report can print, from :func:`path_shape` and
    :func:`reversals`: "close to one circle" only when the path has no cusp, turns at least
    twice and its radius of curvature varies by less than :data:`CIRCLE_DEPTH` of its mean."""
    reach = np.hypot(x - x[0], y - y[0])
    if not np.any(reach > STILL_M):  # (NaN compares false: a path that left the numbers is no path)
        if np.all(np.isfinite(reach)):
            return f"stays at its start (it never moves {STILL_M:g} m from it)"
    n = reversals(u)
    if n:
        return (f"reverses {n} time{'s' if n != 1 else ''} (u changes sign, a cusp each time), so it is "
                "not a smooth curve such as a circle")
    sh = path_shape(x, y)
    if not sh.turns >= 2.0:
        return f"turns through {sh.turns:.2f} turns of heading in all, too few to measure its shape"
    how = f"its radius of curvature varies by {sh.depth:.2f} of its mean over {sh.turns:.1f} turns"
    if sh.depth < CIRCLE_DEPTH:
        return f"is close to one circle ({how}; a circle: < {CIRCLE_DEPTH:g})"
    return f"is not a circle ({how}, peaking {sh.f_peak:.2f} times a turn of heading)"
