r"""Batch simulation: many cases stepped at once with fixed-step RK4.

The single-case paths (:func:`twbr_cli.sim.open_loop.simulate_open_loop`, and
``control.simulate_closed_loop``) integrate one case with ``solve_ivp`` to tight tolerances.
A sweep needs thousands of cases, so this module steps a whole batch with the classical
fourth-order Runge-Kutta method at a fixed step ``h``:

* **open loop**: ``h = dt`` (a constant torque may be applied);
* **closed loop**: the controller samples the state every ``dt = 1 / rate_hz`` (zero-order
  hold, exactly as in the single-case path) and the plant is advanced by ``substeps`` RK4
  steps of ``h = dt / substeps`` between samples. The torque is constant over each sample
  interval, so the right-hand side is smooth inside it and RK4 keeps its fourth order.

Two backends compute the same thing:

``"numpy"``
    The batch is an array dimension (states ``(7, N)``, parameters ``(N,)``) and every
    evaluation calls :func:`twbr_cli.dynamics.models.rhs` and ``control.control_step`` themselves:
    no second copy of the physics. It handles every controller option.
``"numba"``
    Compiled loops. The closed loop runs :func:`.sweep_kernels.closed_loop_lanes`: blocks of
    16 cases stepped together, each RK4 stage a loop over the cases that LLVM vectorises
    (structure of arrays, a polynomial sine/cosine of our own, no branches); the open loop one
    compiled loop per case over the whole time span, the state held in registers.
    Their right-hand side (:func:`_deriv`) and controller are a second transcription of
    :mod:`twbr_cli.dynamics.models` and :mod:`twbr_cli.control.sliding_mode`; ``tests/test_batch.py``
    holds them to
    those modules at random states to ``1e-12`` and holds the two backends to each other,
    so no unchecked physics enters. The control-affine coefficients are probed from the
    compiled model exactly as :func:`twbr_cli.dynamics.models.control_affine_terms` probes the numpy
    one.

``"auto"`` picks numba: measured on this project's 2-core machine (``benchmarks/run.py``)
it steps ~7x more closed-loop cases per second than the numpy backend (~2.5x in open loop),
because numpy allocates and sweeps ~60 temporary arrays per right-hand side (and ~7x that
per controller sample, whose eq. (30) coefficients are probed from the model) while the
compiled loop keeps the state in registers.

Work-energy bookkeeping: the motors' work ``W = int tau1 (phi1dot - gdot) + tau2 (phi2dot - gdot) dt``
is integrated as an eighth state by the same RK4 stages, so ``E(t) - E0 - W(t)`` is the
work-energy residual of the batch run (zero to integration accuracy for an MM plant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control.sliding_mode import GAIN_KEYS
from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import PARAM_KEYS, RobotParams
from ..dynamics.state import N_STATE, Idx
from . import metrics
from .closed_loop import plant_step
from .jit import numba_available as _numba_available
from .metrics import GAMMA_TOL, OUTCOME_WINDOW, TRACKING_FROM, classify_outcome
from .rk4 import rk4_step

BACKENDS: tuple[str, ...] = ("auto", "numpy", "numba")


#: Metrics of an open-loop batch run, one value per case.
OPEN_LOOP_METRICS: tuple[str, ...] = ("energy_initial", "energy_max_abs_drift", "energy_max_rel_drift",
                                      "work_energy_residual")
#: Metrics the closed-loop kernels accumulate over the control samples, in their row order.
KERNEL_METRICS: tuple[str, ...] = (
    "final_abs_gamma", "settle_time_gamma", "max_abs_theta_dot_error", "rms_theta_dot_error",
    "peak_abs_tau1", "peak_abs_tau2", "torque_total_variation_per_s", "work_energy_residual",
    "balanced", "max_abs_heading_error", "max_abs_gamma", "prior_abs_gamma",
)
#: Metrics of a closed-loop batch run, one value per case: the names (and meaning) of
#: ``control.closed_loop_metrics``; five come from the final state, and ``outcome`` from
#: ``control.classify_outcome`` (the same function as the single-case path).
CLOSED_LOOP_METRICS: tuple[str, ...] = KERNEL_METRICS + (
    "final_abs_heading_error", "final_abs_theta_dot_error", "turn_centre_x", "turn_centre_y", "turn_radius",
    "outcome",
)


@dataclass
class BatchResult:
    """Outcome of a batch run.

    Attributes
    ----------
    final_states : ndarray, shape (7, N)
        State of every case at ``t_end`` (NaN where a case diverged).
    metrics : dict of ndarray (N,)
        Per-case metrics (:data:`OPEN_LOOP_METRICS` or :data:`CLOSED_LOOP_METRICS`).
    t_end, dt : float
        Simulated span and sample (control) period [s].
    substeps : int
        RK4 steps per sample period.
    backend : str
        The backend that ran (``"numpy"`` or ``"numba"``).
    """

    final_states: np.ndarray
    metrics: dict[str, np.ndarray]
    t_end: float
    dt: float
    substeps: int
    backend: str
    finite: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    @property
    def n_cases(self) -> int:
        return int(self.final_states.shape[1])

    @property
    def rk4_steps(self) -> int:
        """RK4 steps taken in total (all cases)."""
        return self.n_cases * n_samples(self.t_end, self.dt) * self.substeps


def n_samples(t_end: float, dt: float) -> int:
    """Number of sample periods in ``[0, t_end]``; ``t_end`` must be a multiple of ``dt``."""
    n = int(round(t_end / dt))
    if n < 1 or abs(n * dt - t_end) > 1e-9 * max(t_end, 1.0):
        raise ValueError(f"t_end ({t_end}) must be a positive multiple of the step dt ({dt})")
    return n


def pack_params(p: RobotParams, n: int) -> np.ndarray:
    """Parameters as an array ``(11, n)`` in :data:`~twbr_cli.dynamics.params.PARAM_KEYS` order."""
    return np.array([np.broadcast_to(np.asarray(getattr(p, k), float), (n,)) for k in PARAM_KEYS])


def _batch_states(x0: np.ndarray) -> np.ndarray:
    x0 = np.array(x0, dtype=float)
    if x0.ndim == 1:
        x0 = x0[:, None]
    if x0.ndim != 2 or x0.shape[0] != N_STATE:
        raise ValueError(f"x0 must have shape (7, N), got {x0.shape}")
    return x0


def _coupling_array(model: Model | str | Any, n: int) -> np.ndarray:
    if isinstance(model, (Model, str)):
        return np.full(n, models.as_model(model).coupling)
    return np.broadcast_to(np.asarray(model, float), (n,)).copy()


def _resolve_backend(backend: str) -> str:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "auto":
        return "numba" if _numba_available() else "numpy"
    return backend


# --------------------------------------------------------------------------------------
# numpy backend: the batch as an array dimension, physics from models.py / control.py
# --------------------------------------------------------------------------------------


def _rk4_numpy(x: np.ndarray, h: float, p: RobotParams, tau: tuple[Any, Any], c: np.ndarray) -> np.ndarray:
    """One RK4 step of ``[state; W]`` (8, N) with :func:`models.rhs` and the motor power."""

    def f(y: np.ndarray) -> np.ndarray:
        s = y[:N_STATE]
        return np.concatenate([models.rhs(0.0, s, p, tau, c), models.motor_power(s, p, tau[0], tau[1])[None]])

    return rk4_step(f, x, h)


def _open_loop_numpy(c, p, x0, tau, dt, n):
    N = x0.shape[1]
    tau = (np.broadcast_to(np.asarray(tau[0], float), (N,)), np.broadcast_to(np.asarray(tau[1], float), (N,)))
    y = np.vstack([x0, np.zeros((1, N))])
    e0 = models.total_energy(x0, p)
    drift = np.zeros(N)
    residual = np.zeros(N)
    with np.errstate(all="ignore"):
        for _ in range(n):
            y = _rk4_numpy(y, dt, p, tau, c)
            change = models.total_energy(y[:N_STATE], p) - e0
            drift = np.fmax(drift, np.abs(change))
            residual = np.fmax(residual, np.abs(change - y[N_STATE]))
    return y[:N_STATE], e0, drift, residual


# --------------------------------------------------------------------------------------
# numba backend
# --------------------------------------------------------------------------------------

_KERNELS: dict[str, Any] = {}


def _kernels() -> dict[str, Any]:
    """Compile (or load from numba's on-disk cache) the numba kernels, once per process."""
    if not _KERNELS:
        from . import batch_kernels as _batch_numba  # numba compiles at import: only when chosen
        from . import sweep_kernels

        _KERNELS.update(
            deriv=_batch_numba.deriv_batch,
            open_loop=_batch_numba.open_loop,
            consts=_batch_numba.plant_constants,
            control=_batch_numba.control_batch,
            lqr_control=_batch_numba.lqr_control_batch,
            law_codes={"sliding_mode": _batch_numba.LAW_SLIDING_MODE, "lqr": _batch_numba.LAW_LQR},
            closed_loop=sweep_kernels.closed_loop_lanes,
            closed_loop_per_case=_batch_numba.closed_loop,
            energy=_batch_numba.energy_batch,
        )
    return _KERNELS


def simulate_open_loop_batch(
    model: Model | str | Any,
    params: RobotParams,
    x0: np.ndarray,
    t_end: float,
    dt: float,
    tau: tuple[Any, Any] = (0.0, 0.0),
    backend: str = "auto",
) -> BatchResult:
    """Open-loop (constant-torque) response of N cases by fixed-step RK4.

    Parameters
    ----------
    model : Model, str, or array (N,)
        MM or CM for all cases, or the coupling factor ``c`` per case (1: MM, 0: CM).
    params : RobotParams
        Fields may be arrays ``(N,)``.
    x0 : ndarray, shape (7, N) or (7,)
        Initial states, component first.
    t_end, dt : float
        Span and RK4 step [s]; ``t_end`` a multiple of ``dt``.
    tau : (float or ndarray, float or ndarray)
        Constant torques ``(tau1, tau2)`` [N m].
    backend : {"auto", "numpy", "numba"}

    Returns
    -------
    BatchResult
        With :data:`OPEN_LOOP_METRICS`: the initial energy [J], the largest ``|E(t) - E0|`` over
        the RK4 steps (absolute [J] and relative to ``|E0|``: the energy's change, which with
        torques is also the motors' work ``W``) and the largest ``|E(t) - E0 - W(t)|`` (the
        work-energy residual [J]: the same as the change with no torque).
    """
    x0 = _batch_states(x0)
    N = x0.shape[1]
    n = n_samples(t_end, dt)
    c = _coupling_array(model, N)
    backend = _resolve_backend(backend)
    if backend == "numpy":
        final, e0, drift, residual = _open_loop_numpy(c, params, x0, tau, dt, n)
    else:
        k = _kernels()
        P = pack_params(params, N)
        t1 = np.broadcast_to(np.asarray(tau[0], float), (N,)).copy()
        t2 = np.broadcast_to(np.asarray(tau[1], float), (N,)).copy()
        final, e0, drift, residual = k["open_loop"](np.ascontiguousarray(x0), P, c, t1, t2, float(dt), int(n))
    metrics = {
        "energy_initial": e0,
        "energy_max_abs_drift": drift,
        "energy_max_rel_drift": drift / np.abs(e0),
        "work_energy_residual": residual,
    }
    finite = np.all(np.isfinite(final), axis=0)
    return BatchResult(final, metrics, float(t_end), float(dt), 1, backend, finite)


def rhs_batch(
    state: np.ndarray, params: RobotParams, tau1: Any, tau2: Any, model: Model | str | Any
) -> np.ndarray:
    """The compiled right-hand side over a batch, ``(7, N)``: for testing against :func:`models.rhs`."""
    state = _batch_states(state)
    N = state.shape[1]
    k = _kernels()
    return k["deriv"](
        np.ascontiguousarray(state), pack_params(params, N), _coupling_array(model, N),
        _per_case(tau1, N, 0.0), _per_case(tau2, N, 0.0),
    )


def _per_case(value: Any, n: int, none: float) -> np.ndarray:
    if value is None:
        return np.full(n, none)
    return np.broadcast_to(np.asarray(value, float), (n,)).copy()


def _gains_array(gains: Any, n: int) -> np.ndarray:
    if gains is None:  # an LQR: no sliding-mode gains (the kernel does not read them)
        return np.zeros((len(GAIN_KEYS), n))
    return np.array([np.broadcast_to(np.asarray(getattr(gains, k), float), (n,)) for k in GAIN_KEYS])


def _lqr_gain_array(config: Any, n: int) -> np.ndarray:
    """The LQR gain ``K`` flattened row-major per case, ``(12, n)`` (zeros for a sliding-mode config)."""
    if getattr(config, "law", "") != "lqr":
        return np.zeros((12, n))
    K = np.asarray(config.gain, float)
    if K.ndim == 2:
        return np.repeat(K.reshape(12, 1), n, axis=1)
    return np.ascontiguousarray(K.reshape(12, -1))


def lqr_control_batch(x: np.ndarray, z: np.ndarray, config: Any) -> np.ndarray:
    """The compiled LQR law over a batch, ``(6, N)``: for testing against :func:`control.lqr.control_law`."""
    x = _batch_states(x)
    N = x.shape[1]
    return _kernels()["lqr_control"](
        np.ascontiguousarray(x), np.ascontiguousarray(np.asarray(z, float)), _lqr_gain_array(config, N),
        _per_case(config.theta_dot_d, N, 0.0), _per_case(config.torque_limit, N, math.inf),
    )


def control_batch(x: np.ndarray, z: np.ndarray, config: Any) -> np.ndarray:
    """The compiled control law over a batch, ``(6, N)``: tau1, tau2, udot_d, s1, s2, s3.

    For testing against :func:`control.control_law`.
    """
    x = _batch_states(x)
    N = x.shape[1]
    k = _kernels()
    return k["control"](
        np.ascontiguousarray(x), np.ascontiguousarray(np.asarray(z, float)), pack_params(config.params, N),
        _coupling_array(config.model, N), _gains_array(config.gains, N),
        _per_case(config.theta_dot_d, N, 0.0), _per_case(config.gamma_d, N, 0.0),
        _per_case(config.boundary_layer, N, 0.0), _per_case(config.torque_limit, N, math.inf),
    )


def simulate_closed_loop_batch(
    plant_model: Model | str | Any,
    plant_params: RobotParams,
    x0: np.ndarray,
    config: Any,
    t_end: float,
    substeps: int = 1,
    backend: str = "auto",
) -> BatchResult:
    """Digital closed loop of N cases (sliding mode or LQR), as ``sim.closed_loop.simulate_closed_loop``
    per case.

    Parameters
    ----------
    plant_model : Model, str, or array (N,)
        The plant's equations (or coupling factor per case).
    plant_params : RobotParams
        The plant's parameters; fields may be arrays ``(N,)``.
    x0 : ndarray, shape (7, N)
    config : control.ControllerConfig or control.lqr.LqrConfig
        The controller's own model and parameters (separate from the plant's), gains and
        options; any numeric field may hold an array ``(N,)``; ``rate_hz`` is one number.
    t_end : float
        Span [s], a whole number of control periods.
    substeps : int
        RK4 steps per control period.
    backend : {"auto", "numpy", "numba"}

    Returns
    -------
    BatchResult
        With :data:`CLOSED_LOOP_METRICS` (names and meaning as ``control.closed_loop_metrics``,
        measured at every control sample instead of at output samples). A case whose state
        leaves the finite numbers gets NaN metrics and ``balanced = 0``.
    """
    x0 = _batch_states(x0)
    N = x0.shape[1]
    dt = 1.0 / float(config.rate_hz)
    n = n_samples(t_end, dt)
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    backend = _resolve_backend(backend)
    c = _coupling_array(plant_model, N)
    if backend == "numpy":
        final, M = _closed_loop_numpy(c, plant_params, x0, config, dt, n, int(substeps))
    else:
        args = closed_loop_kernel_args(c, plant_params, x0, config, t_end, substeps)
        final, M = _kernels()["closed_loop"](*args)
    metrics = {name: M[i] for i, name in enumerate(KERNEL_METRICS)}
    metrics.update(_final_state_metrics(x0, final, config, float(t_end), N))

    metrics["outcome"] = classify_outcome(metrics["final_abs_gamma"], metrics["prior_abs_gamma"],
                                          metrics["max_abs_gamma"])
    finite = np.all(np.isfinite(final), axis=0)
    return BatchResult(final, metrics, float(t_end), dt, int(substeps), backend, finite)


def closed_loop_kernel_args(c: np.ndarray, plant_params: RobotParams, x0: np.ndarray, config: Any,
                            t_end: float, substeps: int) -> tuple:
    """The arguments of the compiled closed loop (:func:`.sweep_kernels.closed_loop_lanes`; the
    per-case ``batch_kernels.closed_loop`` takes the same with ``dt`` an array ``(N,)``)."""
    N = x0.shape[1]
    return (
        np.ascontiguousarray(x0), pack_params(plant_params, N), c, pack_params(config.params, N),
        _coupling_array(config.model, N), _gains_array(getattr(config, "gains", None), N),
        _per_case(config.theta_dot_d, N, 0.0), _per_case(config.gamma_d, N, 0.0),
        _per_case(config.boundary_layer, N, 0.0), _per_case(config.torque_limit, N, math.inf),
        1.0 / float(config.rate_hz), float(t_end), int(substeps),
        GAMMA_TOL, TRACKING_FROM, float(OUTCOME_WINDOW),
        _kernels()["law_codes"][config.law], _lqr_gain_array(config, N),
        _per_case(getattr(config, "u_d", 0.0), N, 0.0),
    )


def _final_state_metrics(x0: np.ndarray, final: np.ndarray, config: Any, t_end: float, N: int) -> dict:
    """The path metrics of ``control.closed_loop_metrics`` that depend on the final state only."""

    thd_ref = _per_case(config.theta_dot_d, N, 0.0)
    with np.errstate(invalid="ignore"):  # diverged cases have non-finite states: NaN, already counted
        centre = metrics.turn_centre(final)
    return {
        "final_abs_heading_error": np.abs(final[Idx.theta] - (x0[Idx.theta] + thd_ref * t_end)),
        "final_abs_theta_dot_error": np.abs(final[Idx.theta_dot] - thd_ref),
        "turn_centre_x": centre[0],
        "turn_centre_y": centre[1],
        "turn_radius": np.hypot(centre[0] - final[Idx.x], centre[1] - final[Idx.y]),
    }


def _closed_loop_numpy(c, plant_params, x0, config, dt, n, substeps):
    """The closed loop with control.py's own functions over the batch (the reference backend)."""

    N = x0.shape[1]
    x = x0.copy()
    z = config.initial_state(x)
    w = np.zeros(N)
    e0 = models.total_energy(x, plant_params)
    thd_ref = _per_case(config.theta_dot_d, N, 0.0)
    peak1 = np.zeros(N)
    peak2 = np.zeros(N)
    tv = np.zeros(N)
    prev = None
    last_out = np.full(N, -1)
    err_max = np.zeros(N)
    err_sq = np.zeros(N)
    n_err = 0
    resid = np.zeros(N)
    head = np.zeros(N)
    th0 = x[Idx.theta].copy()
    gmax = np.zeros(N)
    j_prior = max(n - int(round(OUTCOME_WINDOW / dt)), 0)
    g_prior = np.zeros(N)
    alive = np.ones(N, bool)
    with np.errstate(all="ignore"):
        for j in range(n + 1):
            t = j * dt
            out = config.compute(x, z)
            tau1 = np.broadcast_to(out.tau1, (N,))
            tau2 = np.broadcast_to(out.tau2, (N,))
            if j < n:
                peak1 = np.fmax(peak1, np.abs(tau1))
                peak2 = np.fmax(peak2, np.abs(tau2))
                if prev is not None:
                    tv = tv + np.abs(tau1 - prev[0]) + np.abs(tau2 - prev[1])
                prev = (tau1, tau2)
            last_out = np.where(~(np.abs(x[Idx.gamma]) < GAMMA_TOL), j, last_out)
            if t >= TRACKING_FROM - 1e-12:
                e = x[Idx.theta_dot] - thd_ref
                err_max = np.fmax(err_max, np.abs(e))
                err_sq = err_sq + e * e
                n_err += 1
            resid = np.fmax(resid, np.abs(models.total_energy(x, plant_params) - e0 - w))
            head = np.fmax(head, np.abs(x[Idx.theta] - (th0 + thd_ref * t)))
            gmax = np.fmax(gmax, np.abs(x[Idx.gamma]))
            if j == j_prior:
                g_prior = np.abs(x[Idx.gamma])
            if j == n:
                break
            z = config.advance(x, z, out)
            x, w = plant_step(x, tau1, tau2, dt, c, plant_params, substeps, w)
            alive &= np.all(np.isfinite(x), axis=0)
    g = x[Idx.gamma]
    M = np.array([
        np.abs(g),
        np.where(last_out == n, np.nan, (last_out + 1) * dt),
        err_max if n_err else np.full(N, np.nan),
        np.sqrt(err_sq / n_err) if n_err else np.full(N, np.nan),
        peak1, peak2, tv / (n * dt), resid,
        (np.abs(g) < GAMMA_TOL).astype(float),
        head, gmax, g_prior,
    ])
    M[:, ~alive] = np.nan
    M[8, ~alive] = 0.0
    return x, M
