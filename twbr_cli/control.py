r"""Sliding-mode path tracking of the paper's Sect. 3, run as a digital controller.

The controller
--------------
Three sliding-mode subcontrollers act on the control-affine form of eq. (30),

.. math::
    \dot u = \Lambda_u \dot\theta^2 + \Psi_u \dot\gamma^2 + X_u \tau_v + \Phi_u g, \quad
    \ddot\gamma = \Lambda_\gamma \dot\theta^2 + \Psi_\gamma \dot\gamma^2 + X_\gamma \tau_v
    + \Phi_\gamma g, \quad
    \ddot\theta = \Lambda_\theta \dot\theta u + \Psi_\theta \dot\gamma\dot\theta + X_\theta \tau_w,

with ``tau_v = tau1 + tau2`` and ``tau_w = tau1 - tau2`` [N m]. Every coefficient comes from
the *controller's own* model and parameters through :func:`twbr_cli.models.control_affine_terms`
(probed from the equations, never copied from Appendix 2): a controller built on the
conventional model (CM) gets ``Lambda_theta = 0`` because its model lacks the modified term;
its parameters may differ from the plant's. Note ``X_theta = -l / (r_w J(gamma)) < 0``, not
Appendix 2's ``1/(r_w A_theta)`` (errata ``appendix2-x-theta``).

Errors (paper, before Sect. 3.1): ``e1 = theta - theta_d``, ``e2 = thetadot - thetadot_d``,
``e3 = xi - xi_d``, ``e4 = u - u_d`` (so ``edot3 = e4``), ``e5 = gamma - gamma_d``,
``e6 = gammadot - gammadot_d``. Surfaces and exponential reaching laws:

``s1 = e4 + c1 e3``  (longitudinal, eq. 36), ``s1dot = -k1 sgn(s1) - k2 s1``:
    ``tau_v = [-Lambda_u thd^2 - Psi_u gd^2 - Phi_u g + udot_d - c1 e4 - k1 sgn(s1) - k2 s1] / X_u``.
    This is eq. (38) *with* the ``-c1 edot3 / X_u`` term that eq. (37) implies and eq. (38)
    drops (errata ``eq38-c1-term``); without it ``s1`` does not obey its reaching law.

``s2 = e6 + c2 e5``  (zero dynamics, eq. 41), ``s2dot = -k3 sgn(s2) - k4 s2``:
    eliminating ``tau_v`` between (30a) and (30b) gives, exactly,
    ``gdd = a_th thd^2 + a_gd gd^2 + a_g g + b udot`` with ``a_th = Lambda_g - X_g Lambda_u / X_u``,
    ``a_gd = Psi_g - X_g Psi_u / X_u``, ``a_g = Phi_g - X_g Phi_u / X_u``, ``b = X_g / X_u``
    (:func:`zero_dynamics_terms`). Eq. (40) as printed drops the ``a_gd gd^2`` term and has a
    different gravity denominator (errata ``eq40-zero-dynamics``); twbr uses the eliminated form:
    ``udot_d = [-a_th thd^2 - a_gd gd^2 - a_g g + gdd_d - c2 e6 - k3 sgn(s2) - k4 s2] / b``.
    With ``udot = udot_d + edot4`` the true law is ``s2dot = -k3 sgn(s2) - k4 s2 + b edot4``:
    exact once the longitudinal loop holds ``u`` on ``u_d``.

``s3 = e2 + c3 e1``  (rotational, eq. 44), ``s3dot = -k5 sgn(s3) - k6 s3``:
    ``tau_w = [-Lambda_theta thd u - Psi_theta gd thd + thdd_d - c3 e2 - k5 sgn(s3) - k6 s3] / X_theta``
    (eq. 46; the line above it says ``sgn(s2)``, a typo: errata ``eq46-sgn-s2``).

Choices the paper leaves open (twbr's answers)
----------------------------------------------
- **References.** ``gamma_d`` is a constant (default 0, so ``gammadot_d = gammaddot_d = 0``);
  ``theta_d(t) = theta(0) + thetadot_d t`` with a constant ``thetadot_d`` (default 1 rad/s,
  ``thetaddot_d = 0``): the heading reference starts at the robot's heading.
- **Controller states** (:data:`CTRL_STATE_LABELS`, integrated by the controller itself with
  forward Euler over each sample ``dt``): ``u_d`` (desired speed, ``u_d' = udot_d``; starts at
  the robot's ``u(0)``, so ``e4(0) = 0``), ``xi_d`` (desired distance, ``xi_d' = u_d``; starts at
  0), ``xi`` (the robot's distance travelled along its heading, ``xi' = u``, dead-reckoned from
  the sampled ``u``; starts at 0, as an odometer would), and ``theta_d``
  (``theta_d' = thetadot_d``, which Euler integrates exactly).
- **Torque split.** ``tau1 = (tau_v + tau_w) / 2``, ``tau2 = (tau_v - tau_w) / 2`` (inverting the
  paper's ``tau_v = tau1 + tau2``, ``tau_w = tau1 - tau2``; wheel 1 is the left wheel).
- **Sampling.** The controller runs at ``rate_hz`` (default 1 kHz); torques are held constant
  (zero-order hold) until the next sample; it measures the full plant state without noise.
- **Switching function.** ``sgn`` as printed (``sgn(0) = 0``) by default; with
  ``boundary_layer = phi > 0`` every ``sgn(s)`` becomes ``sat(s / phi)``.
- **Torque limit.** Optional, per wheel: each ``tau_i`` is clipped to ``[-limit, limit]``
  after the split (as a motor driver would); the controller states are not wound back.

Domain: the law divides by ``X_u``, ``b = X_gamma / X_u`` and ``X_theta``. ``X_theta`` and
``X_gamma`` never vanish; ``X_u`` (proportional to ``A_gamma / r_w + m_ch h cos gamma``) does,
at ``|gamma| = 2.58 rad`` for Table 5, far below the horizontal: the controller is meant for an
upper-half-plane chassis, as in the paper.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np

from . import models
from .models import Model
from .params import RobotParams
from .simulate import IntegrationSettings, SimulationError, Trajectory, check_finite, integrate
from .state import N_STATE, Idx

GAIN_KEYS: tuple[str, ...] = ("k1", "k2", "k3", "k4", "k5", "k6", "c1", "c2", "c3")


@dataclass(frozen=True)
class Gains:
    """Sliding-mode gains (paper Sect. 3.4 defaults); fields may be arrays ``(N,)`` for sweeps.

    Parameters
    ----------
    k1, k2 : float
        Switching [m s^-2] and linear [s^-1] gains of the longitudinal reaching law.
    k3, k4 : float
        Switching [rad s^-2] and linear [s^-1] gains of the zero-dynamics reaching law.
    k5, k6 : float
        Switching [rad s^-2] and linear [s^-1] gains of the rotational reaching law.
    c1, c2, c3 : float
        Slopes [s^-1] of the surfaces s1, s2 and s3.
    """

    k1: Any = 2.0
    k2: Any = 4.0
    k3: Any = 0.4
    k4: Any = 0.2
    k5: Any = 0.4
    k6: Any = 0.2
    c1: Any = 0.4
    c2: Any = 0.4
    c3: Any = 0.4

    def __post_init__(self) -> None:
        for key in GAIN_KEYS:
            value = np.asarray(getattr(self, key), dtype=float)
            if not np.all(np.isfinite(value)) or not np.all(value >= 0):
                raise ValueError(f"gain {key} must be finite and non-negative, got {getattr(self, key)!r}")

    def as_dict(self) -> dict[str, Any]:
        """Gains as ``{name: value}``; arrays become lists."""
        values = {k: getattr(self, k) for k in GAIN_KEYS}
        return {k: (np.asarray(v).tolist() if np.ndim(v) else float(v)) for k, v in values.items()}


@dataclass(frozen=True)
class ControllerConfig:
    """A sliding-mode controller: its own model, parameters, gains and digital options.

    Parameters
    ----------
    model : Model or str
        The model the controller is built on (MM or CM); its eq. (30) coefficients.
    params : RobotParams
        The controller's parameters (may differ from the plant's).
    gains : Gains
    rate_hz : float
        Control rate [Hz]; torques are held (zero-order hold) between samples.
    boundary_layer : float or None
        None: ``sgn`` as printed. ``phi > 0``: ``sat(s / phi)`` in every reaching law.
    torque_limit : float or None
        Per-wheel limit ``|tau_i| <= torque_limit`` [N m]; None: unlimited.
    theta_dot_d : float
        Reference yaw rate [rad/s]; ``theta_d(t) = theta(0) + theta_dot_d t``.
    gamma_d : float
        Reference tilt [rad] (constant; the paper's is 0).
    """

    model: Model
    params: RobotParams = field(default_factory=RobotParams)
    gains: Gains = field(default_factory=Gains)
    rate_hz: float = 1000.0
    boundary_layer: float | None = None
    torque_limit: float | None = None
    theta_dot_d: Any = 1.0
    gamma_d: Any = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", models.as_model(self.model))
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz!r}")
        if self.boundary_layer is not None and not (np.all(np.asarray(self.boundary_layer) > 0)):
            raise ValueError(f"boundary_layer must be positive or None, got {self.boundary_layer!r}")
        if self.torque_limit is not None and not (np.all(np.asarray(self.torque_limit) > 0)):
            raise ValueError(f"torque_limit must be positive or None, got {self.torque_limit!r}")
        for key in ("theta_dot_d", "gamma_d"):
            if not np.all(np.isfinite(np.asarray(getattr(self, key), dtype=float))):
                raise ValueError(f"{key} must be finite, got {getattr(self, key)!r}")

    @property
    def dt(self) -> float:
        """Control period ``1 / rate_hz`` [s]."""
        return 1.0 / self.rate_hz

    def replace(self, **changes: Any) -> ControllerConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


class CIdx(IntEnum):
    """Index of each controller state (see the module docstring)."""

    xi = 0       # distance travelled along the heading [m]
    xi_d = 1     # desired distance [m]
    u_d = 2      # desired forward speed [m/s]
    theta_d = 3  # heading reference [rad]


CTRL_STATE_LABELS: tuple[str, ...] = tuple(i.name for i in CIdx)
N_CTRL = len(CIdx)
SLIDING_LABELS: tuple[str, ...] = ("s1", "s2", "s3")


def initial_controller_state(x0: np.ndarray, config: ControllerConfig) -> np.ndarray:
    """Controller state at ``t = 0``: ``xi = xi_d = 0``, ``u_d = u(0)``, ``theta_d = theta(0)``.

    Parameters
    ----------
    x0 : ndarray, shape (7,) or (7, N)
    config : ControllerConfig

    Returns
    -------
    ndarray, shape (4,) or (4, N), component first (:data:`CTRL_STATE_LABELS`).
    """
    x0 = np.asarray(x0, dtype=float)
    z0 = np.zeros((N_CTRL,) + x0.shape[1:])
    z0[CIdx.u_d] = x0[Idx.u]
    z0[CIdx.theta_d] = x0[Idx.theta]
    return z0


def switch(s: Any, boundary_layer: Any = None) -> Any:
    """``sgn(s)`` (``sgn(0) = 0``) or, with a boundary layer ``phi``, ``clip(s / phi, -1, 1)``."""
    if boundary_layer is None:
        return np.sign(s)
    return np.clip(s / boundary_layer, -1.0, 1.0)


def zero_dynamics_terms(gamma: Any, p: RobotParams, model: Model | str | float) -> dict[str, Any]:
    r"""Coefficients of the exact zero dynamics, from eq. (30) with ``tau_v`` eliminated.

    .. math:: \ddot\gamma = a_\theta \dot\theta^2 + a_{\dot\gamma} \dot\gamma^2 + a_g g + b \dot u

    Returns
    -------
    dict with ``a_th`` [1], ``a_gd`` [1], ``a_g`` [1/m... per unit g: rad/m], ``b`` [rad/m]
    (``b = X_gamma / X_u``), and the eq. (30) terms themselves under their own names.
    """
    c = models.control_affine_terms(gamma, p, model)
    b = c["X_gamma"] / c["X_u"]
    c.update(
        a_th=c["Lambda_gamma"] - b * c["Lambda_u"],
        a_gd=c["Psi_gamma"] - b * c["Psi_u"],
        a_g=c["Phi_gamma"] - b * c["Phi_u"],
        b=b,
    )
    return c


class ControlOutput(NamedTuple):
    """Everything one controller sample computes (arrays broadcast like the state)."""

    tau1: Any       # applied torque on wheel 1 [N m] (after the limit)
    tau2: Any       # applied torque on wheel 2 [N m]
    tau_v: Any      # commanded tau1 + tau2 [N m] (before the limit)
    tau_w: Any      # commanded tau1 - tau2 [N m]
    s1: Any         # longitudinal surface [m/s]
    s2: Any         # zero-dynamics surface [rad/s]
    s3: Any         # rotational surface [rad/s]
    udot_d: Any     # desired acceleration from the zero-dynamics controller [m/s^2]


def control_law(x: np.ndarray, z: np.ndarray, config: ControllerConfig) -> ControlOutput:
    """The continuous-time control law at one instant (see the module docstring).

    Parameters
    ----------
    x : ndarray, shape (7,) or (7, N)
        Measured plant state.
    z : ndarray, shape (4,) or (4, N)
        Controller state.
    config : ControllerConfig
        Gains, parameters and references may be arrays ``(N,)``.
    """
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    g_ = config.gains
    p = config.params
    gamma, u, thd, gd = x[Idx.gamma], x[Idx.u], x[Idx.theta_dot], x[Idx.gamma_dot]
    c = zero_dynamics_terms(gamma, p, config.model)
    bl = config.boundary_layer

    e1 = x[Idx.theta] - z[CIdx.theta_d]
    e2 = thd - config.theta_dot_d
    e3 = z[CIdx.xi] - z[CIdx.xi_d]
    e4 = u - z[CIdx.u_d]
    e5 = gamma - config.gamma_d
    e6 = gd  # gammadot_d = 0 (constant gamma_d)
    thdd_d = 0.0  # constant thetadot_d
    gdd_d = 0.0

    s1 = e4 + g_.c1 * e3
    s2 = e6 + g_.c2 * e5
    s3 = e2 + g_.c3 * e1

    udot_d = (-c["a_th"] * thd**2 - c["a_gd"] * gd**2 - c["a_g"] * p.g + gdd_d - g_.c2 * e6
              - g_.k3 * switch(s2, bl) - g_.k4 * s2) / c["b"]
    tau_v = (-c["Lambda_u"] * thd**2 - c["Psi_u"] * gd**2 - c["Phi_u"] * p.g + udot_d - g_.c1 * e4
             - g_.k1 * switch(s1, bl) - g_.k2 * s1) / c["X_u"]
    tau_w = (-c["Lambda_theta"] * thd * u - c["Psi_theta"] * gd * thd + thdd_d - g_.c3 * e2
             - g_.k5 * switch(s3, bl) - g_.k6 * s3) / c["X_theta"]
    tau1 = 0.5 * (tau_v + tau_w)
    tau2 = 0.5 * (tau_v - tau_w)
    if config.torque_limit is not None:
        tau1 = np.clip(tau1, -config.torque_limit, config.torque_limit)
        tau2 = np.clip(tau2, -config.torque_limit, config.torque_limit)
    return ControlOutput(tau1, tau2, tau_v, tau_w, s1, s2, s3, udot_d)


def advance_controller_state(
    x: np.ndarray, z: np.ndarray, udot_d: Any, config: ControllerConfig
) -> np.ndarray:
    """Controller state at the next sample: forward Euler over ``dt`` (module docstring)."""
    dt = config.dt
    z = np.asarray(z, dtype=float)
    z_next = np.empty(np.broadcast_shapes(z.shape, (N_CTRL,) + np.shape(udot_d)))
    z_next[CIdx.xi] = z[CIdx.xi] + dt * x[Idx.u]
    z_next[CIdx.xi_d] = z[CIdx.xi_d] + dt * z[CIdx.u_d]
    z_next[CIdx.u_d] = z[CIdx.u_d] + dt * udot_d
    z_next[CIdx.theta_d] = z[CIdx.theta_d] + dt * config.theta_dot_d
    return z_next


def control_step(
    t: float, x: np.ndarray, z: np.ndarray, config: ControllerConfig
) -> tuple[Any, Any, tuple[Any, Any, Any], np.ndarray]:
    """One controller sample: the torques to hold and the controller state at the next sample.

    Pure numpy; broadcasts over a batch (``x (7, N)``, ``z (4, N)``, gains/params ``(N,)``).

    Parameters
    ----------
    t : float
        Sample time [s] (the references are carried in ``z``; ``t`` is not needed by this law).
    x : ndarray, shape (7,) or (7, N)
        Measured plant state at ``t``.
    z : ndarray, shape (4,) or (4, N)
        Controller state at ``t`` (:data:`CTRL_STATE_LABELS`).
    config : ControllerConfig

    Returns
    -------
    tau1, tau2 : torques [N m] held until ``t + dt``
    (s1, s2, s3) : sliding variables at ``t``
    z_next : controller state at ``t + dt``
    """
    out = control_law(x, z, config)
    z_next = advance_controller_state(x, z, out.udot_d, config)
    return out.tau1, out.tau2, (out.s1, out.s2, out.s3), z_next


# --------------------------------------------------------------------------- plant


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
    for _ in range(substeps):
        k1 = _augmented_rhs(y, plant_params, tau1, tau2, coupling)
        k2 = _augmented_rhs(y + 0.5 * h * k1, plant_params, tau1, tau2, coupling)
        k3 = _augmented_rhs(y + 0.5 * h * k2, plant_params, tau1, tau2, coupling)
        k4 = _augmented_rhs(y + h * k3, plant_params, tau1, tau2, coupling)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y[:N_STATE], y[N_STATE]


INTEGRATORS: tuple[str, ...] = ("rk4", "solve_ivp")

#: Extra series a closed-loop :class:`Trajectory` carries, at its output samples.
EXTRA_LABELS: tuple[str, ...] = (
    "tau1", "tau2", "s1", "s2", "s3", "tau_v", "tau_w", "udot_d", "work", "work_energy_residual",
    "xi", "xi_d", "u_d", "theta_d",
)


#: Series whose range over every control sample since the previous output sample is kept as
#: ``<name>_lo`` / ``<name>_hi``: with sgn they chatter with a period of two control samples,
#: which output samples taken every 10 control samples would alias to one phase.
ENVELOPE_LABELS: tuple[str, ...] = ("tau1", "tau2", "s1", "s2", "s3")


def control_grid(settings: IntegrationSettings, config: ControllerConfig) -> tuple[int, np.ndarray]:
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
    config: ControllerConfig,
    settings: IntegrationSettings = IntegrationSettings(t_end=30.0),
    label: str = "case",
    *,
    integrator: str = "rk4",
    substeps: int = 1,
) -> Trajectory:
    """Digital closed loop: ``control_step`` every ``1/rate_hz``, plant integrated in between.

    Parameters
    ----------
    plant_model : Model or str
        The plant's equations (the paper's study: MM).
    plant_params : RobotParams
    x0 : ndarray, shape (7,)
    config : ControllerConfig
    settings : IntegrationSettings
        ``t_end`` and ``sample_dt`` (whole multiples of the control period); with
        ``integrator="solve_ivp"`` also the method and tolerances.
    label : str
        Case name for error messages.
    integrator : {"rk4", "solve_ivp"}
        Fixed-step RK4 (``substeps`` per sample, the default) or one ``solve_ivp`` per sample.
    substeps : int
        RK4 steps per control period.

    Returns
    -------
    Trajectory
        States at the output samples; ``extra`` holds :data:`EXTRA_LABELS` at the same samples
        (torques and sliding variables are those computed at the sample and held after it),
        their range over the control samples from the previous output sample to this one
        (both included; ``tau1_lo``, ``tau1_hi``, ... for :data:`ENVELOPE_LABELS`), and the
        full-rate summaries ``peak_abs_tau1``, ``peak_abs_tau2`` and ``torque_total_variation``
        (one element each).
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
    dt = config.dt
    coupling = plant_model.coupling
    z = initial_controller_state(x, config)
    w = 0.0
    e0 = float(models.total_energy(x, plant_params))

    n_out = out_idx.size
    states = np.empty((N_STATE, n_out))
    extra = {k: np.empty(n_out) for k in EXTRA_LABELS}
    extra.update({f"{k}_{side}": np.empty(n_out) for k in ENVELOPE_LABELS for side in ("lo", "hi")})
    peak1 = peak2 = tv = 0.0
    prev: tuple[float, float] | None = None
    lo = [math.inf] * len(ENVELOPE_LABELS)
    hi = [-math.inf] * len(ENVELOPE_LABELS)
    j = 0
    for k in range(n_ctrl + 1):
        t = k * dt
        with np.errstate(all="ignore"):
            out = control_law(x, z, config)
        tau1, tau2 = float(out.tau1), float(out.tau2)
        values = (tau1, tau2, float(out.s1), float(out.s2), float(out.s3))
        lo = [min(a, b) for a, b in zip(lo, values)]
        hi = [max(a, b) for a, b in zip(hi, values)]
        if k < n_ctrl:  # the held torques act over [t, t + dt); the final sample is only recorded
            peak1, peak2 = max(peak1, abs(tau1)), max(peak2, abs(tau2))
            if prev is not None:
                tv += abs(tau1 - prev[0]) + abs(tau2 - prev[1])
            prev = (tau1, tau2)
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
        z = advance_controller_state(x, z, out.udot_d, config)
        if integrator == "rk4":
            with np.errstate(all="ignore"):  # a diverging run is reported below, not warned about
                x, w = plant_step(x, tau1, tau2, dt, coupling, plant_params, substeps, w)
            w = float(w)
        else:
            def fun(_t: float, y: np.ndarray, tau1: float = tau1, tau2: float = tau2) -> np.ndarray:
                return _augmented_rhs(y, plant_params, tau1, tau2, coupling)

            sol = integrate(fun, np.append(x, w), settings, label, t_span=(t, t + dt))
            x, w = sol.y[:N_STATE, -1].copy(), float(sol.y[N_STATE, -1])
        if not np.all(np.isfinite(x)):
            raise SimulationError(f"case {label!r}: state became non-finite at t = {t + dt:.6g} s")
    extra["work_energy_residual"] = models.total_energy(states, plant_params) - e0 - extra["work"]
    extra["peak_abs_tau1"] = np.array([peak1])
    extra["peak_abs_tau2"] = np.array([peak2])
    extra["torque_total_variation"] = np.array([tv])
    return Trajectory(t=settings.sample_times(), states=states, model=plant_model, params=plant_params,
                      extra=extra, nfev=4 * substeps * n_ctrl if integrator == "rk4" else 0)


# --------------------------------------------------------------------------- metrics

#: Threshold [rad] for "balanced" and the settling time of gamma.
GAMMA_TOL = 0.01
#: Time [s] after which the yaw-rate tracking error is measured.
TRACKING_FROM = 5.0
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
        (``|gamma(t_end - OUTCOME_WINDOW)|``) [rad], and ``outcome``, a code into
        :data:`OUTCOMES` (:func:`classify_outcome`).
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
