"""The open-loop study page: Figs. 4, 5 a-k and 6 of the paper, the wheels' normal forces,
the inputs, the paper comparison, the errata and the scenario. Figures and stylesheet are
inlined, so the page opens from disk with no network.
"""

from __future__ import annotations

from typing import Any

from ..analysis import errata
from ..analysis.crosscheck import MUJOCO_KIND
from ..analysis.ledger import CLAIMS
from ..analysis.pathshape import path_words
from ..dynamics import models
from ..dynamics.params import PARAM_DOC, PARAM_KEYS
from ..dynamics.state import Idx
from ..records import ScenarioResult
from . import figures
from .common import (
    contact_sentence,
    fixed,
    fmt,
    generated,
    render_page,
    settings_rows,
    span_words,
    state_rows,
    stylesheet,
    versions,
)
from .player import player_html


def _param_rows(result: ScenarioResult) -> list[dict[str, Any]]:
    base = result.scenario.params
    rows = []
    for key in PARAM_KEYS:
        unit, meaning = PARAM_DOC[key]
        per_case = {c.case_id: getattr(c.case.params, key) for c in result.cases
                    if getattr(c.case.params, key) != getattr(base, key)}
        rows.append({"key": key, "value": getattr(base, key), "unit": unit, "meaning": meaning,
                     "overrides": per_case})
    return rows


def _torque_words(case: Any) -> tuple[str, str, bool]:
    """``(tau1 in words, tau2 in words, whether either is not identically zero)``: an open-loop
    or MuJoCo case's profiles (its options, or their ``drive``) or constants; a closed loop's are
    its controller's."""
    if case.kind not in ("open_loop", MUJOCO_KIND):
        return "tau1, tau2: the controller's (closed loop)", "", False
    drive = case.options if case.kind == "open_loop" else getattr(case.options, "drive", None)
    if drive is not None:
        words = drive.describe()
        return words[0], words[1], not drive.is_zero
    t1, t2 = case.tau
    return f"tau1 = {fmt(float(t1))} N m", f"tau2 = {fmt(float(t2))} N m", bool(t1 != 0 or t2 != 0)


#: Largest relative energy drift an undriven MM case may show to be called conserving energy
#: (the integrator's error at the tolerances twbr uses is orders of magnitude below it).
CONSERVED_REL = 1e-6


def torques_text(case: Any) -> str | None:
    """The case's torques in words (``"tau1 = 0.1 N m, tau2 = -0.1 N m"``, or its profiles),
    ``None`` when there are none (both identically zero)."""
    t1, t2, driven = _torque_words(case)
    return f"{t1}, {t2}" if driven else None


def captions(result: ScenarioResult) -> dict[str, Any]:
    """The sentences of the figure captions that depend on the run, computed from it.

    ``path``: per case, what its drawn path is (:func:`twbr_cli.analysis.pathshape.path_words`);
    ``ranges``: per case, the spans of θ̇ and γ; ``energy``: per case, what its energy drift
    means (conserved by MM with no torque, CM's own rate of change, or the motors' work).
    """
    path, ranges, energy = [], [], []
    undriven_mm = [c for c in result.cases
                   if c.model is models.Model.MODIFIED and torques_text(c.case) is None]
    mm_drift = min((c.energy["max_rel_drift"] for c in undriven_mm), default=None)
    for c in result.cases:
        x, s = c.states, c.case.settings
        until = "" if c.failure is None else f" until the simulation failed at t = {c.failure['t']:.6g} s"
        path.append(f"{c.case_id}: the path{until} {path_words(x[Idx.x], x[Idx.y], x[Idx.u])}.")
        ranges.append(f"in {c.case_id}{until} θ̇ spans [{fixed(x[Idx.theta_dot].min(), 2)}, "
                      f"{fixed(x[Idx.theta_dot].max(), 2)}] rad/s and γ [{fixed(x[Idx.gamma].min(), 2)}, "
                      f"{fixed(x[Idx.gamma].max(), 2)}] rad")
        rel = c.energy["max_rel_drift"]
        driven = torques_text(c.case)
        if c.failure is not None:
            energy.append(f"{c.case_id}: the simulation failed at t = {c.failure['t']:.6g} s; its energy "
                          "up to there is drawn, and not checked.")
        elif c.energy["initial_total"] == 0:
            energy.append(f"{c.case_id}: E0 = 0 (at rest, the chassis straight down), so it has no "
                          "relative drift; its energy stays within "
                          f"{c.energy['max_abs_drift']:.1e} J of E0.")
        elif driven is not None:
            residual = c.metrics.get("max_rel_work_energy_residual") if c.metrics else None
            balance = ("" if residual is None else
                       f"; E − E0 − W, the work-energy residual, stays within {residual:.1e} of E0")
            energy.append(f"{c.case_id} is driven ({driven}): the motors do work, so its energy changes "
                          f"(by up to {rel:.1e} of E0) and the drift alone is no measure of error{balance}.")
        elif c.model is models.Model.MODIFIED:
            if rel <= CONSERVED_REL:
                energy.append(f"{c.case_id}: with no torque MM conserves energy; the drift left, "
                              f"{rel:.1e} of E0, is the integrator's error "
                              f"(rtol = {s.rtol:g}, atol = {s.atol:g}).")
            else:
                energy.append(f"{c.case_id}: with no torque MM conserves energy, yet this run drifts by "
                              f"{rel:.1e} of E0, more than {CONSERVED_REL:g}: the integration settings "
                              "are too loose for this case.")
        else:
            above = ""
            if mm_drift is not None and mm_drift > 0 and rel > 10 * mm_drift:
                above = f", {rel / mm_drift:.1e} times the undriven MM drift"
            energy.append(f"{c.case_id}: CM's energy changes at the rate dE/dt = m_ch h sin(γ) θ̇² u, "
                          f"a property of its equations, not a numerical error: {rel:.1e} of E0{above}.")
    return {"path": path, "ranges": ranges, "energy": energy}


def paper_claims(scenario: Any) -> list[Any]:
    """The ledger claims the scenario's ``paper.claims`` names, in the ledger's order."""
    return [c for c in CLAIMS if c.id in scenario.claims]


#: Time span [s] of the report's close-up of the normal forces (the first lift is early).
CONTACT_ZOOM_S = 5.0


def _contact_zoom(cases: Any) -> Any:
    return figures.contact_figure(cases, t_max=CONTACT_ZOOM_S)


#: The page's figures by key, each a function of the case results returning a matplotlib Figure.
FIGURES = {
    "fig4": figures.fig4_path, "fig5": figures.fig5_panels, "fig6": figures.fig6_energy,
    "contact": figures.contact_figure, "contact_zoom": _contact_zoom,
}


def render_open_loop(
    result: ScenarioResult, paper_rows: list[dict[str, Any]], fig_format: str = "png"
) -> str:
    """The open-loop report of one scenario, as a self-contained HTML string."""
    driven = [c for c in result.cases if c.failure is None and c.metrics.get("work_final") is not None
              and _torque_words(c.case)[2]]
    cases = result.cases
    # a close-up of the first seconds only where some case runs longer: else it repeats the whole run
    span = max(float(c.t[-1] - c.t[0]) for c in cases)
    # all submitted, then collected: built and drawn on the figure pool's workers, the costliest
    # (Fig. 5's nine panels) first
    pending = {
        "fig5": figures.draw(lambda: figures.fig5_panels(cases), fig_format),
        "torques": figures.draw(lambda: figures.torque_figure(driven), fig_format) if driven else "",
        "fig4": figures.draw(lambda: figures.fig4_path(cases), fig_format),
        "fig5_zoom": (figures.draw(lambda: figures.fig5_zoom(cases), fig_format)
                      if span > figures.ZOOM_S else ""),
        "fig6": figures.draw(lambda: figures.fig6_energy(cases), fig_format),
        "contact": figures.draw(lambda: figures.contact_figure(cases), fig_format),
        "contact_zoom": (figures.draw(lambda: figures.contact_figure(cases, t_max=CONTACT_ZOOM_S), fig_format)
                         if span > CONTACT_ZOOM_S else ""),
    }
    figures.start_drawing()  # the rest of the page is computed while they draw
    s = result.scenario
    models_present = {c.model for c in result.cases}
    page = dict(
        s=s,
        result=result,
        cases=result.cases,
        both_models=models_present == {models.Model.MODIFIED, models.Model.CONVENTIONAL},
        has_mm=models.Model.MODIFIED in models_present,
        has_cm=models.Model.CONVENTIONAL in models_present,
        fig_format=fig_format,
        colours={m.short: c for m, c in figures.MODEL_COLOURS.items()},
        paper_rows=paper_rows,
        param_rows=_param_rows(result),
        state_rows=state_rows(result),
        errata=errata.ERRATA,
        versions=versions(),
        generated=generated(),
        css=stylesheet(),
        drift_floor=figures.DRIFT_FLOOR,
        settings_rows=settings_rows(result),
        span=span_words(result),
        energy_absolute=figures.energy_drift_absolute(result.cases),
        contact_sentence=contact_sentence(result),
        contact_zoom=CONTACT_ZOOM_S,
        paper=s.paper_declared,
        claims=paper_claims(s),
        captions=captions(result),
        torques={c.case_id: torques_text(c.case) for c in result.cases},
        torque_rows=[{"case_id": c.case_id, "words": _torque_words(c.case)[:2]} for c in result.cases],
        driven=driven,
        zoom=figures.ZOOM_S,
        player=player_html(result.cases, figures._style(result.cases)),
    )
    return render_page("open_loop.html", figs=figures.collect(pending), **page)
