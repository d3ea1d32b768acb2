"""The closed-loop report (paper Sect. 3.4, Figs. 7-10): its HTML.

The figures are in :mod:`twbr_cli.report.figures_closed` (inlined as PNG by
:func:`twbr_cli.report.figures.embed`); the page is ``templates/closed_loop.html`` rendered
with autoescape on. Colours follow the *controller's* law and model
(:func:`twbr_cli.report.figures_closed.styles`); LQR cases (:mod:`twbr_cli.report.lqr` adds
their section) have colours of their own.

What a case result must provide (duck-typed, as :class:`twbr_cli.run.scenario.CaseResult` does):
``case_id``, ``case.controller`` (a :class:`twbr_cli.control.ControllerConfig`),
``trajectory`` (a closed-loop :class:`twbr_cli.sim.open_loop.Trajectory`), ``metrics``, ``checks``,
``passed`` and ``seconds``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..analysis import errata
from ..analysis.ledger import CLAIMS
from ..control.sliding_mode import GAIN_KEYS, ControllerConfig
from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import PARAM_DOC, PARAM_KEYS
from ..dynamics.state import Idx
from ..sim.metrics import GAMMA_TOL, TRACKING_FROM
from .common import (
    contact_sentence,
    fmt,
    generated,
    render_page,
    settings_rows,
    span_words,
    state_rows,
    stylesheet,
    versions,
)
from .figures import collect, draw, start_drawing
from .figures_closed import DRAW_ORDER, FIGURES, RESIDUAL_FLOOR, chatter_one_row, chatter_zoom, styles
from .lqr import lqr_context, lqr_rows
from .player import player_html

#: Errata entries that bear on the controller (shown in the closed-loop report).
CONTROL_ERRATA: tuple[str, ...] = ("appendix2-lambda-u", "appendix2-x-theta", "eq38-c1-term",
                                   "eq40-zero-dynamics", "eq46-sgn-s2", "wheel-spin-inertia")



def controller_rows(config: ControllerConfig) -> dict[str, Any]:
    """A controller's settings as plain values for the report and ``summary.json``."""
    if getattr(config, "law", "") == "lqr":
        return lqr_rows(config)
    g = config.gains
    return {
        "law": "sliding_mode",
        "model": config.model.value,
        "rate_hz": float(config.rate_hz),
        "boundary_layer": None if config.boundary_layer is None else float(config.boundary_layer),
        "torque_limit": None if config.torque_limit is None else float(config.torque_limit),
        "theta_dot_d": float(config.theta_dot_d),
        "gamma_d": float(config.gamma_d),
        "gains": {k: float(getattr(g, k)) for k in GAIN_KEYS},
        "params": config.params.as_dict(),
    }


#: The choices the paper leaves open, as the report states them (mirrors control's docstring).
OPEN_CHOICES: tuple[tuple[str, str], ...] = (
    ("References", "γ_d is constant (0 here, so γ̇_d = γ̈_d = 0); θ_d(t) = θ(0) + θ̇_d t with constant "
     "θ̇_d (θ̈_d = 0): the heading reference starts at the robot's own heading."),
    ("Controller states", "u_d (u̇_d from the zero-dynamics law; starts at u(0), so e4(0) = 0), ξ_d "
     "(ξ̇_d = u_d, starts at 0), ξ (the distance travelled along the heading, ξ̇ = u, dead-reckoned "
     "from the sampled u like an odometer, starts at 0) and θ_d, each integrated by the controller "
     "with forward Euler over one sample."),
    ("Torque split", "τ1 = (τ_v + τ_w)/2, τ2 = (τ_v − τ_w)/2, inverting the paper's τ_v = τ1 + τ2, "
     "τ_w = τ1 − τ2 (wheel 1 is the left wheel)."),
    ("Model terms", "Λ, Ψ, X, Φ of eq. (30) are probed from the controller's own model "
     "(models.control_affine_terms), not copied from Appendix 2 (whose Λ_u sign and X_θ are wrong: "
     "see errata); X_θ = −l/(r_w J) < 0."),
    ("Zero dynamics", "τ_v eliminated exactly between (30a) and (30b): "
     "γ̈ = a_θ θ̇² + a_γ̇ γ̇² + a_g g + (X_γ/X_u) u̇, keeping the γ̇² term eq. (40) drops."),
    ("Longitudinal law", "τ_v keeps eq. (37)'s −c1 ė3 / X_u term that eq. (38) drops, so s1 obeys "
     "its reaching law."),
    ("Rotational law", "−k5 sgn(s3) − k6 s3 (eq. 46), not sgn(s2) as the line above it prints."),
    ("Sampling", "Control at a fixed rate with zero-order hold; the full state is measured without "
     "noise or delay."),
    ("Switching", "sgn as printed (sgn(0) = 0) unless a boundary layer φ is set, then sat(s/φ)."),
    ("Torque limit", "Optional, per wheel, applied after the split (each τ_i clipped)."),
    ("Plant integration", "Classical RK4 with the torques held over each sample (substeps per sample), "
     "the motor work W integrated alongside; held to solve_ivp (DOP853) in tests/test_control.py."),
)


def open_choices(cases: Any) -> tuple[tuple[str, str], ...]:
    """:data:`OPEN_CHOICES` with the tilt reference these sliding-mode cases use (0 in the paper's
    and most studies; a case may set its own ``gamma_d``)."""
    values = {c.case_id: float(c.case.controller.gamma_d) for c in cases
              if getattr(c.case.controller, "law", "sliding_mode") != "lqr"}
    if set(values.values()) <= {0.0}:
        return OPEN_CHOICES
    same = len(set(values.values())) == 1
    here = (f"{fmt(next(iter(values.values())))} rad here" if same else
            "per case: " + ", ".join(f"{fmt(v)} rad in {cid}" for cid, v in values.items()))
    refs = OPEN_CHOICES[0][1].replace("γ_d is constant (0 here, so γ̇_d = γ̈_d = 0)",
                                      f"γ_d is constant ({here}; γ̇_d = γ̈_d = 0)")
    return ((OPEN_CHOICES[0][0], refs),) + OPEN_CHOICES[1:]


#: How twbr runs an LQR case (control/lqr.py), shown instead of / beside :data:`OPEN_CHOICES`.
LQR_CHOICES: tuple[tuple[str, str], ...] = (
    ("Error state", "e = (ξ − ξ_d, θ − θ_d, γ, u − u_d, θ̇ − θ̇_d, γ̇), τ = −K e (τ1, τ2 directly: no "
     "split); x, y are ignorable and left out."),
    ("References", "θ_d(t) = θ(0) + θ̇_d t, a constant forward-speed reference u_d (ξ_d = u_d t), ξ "
     "dead-reckoned from the sampled u: the controller states the sliding-mode law also carries."),
    ("Gains", "K from the continuous Riccati equation on the controller's own linearisation (model, "
     "params; about the upright at rest or the reference's steady turn), or from the discrete one on "
     "its zero-order-hold model at rate_hz (design: discrete)."),
    ("Sampling", "Control at a fixed rate with zero-order hold; the full state is measured without "
     "noise or delay."),
    ("Torque limit", "Optional, per wheel (each τ_i clipped)."),
    ("Plant integration", "Classical RK4 with the torques held over each sample, the motor work W "
     "integrated alongside, as for the sliding-mode cases."),
)


def controller_laws(results: Sequence[Any]) -> set[str]:
    """The control laws of a study's cases (``sliding_mode``, ``lqr``)."""
    return {getattr(r.case.controller, "law", "sliding_mode") for r in results}


def start_words(x0: np.ndarray) -> str:
    """How the robot starts, in words: at rest or not, and its tilt (computed from ``x0``)."""
    rest = x0[Idx.u] == 0 and x0[Idx.theta_dot] == 0 and x0[Idx.gamma_dot] == 0
    g = float(x0[Idx.gamma])
    tilt = ("upright" if g == 0 else f"tilted {'forward' if g > 0 else 'backward'} by γ0 = {abs(g):.3g} rad")
    return f"the robot {'at rest' if rest else 'moving'}, {tilt}"


def _contrast(results: Sequence[Any]) -> dict[str, Any] | None:
    """The paper's claim, checked on the first MM- and CM-controller cases with sgn as printed."""
    def pick(model: Model) -> Any:
        for r in results:
            c = r.case.controller
            if (c.law == "sliding_mode" and c.model is model and c.boundary_layer is None
                    and r.trajectory.model is Model.MODIFIED and r.failure is None):
                return r
        return None

    mm, cm = pick(Model.MODIFIED), pick(Model.CONVENTIONAL)
    if mm is None or cm is None:
        return None
    S = cm.trajectory.states
    lam = models.control_affine_terms(S[Idx.gamma], cm.trajectory.params, Model.MODIFIED)["Lambda_theta"]
    missing = np.abs(lam * S[Idx.theta_dot] * S[Idx.u])  # what the CM-based s3 law lacks [rad/s^2]
    k5 = float(cm.case.controller.gains.k5)
    above = missing > k5
    dx = cm.metrics["turn_centre_x"] - mm.metrics["turn_centre_x"]
    dy = cm.metrics["turn_centre_y"] - mm.metrics["turn_centre_y"]
    return {"mm": mm, "cm": cm, "centre_distance": float(np.hypot(dx, dy)),
            "missing_max": float(np.max(missing)), "k5": k5,
            "missing_above_until": (float(cm.trajectory.t[np.nonzero(above)[0][-1]])
                                    if np.any(above) else None),
            "both_balance": bool(mm.metrics["balanced"] and cm.metrics["balanced"])}


def render_closed_loop(
    result: Any, paper_rows: list[dict[str, Any]] | None = None, fig_format: str = "png"
) -> str:
    """The closed-loop report of one scenario, as a self-contained HTML string.

    ``paper_rows`` (the open-loop energy comparison) is accepted for the common renderer
    signature of :data:`twbr_cli.report.RENDERERS` and not used: Sect. 3.4 prints no numbers.
    """
    cases = list(result.cases)
    laws = controller_laws(cases)
    smc = "sliding_mode" in laws
    # a study without a sliding-mode case has no sliding variables to draw
    # all submitted, then collected: built and drawn on the figure pool's workers (report.pool)
    pending = {key: draw(lambda make=FIGURES[key]: make(cases), fig_format) for key in DRAW_ORDER
               if key != "sliding" or smc}
    start_drawing()  # the rest of the page is computed while they draw
    s = result.scenario
    base = s.params
    param_rows = []
    for key in PARAM_KEYS:
        unit, meaning = PARAM_DOC[key]
        overrides = {}
        for c in cases:
            if getattr(c.case.params, key) != getattr(base, key):
                overrides[f"{c.case_id} plant"] = getattr(c.case.params, key)
            if getattr(c.case.controller.params, key) != getattr(c.case.params, key):
                overrides[f"{c.case_id} controller"] = getattr(c.case.controller.params, key)
        param_rows.append({"key": key, "value": getattr(base, key), "unit": unit, "meaning": meaning,
                           "overrides": overrides})
    page = dict(
        s=s,
        result=result,
        cases=cases,
        styles=styles(cases),
        controllers=[controller_rows(c.case.controller) for c in cases],
        gain_keys=GAIN_KEYS,
        fig_format=fig_format,
        contrast=_contrast(cases),
        open_choices=open_choices(cases) if smc else (),
        gamma_d_set=any(float(getattr(c.case.controller, "gamma_d", 0.0)) != 0.0 for c in cases),
        lqr_choices=LQR_CHOICES if "lqr" in laws else (),
        smc=smc,
        has_lqr="lqr" in laws,
        param_rows=param_rows,
        state_rows=state_rows(result),
        span=span_words(result),
        run_rows={r["key"]: r for r in settings_rows(result)},
        errata=[e for e in errata.ERRATA if e.id in CONTROL_ERRATA],
        gamma_tol=GAMMA_TOL,
        tracking_from=TRACKING_FROM,
        residual_floor=RESIDUAL_FLOOR,
        chatter_zoom=chatter_zoom(cases),
        chatter_one_row=chatter_one_row(cases),
        contact_sentence=contact_sentence(result),
        paper=s.paper_declared,
        claims=[c for c in CLAIMS if c.id in s.claims],
        start_words=start_words(s.x0),
        player=player_html(cases, styles(cases)),
        lqr=lqr_context(cases),
        versions=versions(),
        generated=generated(),
        css=stylesheet(),
    )
    return render_page("closed_loop.html", figs=collect(pending), **page)
