"""Names and units of every column a sweep report shows: one table, read by the axes, colour
bars, titles and tables of the sweep page (:func:`label`, :func:`name`).

A column is a varied key (``initial_state.gamma_dot``, ``params.h``, ``controller.gains.k5``,
``integration.rtol``, ``model``), a relative error (``rel.params.h``, ``error_size``), or a
metric of the run (:data:`METRICS`; ``final_<state>``). An unknown column is shown as itself,
so a new metric is never hidden, only unlabelled.

:func:`diverged` flags values no physical run of this robot reaches (a state beyond
:data:`DIVERGED_ABOVE` in SI units is an integration that left the physics, not a result).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.sliding_mode import GAIN_KEYS
from ..dynamics.params import PARAM_DOC
from ..dynamics.state import STATE_LABELS, STATE_UNITS

#: What each state component is, in words (units in :data:`twbr_cli.dynamics.state.STATE_UNITS`).
STATE_WORDS: dict[str, str] = {
    "x": "position x", "y": "position y", "theta": "heading theta", "gamma": "tilt gamma",
    "u": "forward speed u", "theta_dot": "yaw rate theta_dot", "gamma_dot": "tilt rate gamma_dot",
}

#: Units of the controller's gains (:class:`twbr_cli.control.sliding_mode.Gains`).
GAIN_UNITS: dict[str, str] = {"k1": "m/s^2", "k2": "1/s", "k3": "rad/s^2", "k4": "1/s", "k5": "rad/s^2",
                              "k6": "1/s", "c1": "1/s", "c2": "1/s", "c3": "1/s"}

#: Metrics of a run: column -> (words, unit; "" when dimensionless).
METRICS: dict[str, tuple[str, str]] = {
    "balanced": ("balanced, |gamma(t_end)| < 0.01 rad", ""),
    "passed": ("passed the sweep's success test", ""),
    "failed": ("failed to integrate", ""),
    "outcome": ("outcome (lost, offset, recovering, balanced)", ""),
    "final_abs_gamma": ("final tilt |gamma(t_end)|", "rad"),
    "prior_abs_gamma": ("tilt |gamma| one window before the end", "rad"),
    "max_abs_gamma": ("largest tilt max |gamma|", "rad"),
    "settle_time_gamma": ("tilt settling time (|gamma| < 0.01 rad from then on)", "s"),
    "max_abs_theta_dot_error": ("largest yaw-rate error max |theta_dot - theta_dot_d|", "rad/s"),
    "rms_theta_dot_error": ("RMS yaw-rate error", "rad/s"),
    "final_abs_theta_dot_error": ("final yaw-rate error", "rad/s"),
    "max_abs_heading_error": ("largest heading error max |theta - theta_d|", "rad"),
    "final_abs_heading_error": ("final heading error", "rad"),
    "peak_abs_tau1": ("peak wheel-1 torque |tau1|", "N m"),
    "peak_abs_tau2": ("peak wheel-2 torque |tau2|", "N m"),
    "torque_total_variation_per_s": ("torque total variation per second", "N m/s"),
    "work_energy_residual": ("work-energy residual max |E - E0 - W|", "J"),
    "turn_centre_x": ("centre of the final turn, x", "m"),
    "turn_centre_y": ("centre of the final turn, y", "m"),
    "turn_radius": ("radius of the final turn", "m"),
    "energy_initial": ("initial energy E0", "J"),
    "energy_max_abs_drift": ("energy drift max |E - E0|", "J"),
    "energy_max_rel_drift": ("relative energy drift max |E - E0| / |E0|", ""),
    "nfev": ("right-hand-side evaluations", ""),
    "error_size": ("size of the relative parameter errors", ""),
    "model": ("plant model (modified, conventional)", ""),
    "integration.rtol": ("solver relative tolerance rtol", ""),
    "integration.atol": ("solver absolute tolerance atol", ""),
}

#: Magnitude (SI units) past which a state or metric value is flagged as diverged.
DIVERGED_ABOVE = 1e6


def _lookup(key: str) -> tuple[str, str] | None:
    if key in METRICS:
        return METRICS[key]
    head, _, tail = key.partition(".")
    if head == "rel":
        inner = _lookup(tail)
        return (f"relative error of {inner[0] if inner else tail}", "") if inner else None
    if head == "initial_state" and tail in STATE_UNITS:
        return f"initial {STATE_WORDS[tail]}0", STATE_UNITS[tail]
    if head == "params" and tail in PARAM_DOC:
        unit, meaning = PARAM_DOC[tail]
        return f"{meaning} {tail}", unit
    if key.startswith("controller.gains.") and key.rsplit(".", 1)[1] in GAIN_KEYS:
        k = key.rsplit(".", 1)[1]
        return f"controller gain {k}", GAIN_UNITS.get(k, "")
    if key.startswith("controller.params.") and key.rsplit(".", 1)[1] in PARAM_DOC:
        k = key.rsplit(".", 1)[1]
        unit, meaning = PARAM_DOC[k]
        return f"controller's {meaning} {k}", unit
    if key.startswith("final_") and key[6:] in STATE_UNITS:
        return f"final {STATE_WORDS[key[6:]]}", STATE_UNITS[key[6:]]
    return None


def name(key: str) -> str:
    """The words for a column, without its unit (the key itself when unknown)."""
    found = _lookup(key)
    return found[0] if found else key


def unit(key: str) -> str:
    found = _lookup(key)
    return found[1] if found else ""


def label(key: str) -> str:
    """Axis label of a column: words and unit, e.g. ``initial tilt rate gamma_dot0 [rad/s]``."""
    found = _lookup(key)
    if found is None:
        return key
    words, u = found
    return f"{words} [{u}]" if u else words


#: Columns that count things (no physical magnitude to exceed).
COUNTS = frozenset({"sample", "nfev"})


def diverged(value: Any, key: str = "") -> bool:
    """True for a number no run of this robot reaches: infinite, or beyond :data:`DIVERGED_ABOVE`
    (column ``key``: never for the counts in :data:`COUNTS`)."""
    if key in COUNTS:
        return False
    try:
        v = float(value)
    except (TypeError, ValueError):
        return False
    return math.isinf(v) or abs(v) > DIVERGED_ABOVE


def count_diverged(values: np.ndarray, key: str = "") -> int:
    """How many of ``values`` (an array of column ``key``) :func:`diverged` says, at array speed."""
    if key in COUNTS:
        return 0
    v = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        return int(np.count_nonzero(np.isinf(v) | (np.abs(v) > DIVERGED_ABOVE)))


__all__ = ["COUNTS", "DIVERGED_ABOVE", "METRICS", "STATE_LABELS", "count_diverged", "diverged", "label",
           "name", "unit"]
