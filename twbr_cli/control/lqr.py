r"""Linear-quadratic regulator (LQR) path tracking, run by the same digital loop as the
sliding-mode controller (:mod:`twbr_cli.sim.closed_loop`).

The law
-------
The controller regulates the error state of :mod:`twbr_cli.control.linearize`,

    ``e = (xi - xi_d, theta - theta_d, gamma, u - u_d, theta_dot - thetadot_d, gamma_dot)``

to zero: ``(tau1, tau2) = tau_e - K e`` [N m], each then clipped to the optional per-wheel
``torque_limit`` (as the sliding-mode controller's). The references are the sliding-mode
controller's: ``theta_d(t) = theta(0) + thetadot_d t`` and a forward-speed reference ``u_d``
(constant here, default 0 m/s, so ``xi_d(t) = u_d t``); ``xi`` is dead-reckoned from the
sampled ``u``. They are carried in the same four controller states (``xi, xi_d, u_d,
theta_d``) advanced by the same forward-Euler function
(:func:`twbr_cli.control.sliding_mode.advance_controller_state`) with ``udot_d = 0``.

Why this tracks: the linearize module derives that the only steady turn in the upper half plane
is upright with zero torque at any ``(u_d, thetadot_d)``, so the equilibrium feedforward is
``tau_e = 0`` and tracking the reference is regulating ``e``. The reference needs ``gamma_d = 0``
(a constant tilt is no equilibrium: it needs a constant acceleration).

Gains
-----
From the controller's *own* model and parameters (``model``, ``params``, which may differ from
the plant's), linearised ``about`` the upright at rest or the reference's steady turn
(``u = u_d``, ``theta_dot = thetadot_d``; the default, where MM's linearisation has the
modified term's ``-c m_ch h W U / J`` coupling):

- ``design: continuous``: ``P`` from ``A^T P + P A - P B R^-1 B^T P + Q = 0``
  (``scipy.linalg.solve_continuous_are``), ``K = R^-1 B^T P``; minimises
  ``int e^T Q e + tau^T R tau dt`` for the continuous plant.
- ``design: discrete``: the ZOH model at the controller's own rate, ``(Ad, Bd) = zoh(A, B, dt)``,
  ``P`` from the discrete algebraic Riccati equation (``solve_discrete_are``),
  ``K = (R + Bd^T P Bd)^-1 Bd^T P Ad``; minimises ``sum_k e_k^T Q e_k + tau_k^T R tau_k`` over the
  samples: the gain the digital loop actually needs (it holds the torque for ``dt``).

``Q`` (6x6, symmetric positive semi-definite, in :data:`~twbr_cli.control.linearize.LIN_LABELS`
order and SI units) and ``R`` (2x2, symmetric positive definite, over ``tau1, tau2``) come from
the scenario; the defaults follow Bryson's rule (``1 / max^2``) with 1 m, 0.1 rad, 0.1 rad, 1 m/s,
0.1 rad/s, 1 rad/s and 5 N m. A design whose Riccati equation has no stabilising solution
(``(A, B)`` not stabilisable, or an unstable mode ``Q`` does not see) is refused.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any, ClassVar

import numpy as np

from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import PARAM_KEYS, RobotParams
from ..dynamics.state import Idx
from . import linearize as lin
from .sliding_mode import N_CTRL, CIdx, ControlOutput, advance_controller_state

DESIGNS: tuple[str, ...] = ("continuous", "discrete")

#: Bryson's-rule defaults (module docstring): the diagonals of Q and R.
DEFAULT_Q: tuple[float, ...] = (1.0, 100.0, 100.0, 1.0, 100.0, 1.0)
DEFAULT_R: tuple[float, ...] = (0.04, 0.04)


def as_matrix(value: Any, n: int) -> np.ndarray:
    """A weight as an ``(n, n)`` array: a list of ``n`` numbers is the diagonal."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1 and arr.shape == (n,):
        return np.diag(arr)
    return arr


def weight_problems(q: Any, r: Any) -> list[tuple[str, str]]:
    """``[(key, message)]`` of what is wrong with ``Q`` and ``R`` (empty when both are valid)."""
    out: list[tuple[str, str]] = []
    for key, value, n, definite in (("q", q, lin.N_LIN, False), ("r", r, 2, True)):
        try:
            m = as_matrix(value, n)
        except (TypeError, ValueError):
            out.append((key, f"must be {n} numbers (the diagonal) or a {n}x{n} matrix of numbers"))
            continue
        if m.shape != (n, n):
            out.append((key, f"must be {n} numbers (the diagonal) or a {n}x{n} matrix, got shape "
                             f"{'x'.join(map(str, m.shape)) or 'scalar'}"))
            continue
        if not np.all(np.isfinite(m)):
            out.append((key, "must be finite"))
            continue
        if not np.allclose(m, m.T, rtol=1e-12, atol=0.0):
            out.append((key, "must be symmetric"))
            continue
        eig = np.linalg.eigvalsh(m)
        tol = 1e-12 * max(1.0, float(np.max(np.abs(eig))))
        if definite and not eig[0] > tol:
            out.append((key, f"must be positive definite (smallest eigenvalue {eig[0]:.3g})"))
        elif not definite and eig[0] < -tol:
            out.append((key, f"must be positive semi-definite (smallest eigenvalue {eig[0]:.3g})"))
    return out


#: A closed-loop pole must clear the imaginary axis (unit circle) by this much, relative: a
#: mode ``Q`` does not see is left where it is, and an integrator then sits at ~1e-17.
STABILITY_MARGIN = 1e-9


def lqr_gain(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, design: str,
             dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(K, P)``: the gain ``(2, 6)`` and the Riccati solution (module docstring).

    Raises ValueError when the Riccati equation has no stabilising solution.
    """
    from scipy import linalg  # imported here: 0.2 s that a run without an LQR case skips

    if design not in DESIGNS:
        raise ValueError(f"design must be one of {', '.join(DESIGNS)}, got {design!r}")
    try:
        if design == "continuous":
            P = linalg.solve_continuous_are(A, B, Q, R)
            K = np.linalg.solve(R, B.T @ P)
            poles = np.linalg.eigvals(A - B @ K)
            margin = STABILITY_MARGIN * (1.0 + float(np.max(np.abs(np.linalg.eigvals(A)))))
            stable = bool(np.all(poles.real < -margin))
        else:
            Ad, Bd = lin.zoh(A, B, dt)
            P = linalg.solve_discrete_are(Ad, Bd, Q, R)
            K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
            stable = bool(np.all(np.abs(np.linalg.eigvals(Ad - Bd @ K)) < 1.0 - STABILITY_MARGIN))
    except (np.linalg.LinAlgError, ValueError) as err:
        raise ValueError(f"the {design} Riccati equation has no stabilising solution ({err}); "
                         "is every unstable mode weighted in q?") from None
    if not (stable and np.all(np.isfinite(K))):
        raise ValueError(f"the {design} LQR gain does not stabilise the linearisation (no stabilising "
                         "solution); is every unstable or marginal mode weighted in q?")
    return K, P


@dataclass(frozen=True)
class LqrConfig:
    """An LQR controller: its own model and parameters, weights, design and digital options.

    Parameters
    ----------
    model : Model or str
        The model the gains are designed on (MM or CM).
    params : RobotParams
        The controller's parameters (may differ from the plant's); fields may be arrays ``(N,)``.
    q, r : array-like
        State weight (6 numbers or 6x6) and torque weight (2 numbers or 2x2), module docstring.
    design : {"continuous", "discrete"}
    about : {"upright", "turn"}
        Linearise about the upright at rest or about the reference's steady turn.
    rate_hz : float
        Control rate [Hz]; zero-order hold.
    torque_limit : float or None
        Per-wheel bound ``|tau_i| <= torque_limit`` [N m].
    theta_dot_d : float
        Reference yaw rate [rad/s].
    u_d : float
        Reference forward speed [m/s].
    gamma_d : float
        Must be 0 (module docstring); kept so every closed-loop controller has one.
    """

    law: ClassVar[str] = "lqr"
    model: Model
    params: RobotParams = field(default_factory=RobotParams)
    q: Any = DEFAULT_Q
    r: Any = DEFAULT_R
    design: str = "continuous"
    about: str = "turn"
    rate_hz: float = 1000.0
    torque_limit: float | None = None
    theta_dot_d: Any = 1.0
    u_d: Any = 0.0
    gamma_d: Any = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", models.as_model(self.model))
        problems = weight_problems(self.q, self.r)
        if problems:
            raise ValueError("; ".join(f"{k}: {m}" for k, m in problems))
        # stored as nested tuples: hashable and comparable like every other field
        object.__setattr__(self, "q", tuple(map(tuple, as_matrix(self.q, lin.N_LIN).tolist())))
        object.__setattr__(self, "r", tuple(map(tuple, as_matrix(self.r, 2).tolist())))
        if self.design not in DESIGNS:
            raise ValueError(f"design must be one of {', '.join(DESIGNS)}, got {self.design!r}")
        if self.about not in lin.ABOUT:
            raise ValueError(f"about must be one of {', '.join(lin.ABOUT)}, got {self.about!r}")
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {self.rate_hz!r}")
        if self.torque_limit is not None and not (np.all(np.asarray(self.torque_limit) > 0)):
            raise ValueError(f"torque_limit must be positive or None, got {self.torque_limit!r}")
        for key in ("theta_dot_d", "u_d"):
            if not np.all(np.isfinite(np.asarray(getattr(self, key), dtype=float))):
                raise ValueError(f"{key} must be finite, got {getattr(self, key)!r}")
        if np.any(np.asarray(self.gamma_d, dtype=float) != 0):
            raise ValueError("gamma_d must be 0 for lqr: the only upright steady turn has gamma = 0")

    @property
    def dt(self) -> float:
        """Control period ``1 / rate_hz`` [s]."""
        return 1.0 / self.rate_hz

    @property
    def Q(self) -> np.ndarray:
        """State weight ``(6, 6)``."""
        return np.array(self.q)

    @property
    def R(self) -> np.ndarray:
        """Torque weight ``(2, 2)``."""
        return np.array(self.r)

    @property
    def boundary_layer(self) -> None:
        """LQR has no switching function (the sliding-mode option does not apply)."""
        return None

    def replace(self, **changes: Any) -> LqrConfig:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def _case_values(self) -> tuple[int | None, list[tuple]]:
        """Per-case ``(params, theta_dot_d, u_d)`` tuples, or ``None`` size when all scalar."""
        fields = [np.asarray(getattr(self.params, k), float) for k in PARAM_KEYS]
        fields += [np.asarray(self.theta_dot_d, float), np.asarray(self.u_d, float)]
        sizes = {f.size for f in fields if f.ndim}
        if not sizes:
            return None, [tuple(float(f) for f in fields)]
        n = max(sizes)
        cols = [np.broadcast_to(f, (n,)) for f in fields]
        return n, [tuple(float(c[k]) for c in cols) for k in range(n)]

    def _design_one(self, values: tuple) -> np.ndarray:
        p = RobotParams(**dict(zip(PARAM_KEYS, values[:len(PARAM_KEYS)])))
        eq = lin.reference_equilibrium(p, self.model, self.about, values[-2], values[-1])
        A, B = lin.state_space(p, self.model, eq)
        return lqr_gain(A, B, self.Q, self.R, self.design, self.dt)[0]

    @cached_property
    def gain(self) -> np.ndarray:
        """The feedback gain ``K``: ``(2, 6)``, or ``(2, 6, N)`` when parameters or references
        are arrays (one Riccati solution per distinct case)."""
        n, rows = self._case_values()
        if n is None:
            return self._design_one(rows[0])
        cache: dict[tuple, np.ndarray] = {}
        out = np.empty((2, lin.N_LIN, n))
        for k, values in enumerate(rows):
            if values not in cache:
                cache[values] = self._design_one(values)
            out[:, :, k] = cache[values]
        return out

    def design_report(self) -> dict[str, Any]:
        """The design as plain values (scalar configurations): linearisation, K, P, closed-loop poles."""
        n, rows = self._case_values()
        values = rows[0]
        p = RobotParams(**dict(zip(PARAM_KEYS, values[:len(PARAM_KEYS)])))
        out = lin.linearization(p, self.model, self.about, values[-2], values[-1])
        A, B = np.array(out["A"]), np.array(out["B"])
        K, P = lqr_gain(A, B, self.Q, self.R, self.design, self.dt)
        if self.design == "continuous":
            poles = np.linalg.eigvals(A - B @ K)
        else:
            Ad, Bd = lin.zoh(A, B, self.dt)
            poles = np.log(np.linalg.eigvals(Ad - Bd @ K).astype(complex)) / self.dt  # as s-plane poles
        out.update(design=self.design, K=K.tolist(), P=P.tolist(), Q=self.Q.tolist(), R=self.R.tolist(),
                   closed_loop_poles=lin._complex_list(poles), varies=n is not None)
        return out

    # ---- the interface the digital loop calls (shared with the sliding-mode controller)

    def initial_state(self, x0: np.ndarray) -> np.ndarray:
        return initial_controller_state(x0, self)

    def compute(self, x: np.ndarray, z: np.ndarray) -> ControlOutput:
        return control_law(x, z, self)

    def advance(self, x: np.ndarray, z: np.ndarray, out: ControlOutput) -> np.ndarray:
        return advance_controller_state(x, z, out.udot_d, self)


def initial_controller_state(x0: np.ndarray, config: LqrConfig) -> np.ndarray:
    """``xi = xi_d = 0``, ``u_d`` the configured reference speed, ``theta_d = theta(0)``."""
    x0 = np.asarray(x0, dtype=float)
    z0 = np.zeros((N_CTRL,) + x0.shape[1:])
    z0[CIdx.u_d] = config.u_d
    z0[CIdx.theta_d] = x0[Idx.theta]
    return z0


def error_state(x: np.ndarray, z: np.ndarray, config: LqrConfig) -> np.ndarray:
    """``e`` (module docstring), shape ``(6,)`` or ``(6, N)``."""
    x = np.asarray(x, dtype=float)
    z = np.asarray(z, dtype=float)
    return np.array([
        z[CIdx.xi] - z[CIdx.xi_d],
        x[Idx.theta] - z[CIdx.theta_d],
        x[Idx.gamma] + 0.0 * x[Idx.u],
        x[Idx.u] - z[CIdx.u_d],
        x[Idx.theta_dot] - config.theta_dot_d,
        x[Idx.gamma_dot] + 0.0 * x[Idx.u],
    ])


def control_law(x: np.ndarray, z: np.ndarray, config: LqrConfig) -> ControlOutput:
    """``tau = -K e`` (``tau_e = 0``), clipped per wheel; the sliding variables are NaN."""
    e = error_state(x, z, config)
    K = config.gain
    if K.ndim == 2:
        tau = -(K @ e)
    else:
        tau = -np.einsum("ijk,jk->ik", K, e)
    tau1c, tau2c = tau[0], tau[1]
    tau1, tau2 = tau1c, tau2c
    if config.torque_limit is not None:
        tau1 = np.clip(tau1, -config.torque_limit, config.torque_limit)
        tau2 = np.clip(tau2, -config.torque_limit, config.torque_limit)
    nan = np.full(np.shape(tau1c), np.nan)
    return ControlOutput(tau1, tau2, tau1c + tau2c, tau1c - tau2c, nan, nan, nan, 0.0 * tau1c)
