"""The numeric check of the derivation against twbr's models (``twbr derive --check``).

:func:`check_residuals` lambdifies the derived equations, Appendix 2 and the energies and
compares them with :mod:`twbr_cli.dynamics.models` at random states, torques and parameter
sets; :func:`check_models` is the largest residual, :data:`CHECK_TOLERANCE` its bound.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from ..dynamics import models
from ..dynamics.params import PARAM_KEYS, RobotParams
from ..dynamics.state import Idx
from ._sympy import _require_sympy, sm
from .cache import _derived
from .coefficients import modified_term_of
from .derived import _derived_energy, _energy_rate_expr, _lambdify, appendix2_numeric
from .robot import _STATE_ARGS, symbols

#: ``twbr derive --check`` passes when the largest relative residual is below this.
CHECK_TOLERANCE = 1e-10


def _lambdify_matrix(mat: Any, names: tuple[str, ...]) -> Callable[..., np.ndarray]:
    """Lambdify every entry of ``mat``; the result stacks them, broadcast, as ``mat.shape + (...)``."""
    rows, cols = mat.shape
    fns = [_lambdify(mat[i, j], names) for i in range(rows) for j in range(cols)]

    def evaluate(*args: Any) -> np.ndarray:
        shape = np.broadcast(*[np.asarray(a) for a in args]).shape
        vals = [np.broadcast_to(np.asarray(fn(*args), dtype=float), shape) for fn in fns]
        return np.array(vals).reshape((rows, cols) + shape)

    return evaluate


@functools.cache
def _numeric_equations(method: str) -> tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]:
    """Lambdified ``(M, f, f_scale)`` of the derived equations with the factor ``c`` kept.

    ``f_scale`` is the sum of the absolute values of ``f``'s terms, the scale of its rounding.
    """
    d = _derived()
    M, f = d[f"{method}_M"], d[f"{method}_f"]
    s = symbols()
    mod = modified_term_of(f)
    f_c = f + sm.Matrix([0, (1 - s["c"]) * mod, 0])
    scale = sm.Matrix([sum(sm.Abs(t) for t in sm.Add.make_args(sm.expand(e))) for e in f_c])
    names = _STATE_ARGS + PARAM_KEYS
    return _lambdify_matrix(M, names), _lambdify_matrix(f_c, names), _lambdify_matrix(scale, names)


def _random_cases(n: int, rng: np.random.Generator) -> tuple[np.ndarray, RobotParams, np.ndarray, np.ndarray]:
    """Random states (7, n), parameter sets (Table 5 scaled by 0.5..2 per field), torques."""
    base = RobotParams.table5()
    p = RobotParams(**{k: getattr(base, k) * rng.uniform(0.5, 2.0, n) for k in PARAM_KEYS})
    state = np.zeros((7, n))
    state[0:3] = rng.normal(0.0, 3.0, (3, n))
    state[3] = rng.uniform(-np.pi, np.pi, n)
    state[4] = rng.normal(0.0, 3.0, n)
    state[5] = rng.normal(0.0, 2.0, n)
    state[6] = rng.normal(0.0, 3.0, n)
    tau1 = rng.normal(0.0, 5.0, n)
    tau2 = rng.normal(0.0, 5.0, n)
    return state, p, tau1, tau2


def _terms_scale(expr: Any) -> Any:
    """Sum of the absolute values of ``expr``'s terms: the scale of its rounding error."""
    return sum(sm.Abs(t) for t in sm.Add.make_args(sm.expand(expr)))


@functools.cache
def _numeric_energy() -> dict[str, Callable[..., Any]]:
    """Lambdified derived energies (and their scales), arguments ``_STATE_ARGS + PARAM_KEYS``.

    ``U0`` is the derived potential energy minus its value hanging straight down
    (``gamma = pi``), the zero of eq. (12); ``dE_c`` is ``dE/dt`` along the derived flow
    with the factor ``c`` of the modified term.
    """
    s = symbols()
    T, U, _ = _derived_energy()
    U0 = U - U.subs(s["gamma"], sm.pi)
    dE_mm = _energy_rate_expr("modified")
    dE_cm = _energy_rate_expr("conventional")
    dE_c = s["c"] * dE_mm + (1 - s["c"]) * dE_cm
    names = _STATE_ARGS + PARAM_KEYS
    exprs = {"T": T, "T_scale": _terms_scale(T), "U0": U0, "U0_scale": _terms_scale(U) + _terms_scale(U0),
             "dE": dE_c, "dE_scale": s["c"] * _terms_scale(dE_mm) + (1 - s["c"]) * _terms_scale(dE_cm)}
    return {k: _lambdify(v, names) for k, v in exprs.items()}


def check_residuals(samples: int = 2000, seed: int = 0) -> dict[str, float]:
    """Largest relative residual of each comparison between the derivation and twbr's models.

    At ``samples`` random states, torques and parameter sets (Table 5 with every field scaled
    by a factor in 0.5..2), for MM and CM and for both Kane's and Lagrange's equations,
    compares (each residual relative to the scale of the quantity it measures):

    - ``mass_matrix``: ``models.mass_matrix`` with the derived ``M`` (per row, relative to its
      largest entry);
    - ``forcing``: ``models.forcing`` with the derived ``f`` (relative to the sum of ``|terms|``);
    - ``speed_derivatives``: the derived equations' residual ``M vdot_model - f`` relative to
      ``sum_j |M_ij vdot_j| + sum |terms of f_i|``;
    - ``control_affine_terms``: ``models.control_affine_terms`` with :func:`appendix2_numeric`,
      per equation of (30): ``|dcoef_k factor_k| / sum_j |coef_j factor_j|`` with the factors
      ``(thetadot^2, gammadot^2, tau_v, g)`` or ``(thetadot u, gammadot thetadot, tau_w)``;
    - ``energy``: ``models.kinetic_energy``, ``potential_energy`` and ``energy_rate`` with the
      derived ``T``, ``U`` (zero hanging down) and ``dE/dt`` along the derived flow.

    Returns
    -------
    dict
        ``{comparison: largest residual}`` for the five comparisons above.
    """
    _require_sympy()

    rng = np.random.default_rng(seed)
    state, p, tau1, tau2 = _random_cases(samples, rng)
    ga, u, thd, gd = state[Idx.gamma], state[Idx.u], state[Idx.theta_dot], state[Idx.gamma_dot]
    pargs = [np.asarray(getattr(p, k), dtype=float) for k in PARAM_KEYS]
    shape = (samples,)
    keys = ("mass_matrix", "forcing", "speed_derivatives", "control_affine_terms", "energy")
    worst = dict.fromkeys(keys, 0.0)

    def record(key: str, residual: np.ndarray) -> None:
        worst[key] = max(worst[key], float(np.max(residual)))

    energy = _numeric_energy()
    for model in (models.Model.MODIFIED, models.Model.CONVENTIONAL):
        c = np.full(shape, model.coupling)
        args = [ga, u, thd, gd, tau1, tau2, c] + pargs
        M_ref = models.mass_matrix(state, p)
        f_ref = np.array(models.forcing(state, p, tau1, tau2, model))
        vdot = np.array(models.speed_derivatives(state, p, tau1, tau2, model))
        for method in ("kane", "lagrange"):
            fM, ff, fs = _numeric_equations(method)
            M = fM(*args)
            f = ff(*args)[:, 0]
            scale = fs(*args)[:, 0]
            rowmax = np.max(np.abs(M), axis=1)
            record("mass_matrix", np.abs(M - M_ref) / rowmax[:, None, :])
            record("forcing", np.abs(f - f_ref) / scale)
            Mv = np.einsum("ijn,jn->in", M, vdot)
            Mv_scale = np.einsum("ijn,jn->in", np.abs(M), np.abs(vdot))
            record("speed_derivatives", np.abs(Mv - f) / (Mv_scale + scale))
        ref = models.control_affine_terms(ga, p, model)
        der = appendix2_numeric(ga, p, model)
        tv, tw = tau1 + tau2, tau1 - tau2
        groups = (
            (("Lambda_u", thd**2), ("Psi_u", gd**2), ("X_u", tv), ("Phi_u", p.g)),
            (("Lambda_gamma", thd**2), ("Psi_gamma", gd**2), ("X_gamma", tv), ("Phi_gamma", p.g)),
            (("Lambda_theta", thd * u), ("Psi_theta", gd * thd), ("X_theta", tw)),
        )
        for group in groups:
            denom = sum(np.abs(der[k] * fac) for k, fac in group)
            for k, fac in group:
                record("control_affine_terms", np.abs((ref[k] - der[k]) * fac) / denom)
        ev = {k: np.broadcast_to(fn(*args), shape) for k, fn in energy.items()}
        record("energy", np.abs(models.kinetic_energy(state, p) - ev["T"]) / ev["T_scale"])
        record("energy", np.abs(models.potential_energy(state, p) - ev["U0"]) / ev["U0_scale"])
        record("energy", np.abs(models.energy_rate(state, p, tau1, tau2, model) - ev["dE"]) / ev["dE_scale"])
    return worst


def check_models(samples: int = 2000, seed: int = 0) -> float:
    """The largest of :func:`check_residuals`: what ``twbr derive --check`` prints last."""
    return max(check_residuals(samples, seed).values())
