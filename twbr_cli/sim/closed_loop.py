r"""The digital closed loop: the controller sampled at ``rate_hz``, the plant in between.

The plant
---------
:func:`simulate_closed_loop` integrates the plant (MM or CM, its own parameters) between
samples with a fixed-step classical Runge-Kutta scheme (:func:`plant_step`, ``substeps`` per
sample) together with the motors' work ``W = int tau1 (phi1dot - gd) + tau2 (phi2dot - gd) dt``,
so the work-energy residual ``E(t) - E(0) - W(t)`` checks the run (zero for an MM plant up to
integration error; for a CM plant it equals the work of CM's spurious term). The scheme is
held to ``solve_ivp`` (DOP853, tight tolerances) re-integrating the same held torques in
``tests/test_control.py``; ``integrator="solve_ivp"`` runs one ``solve_ivp`` per sample instead.
Accuracy, measured on the paper's start with 1 ms samples: one RK4 step per sample stays within
1.7e-9 (largest state component, SI units) of DOP853 at 1e-13 over 1 s, and two steps within
1.0e-10 (order 4); over 2 s of closed loop it is 2e-10 from the ``solve_ivp`` option at 1e-11
and 2.6x faster (``benchmarks/bench_closed_loop.py``). The work-energy residual of the paper's
30 s MM run is 1.4e-9 J (sgn) and 9e-12 J (boundary layer) for an energy that grows by 140 J.

Engines
-------
The loop below is the readable reference. With ``integrator="rk4"`` and a scalar case (every
run of ``twbr run``), ``engine="auto"`` runs the same loop compiled
(:func:`twbr_cli.sim.case_kernels.closed_loop_case`, numba, cached on disk): the reference's
floating-point operations in its order, so the same numbers bit for bit
(``tests/test_case_kernels.py``), some 200 times faster (one 30 s paper case: 14 ms of CPU;
``benchmarks/bench_closed_loop.py``). Without numba, or for array-valued configurations and
``integrator="solve_ivp"``, the numpy loop runs.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..control.lqr import LqrConfig
from ..control.sliding_mode import CTRL_STATE_LABELS, GAIN_KEYS, ControllerConfig
from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import PARAM_KEYS, RobotParams
from ..dynamics.state import N_STATE
from .jit import compiling
from .jit import numba_available as _numba_available
from .open_loop import integrate
from .rk4 import rk4_step
from .settings import IntegrationSettings, SimulationError, Trajectory, check_finite


def _augmented_rhs(x: np.ndarray, p: RobotParams, tau1: Any, tau2: Any, coupling: Any) -> np.ndarray:
    """Derivative of ``(state, W)``: the model's ``rhs`` and the motors' power."""
    dx = models.rhs(0.0, x[:N_STATE], p, (tau1, tau2), coupling)
    dw = models.motor_power(x[:N_STATE], p, tau1, tau2)
    return np.concatenate([dx, np.asarray(dw, dtype=float)[None, ...] + 0.0 * dx[:1]], axis=0)


def plant_step(
    x: np.ndarray,
    tau1: Any,
    tau2: Any,
    dt: float,
    plant_model: Model | str | float,
    plant_params: RobotParams,
    substeps: int = 1,
    work: Any = 0.0,
) -> tuple[np.ndarray, Any]:
    """Advance the plant over one held-torque interval with classical RK4.

    Parameters
    ----------
    x : ndarray, shape (7,) or (7, N)
    tau1, tau2 : float or ndarray (N,)
        Torques held over the interval [N m].
    dt : float
        Interval [s]; split into ``substeps`` equal RK4 steps.
    plant_model : Model, name, or coupling factor(s)
    plant_params : RobotParams
    work : float or ndarray (N,)
        Motor work so far [J]; returned advanced by the same scheme.

    Returns
    -------
    x_next, work_next
    """
    coupling = models._coupling(plant_model)
    y = np.concatenate([np.asarray(x, dtype=float), np.asarray(work, dtype=float)[None, ...] + 0.0 * x[:1]])
    h = dt / substeps
    def fun(z: np.ndarray) -> np.ndarray:
        return _augmented_rhs(z, plant_params, tau1, tau2, coupling)

    for _ in range(substeps):
        y = rk4_step(fun, y, h)
    return y[:N_STATE], y[N_STATE]


INTEGRATORS: tuple[str, ...] = ("rk4", "solve_ivp")

#: Engines of the rk4 loop: ``auto`` (compiled when it can), ``numpy`` (the reference),
#: ``compiled`` (the numba kernel; an error when numba is missing or the case is not scalar).
ENGINES: tuple[str, ...] = ("auto", "numpy", "compiled")

#: Extra series a closed-loop :class:`Trajectory` carries, at its output samples.
EXTRA_LABELS: tuple[str, ...] = (
    "tau1", "tau2", "s1", "s2", "s3", "tau_v", "tau_w", "udot_d", "work", "work_energy_residual",
    "xi", "xi_d", "u_d", "theta_d",
)

#: Series whose range over every control sample since the previous output sample is kept as
#: ``<name>_lo`` / ``<name>_hi``: with sgn they chatter with a period of two control samples,
#: which output samples taken every 10 control samples would alias to one phase.
ENVELOPE_LABELS: tuple[str, ...] = ("tau1", "tau2", "s1", "s2", "s3")


#: Every controller the digital loop runs: each provides ``rate_hz``, ``dt``, ``initial_state``,
#: ``compute`` (one sample: a ``ControlOutput``) and ``advance`` (the controller states).
Controller = ControllerConfig | LqrConfig


def _low(a: float, b: float) -> float:
    return b if b != b else min(a, b)  # a NaN series (an LQR's sliding variables) stays NaN


def _high(a: float, b: float) -> float:
    return b if b != b else max(a, b)


def control_grid(settings: IntegrationSettings, config: Controller) -> tuple[int, np.ndarray]:
    """Number of control samples over the run and the sample index of each output time.

    The run length and the output interval must be whole numbers of control periods.
    """
    n = settings.t_end * config.rate_hz
    m = settings.sample_dt * config.rate_hz
    if abs(n - round(n)) > 1e-6 or abs(m - round(m)) > 1e-6 or round(m) < 1:
        raise ValueError(
            f"t_end ({settings.t_end} s) and sample_dt ({settings.sample_dt} s) must be whole multiples "
            f"of the control period 1/rate_hz = {config.dt:g} s"
        )
    n_ctrl = int(round(n))
    idx = np.rint(settings.sample_times() * config.rate_hz).astype(int)
    return n_ctrl, idx


def simulate_closed_loop(
    plant_model: Model | str,
    plant_params: RobotParams,
    x0: np.ndarray,
    config: Controller,
    settings: IntegrationSettings = IntegrationSettings(t_end=30.0),
    label: str = "case",
    *,
    integrator: str = "rk4",
    substeps: int = 1,
    engine: str = "auto",
) -> Trajectory:
    """Digital closed loop: the controller every ``1/rate_hz``, plant integrated in between.

    The same loop for every controller law (sliding mode, LQR): it calls only the
    controller's ``initial_state``, ``compute`` and ``advance``.

    Parameters
    ----------
    plant_model : Model or str
        The plant's equations (the paper's study: MM).
    plant_params : RobotParams
    x0 : ndarray, shape (7,)
    config : ControllerConfig or LqrConfig
    settings : IntegrationSettings
        ``t_end`` and ``sample_dt`` (whole multiples of the control period); with
        ``integrator="solve_ivp"`` also the method and tolerances.
    label : str
        Case name for error messages.
    integrator : {"rk4", "solve_ivp"}
        Fixed-step RK4 (``substeps`` per sample, the default) or one ``solve_ivp`` per sample.
    substeps : int
        RK4 steps per control period.
    engine : {"auto", "numpy", "compiled"}
        Who runs the ``rk4`` loop (module docstring, :data:`ENGINES`); the numbers are the same.

    Returns
    -------
    Trajectory
        States at the output samples; ``extra`` holds :data:`EXTRA_LABELS` at the same samples
        (torques and sliding variables are those computed at the sample and held after it),
        their range over the control samples from the previous output sample to this one
        (both included; ``tau1_lo``, ``tau1_hi``, ... for :data:`ENVELOPE_LABELS`), and the
        full-rate summaries ``peak_abs_tau1``, ``peak_abs_tau2``, ``torque_total_variation``,
        ``torque_effort`` (``sum (tau1^2 + tau2^2) dt`` over the held samples [N^2 m^2 s]) and
        ``abs_work`` (``sum |W(t_k+1) - W(t_k)|`` over the samples: the motors' work counting
        braking as spent [J]), one element each.
    """
    plant_model = models.as_model(plant_model)
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}, got {integrator!r}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    x = np.asarray(x0, dtype=float).copy()
    if x.shape != (N_STATE,):
        raise ValueError(f"x0 must have shape ({N_STATE},), got {x.shape}")
    check_finite(label, np.zeros(1), x[:, None])
    n_ctrl, out_idx = control_grid(settings, config)
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if integrator == "rk4" and engine != "numpy":
        args = _kernel_arguments(plant_params, config)
        if args is not None and _numba_available():
            return _simulate_compiled(plant_model, plant_params, x, config, settings, label, substeps,
                                      n_ctrl, out_idx, args)
        if engine == "compiled":
            why = "numba is not installed" if args is not None else "the case has array-valued settings"
            raise ValueError(f"engine='compiled' cannot run this case: {why}")
    dt = config.dt
    coupling = plant_model.coupling
    z = config.initial_state(x)
    w = 0.0
    e0 = float(models.total_energy(x, plant_params))

    n_out = out_idx.size
    states = np.empty((N_STATE, n_out))
    extra = {k: np.empty(n_out) for k in EXTRA_LABELS}
    extra.update({f"{k}_{side}": np.empty(n_out) for k in ENVELOPE_LABELS for side in ("lo", "hi")})
    peak1 = peak2 = tv = effort = abs_work = 0.0
    prev: tuple[float, float] | None = None
    lo = [math.inf] * len(ENVELOPE_LABELS)
    hi = [-math.inf] * len(ENVELOPE_LABELS)
    j = 0
    for k in range(n_ctrl + 1):
        t = k * dt
        with np.errstate(all="ignore"):
            out = config.compute(x, z)
        tau1, tau2 = float(out.tau1), float(out.tau2)
        values = (tau1, tau2, float(out.s1), float(out.s2), float(out.s3))
        lo = [_low(a, b) for a, b in zip(lo, values)]
        hi = [_high(a, b) for a, b in zip(hi, values)]
        if k < n_ctrl:  # the held torques act over [t, t + dt); the final sample is only recorded
            peak1, peak2 = max(peak1, abs(tau1)), max(peak2, abs(tau2))
            if prev is not None:
                tv += abs(tau1 - prev[0]) + abs(tau2 - prev[1])
            prev = (tau1, tau2)
            effort += (tau1 * tau1 + tau2 * tau2) * dt
        if j < n_out and out_idx[j] == k:
            states[:, j] = x
            recorded = {"tau1": tau1, "tau2": tau2, "s1": out.s1, "s2": out.s2, "s3": out.s3,
                        "tau_v": out.tau_v, "tau_w": out.tau_w, "udot_d": out.udot_d, "work": w}
            for name, value in recorded.items():
                extra[name][j] = value
            for i, name in enumerate(CTRL_STATE_LABELS):
                extra[name][j] = z[i]
            for i, name in enumerate(ENVELOPE_LABELS):
                extra[name + "_lo"][j], extra[name + "_hi"][j] = lo[i], hi[i]
            lo, hi = list(values), list(values)  # the next envelope starts at this sample
            j += 1
        if k == n_ctrl:
            break
        z = config.advance(x, z, out)
        w_before = w
        if integrator == "rk4":
            with np.errstate(all="ignore"):  # a diverging run is reported below, not warned about
                x, w = plant_step(x, tau1, tau2, dt, coupling, plant_params, substeps, w)
            w = float(w)
        else:
            def fun(_t: float, y: np.ndarray, tau1: float = tau1, tau2: float = tau2) -> np.ndarray:
                return _augmented_rhs(y, plant_params, tau1, tau2, coupling)

            try:
                sol = integrate(fun, np.append(x, w), settings, label, t_span=(t, t + dt))
            except SimulationError as err:
                err.trajectory = _partial(settings, states, extra, j, plant_model, plant_params, e0)
                raise
            x, w = sol.y[:N_STATE, -1].copy(), float(sol.y[N_STATE, -1])
        abs_work += abs(w - w_before)
        if not np.all(np.isfinite(x)):
            partial = _partial(settings, states, extra, j, plant_model, plant_params, e0)
            raise SimulationError(f"case {label!r}: state became non-finite at t = {t + dt:.6g} s",
                                  t_fail=t + dt, trajectory=partial)
    extra["work_energy_residual"] = models.total_energy(states, plant_params) - e0 - extra["work"]
    extra["peak_abs_tau1"] = np.array([peak1])
    extra["peak_abs_tau2"] = np.array([peak2])
    extra["torque_total_variation"] = np.array([tv])
    extra["torque_effort"] = np.array([effort])
    extra["abs_work"] = np.array([abs_work])
    return Trajectory(t=settings.sample_times(), states=states, model=plant_model, params=plant_params,
                      extra=extra, nfev=4 * substeps * n_ctrl if integrator == "rk4" else 0)


def _scalar(*values: Any) -> bool:
    return all(np.ndim(v) == 0 for v in values)


def _kernel_arguments(plant_params: RobotParams, config: Controller) -> tuple | None:
    """The controller's part of the kernel's arguments, or None when the case is not scalar
    (array-valued parameters, gains or references: the numpy loop broadcasts those)."""
    params = [getattr(p, k) for p in (plant_params, config.params) for k in PARAM_KEYS]
    if not _scalar(*params, config.theta_dot_d, config.gamma_d, config.torque_limit):
        return None
    limit = math.inf if config.torque_limit is None else float(config.torque_limit)
    if config.law == "lqr":
        gain = np.ascontiguousarray(config.gain, dtype=float)
        if gain.shape != (2, 6) or not _scalar(config.u_d):
            return None
        return (1, np.zeros(9), gain, float(config.theta_dot_d), 0.0, 0.0, limit)
    gains = [getattr(config.gains, k) for k in GAIN_KEYS]
    if not _scalar(*gains, config.boundary_layer):
        return None
    phi = 0.0 if config.boundary_layer is None else float(config.boundary_layer)
    return (0, np.array(gains, dtype=float), np.zeros((2, 6)), float(config.theta_dot_d),
            float(config.gamma_d), phi, limit)


def _simulate_compiled(plant_model: Model, plant_params: RobotParams, x: np.ndarray, config: Controller,
                       settings: IntegrationSettings, label: str, substeps: int, n_ctrl: int,
                       out_idx: np.ndarray, args: tuple) -> Trajectory:
    """:func:`simulate_closed_loop`'s rk4 loop run by the compiled kernel (same records)."""
    law, gains, gain, thd_ref, g_ref, phi, limit = args
    z0 = np.asarray(config.initial_state(x), dtype=float)
    e0 = float(models.total_energy(x, plant_params))
    with compiling():  # a Ctrl-C while numba compiles would be lost: held until the case returns
        from . import case_kernels as ck  # numba compiles (or loads its disk cache): only when run

        states, rec, summ, j, fail = ck.closed_loop_case(
            x, z0, ck.model_constants(plant_params), float(plant_model.coupling), law,
            ck.model_constants(config.params), float(config.model.coupling), gains, gain, thd_ref, g_ref,
            phi, limit, config.dt, n_ctrl, out_idx.astype(np.int64), int(substeps))
    rows = {name: rec[i] for i, name in enumerate(ck.RECORD_LABELS)}
    for i, name in enumerate(ck.ENVELOPE_LABELS):
        rows[name + "_lo"], rows[name + "_hi"] = rec[ck.N_REC + 2 * i], rec[ck.N_REC + 2 * i + 1]
    envelopes = [f"{n}_{side}" for n in ENVELOPE_LABELS for side in ("lo", "hi")]
    extra = {k: rows.get(k, np.empty(states.shape[1])) for k in (*EXTRA_LABELS, *envelopes)}  # numpy's order
    if fail >= 0:
        t = fail * config.dt
        partial = _partial(settings, states, extra, j, plant_model, plant_params, e0)
        raise SimulationError(f"case {label!r}: state became non-finite at t = {t + config.dt:.6g} s",
                              t_fail=t + config.dt, trajectory=partial)
    extra["work_energy_residual"] = models.total_energy(states, plant_params) - e0 - extra["work"]
    for i, name in enumerate(ck.SUMMARY_LABELS):
        extra[name] = summ[i:i + 1].copy()
    return Trajectory(t=settings.sample_times(), states=states, model=plant_model, params=plant_params,
                      extra=extra, nfev=4 * substeps * n_ctrl)


def _partial(settings: IntegrationSettings, states: np.ndarray, extra: dict[str, np.ndarray], j: int,
             plant_model: Model, plant_params: RobotParams, e0: float) -> Trajectory:
    """The run up to a failure: the ``j`` output samples recorded so far (all finite)."""
    kept = {k: v[:j].copy() for k, v in extra.items()}
    with np.errstate(all="ignore"):  # finite states of a diverging run may overflow the energy
        kept["work_energy_residual"] = models.total_energy(states[:, :j], plant_params) - e0 - kept["work"]
    return Trajectory(t=settings.sample_times()[:j], states=states[:, :j].copy(), model=plant_model,
                      params=plant_params, extra=kept)
