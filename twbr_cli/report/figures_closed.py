"""Figures of the closed-loop report (paper Figs. 7-10, torques, sliding variables, work-energy),
matplotlib object API only; the shared drawing rules (sizes, legends above the panels,
envelopes for long runs, :func:`twbr_cli.report.figures.embed`) are in :mod:`.figures`.

Colours follow the *controller's* model (every plant in the paper's study is MM): the
MM-based controller in MM's colour, the CM-based one in CM's; a second case with the same
controller model (e.g. with a boundary layer) gets a dashed line (:func:`styles`).

Chattering signals (held torques, sliding variables) are drawn twice: the whole run as the
envelope of every control sample per pixel column plus a moving mean
(:func:`twbr_cli.report.figures.chatter_band`), and beside it the first
:data:`CHATTER_ZOOM_S` seconds at the output samples over the shaded range of the control
samples between them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from ..dynamics.models import Model
from ..dynamics.state import Idx
from ..sim.metrics import GAMMA_TOL, TRACKING_FROM
from . import figures
from .figures import WIDE, chatter_band, columns, dense_line, legend_above

#: Smallest |residual| drawn on the log axis of the work-energy figure [J].
RESIDUAL_FLOOR = 1e-14
#: Span [s] of the close-up of the chattering signals (torques, sliding variables).
CHATTER_ZOOM_S = 2.0


def _longest_run(results: Sequence[Any]) -> float:
    return max(float(r.trajectory.t[-1] - r.trajectory.t[0]) for r in results)


def chatter_one_row(results: Sequence[Any]) -> bool:
    """Whether the chatter figures have one row: no case runs longer than the close-up
    (:data:`CHATTER_ZOOM_S`), so a "whole run" row would repeat "the first seconds" (a 1 s run)."""
    return _longest_run(results) <= CHATTER_ZOOM_S


def chatter_zoom(results: Sequence[Any]) -> float:
    """The span of the chatter figures' close-up row [s]: :data:`CHATTER_ZOOM_S`, or the whole
    run when no case runs longer (a 1 s run's row is "first 1 s", not "first 2 s")."""
    span = _longest_run(results)
    return min(CHATTER_ZOOM_S, span) if span > 0 else CHATTER_ZOOM_S  # (0: every case failed at its start)


#: LQR cases' colours (by the controller's model), apart from the sliding-mode cases' model colours.
LQR_COLOURS: dict[Model, str] = {Model.MODIFIED: "#6a3d9a", Model.CONVENTIONAL: "#b15928"}


def law_of(result: Any) -> str:
    """The case's control law: ``"sliding_mode"`` or ``"lqr"``."""
    return getattr(result.case.controller, "law", "sliding_mode")


def styles(results: Sequence[Any]) -> list[dict[str, Any]]:
    """Colour by the controller's law and model (LQR cases have colours of their own); a second
    case of the same law and model gets another line style."""
    seen: dict[tuple[str, Model], int] = {}
    out = []
    for r in results:
        m, law = r.case.controller.model, law_of(r)
        k = seen.get((law, m), 0)
        seen[(law, m)] = k + 1
        if law == "lqr":
            out.append({**figures.variant(LQR_COLOURS[m], k), "label": f"{r.case_id} (LQR on {m.short})"})
            continue
        out.append({**figures.variant(figures.MODEL_COLOURS[m], k),
                    "label": f"{r.case_id} ({m.short} controller)"})
    return out


def _new(width: float, height: float) -> Figure:
    return Figure(figsize=(width, height), dpi=100, layout="constrained")


def _finish(ax: Any) -> None:
    ax.grid(True, color="#e4e7eb", linewidth=0.6)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)


def fig7_path(results: Sequence[Any]) -> Figure:
    """Fig. 7: x-y path of each case; start marked, end dotted."""
    fig = _new(6.6, 6.4)
    ax = fig.add_subplot()
    for r, st in zip(results, styles(results)):
        S = r.trajectory.states
        ax.plot(S[Idx.x], S[Idx.y], linewidth=0.9, **st)
        ax.plot(S[Idx.x, -1], S[Idx.y, -1], "o", color=st["color"], markersize=4)
    x0 = results[0].trajectory.states[:, 0]
    ax.plot(x0[Idx.x], x0[Idx.y], "k+", markersize=12, markeredgewidth=1.6, label="start", zorder=5)
    ax.plot([], [], "o", color="#5b6675", markersize=4, label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    legend_above(fig, ncols=2)
    _finish(ax)
    return fig


def fig8_theta_dot(results: Sequence[Any]) -> Figure:
    """Fig. 8: yaw rate with its reference, and the heading error theta - theta_d."""
    fig = _new(WIDE, 4.2)
    ax, ax_e = fig.subplots(1, 2)
    n_col = columns(fig, 2)
    for r, st in zip(results, styles(results)):
        tr = r.trajectory
        dense_line(ax, tr.t, tr.states[Idx.theta_dot], n_col, linewidth=0.9, **st)
        th_d = tr.states[Idx.theta, 0] + r.case.controller.theta_dot_d * tr.t
        ax_e.plot(tr.t, tr.states[Idx.theta] - th_d, linewidth=0.9, **st)
    refs = sorted({float(r.case.controller.theta_dot_d) for r in results})
    for ref in refs:
        ax.axhline(ref, color="k", linewidth=0.8, linestyle=(0, (4, 3)),
                   label=rf"$\dot\theta_d$ = {ref:g} rad/s")
    ax.axvline(TRACKING_FROM, color="#9aa4b1", linewidth=0.8, label=f"t = {TRACKING_FROM:g} s (metrics from)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\dot\theta$ [rad/s]")
    ax.set_title(r"(a) yaw rate $\dot\theta$ and its reference", loc="left", fontsize=10)
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel(r"$\theta - \theta_d$ [rad]")
    ax_e.set_title(r"(b) heading error $e_1 = \theta - \theta_d$", loc="left", fontsize=10)
    legend_above(fig, ncols=3)
    for a in (ax, ax_e):
        _finish(a)
    return fig


def _time_plot(results: Sequence[Any], key: str, ylabel: str, band: float | None = None,
               width: float = 8.0) -> Figure:
    fig = _new(width, 4.2)
    ax = fig.add_subplot()
    n_col = columns(fig)
    for r, st in zip(results, styles(results)):
        dense_line(ax, r.trajectory.t, r.trajectory.states[Idx[key]], n_col, linewidth=0.9, **st)
    if band is not None:
        ax.axhspan(-band, band, color="#1e7b45", alpha=0.12, linewidth=0, label=f"|γ| < {band:g} rad")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    _finish(ax)
    return fig


def fig9_u(results: Sequence[Any]) -> Figure:
    """Fig. 9: forward speed u against time."""
    fig = _time_plot(results, "u", "u [m/s]")
    legend_above(fig, ncols=2)
    return fig


def fig10_gamma(results: Sequence[Any]) -> Figure:
    """Fig. 10: tilt gamma against time with the |gamma| < 0.01 rad band, and beside it |gamma|
    on a log axis (a panel of its own: an inset would sit on the data or under the legend)."""
    fig = _new(WIDE, 4.2)
    ax, ax_log = fig.subplots(1, 2)
    n_col = columns(fig, 2)
    for r, st in zip(results, styles(results)):
        t, g = r.trajectory.t, r.trajectory.states[Idx.gamma]
        dense_line(ax, t, g, n_col, linewidth=0.9, **st)
        ax_log.plot(t, np.maximum(np.abs(g), 1e-8), linewidth=0.8, color=st["color"],
                    linestyle=st["linestyle"])
    ax.axhspan(-GAMMA_TOL, GAMMA_TOL, color="#1e7b45", alpha=0.15, linewidth=0,
               label=f"|γ| < {GAMMA_TOL:g} rad (balanced)")
    ax_log.axhline(GAMMA_TOL, color="#1e7b45", linewidth=0.9)
    ax_log.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\gamma$ [rad]")
    ax.set_title(r"(a) tilt $\gamma$", loc="left", fontsize=10)
    ax_log.set_xlabel("t [s]")
    ax_log.set_ylabel(r"$|\gamma|$ [rad]")
    ax_log.set_title(rf"(b) $|\gamma|$ on a log axis (floor 1e-8; green: {GAMMA_TOL:g} rad)", loc="left",
                     fontsize=10)
    legend_above(fig, ncols=3)
    for a in (ax, ax_log):
        _finish(a)
    return fig


def _chatter_figure(results: Sequence[Any], keys: Sequence[str], ylabels: dict[str, str],
                    titles: dict[str, str], height: float, law: str | None = None) -> Figure:
    """Whole run (envelope and moving mean) on the top row; the first seconds below. With
    ``law``, only the cases of that control law are drawn (in the colours of the whole study)."""
    n = len(keys)
    zoom = chatter_zoom(results)
    one_row = chatter_one_row(results)  # a run no longer than the close-up: its rows would repeat
    fig = _new(WIDE, height / 2 + 0.6 if one_row else height)
    axes = fig.subplots(1 if one_row else 2, n, squeeze=False)
    n_col = columns(fig, n)
    for r, st in zip(results, styles(results)):
        if law is not None and law_of(r) != law:
            continue
        tr, ex = r.trajectory, r.trajectory.extra
        early = tr.t <= tr.t[0] + zoom
        for j, key in enumerate(keys):
            lo, hi = ex.get(f"{key}_lo"), ex.get(f"{key}_hi")
            what = "range of every control sample" if lo is not None else "range"
            if not one_row:
                chatter_band(axes[0, j], tr.t, ex[key], lo, hi, n_col, st["label"], st["color"],
                             st["linestyle"], what=what)
            ax = axes[-1, j]
            if lo is not None:
                ax.fill_between(tr.t[early], lo[early], hi[early], color=st["color"], alpha=0.2, linewidth=0,
                                label=f"{st['label']}: {what}" if one_row else None)
            ax.plot(tr.t[early], ex[key][early], linewidth=0.8, color=st["color"], linestyle=st["linestyle"],
                    label=f"{st['label']}: at the output samples" if one_row else None)
    rows = ((0, "whole run"),) if one_row else ((0, "whole run"), (1, f"first {zoom:g} s"))
    for j, key in enumerate(keys):
        for row, when in rows:
            ax = axes[row, j]
            ax.set_xlabel("t [s]")
            ax.set_ylabel(ylabels[key])
            ax.set_title(f"({'abcdef'[row * n + j]}) {titles[key]}, {when}", loc="left", fontsize=10)
            _finish(ax)
    legend_above(fig, list(axes[0]), ncols=2)
    return fig


def fig_torques(results: Sequence[Any]) -> Figure:
    """Held wheel torques tau1, tau2 (see :func:`_chatter_figure`)."""
    return _chatter_figure(results, ("tau1", "tau2"), {"tau1": r"$\tau_1$ [N m]", "tau2": r"$\tau_2$ [N m]"},
                           {"tau1": "τ1 (wheel 1, left)", "tau2": "τ2 (wheel 2, right)"}, 7.2)


def fig_sliding(results: Sequence[Any]) -> Figure:
    """Sliding variables s1 (longitudinal), s2 (zero dynamics), s3 (rotational), with their range."""
    names = {"s1": r"$s_1 = e_4 + c_1 e_3$ [m/s]", "s2": r"$s_2 = e_6 + c_2 e_5$ [rad/s]",
             "s3": r"$s_3 = e_2 + c_3 e_1$ [rad/s]"}
    # an LQR case has no sliding variables (its columns are NaN)
    return _chatter_figure(results, ("s1", "s2", "s3"), names, {k: k for k in names}, 7.2,
                           law="sliding_mode")


def fig_work_energy(results: Sequence[Any]) -> Figure:
    """Work-energy check: E(t) against E0 + W(t), and |E - E0 - W| on a log axis."""
    fig = _new(WIDE, 4.4)
    ax_e, ax_r = fig.subplots(1, 2)
    for r, st in zip(results, styles(results)):
        tr = r.trajectory
        ax_e.plot(tr.t, tr.energy, linewidth=1.0, **st)
        ax_e.plot(tr.t, tr.energy[0] + tr.extra["work"], linewidth=2.4, alpha=0.25, color=st["color"])
        res = np.abs(tr.extra["work_energy_residual"])
        ax_r.plot(tr.t, np.maximum(res, RESIDUAL_FLOOR), linewidth=0.7, color=st["color"],
                  linestyle=st["linestyle"])
    ax_e.plot([], [], linewidth=2.4, alpha=0.25, color="#5b6675", label="E0 + W(t) (wide, pale)")
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel("E [J]")
    ax_e.set_title("(a) E(t) (thin) and E0 + motor work W(t) (wide, pale)", loc="left", fontsize=10)
    ax_r.set_yscale("log")
    ax_r.set_xlabel("t [s]")
    ax_r.set_ylabel(r"$|E - E_0 - W|$ [J]")
    ax_r.set_title(f"(b) work-energy residual (floor {RESIDUAL_FLOOR:.0e} J)", loc="left", fontsize=10)
    legend_above(fig, ncols=3)
    for a in (ax_e, ax_r):
        _finish(a)
    return fig


FIGURES = {
    "fig7": fig7_path, "fig8": fig8_theta_dot, "fig9": fig9_u, "fig10": fig10_gamma,
    "torques": fig_torques, "sliding": fig_sliding, "work": fig_work_energy,
    "contact": figures.contact_figure,
}
#: The order the page submits them to the figure workers: the costliest first (measured on
#: paper-closed-loop with benchmarks/bench_figures.py: sliding 0.5-0.7 s, contact, torques and
#: fig10 0.3-0.5 s, the others 0.1-0.3 s), so that the last to start is a short one.
DRAW_ORDER = ("sliding", "contact", "torques", "fig10", "work", "fig8", "fig7", "fig9")
