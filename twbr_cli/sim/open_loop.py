"""Open-loop integration of the models with ``scipy.integrate.solve_ivp``.

The right-hand side is :func:`twbr_cli.dynamics.models.rhs`; torques are constant over a run
or functions of time (:mod:`twbr_cli.dynamics.torques`), and the motors' work rides along
as a quadrature on the integrator's dense output (:func:`motor_work`), outside the ODE.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import PARAM_KEYS, RobotParams
from ..dynamics.state import N_STATE
from ..dynamics.torques import Constant, Drive, Ramp, Sine, Step, Table
from .jit import compiling
from .settings import IntegrationSettings, SimulationError, Trajectory, check_finite


def integrate(
    fun: Callable[[float, np.ndarray], np.ndarray],
    x0: np.ndarray,
    settings: IntegrationSettings,
    label: str,
    t_span: tuple[float, float] | None = None,
    t_eval: np.ndarray | None = None,
    dense_output: bool = False,
) -> Any:
    """``solve_ivp`` with twbr's error policy; returns the scipy solution object.

    ``dense_output`` keeps the steps' interpolants (``sol.sol``) without changing a step:
    the samples are the same numbers either way. A failure raises :class:`SimulationError`
    with the time, the finite samples before it and (``err.solution``) the partial solution.
    """
    # imported here: scipy.integrate costs ~0.5 s to import, and compiled runs need none of it
    from scipy.integrate import solve_ivp

    t0, t1 = t_span if t_span is not None else (0.0, settings.t_end)
    reached = [t0]  # the latest time the integrator evaluated: where a failure happened

    def traced(t: float, x: np.ndarray) -> np.ndarray:
        if t > reached[0]:
            reached[0] = t
        return fun(t, x)

    with np.errstate(all="ignore"):
        sol = solve_ivp(
            traced,
            (t0, t1),
            np.asarray(x0, dtype=float),
            method=settings.method,
            t_eval=t_eval,
            dense_output=dense_output,
            rtol=settings.rtol,
            atol=settings.atol,
            max_step=settings.max_step,
        )
    # a failure before the first sample leaves solve_ivp's t and y empty lists: make them arrays
    sol.t = np.asarray(sol.t, dtype=float)
    sol.y = np.asarray(sol.y, dtype=float).reshape(np.size(x0), -1)
    try:
        check_finite(label, sol.t, sol.y)
    except SimulationError as err:
        err.solution = sol
        raise
    if not sol.success:
        t_fail = float(reached[0])
        err = SimulationError(
            f"case {label!r}: integrator {settings.method} failed at t = {t_fail:.6g} s: {sol.message}",
            t_fail=t_fail, samples=(sol.t, sol.y))
        err.solution = sol
        raise err
    return sol


def scalar_rhs(
    params: RobotParams, tau: tuple[float, float] = (0.0, 0.0), model: Model | str | float = Model.MODIFIED,
    drive: Drive | None = None,
) -> Callable[[float, np.ndarray], np.ndarray]:
    """``models.rhs`` for one state and scalar parameters, with ``math`` instead of numpy.

    The same equations as :func:`twbr_cli.dynamics.models.forcing` and
    :func:`twbr_cli.dynamics.models.speed_derivatives`, term by term, with every parameter
    combination computed once: a ``solve_ivp`` call evaluates the right-hand side ~10^5
    times, and numpy's per-call overhead on 7-element arrays dominates it.
    ``tests/test_models.py::test_scalar_rhs_equals_models_rhs`` holds it to ``models.rhs``.
    With ``drive`` the torques are ``drive.at(t)`` (the generalized forces of ``forcing``:
    ``(tau1 + tau2) / r_w`` on ``u``, ``l (tau2 - tau1) / r_w`` on ``thetadot``,
    ``-(tau1 + tau2)`` on ``gammadot``); without it the constants ``tau``.
    """
    p = params
    c = float(models._coupling(model))
    m_ch, h, g, r_w, l = (float(v) for v in (p.m_ch, p.h, p.g, p.r_w, p.l))
    M_u, A, K, J_0 = float(p.M_u), float(p.A_gamma), float(p.K_gamma), float(p.J_0)
    I_sin, I_cos = float(p.I_xx) + m_ch * h * h, float(p.I_zz)
    mh, mgh = m_ch * h, m_ch * g * h
    sin, cos = math.sin, math.cos

    def speeds(x: np.ndarray, f_u_tau: float, f_th_tau: float, tau_v: float) -> np.ndarray:
        _, _, th, ga, u, thd, gd = x.tolist()
        try:
            s, co, sin2, ct, st = sin(ga), cos(ga), sin(2.0 * ga), cos(th), sin(th)
        except ValueError:  # math.sin(inf): hand the integrator a NaN, as numpy would
            return np.full(7, math.nan)
        B = mh * co
        J = J_0 + I_sin * s * s + I_cos * co * co
        mhs = mh * s
        f_u = mhs * (gd * gd + thd * thd) + f_u_tau
        f_th = -K * sin2 * gd * thd - c * mhs * thd * u + f_th_tau
        f_g = 0.5 * K * sin2 * thd * thd + mgh * s - tau_v
        det = M_u * A - B * B
        return np.array(
            [u * ct, u * st, thd, gd, (A * f_u - B * f_g) / det, f_th / J, (M_u * f_g - B * f_u) / det]
        )

    if drive is None:
        tau_v = float(tau[0]) + float(tau[1])
        f_u_tau, f_th_tau = tau_v / r_w, l * (float(tau[1]) - float(tau[0])) / r_w

        def fun(t: float, x: np.ndarray) -> np.ndarray:
            return speeds(x, f_u_tau, f_th_tau, tau_v)
    else:
        at1, at2 = drive.tau1.at, drive.tau2.at

        def fun(t: float, x: np.ndarray) -> np.ndarray:
            t1, t2 = at1(t), at2(t)
            tv = t1 + t2
            return speeds(x, tv / r_w, l * (t2 - t1) / r_w, tv)

    return fun


#: Gauss-Legendre nodes and weights on [-1, 1] of the motor-work quadrature (exact to degree 11).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(6)


def motor_work(dense: Any, t_samples: np.ndarray, params: RobotParams, drive: Drive) -> np.ndarray:
    r"""``W(t) = \int_{t_0}^{t} P dt`` at ``t_samples`` (the first is ``t_0``: W = 0) [J].

    ``P = tau1 (phi1dot - gammadot) + tau2 (phi2dot - gammadot)``
    (:func:`twbr_cli.dynamics.models.motor_power`: the torques' generalized forces of
    :func:`twbr_cli.dynamics.models.forcing` times the generalized speeds, from the virtual
    work of the motor torques in the physics notes; ``tests/test_models.py`` holds
    ``dE/dt = P`` for MM at random states). ``dense`` is the integrator's dense output
    (``sol.sol``, or the compiled DOP853's :class:`twbr_cli.sim.dop853.Dense`: its ``ts`` and
    ``dense(t)``); the grid is every integrator step and every sample, and each sub-interval
    gets 6-point Gauss-Legendre on the step's interpolant, so
    the quadrature adds nothing to the ODE (the state's steps are unchanged) and its error
    is that of the interpolant (DOP853: order 7), far below the integrator tolerance for a
    smooth torque (the caller splits the run at the torques' breakpoints).
    """
    grid = np.union1d(np.asarray(dense.ts, dtype=float), t_samples)
    grid = grid[(grid >= t_samples[0]) & (grid <= t_samples[-1])]
    if grid.size < 2:
        return np.zeros(t_samples.size)
    a, b = grid[:-1], grid[1:]
    half = 0.5 * (b - a)
    nodes = (0.5 * (a + b))[:, None] + half[:, None] * _GL_X[None, :]
    flat = nodes.ravel()
    x = dense(flat)
    tau1, tau2 = drive(flat)
    power = np.asarray(models.motor_power(x, params, tau1, tau2), dtype=float).reshape(nodes.shape)
    cumulative = np.concatenate([[0.0], np.cumsum((power @ _GL_W) * half)])
    return cumulative[np.searchsorted(grid, t_samples)]


def simulate_open_loop(
    model: Model | str,
    params: RobotParams,
    x0: np.ndarray,
    settings: IntegrationSettings = IntegrationSettings(),
    tau: tuple[float, float] = (0.0, 0.0),
    label: str = "case",
    drive: Drive | None = None,
    engine: str = "auto",
) -> Trajectory:
    """Free, constant-torque or driven response of one model from ``x0``.

    Parameters
    ----------
    model : Model or str
        ``"modified"`` or ``"conventional"``.
    params : RobotParams
    x0 : array, shape (7,)
        Initial state in the layout of :mod:`twbr_cli.dynamics.state`.
    settings : IntegrationSettings
    tau : (float, float)
        Constant motor torques ``(tau1, tau2)`` [N m]; zero for the paper's free response.
    label : str
        Case name used in error messages.
    drive : Drive, optional
        Torques as functions of time (:mod:`twbr_cli.dynamics.torques`); replaces ``tau``.
        The run is integrated piece by piece between the torques' breakpoints (a step's
        time, a table's points), each piece a fresh ``solve_ivp`` from the state the last
        one ended with, so the adaptive steps never straddle a jump of the torque or of
        its slope and the accuracy is that of the tolerances on each smooth piece.
    engine : {"auto", "compiled", "scipy"}
        ``"scipy"``: ``solve_ivp`` with the Python right-hand side (:func:`scalar_rhs`), the
        readable reference. ``"compiled"``: the numba port of the same DOP853
        (:mod:`twbr_cli.sim.dop853`: same coefficients, step control, dense output, samples and
        work quadrature, ~50x faster), for DOP853 with scalar parameters and the five profile
        kinds of :mod:`twbr_cli.dynamics.torques` (:func:`compiled_unsupported` says what it
        does not take); a run that fails in it is run again by scipy, whose error (time,
        message, partial trajectory) is the one raised. ``"auto"``: compiled when it applies
        and numba imports, scipy otherwise.

    Returns
    -------
    Trajectory
        ``extra`` holds ``tau1``, ``tau2`` [N m] and the motors' work ``work`` [J] at the
        samples (:func:`motor_work`). A failure raises :class:`SimulationError` whose
        ``trajectory`` is the run up to the failure.
    """
    model = models.as_model(model)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (N_STATE,):
        raise ValueError(f"x0 must have shape ({N_STATE},), got {x0.shape}")
    check_finite(label, np.zeros(1), x0[:, None])
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    torques = drive if drive is not None else Drive(Constant(float(tau[0])), Constant(float(tau[1])))
    if engine != "scipy":
        why = compiled_unsupported(params, settings, torques)
        if why is None:
            kernel = _compiled_kernel()
            if kernel is not None:
                traj = _simulate_compiled(kernel, model, params, x0, settings, torques)
                if traj is not None:
                    return traj
                # a failure: the reference below raises it with its time, message and samples
            elif engine == "compiled":
                raise ValueError("engine 'compiled' needs numba, which does not import here")
        elif engine == "compiled":
            raise ValueError(f"engine 'compiled' does not take this case: {why}")
    return _simulate_scipy(model, params, x0, settings, tau, label, drive, torques)


#: The integrators :func:`simulate_open_loop` can use (its ``engine``).
ENGINES: tuple[str, ...] = ("auto", "compiled", "scipy")


def compiled_unsupported(params: RobotParams, settings: IntegrationSettings, torques: Drive) -> str | None:
    """Why the compiled DOP853 cannot run a case (``None``: it can)."""
    if settings.method != "DOP853":
        return f"method {settings.method} (the compiled integrator is DOP853)"
    if not all(np.ndim(getattr(params, k)) == 0 for k in PARAM_KEYS):
        return "parameters given as arrays"
    if type(torques) is not Drive:  # a subclass may redefine at(), __call__ or the breakpoints
        return f"torques of type {type(torques).__name__} (a subclass of Drive)"
    for profile in (torques.tau1, torques.tau2):
        if type(profile) not in (Constant, Sine, Step, Ramp, Table):
            return f"torque profile {type(profile).__name__} (not one of constant, sine, step, ramp, table)"
    if settings.rtol < 100 * np.finfo(float).eps:
        return "rtol below 100 eps (solve_ivp raises it, with a warning)"
    return None


_KERNEL: list[Any] = []


def _compiled_kernel() -> Any:
    """The compiled integrator's module (numba compiles or loads its cache on first import),
    or ``None`` when numba does not import."""
    if not _KERNEL:
        try:
            with compiling():
                from . import dop853  # numba: loaded only when a case runs compiled
        except ImportError:  # pragma: no cover - numba is a dependency
            _KERNEL.append(None)
        else:
            _KERNEL.append(dop853)
    return _KERNEL[0]


def _pieces(t_eval: np.ndarray, edges: list[float]) -> list[tuple[float, float, np.ndarray, int, int]]:
    """``(a, b, seg_eval, off, n_keep)`` of each piece between breakpoints: the piece's own
    output times (its start and end always included) and which of them are the run's samples."""
    out = []
    for i, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        last = i == len(edges) - 2
        keep = (t_eval >= a) & ((t_eval <= b) if last else (t_eval < b))
        seg_eval = t_eval[keep] if last else np.append(t_eval[keep], b)
        if seg_eval.size == 0 or seg_eval[0] != a:
            seg_eval = np.insert(seg_eval, 0, a)
        off = 0 if a in t_eval[keep][:1] else 1  # a piece's start is a sample, or added above
        out.append((a, b, seg_eval, off, int(np.sum(keep))))
    return out


def _simulate_compiled(kernel: Any, model: Model, params: RobotParams, x0: np.ndarray,
                       settings: IntegrationSettings, torques: Drive) -> Trajectory | None:
    """:func:`_simulate_scipy`'s pieces through the compiled DOP853 (``None``: it failed)."""
    cst = kernel.pack_constants(params, model)
    packed = kernel.pack_drive(torques)
    t_eval = settings.sample_times()
    idle = torques.is_zero
    edges = [0.0, *torques.breakpoints(0.0, settings.t_end), settings.t_end]
    ts, ys, works = [], [], []
    w0, nfev, x = 0.0, 0, x0
    for a, b, seg_eval, off, n_keep in _pieces(t_eval, edges):
        with compiling():  # a Ctrl-C while numba compiles would be lost: held until the piece returns
            y, dense, n, status, _, _ = kernel.integrate_piece(cst, packed, x, a, b, seg_eval, settings.rtol,
                                                               settings.atol, settings.max_step, not idle)
        if status != kernel.OK or not np.all(np.isfinite(y)):
            return None
        w = np.zeros(seg_eval.size) if idle else w0 + motor_work(dense, seg_eval, params, torques)
        nfev += n
        ts.append(seg_eval[off:off + n_keep])
        ys.append(y[:, off:off + n_keep])
        works.append(w[off:off + n_keep])
        x, w0 = y[:, -1], float(w[-1])
    t = np.concatenate(ts)
    tau1, tau2 = torques(t)
    return Trajectory(t=t, states=np.concatenate(ys, axis=1), model=model, params=params, nfev=nfev,
                      extra={"tau1": tau1, "tau2": tau2, "work": np.concatenate(works)})


def _simulate_scipy(model: Model, params: RobotParams, x0: np.ndarray, settings: IntegrationSettings,
                    tau: tuple[float, float], label: str, drive: Drive | None, torques: Drive) -> Trajectory:
    """The reference: each piece one ``solve_ivp`` call, the work by :func:`motor_work`."""
    t_eval = settings.sample_times()
    coupling = model.coupling
    if all(np.ndim(getattr(params, k)) == 0 for k in PARAM_KEYS):
        fun = scalar_rhs(params, tau, coupling, drive)
    elif drive is None:

        def fun(t: float, x: np.ndarray) -> np.ndarray:
            return models.rhs(t, x, params, tau, coupling)
    else:

        def fun(t: float, x: np.ndarray) -> np.ndarray:
            return models.rhs(t, x, params, drive.at(t), coupling)

    # Motors at rest do no work (W = 0 exactly) and need no dense output: the run is then the
    # very same solve_ivp call as without the work (same steps, same evaluations). Otherwise
    # the dense output costs DOP853 3 more evaluations in each step that holds no sample
    # (counted in nfev); the steps and samples are unchanged.
    idle = torques.is_zero
    edges = [0.0, *torques.breakpoints(0.0, settings.t_end), settings.t_end]
    ts: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    works: list[np.ndarray] = []
    w0, nfev, x = 0.0, 0, x0
    for a, b, seg_eval, off, n_keep in _pieces(t_eval, edges):
        try:
            sol = integrate(fun, x, settings, label, t_span=(a, b), t_eval=seg_eval, dense_output=not idle)
        except SimulationError as err:
            err.trajectory = _partial(err, ts, ys, works, w0, off, n_keep, model, params, torques, t_eval)
            raise
        nfev += int(sol.nfev)
        w = np.zeros(seg_eval.size) if idle else w0 + motor_work(sol.sol, seg_eval, params, torques)
        ts.append(sol.t[off:off + n_keep])
        ys.append(sol.y[:, off:off + n_keep])
        works.append(w[off:off + n_keep])
        x, w0 = sol.y[:, -1], float(w[-1])
    t = np.concatenate(ts)
    if t.size != t_eval.size:
        raise SimulationError(
            f"case {label!r}: integrator stopped at t = {t[-1]:.6g} s of {settings.t_end:.6g} s",
            t_fail=float(t[-1]))
    tau1, tau2 = torques(t)
    states = np.concatenate(ys, axis=1)
    return Trajectory(t=t, states=states, model=model, params=params, nfev=nfev,
                      extra={"tau1": tau1, "tau2": tau2, "work": np.concatenate(works)})


def _partial(err: SimulationError, ts: list[np.ndarray], ys: list[np.ndarray], works: list[np.ndarray],
             w0: float, off: int, n_keep: int, model: Model, params: RobotParams, torques: Drive,
             t_eval: np.ndarray) -> Trajectory:
    """The run up to a failure: the finished pieces and the failing piece's finite samples."""
    t_seg = np.empty(0)
    y_seg = np.empty((N_STATE, 0))
    w_seg = np.empty(0)
    if err.samples is not None:
        t_seg, y_seg = err.samples[0][off:off + n_keep], err.samples[1][:, off:off + n_keep]
        w_seg = np.full(t_seg.size, np.nan)
        sol = getattr(err.solution, "sol", None)
        if sol is not None and t_seg.size:
            try:
                w_seg = w0 + motor_work(sol, np.concatenate([[err.samples[0][0]], t_seg]), params,
                                        torques)[1:]
            except (ValueError, IndexError):  # pragma: no cover - no step was taken
                pass
    t = np.concatenate([*ts, t_seg])
    tau1, tau2 = torques(t)
    return Trajectory(t=t, states=np.concatenate([*ys, y_seg], axis=1), model=model, params=params,
                      extra={"tau1": tau1, "tau2": tau2, "work": np.concatenate([*works, w_seg])})
