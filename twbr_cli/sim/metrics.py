"""Metrics of a run, computed from its trajectory: energy drift, contact, closed-loop tilt,
tracking and outcome. The thresholds are defined here once."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.sliding_mode import ControllerConfig
from ..dynamics.contact import ContactForces
from ..dynamics.state import Idx
from .settings import Trajectory

#: Threshold [rad] for "balanced" and the settling time of gamma.
GAMMA_TOL = 0.01

#: Time [s] after which the yaw-rate tracking error is measured.
TRACKING_FROM = 5.0
#: The yes/no columns of a sweep's results (1 or 0; a cell of a map: the fraction of its samples):
#: ``passed`` (what ``success:`` sets), ``balanced``, ``failed`` (the integration failed).
FLAG_METRICS: tuple[str, ...] = ("passed", "balanced", "failed")

#: Window [s] at the end of a run over which :func:`classify_outcome` judges convergence.
OUTCOME_WINDOW = 1.0

#: Outcome of a run, by code (the metric ``outcome`` holds the index): see :func:`classify_outcome`.
OUTCOMES: tuple[str, ...] = ("lost", "offset", "recovering", "balanced")

#: Relative change of |gamma| over the last :data:`OUTCOME_WINDOW` below which it is "held".
OUTCOME_HELD = 0.1

METRIC_KEYS: tuple[str, ...] = (
    "final_abs_gamma", "settle_time_gamma", "max_abs_theta_dot_error", "rms_theta_dot_error",
    "peak_abs_tau1", "peak_abs_tau2", "torque_total_variation_per_s", "work_energy_residual", "balanced",
    "max_abs_heading_error", "final_abs_heading_error", "final_abs_theta_dot_error",
    "turn_centre_x", "turn_centre_y", "turn_radius",
    "max_abs_gamma", "prior_abs_gamma", "outcome",
)


def classify_outcome(final_abs_gamma: Any, prior_abs_gamma: Any, max_abs_gamma: Any) -> np.ndarray:
    """What a run did with its tilt, as a code into :data:`OUTCOMES` (float array, or a float).

    Rules, in order (``g1 = |gamma(t_end)|``, ``g0 = |gamma(t_end - OUTCOME_WINDOW)|``,
    ``gmax = max |gamma|`` over the run):

    - ``0 lost``: a non-finite value (the state left the numbers), or ``gmax >= pi/2`` (the
      chassis fell past horizontal: a real one hits the floor, whatever the simulation does
      next);
    - ``3 balanced``: ``g1 < GAMMA_TOL`` (the ``balanced`` metric);
    - ``0 lost``: ``g1 > (1 + OUTCOME_HELD) g0`` (|gamma| growing at the end: diverging);
    - ``2 recovering``: ``g1 < (1 - OUTCOME_HELD) g0``: |gamma| still falling by more than 10 %
      per second at the end (on the sliding surface ``s2 = 0`` it falls as ``exp(-c2 t)``, 33 %
      per second for ``c2 = 0.4``), so the run is converging but slower than its span;
    - ``1 offset``: otherwise: |gamma| held (within 10 % over the last second) outside
      ``GAMMA_TOL``: the loop settled at a tilt offset.

    A run shorter than the window has ``g0 = |gamma(0)|`` (:func:`prior_index`): the last three
    rules then compare its end with its start, and ``offset`` says only that |gamma| changed by
    less than 10 % over the run, not that it settled (the sweep page says so).
    """
    g1 = np.asarray(final_abs_gamma, dtype=float)
    g0 = np.asarray(prior_abs_gamma, dtype=float)
    gmax = np.asarray(max_abs_gamma, dtype=float)
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(g1) & np.isfinite(g0) & np.isfinite(gmax)
        fell = ~finite | (gmax >= math.pi / 2)
        code = np.where(g1 < (1.0 - OUTCOME_HELD) * g0, 2.0, 1.0)
        code = np.where(g1 > (1.0 + OUTCOME_HELD) * g0, 0.0, code)
        code = np.where(g1 < GAMMA_TOL, 3.0, code)
    out = np.where(fell, 0.0, code)
    return out if out.ndim else float(out)


def prior_index(t: np.ndarray) -> int:
    """Index of the sample ``OUTCOME_WINDOW`` before the end (the first sample if the run is shorter)."""
    target = t[-1] - OUTCOME_WINDOW
    return int(min(np.searchsorted(t, target - 1e-9), t.size - 1)) if target > t[0] else 0


def turn_centre(state: np.ndarray) -> np.ndarray:
    """Centre ``(x_c, y_c)`` [m] of the circle the robot is tracing at this state.

    ``(x - R sin theta, y + R cos theta)`` with the signed radius ``R = u / thetadot``
    (positive thetadot turns left, counter-clockwise); shape ``(2,)`` or ``(2, N)``; NaN when
    ``thetadot = 0`` (a straight line has no centre).
    """
    state = np.asarray(state, dtype=float)
    thd = state[Idx.theta_dot]
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(thd != 0, state[Idx.u] / np.where(thd != 0, thd, 1.0), np.nan)
    th = state[Idx.theta]
    return np.array([state[Idx.x] - radius * np.sin(th), state[Idx.y] + radius * np.cos(th)])


def settle_time(t: np.ndarray, value: np.ndarray, tol: float) -> float:
    """First time after which ``|value| < tol`` for the rest of the run; NaN if it never settles."""
    outside = np.abs(value) >= tol
    if outside[-1]:
        return math.nan
    if not np.any(outside):
        return float(t[0])
    return float(t[np.nonzero(outside)[0][-1] + 1])


def closed_loop_metrics(traj: Trajectory, config: ControllerConfig) -> dict[str, float]:
    """Metrics of one closed-loop run (issue 4, item 5).

    Returns
    -------
    dict
        ``final_abs_gamma`` [rad]; ``settle_time_gamma`` [s] (``|gamma|`` stays below
        :data:`GAMMA_TOL`; NaN if never); ``max_abs_theta_dot_error`` and ``rms_theta_dot_error``
        [rad/s] of ``thetadot - thetadot_d`` over ``t >= 5 s`` (NaN for shorter runs);
        ``peak_abs_tau1``, ``peak_abs_tau2`` [N m] and ``torque_total_variation_per_s``
        (``sum |tau_i[k+1] - tau_i[k]|`` over both wheels, per second) [N m/s], at the full
        control rate when the trajectory carries them, else from the output samples;
        ``work_energy_residual`` [J] (max over the run of ``|E - E0 - W|``); ``balanced``
        (``|gamma(t_end)| < GAMMA_TOL``). Beyond the issue's list, for the path: the heading
        error ``theta - theta_d`` with ``theta_d = theta(0) + thetadot_d t`` (max over the run
        and final) [rad], the final ``|thetadot - thetadot_d|`` [rad/s], and the centre and
        radius of the circle the robot traces at the end (:func:`turn_centre`) [m]. For the
        outcome: ``max_abs_gamma`` (over the run) and ``prior_abs_gamma``
        (``|gamma(t_end - OUTCOME_WINDOW)|``; ``|gamma(0)|`` for a shorter run) [rad], and
        ``outcome``, a code into :data:`OUTCOMES` (:func:`classify_outcome`).
    """
    t = traj.t
    gamma = traj.states[Idx.gamma]
    ex = traj.extra
    late = t >= TRACKING_FROM - 1e-12
    err = traj.states[Idx.theta_dot][late] - config.theta_dot_d
    duration = float(t[-1] - t[0])
    if "torque_total_variation" in ex:
        tv = float(ex["torque_total_variation"][0])
        peak1, peak2 = float(ex["peak_abs_tau1"][0]), float(ex["peak_abs_tau2"][0])
    else:
        tv = float(np.sum(np.abs(np.diff(ex["tau1"]))) + np.sum(np.abs(np.diff(ex["tau2"]))))
        peak1, peak2 = float(np.max(np.abs(ex["tau1"]))), float(np.max(np.abs(ex["tau2"])))
    heading_error = traj.states[Idx.theta] - (traj.states[Idx.theta, 0] + config.theta_dot_d * (t - t[0]))
    with np.errstate(invalid="ignore"):  # a non-finite final state has no centre: NaN
        centre = turn_centre(traj.states[:, -1])
    prior = float(abs(gamma[prior_index(t)]))
    max_gamma = float(np.max(np.abs(gamma)))
    return {
        "final_abs_gamma": float(abs(gamma[-1])),
        "settle_time_gamma": settle_time(t, gamma, GAMMA_TOL),
        "max_abs_theta_dot_error": float(np.max(np.abs(err))) if err.size else math.nan,
        "rms_theta_dot_error": float(np.sqrt(np.mean(err**2))) if err.size else math.nan,
        "peak_abs_tau1": peak1,
        "peak_abs_tau2": peak2,
        "torque_total_variation_per_s": tv / duration if duration > 0 else math.nan,
        "work_energy_residual": float(np.max(np.abs(ex["work_energy_residual"]))),
        "balanced": bool(abs(gamma[-1]) < GAMMA_TOL),
        "max_abs_heading_error": float(np.max(np.abs(heading_error))),
        "final_abs_heading_error": float(abs(heading_error[-1])),
        "final_abs_theta_dot_error": float(abs(traj.states[Idx.theta_dot, -1] - config.theta_dot_d)),
        "turn_centre_x": float(centre[0]),
        "turn_centre_y": float(centre[1]),
        "turn_radius": float(np.hypot(*(centre - traj.states[:2, -1]))),
        "max_abs_gamma": max_gamma,
        "prior_abs_gamma": prior,
        "outcome": classify_outcome(abs(gamma[-1]), prior, max_gamma),
    }


def first_crossing(t: np.ndarray, values: np.ndarray) -> float | None:
    """The first time ``values`` goes below zero, linear between samples; None if never.

    A series already negative at ``t[0]`` crosses at ``t[0]``.
    """
    below = np.flatnonzero(values < 0)
    if below.size == 0:
        return None
    k = int(below[0])
    if k == 0:
        return float(t[0])
    v0, v1 = float(values[k - 1]), float(values[k])
    return float(t[k - 1] + (t[k] - t[k - 1]) * v0 / (v0 - v1))


def contact_summary(t: np.ndarray, cf: ContactForces) -> dict[str, Any]:
    """Does the motion keep both wheels on the ground? (``summary.json``: ``cases.<id>.contact``)

    Returns
    -------
    dict
        ``min_N1``, ``min_N2`` [N] (normal forces, positive up); ``first_lift_time`` [s]: the
        first time a normal force falls below zero (the model's no-lift assumption fails
        there; None if never), and ``first_lift_wheel`` (1, 2 or None); ``max_friction_ratio``:
        the largest ``|(F_x1 + F_x2, F_y)| / (N1 + N2)`` over the samples while both wheels
        push, the least friction coefficient that keeps the motion from slipping there.
    """
    times = {1: first_crossing(t, cf.N1), 2: first_crossing(t, cf.N2)}
    lifted = {w: v for w, v in times.items() if v is not None}
    wheel = min(lifted, key=lifted.get) if lifted else None
    total = cf.N1 + cf.N2
    friction = np.hypot(cf.F_x1 + cf.F_x2, cf.F_y)
    pushing = (cf.N1 > 0) & (cf.N2 > 0)
    ratio = float(np.max(friction[pushing] / total[pushing])) if np.any(pushing) else float("nan")
    return {
        "min_N1": float(np.min(cf.N1)),
        "min_N2": float(np.min(cf.N2)),
        "first_lift_time": lifted[wheel] if wheel is not None else None,
        "first_lift_wheel": wheel,
        "max_friction_ratio": ratio,
    }


def energy_summary(kinetic: np.ndarray, potential: np.ndarray) -> dict[str, Any]:
    """Initial energies and the drift ``max |E(t) - E0|`` (absolute [J] and over ``|E0|``)."""
    energy = kinetic + potential
    e0 = float(energy[0])
    drift = float(np.max(np.abs(energy - e0)))
    out: dict[str, Any] = {
        "initial_kinetic": float(kinetic[0]),
        "initial_potential": float(potential[0]),
        "initial_total": e0,
        "final_total": float(energy[-1]),
        "max_abs_drift": drift,
        "max_rel_drift": drift / abs(e0) if e0 != 0 else float("inf"),
    }
    if e0 == 0:  # a robot hanging at rest: no scale to divide by; say so (summary.json: null + this)
        out["max_rel_drift_reason"] = ("E0 = 0: relative drift undefined; max_abs_drift is the "
                                       "absolute drift [J]")
    return out
