"""HTML reports: the open-loop study (one scenario) and the index of ``reports/``.

Templates are package data (``twbr_cli/templates``), rendered by jinja2 with autoescape
on; the stylesheet and every figure are inlined, so a report opens from disk with no
network. The "paper vs this run" numbers are computed here from the scenario's own
parameters (never typed in): ours, the paper's eq. (14) wheel convention, Table 5's
literal ``I_1w``, and the hypothesis ``h = 0.25 m``.
"""

from __future__ import annotations

import datetime as _dt
import math
import platform
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import jinja2
import numpy as np

from . import __version__, errata, models
from .params import PARAM_DOC, PARAM_KEYS, RobotParams
from .state import STATE_LABELS, STATE_UNITS

if TYPE_CHECKING:
    from .runner import IndexEntry, ScenarioResult
    from .scenario import Scenario

#: The paper prints energies to 0.01 J: a difference within half of that is a match.
PRINT_ROUNDING_J = 0.005
#: A computed variant within this of the paper's number is taken to explain it.
EXPLAINS_J = 0.02
#: The chassis height that reproduces the paper's printed energies (a hypothesis).
H_HYPOTHESIS = 0.25

PAPER_LABELS = {
    "initial_kinetic": "initial kinetic energy T0",
    "initial_potential": "initial potential energy U0",
    "initial_total": "initial total energy E0",
}

_env = jinja2.Environment(
    loader=jinja2.PackageLoader("twbr_cli", "templates"),
    autoescape=jinja2.select_autoescape(["html", "xml"], default_for_string=True),
    undefined=jinja2.StrictUndefined,
    trim_blocks=True,
    lstrip_blocks=True,
)


def _fmt(value: Any, digits: int = 6) -> str:
    if isinstance(value, (float, np.floating)):
        if value == 0:
            return "0"
        if math.isinf(value):
            return "inf"
        return f"{value:.{digits}g}"
    return str(value)


_env.filters["g"] = _fmt
_env.filters["e"] = lambda v, d=3: f"{v:.{d}e}"
_env.filters["f"] = lambda v, d=3: f"{v:.{d}f}"


def versions() -> dict[str, str]:
    """Versions of twbr and the numerical stack this run used."""
    import matplotlib
    import scipy

    return {"twbr": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "matplotlib": matplotlib.__version__, "python": platform.python_version()}


def _energies(p: RobotParams, x0: np.ndarray) -> dict[str, float]:
    t, u = float(models.kinetic_energy(x0, p)), float(models.potential_energy(x0, p))
    return {"initial_kinetic": t, "initial_potential": u, "initial_total": t + u}


def _is_disc(p: RobotParams) -> bool:
    return math.isclose(p.I_1w, 0.5 * p.m_w * p.r_w**2, rel_tol=1e-9)


def paper_comparison(scenario: Scenario) -> list[dict[str, Any]]:
    """Rows of the "paper vs this run" table, one per number the scenario's ``paper:`` lists.

    Each row: ``key, label, paper, ours, difference, status`` (``matches`` within the
    paper's print rounding, ``explained`` when a computed cause accounts for it,
    ``unexplained`` otherwise), ``explanation``, and the hypothesis value
    (``h = 0.25 m``, with the scenario's wheel convention).
    """
    if not scenario.paper:
        return []
    p, x0 = scenario.params, scenario.x0
    ours = _energies(p, x0)
    disc = _is_disc(p)
    as_eq14 = _energies(p.with_disc_wheels(), x0)
    as_table5 = _energies(p.replace(I_1w=RobotParams.table5().I_1w), x0)
    hyp = _energies(p.replace(h=H_HYPOTHESIS), x0)
    hyp_eq14 = _energies(p.with_disc_wheels().replace(h=H_HYPOTHESIS), x0)
    is_hypothesis = math.isclose(p.h, H_HYPOTHESIS)
    rows = []
    status_of: dict[str, str] = {}
    for key in ("initial_kinetic", "initial_potential", "initial_total"):
        if key not in scenario.paper:
            continue
        paper = scenario.paper[key]
        diff = ours[key] - paper
        hyp_value = math.floor(hyp_eq14[key] * 100) / 100
        hyp_note = (f" Hypothesis (not confirmed by the paper): h = {H_HYPOTHESIS} m instead of "
                    f"{p.h:g} m gives {hyp_eq14[key]:.3f} J with eq. (14)'s wheels")
        truncated = math.floor(ours[key] * 100) / 100
        if key == "initial_total":
            t_trunc = math.floor(hyp_eq14["initial_kinetic"] * 100) / 100
            u_trunc = math.floor(hyp_eq14["initial_potential"] * 100) / 100
            same = abs(t_trunc + u_trunc - paper) < 1e-9
            hyp_note += ("; the sum of its two rows truncated to two decimals, "
                         f"{t_trunc:.2f} + {u_trunc:.2f} = {t_trunc + u_trunc:.2f} J, is "
                         + ("" if same else "not ") + "the paper's number.")
        else:
            hyp_note += (", the paper's number truncated to two decimals." if abs(hyp_value - paper) < 1e-9
                         else ", which does not give the paper's number either.")
        if is_hypothesis:
            hyp_note = ""  # this scenario is the hypothesis: its own numbers are the test
        if key != "initial_total" and abs(truncated - paper) < 1e-9:
            status = "matches"
            text = (f"Agrees with the paper's number truncated to two decimals (this run: "
                    f"{ours[key]:.3f} J): the paper appears to truncate, not round.") + hyp_note
        elif abs(diff) <= PRINT_ROUNDING_J:
            status, text = "matches", "Agrees within the paper's print rounding (0.005 J)."
        elif key == "initial_total" and all(status_of.get(k) == "matches"
                                            for k in ("initial_kinetic", "initial_potential")):
            t_trunc = math.floor(ours["initial_kinetic"] * 100) / 100
            u_trunc = math.floor(ours["initial_potential"] * 100) / 100
            same = abs(t_trunc + u_trunc - paper) < 1e-9
            status = "matches" if same else "unexplained"
            text = (f"The sum of the two rows above as the paper prints them, "
                    f"{t_trunc:.2f} + {u_trunc:.2f} = {t_trunc + u_trunc:.2f} J, is "
                    + ("" if same else "not ") + f"the paper's number (this run's sum: {ours[key]:.3f} J).")
        elif key == "initial_kinetic":
            if disc and abs(diff) <= EXPLAINS_J:
                status = "explained"
                text = (f"This scenario uses eq. (14)'s convention I_1w = m_w r_w²/2 = {p.I_1w:.4f} kg m², "
                        f"and T0 agrees to {abs(diff):.3f} J; with Table 5's I_1w = 0.009 kg m² it would be "
                        f"{as_table5[key]:.2f} J. The {abs(diff):.3f} J left is more than the print rounding."
                        + hyp_note)
            elif not disc and abs(as_eq14[key] - paper) <= EXPLAINS_J:
                status = "explained"
                text = (f"This scenario takes Table 5's I_1w = {p.I_1w:g} kg m² literally. The paper's T0 "
                        f"matches eq. (14)'s convention I_1w = m_w r_w²/2 instead, which gives "
                        f"{as_eq14[key]:.3f} J ({abs(as_eq14[key] - paper):.3f} J from the paper's; scenario "
                        "paper-open-loop): a different robot, so a different energy." + hyp_note)
            else:
                status, text = "unexplained", "No computed variant accounts for the difference." + hyp_note
        elif key == "initial_potential":
            status = "unexplained"
            text = (f"Eq. (12) with this scenario's m_ch = {p.m_ch:g} kg, g = {p.g:g} m/s², "
                    f"h = {p.h:g} m and gamma0 = {x0[3]:.4f} rad gives m_ch g h (1 + cos gamma0) = "
                    f"{ours[key]:.3f} J; the wheel "
                    "inertia does not enter U, and no cause is confirmed." + hyp_note)
        else:
            parts = [status_of.get(k, "unexplained") for k in ("initial_kinetic", "initial_potential")]
            status = "explained" if all(s in ("matches", "explained") for s in parts) else "unexplained"
            text = ("The sum of the two rows above: " + (
                "both are accounted for." if status == "explained"
                else "it inherits the unexplained potential energy (and any kinetic difference).") + hyp_note)
        status_of[key] = status
        rows.append({
            "key": key, "label": PAPER_LABELS[key], "paper": paper, "ours": ours[key], "difference": diff,
            "status": status, "explanation": text,
            "hypothesis_h": hyp[key], "hypothesis_h_eq14": hyp_eq14[key],
        })
    return rows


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


def _state_rows(result: ScenarioResult) -> list[dict[str, Any]]:
    x0 = result.scenario.x0
    rows = []
    for i, key in enumerate(STATE_LABELS):
        per_case = {c.case_id: float(c.case.x0[i]) for c in result.cases if c.case.x0[i] != x0[i]}
        rows.append({"key": key, "value": float(x0[i]), "unit": STATE_UNITS[key], "overrides": per_case})
    return rows


#: Time span [s] of the report's close-up of the normal forces (the first lift is early).
CONTACT_ZOOM_S = 5.0


def contact_sentence(result: ScenarioResult) -> str:
    """One plain sentence per case: does the model's no-lift assumption hold along it?"""
    parts = []
    for c in result.cases:
        k = c.contact
        if k["first_lift_time"] is None:
            parts.append(f"{c.case_id} ({c.model.short}): both wheels stay loaded for the whole run "
                         f"(min N1 = {k['min_N1']:.2f} N, min N2 = {k['min_N2']:.2f} N), so the model's "
                         "no-lift assumption holds along it.")
        else:
            parts.append(f"{c.case_id} ({c.model.short}): the normal force on wheel {k['first_lift_wheel']} "
                         f"falls below zero at t = {k['first_lift_time']:.3f} s "
                         f"(min N1 = {k['min_N1']:.2f} N, "
                         f"min N2 = {k['min_N2']:.2f} N): there the ground would have to pull the wheel "
                         "down, so a real robot would lift that wheel and the model's no-lift assumption "
                         "fails; the rest of this trajectory is what the equations give, not what a real "
                         "robot would do.")
    return " ".join(parts)


def render_open_loop(
    result: ScenarioResult, paper_rows: list[dict[str, Any]], fig_format: str = "png"
) -> str:
    """The open-loop report of one scenario, as a self-contained HTML string."""
    from . import figures

    start = time.perf_counter()
    drawn = {
        "fig4": figures.embed(figures.fig4_path(result.cases), fig_format),
        "fig5": figures.embed(figures.fig5_panels(result.cases), fig_format),
        "fig6": figures.embed(figures.fig6_energy(result.cases), fig_format),
        "contact": figures.embed(figures.contact_figure(result.cases), fig_format),
        "contact_zoom": figures.embed(figures.contact_figure(result.cases, t_max=CONTACT_ZOOM_S), fig_format),
    }
    result.seconds["figures"] = time.perf_counter() - start
    s = result.scenario
    models_present = {c.model for c in result.cases}
    return _env.get_template("open_loop.html").render(
        s=s,
        result=result,
        cases=result.cases,
        both_models=models_present == {models.Model.MODIFIED, models.Model.CONVENTIONAL},
        figs=drawn,
        fig_format=fig_format,
        colours={m.short: c for m, c in figures.MODEL_COLOURS.items()},
        paper_rows=paper_rows,
        param_rows=_param_rows(result),
        state_rows=_state_rows(result),
        errata=errata.ERRATA,
        versions=versions(),
        generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        css=_env.loader.get_source(_env, "style.css")[0],
        drift_floor=figures.DRIFT_FLOOR,
        contact_sentence=contact_sentence(result),
        contact_zoom=CONTACT_ZOOM_S,
    )


def render_scenario(result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> str:
    """The report of a scenario, by the kind of its cases (:data:`RENDERERS`; open loop by default)."""
    kinds = {c.case.kind for c in result.cases}
    kind = kinds.pop() if len(kinds) == 1 else "mixed"
    return RENDERERS.get(kind, render_open_loop)(result, paper_rows)


#: Report renderer for each case kind, ``render(result, paper_rows) -> html``; a scenario whose
#: cases are of several kinds looks up ``"mixed"``. Unlisted kinds get the open-loop report.
def render_closed_loop(result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> str:
    """The closed-loop report (:mod:`twbr_cli.report_closed_loop`, imported when needed)."""
    from .report_closed_loop import render_closed_loop as render

    return render(result, paper_rows)


RENDERERS: dict[str, Callable[[ScenarioResult, list[dict[str, Any]]], str]] = {
    "open_loop": render_open_loop, "closed_loop": render_closed_loop}


def render_index(entries: list[IndexEntry], ledger: dict[str, Any] | None = None) -> str:
    """``reports/index.html``: the paper ledger (:func:`twbr_cli.ledger.ledger`, if given) and one
    line per report with its pass/fail state."""
    from .ledger import STATUSES

    return _env.get_template("index.html").render(
        entries=entries,
        ledger=ledger,
        statuses=STATUSES,
        all_passed=all(e.passed for e in entries),
        versions=versions(),
        generated=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        css=_env.loader.get_source(_env, "style.css")[0],
    )
