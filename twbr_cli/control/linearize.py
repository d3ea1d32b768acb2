r"""Linearisation of the robot (MM or CM) about the upright equilibrium and about a steady turn.

Which coordinates enter
-----------------------
The equations of :mod:`twbr_cli.dynamics.models` do not contain ``x``, ``y`` or ``theta``:
they are ignorable. ``x`` and ``y`` enter only the kinematics ``xdot = u cos theta``,
``ydot = u sin theta``, which along a turn trace a circle, never an equilibrium; a
linearisation in them would be time-varying. What a path-tracking controller regulates is
time-invariant once written against the reference: the distance travelled along the heading
``xi`` (``xidot = u``, the sliding-mode controller's ``xi``) and the heading ``theta``, each
minus its reference (``xi_d(t) = u_d t``, ``theta_d(t) = theta(0) + thetadot_d t``). So the
linearised state is, in this order (:data:`LIN_LABELS`),

    ``e = (xi - xi_d, theta - theta_d, gamma - gamma_e, u - u_e, theta_dot - thetadot_e, gamma_dot)``

(metres, radians, m/s, rad/s) and the input is ``(tau1, tau2) - tau_e`` [N m]. Dropping the two
positional errors leaves the dynamic core ``(gamma, u, theta_dot, gamma_dot)`` (rows 2..5):
the eigenvalues of the full 6-state ``A`` are the core's plus two zeros (pure integrators).

Steady turn (derivation)
------------------------
A steady turn has constant ``gamma = G``, ``u = U``, ``theta_dot = W`` and ``gamma_dot = 0``;
with the speeds constant, ``M vdot = f`` requires ``f = 0`` (M is invertible), i.e. (models'
forcing, ``a = m_ch h``, ``K = I_xx + m_ch h^2 - I_zz``)::

    f_u  = a sin G W^2 + tau_v / r_w                           = 0
    f_g  = K sin G cos G W^2 + m_ch g h sin G - tau_v           = 0
    f_th = -c a sin G W U + l (tau2 - tau1) / r_w               = 0

The first gives ``tau_v = -r_w a sin G W^2``; into the second,
``sin G (K cos G W^2 + m_ch g h + r_w a W^2) = 0``. So either ``sin G = 0`` (``G = 0`` upright
or ``G = pi`` hanging) with ``tau_v = 0`` and, from the third, ``tau1 = tau2 = 0``; or
``cos G = -(m_ch g h + r_w a W^2) / (K W^2)``, which needs ``cos G < 0`` (for ``K > 0``): a
chassis below the horizontal. In the upper half plane the only steady turn is upright with
zero torque, for *any* ``U`` and ``W`` (:func:`steady_turns` lists every branch). Tracking a
yaw-rate and speed reference is therefore regulating ``e`` to zero with feedforward
``tau_e = 0``.

A and B (derivation)
--------------------
At ``G = 0``, ``gamma_dot = 0`` the mass matrix is constant to first order (its derivative
multiplies ``vdot = 0``), so ``M dv' = df`` with the first-order forcing::

    df_u  = a W^2 dgamma + (dtau1 + dtau2) / r_w
    df_g  = (K W^2 + m_ch g h) dgamma - (dtau1 + dtau2)
    df_th = -c a W U dgamma + l (dtau2 - dtau1) / r_w

(the ``K sin 2g gd thd`` and ``a sin g (gd^2 + thd^2)`` terms have ``sin G = 0`` or
``gamma_dot = 0`` as a factor in every other derivative). With ``D = M_u A_g - a^2``
(``A_g = I_yy + m_ch h^2``) and ``J = J_0 + I_zz`` (``J(0)``)::

    d(udot)/dgamma   = a (A_g W^2 - K W^2 - m_ch g h) / D
    d(gddot)/dgamma  = (M_u (K W^2 + m_ch g h) - a^2 W^2) / D
    d(thddot)/dgamma = -c a W U / J
    d(udot)/dtau_i   = (A_g / r_w + a) / D
    d(gddot)/dtau_i  = -(M_u + a / r_w) / D
    d(thddot)/dtau_1 = -l / (r_w J),   d(thddot)/dtau_2 = +l / (r_w J)

About the upright at rest (``U = W = 0``) the longitudinal ``(xi, gamma, u, gamma_dot)`` and the
yaw ``(theta, theta_dot)`` parts decouple, and MM and CM have the same linearisation: the
modified term ``c a sin(g) thd u`` is of third order there. About a moving turn (``U W != 0``)
it couples the tilt into the yaw rate (``-c a W U / J``): the only place the two models differ
to first order. ``tests/test_linearize.py`` holds ``A`` and ``B`` to central finite
differences of :func:`twbr_cli.dynamics.models.rhs` for both models.

Controllability: the rank of ``[B, AB, ..., A^5 B]`` (numpy's SVD tolerance) and, as a
scale-aware measure, the Popov-Belevitch-Hautus margin: for each eigenvalue ``lambda`` of ``A``
the smallest singular value of ``[lambda I - A, B]``; zero for an uncontrollable mode, and
the smallest over the eigenvalues says how close the pair is to losing one. Also the finite
horizon Gramian ``W_T = int_0^T e^{At} B B^T e^{A^T t} dt`` (``T = 1 s``, Van Loan's matrix
exponential): ``1 / lambda_min(W_T)`` is the least input energy ``int |tau|^2 dt`` [N^2 m^2 s]
that moves the state by a unit vector (SI) in ``T``.

numpy and scipy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..dynamics.models import Model, as_model
from ..dynamics.params import RobotParams

#: The linearised state, in order (see the module docstring): errors against the reference.
LIN_LABELS: tuple[str, ...] = ("xi", "theta", "gamma", "u", "theta_dot", "gamma_dot")
LIN_UNITS: dict[str, str] = {"xi": "m", "theta": "rad", "gamma": "rad", "u": "m/s", "theta_dot": "rad/s",
                             "gamma_dot": "rad/s"}
#: The linearised input: the wheel torques [N m].
INPUT_LABELS: tuple[str, ...] = ("tau1", "tau2")
N_LIN = len(LIN_LABELS)

#: Where a linearisation is taken: the upright at rest, or the steady turn of the reference.
ABOUT: tuple[str, ...] = ("upright", "turn")

#: Horizon of the controllability Gramian [s].
GRAMIAN_HORIZON = 1.0


@dataclass(frozen=True)
class Equilibrium:
    """A steady turn: ``gamma``, ``u``, ``theta_dot`` constant, ``gamma_dot = 0``, torques held.

    Units: rad, m/s, rad/s, N m. ``upright`` is ``gamma = 0`` (the branch in the controller's
    domain).
    """

    gamma: float
    u: float
    theta_dot: float
    tau1: float
    tau2: float

    @property
    def upright(self) -> bool:
        return self.gamma == 0.0


def steady_turns(p: RobotParams, model: Model | str, theta_dot: float, u: float) -> list[Equilibrium]:
    """Every steady turn at yaw rate ``theta_dot`` and speed ``u`` with ``gamma`` in ``(-pi, pi]``.

    The branches of the module docstring: upright and hanging (``sin gamma = 0``, zero torque)
    and, where ``|m_ch g h + r_w m_ch h W^2| <= K W^2``, the pair
    ``cos gamma = -(m_ch g h + r_w m_ch h W^2) / (K W^2)`` below the horizontal, held by
    ``tau_v = -r_w m_ch h sin(gamma) W^2`` and ``tau2 - tau1 = r_w c m_ch h sin(gamma) W U / l``.
    """
    c = as_model(model).coupling
    a = float(p.m_ch * p.h)
    out = [Equilibrium(0.0, u, theta_dot, 0.0, 0.0), Equilibrium(math.pi, u, theta_dot, 0.0, 0.0)]
    w2 = theta_dot * theta_dot
    K = float(p.K_gamma)
    if w2 > 0 and K > 0:
        cos_g = -(float(p.m_ch * p.g * p.h) + float(p.r_w) * a * w2) / (K * w2)
        if -1.0 < cos_g < 1.0:
            for g in (math.acos(cos_g), -math.acos(cos_g)):
                tau_v = -float(p.r_w) * a * math.sin(g) * w2
                diff = float(p.r_w) * c * a * math.sin(g) * theta_dot * u / float(p.l)  # tau2 - tau1
                out.append(Equilibrium(g, u, theta_dot, 0.5 * (tau_v - diff), 0.5 * (tau_v + diff)))
    return out


def reference_equilibrium(p: RobotParams, model: Model | str, about: str, theta_dot: float,
                          u: float) -> Equilibrium:
    """The upright at rest (``about="upright"``) or the upright steady turn at ``(u, theta_dot)``."""
    if about not in ABOUT:
        raise ValueError(f"about must be one of {', '.join(ABOUT)}, got {about!r}")
    if about == "upright":
        return Equilibrium(0.0, 0.0, 0.0, 0.0, 0.0)
    return steady_turns(p, model, theta_dot, u)[0]


def state_space(p: RobotParams, model: Model | str, eq: Equilibrium) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)``, shapes ``(6, 6)`` and ``(6, 2)``, about an upright equilibrium (docstring formulas).

    Raises ValueError for an equilibrium that is not upright (its linearisation is not
    derived here: it is below the horizontal, outside every controller's domain).
    """
    if not eq.upright:
        raise ValueError(f"the linearisation is derived about the upright (gamma = 0), "
                         f"got gamma = {eq.gamma:g}")
    c = as_model(model).coupling
    a = float(p.m_ch * p.h)
    Mu, Ag, K = float(p.M_u), float(p.A_gamma), float(p.K_gamma)
    mgh = float(p.m_ch * p.g * p.h)
    r, l = float(p.r_w), float(p.l)
    J = float(p.J_0 + p.I_zz)
    D = Mu * Ag - a * a
    W, U = float(eq.theta_dot), float(eq.u)
    ix, ith, ig, iu, ithd, igd = range(N_LIN)
    A = np.zeros((N_LIN, N_LIN))
    A[ix, iu] = 1.0
    A[ith, ithd] = 1.0
    A[ig, igd] = 1.0
    A[iu, ig] = a * (Ag * W * W - K * W * W - mgh) / D
    A[igd, ig] = (Mu * (K * W * W + mgh) - a * a * W * W) / D
    A[ithd, ig] = -c * a * W * U / J + 0.0  # + 0.0: no negative zero in the printout
    B = np.zeros((N_LIN, 2))
    B[iu, :] = (Ag / r + a) / D
    B[igd, :] = -(Mu + a / r) / D
    B[ithd, 0] = -l / (r * J)
    B[ithd, 1] = l / (r * J)
    return A, B


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation over ``dt`` [s]: ``exp([[A, B], [0, 0]] dt)`` (exact)."""
    from scipy import linalg  # imported here: 0.2 s that a run without an LQR case skips

    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    E = linalg.expm(block * dt)
    return E[:n, :n], E[:n, n:]


def controllability(A: np.ndarray, B: np.ndarray, horizon: float = GRAMIAN_HORIZON) -> dict[str, Any]:
    """Rank of ``[B, AB, ...]``, its singular values, PBH margins and the Gramian (docstring).

    Returns
    -------
    dict with ``rank`` (int), ``n`` (state dimension), ``singular_values`` (of the
    controllability matrix, SI units mixed), ``pbh_margins`` (per eigenvalue of ``A``, same
    order as :func:`numpy.linalg.eigvals`), ``pbh_margin_min``, ``gramian_horizon`` [s] and
    ``gramian_min_eig`` (smallest eigenvalue of ``W_T``).
    """
    from scipy import linalg  # imported here: 0.2 s that a run without an LQR case skips

    n, m = B.shape
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    C = np.hstack(blocks)
    sv = np.linalg.svd(C, compute_uv=False)
    eig = np.linalg.eigvals(A)
    margins = [float(np.linalg.svd(np.hstack([lam * np.eye(n) - A, B]), compute_uv=False)[-1]) for lam in eig]
    # Van Loan: exp([[-A, B B^T], [0, A^T]] T) = [[., F12], [0, F22]], W_T = F22^T F12.
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = -A
    block[:n, n:] = B @ B.T
    block[n:, n:] = A.T
    F = linalg.expm(block * horizon)
    gram = F[n:, n:].T @ F[:n, n:]
    gram = 0.5 * (gram + gram.T)
    return {
        "rank": int(np.linalg.matrix_rank(C)),
        "n": n,
        "singular_values": sv.tolist(),
        "pbh_margins": margins,
        "pbh_margin_min": float(min(margins)),
        "gramian_horizon": float(horizon),
        "gramian_min_eig": float(np.linalg.eigvalsh(gram)[0]),
    }


def _complex_list(values: np.ndarray) -> list[list[float]]:
    order = np.lexsort((np.imag(values), np.real(values)))
    return [[float(np.real(v)), float(np.imag(v))] for v in values[order]]


def linearization(p: RobotParams, model: Model | str, about: str = "upright", theta_dot: float = 0.0,
                  u: float = 0.0) -> dict[str, Any]:
    """The linearisation as plain values: equilibrium, ``A``, ``B``, eigenvalues, controllability.

    ``theta_dot`` [rad/s] and ``u`` [m/s] are the steady turn's (``about="turn"``); ignored for
    ``"upright"``. Eigenvalues are ``[real, imag]`` pairs sorted by real part.
    """
    model = as_model(model)
    eq = reference_equilibrium(p, model, about, theta_dot, u)
    A, B = state_space(p, model, eq)
    return {
        "model": model.value,
        "about": about,
        "equilibrium": {"gamma": eq.gamma, "u": eq.u, "theta_dot": eq.theta_dot, "tau1": eq.tau1,
                        "tau2": eq.tau2},
        "states": list(LIN_LABELS),
        "inputs": list(INPUT_LABELS),
        "A": A.tolist(),
        "B": B.tolist(),
        "eigenvalues": _complex_list(np.linalg.eigvals(A)),
        "controllability": controllability(A, B),
        "other_steady_turns": [{"gamma": e.gamma, "tau1": e.tau1, "tau2": e.tau2}
                               for e in steady_turns(p, model, eq.theta_dot, eq.u)[1:]],
    }
