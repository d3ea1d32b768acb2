"""The cross-check page of a scenario with MuJoCo cases: per start, each twbr model's error
against MuJoCo before the first lift (over :data:`twbr_cli.analysis.crosscheck.WINDOWS`), the
errors as the contact stiffens, MuJoCo's lift-off beside twbr's Newton-Euler prediction, and
what the MuJoCo robot does after; figures of the tilt, heading, normal forces and roll.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..analysis import crosscheck
from ..dynamics.state import Idx
from ..records import CaseResult, ScenarioResult
from . import figures
from .common import generated, render_page, stylesheet, versions
from .open_loop import torques_text
from .player import player_html

#: MuJoCo cases' colours, by their rank within a start (MM and CM keep their model colours).
MUJOCO_COLOURS = ("#9e9e9e", "#5e8c31", "#111111", "#7b3294")


def _colour(r: CaseResult, mujoco_rank: dict[str, int]) -> str:
    if r.case.kind == crosscheck.MUJOCO_KIND:
        return MUJOCO_COLOURS[mujoco_rank[r.case_id] % len(MUJOCO_COLOURS)]
    return figures.MODEL_COLOURS[r.model]


def _label(r: CaseResult) -> str:
    if r.case.kind == crosscheck.MUJOCO_KIND:
        return f"{r.case_id} (MuJoCo, timeconst {r.case.options.timeconst:g} s)"
    return f"{r.case_id} ({r.model.short})"


def start_figure(cases: list[CaseResult], start: dict[str, Any]) -> Any:
    """Tilt, heading, normal forces and the axle's roll of one start's cases against time."""
    rank = {m["case"]: i for i, m in enumerate(start["mujoco"])}
    fig = figures._new(figures.WIDE, 6.8)
    axes = fig.subplots(2, 2).ravel()
    for r in cases:
        kw = {"color": _colour(r, rank), "linewidth": 0.9, "label": _label(r)}
        axes[0].plot(r.t, r.states[Idx.gamma], **kw)
        axes[1].plot(r.t, r.states[Idx.theta], **kw)
        if r.case.kind == crosscheck.MUJOCO_KIND:
            axes[2].plot(r.t, r.contact_forces.N1, **kw)
            axes[2].plot(r.t, r.contact_forces.N2, **{**kw, "linestyle": ":", "label": None})
            axes[3].plot(r.t, r.trajectory.extra["roll"], **kw)
        elif r.model.short == "MM":
            kw2 = {**kw, "label": f"{r.case_id}: Newton-Euler N1 (solid), N2 (dotted)"}
            axes[2].plot(r.t, r.contact_forces.N1, **kw2)
            axes[2].plot(r.t, r.contact_forces.N2, **{**kw2, "linestyle": ":", "label": None})
    for m in start["mujoco"][-1:]:
        if m["lift_time"] is not None:
            for ax in axes:
                ax.axvline(m["lift_time"], color="#b00020", linewidth=0.8, linestyle="--")
    for ax, title, unit in zip(axes, ("tilt gamma", "heading theta", "", "MuJoCo: roll of the axle"),
                               ("rad", "rad", "N", "rad")):
        if title:
            ax.set_title(title, loc="left", fontsize=10)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(unit)
        figures._finish(ax)
    axes[2].axhline(0.0, color="#444444", linewidth=0.8)
    # landing impacts reach kN for a few steps: keep the axis on the robot's weight's scale
    p = cases[0].case.params
    weight = float((p.m_ch + 2 * p.m_w) * p.g)
    twbr = [r for r in cases if r.case.kind != crosscheck.MUJOCO_KIND]
    low = min([0.0] + [float(min(np.min(r.contact_forces.N1), np.min(r.contact_forces.N2))) for r in twbr])
    axes[2].set_ylim(max(low, -3 * weight) - 0.1 * weight, 2.5 * weight)
    axes[2].set_title(f"normal forces N1 (solid), N2 (dotted), cut at {2.5 * weight:.0f} N (landings)",
                      loc="left", fontsize=10)
    axes[0].legend(frameon=False, fontsize=7, loc="best")
    axes[2].legend(frameon=False, fontsize=7, loc="best")
    return fig


def start_figures(result: ScenarioResult, found: list[dict[str, Any]] | None = None
                  ) -> dict[str, Callable[[], Any]]:
    """The page's figures, ``start0``, ``start1``, ...: one :func:`start_figure` for each start
    (:func:`twbr_cli.analysis.crosscheck.starts`) over its twbr and MuJoCo cases, each drawn
    when called."""
    found = crosscheck.starts(result) if found is None else found
    by_id = {c.case_id: c for c in result.cases}
    makers = {}
    for i, st in enumerate(found):
        cases = [by_id[t["case"]] for t in st["twbr"]] + [by_id[m["case"]] for m in st["mujoco"]]
        makers[f"start{i}"] = lambda cases=cases, st=st: start_figure(cases, st)
    return makers


def player_styles(result: ScenarioResult, found: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """The animation's colours and labels in the figures' (the page's player, ``twbr animate``): a
    MuJoCo case is named by its plant and contact time constant, not by the model it is checked
    against (its ``model`` is MM only as that), in the colour of its contact's stiffness."""
    found = crosscheck.starts(result) if found is None else found
    rank = {m["case"]: i for st in found for i, m in enumerate(st["mujoco"])}
    rank.update({c.case_id: 0 for c in result.cases if c.case_id not in rank})
    styles = figures._style(result.cases)
    for c, st in zip(result.cases, styles):
        st.update(color=_colour(c, rank), label=_label(c))
    return styles


def render_crosscheck(result: ScenarioResult, fig_format: str = "png") -> str:
    """The cross-check report of one scenario, as a self-contained HTML string."""
    found = crosscheck.starts(result)
    pending = {key: figures.draw(make, fig_format) for key, make in start_figures(result, found).items()}
    figures.start_drawing()  # built and drawn on the figure pool's workers while the rest is computed
    other = [c for c in result.cases if not any(c.case_id in (s["label"].split(", ")) for s in found)]
    player = player_html(result.cases, player_styles(result, found))
    return render_page("crosscheck.html", player=player,
        s=result.scenario, result=result, cases=result.cases, starts=found, figs=figures.collect(pending),
        fig_format=fig_format, windows=[f"{w:g}" for w in crosscheck.WINDOWS],
        components=crosscheck.COMPONENTS, other=other, shrinks=crosscheck.shrinks,
        isfinite=lambda v: v is not None and bool(np.isfinite(v)),
        torques={c.case_id: torques_text(c.case) for c in result.cases},
        versions=versions(), generated=generated(), css=stylesheet(),
    )
