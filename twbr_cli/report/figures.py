"""Figures of the open-loop report (paper Figs. 4, 5 a-k and 6), matplotlib object API only.

Each function takes the case results to draw and returns a :class:`matplotlib.figure.Figure`;
:func:`embed` turns a figure into an inline ``data:`` URI (PNG) so the report opens from
disk with no network. PNG was measured against inline SVG on the paper case (10 001 samples
a curve, three figures): about as fast to write (1.2 s against 1.1 s) and lighter (1.18 MB
against 1.42 MB of HTML), and a browser draws a bitmap faster than 20 paths of 10 000
points, so PNG is the default (``fig_format="svg"`` in :func:`twbr_cli.report.render_open_loop`).

Colours: MM and CM keep one colour each across every figure (:data:`MODEL_COLOURS`).

Size: a figure is drawn at the size the page shows it (:data:`WIDE` inches = the card's width
at :data:`CSS_PX_PER_INCH`), so 10 pt text is 13.9 CSS px and nothing is below 8 pt (11 px).
Legends sit above the panels (:func:`legend_above`), never on the data.

Long runs: a curve with more samples than its panel has pixel columns and that oscillates
faster than the columns resolve is drawn as its envelope, the min and max per pixel column
(:func:`dense_line`), labelled so in the legend; chattering signals (held torques, sliding
variables) as the envelope of every control sample plus a moving mean (:func:`chatter_band`).
A close-up of the first :data:`ZOOM_S` seconds sits beside the whole run.

Drawing: :func:`embed` lays a figure out and draws it once, at :data:`PNG_DPI`, with every plain
line reduced to the samples its pixel columns show (:mod:`twbr_cli.report.raster`).
"""

from __future__ import annotations

import base64
import io
import textwrap
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

import matplotlib

matplotlib.use("Agg")  # no display, whatever the environment says
import numpy as np  # noqa: E402
from matplotlib import colors as mcolors  # noqa: E402
from matplotlib import font_manager  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ..dynamics.models import Model
from ..dynamics.state import Idx
from . import pool, raster


def register_bundled_fonts(manager: font_manager.FontManager | None = None) -> list[str]:
    """Make sure matplotlib's own fonts (DejaVu Sans for text, STIX and Computer Modern for
    mathtext) are known to its font manager; returns the file names it had to add.

    matplotlib keeps the fonts it found in a cache file shared by every environment of the
    same matplotlib version (``~/.cache/matplotlib/fontlist-v*.json``). A cache written while
    an environment's matplotlib was half installed (or half removed) lists only the system's
    fonts; every later run then draws mathtext in a fallback font and logs "findfont: Font
    family ... not found" for each one. The figures should not depend on that file: the
    missing ones are added from matplotlib's own folder (when it is whole, nothing is)."""
    manager = manager or font_manager.fontManager
    known = {Path(font.fname).name for font in manager.ttflist}
    added = []
    for path in sorted(Path(matplotlib.get_data_path(), "fonts", "ttf").glob("*.ttf")):
        if path.name not in known:
            manager.addfont(path)
            added.append(path.name)
    if added and hasattr(manager, "_findfont_cached"):
        manager._findfont_cached.cache_clear()  # (a lookup made before would keep its fallback)
    return added


register_bundled_fonts()

#: One colour per model, everywhere (colour-blind safe pair).
MODEL_COLOURS: dict[Model, str] = {Model.MODIFIED: "#1b6ca8", Model.CONVENTIONAL: "#d95f02"}
_EXTRA_STYLES = ("-", "--", ":", "-.")

#: Smallest relative drift drawn on the log axis (drift exactly 0 at t = 0 would vanish).
DRIFT_FLOOR = 1e-16

#: Width [in] of a full-width figure: the report card's inner width (1078 CSS px) at 100 px/in.
WIDE = 10.7
#: Span [s] of the close-ups of the first seconds drawn beside a long run.
ZOOM_S = 10.0
#: A curve oscillating more than this many times per pixel column is drawn as its envelope.
DENSE_TURNS_PER_COLUMN = 0.25
#: Smallest font of any figure text [pt] (11 CSS px at display size).
MIN_FONT_PT = 8


class Drawable(Protocol):
    """What a figure needs from a case result."""

    case_id: str
    model: Model
    t: np.ndarray
    states: np.ndarray
    energy_series: np.ndarray


def variant(colour: str, k: int) -> dict[str, str]:
    """The ``k``-th case of one colour (0, 1, ...): the first four in :data:`_EXTRA_STYLES`' line
    styles, each further four in a darker, then a lighter, then a darker... shade of it, so
    that up to 16 cases of one model stay apart (ten MM cases were four styles repeated)."""
    level = k // len(_EXTRA_STYLES)
    if level:
        towards = (0.0, 0.0, 0.0) if level % 2 else (1.0, 1.0, 1.0)
        mix = 0.3 * ((level + 1) // 2)
        rgb = [(1 - mix) * c + mix * t for c, t in zip(mcolors.to_rgb(colour), towards)]
        colour = mcolors.to_hex(rgb)
    return {"color": colour, "linestyle": _EXTRA_STYLES[k % len(_EXTRA_STYLES)]}


def _style(results: Sequence[Drawable]) -> list[dict]:
    """Colour by model; a further case of the same model gets another line style or shade
    (:func:`variant`)."""
    seen: dict[Model, int] = {}
    styles = []
    for r in results:
        k = seen.get(r.model, 0)
        seen[r.model] = k + 1
        styles.append({
            **variant(MODEL_COLOURS[r.model], k),
            "label": f"{r.case_id} ({r.model.short})" if r.case_id != r.model.short else r.case_id,
        })
    return styles


def _new(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), dpi=100, layout="constrained")
    return fig


def columns(fig: Figure, ncols: int = 1) -> int:
    """About how many pixel columns one of ``ncols`` side-by-side panels spans at display size."""
    return max(50, int(fig.get_size_inches()[0] * 100 / ncols * 0.82))


def _column_stats(t: np.ndarray, ys: Sequence[np.ndarray], n: int) -> tuple[np.ndarray, list[np.ndarray]]:
    """Split the time axis into ``n`` equal columns; per column the centre time and, per series,
    its min, max and mean (``[lo, hi, mean]`` stacked), empty columns dropped."""
    edges = np.linspace(t[0], t[-1], n + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n - 1)
    starts = np.flatnonzero(np.r_[True, idx[1:] != idx[:-1]])
    tc = 0.5 * (edges[idx[starts]] + edges[idx[starts] + 1])
    out = []
    counts = np.diff(np.r_[starts, t.size])
    for y in ys:
        finite = np.where(np.isfinite(y), y, np.nan)
        lo = np.fmin.reduceat(finite, starts)
        hi = np.fmax.reduceat(finite, starts)
        mean = np.add.reduceat(np.nan_to_num(finite), starts) / counts
        out.append(np.vstack([lo, hi, mean]))
    return tc, out


def _turns(y: np.ndarray) -> int:
    """How many times ``y`` changes direction."""
    d = np.diff(y[np.isfinite(y)])
    return int(np.count_nonzero(np.diff(np.sign(d[d != 0]))))


def is_dense(t: np.ndarray, y: np.ndarray, n_columns: int) -> bool:
    """True when ``y`` turns (changes direction) more than :data:`DENSE_TURNS_PER_COLUMN` times
    per pixel column: a plain line would fill its band solid and hide what lies under it."""
    if t.size < 4 * n_columns:
        return False
    f = y[np.isfinite(y)]
    if f.size == 0 or np.ptp(f) <= 1e-6 * np.max(np.abs(f)):
        return False  # flat to a part in a million: one line (MM's conserved energy)
    return _turns(y) > DENSE_TURNS_PER_COLUMN * n_columns


def dense_line(ax, t: np.ndarray, y: np.ndarray, n_columns: int, linewidth: float = 0.8,
               **style) -> None:
    """``y`` against ``t``: a plain line, or, when :func:`is_dense`, its envelope: the min and max
    over windows of at least two periods (about four turns) and at least one pixel column,
    outlined and lightly filled, with "(min–max envelope)" added to the legend label."""
    if not is_dense(t, y, n_columns):
        ax.plot(t, y, linewidth=linewidth, **style)
        return
    windows = int(min(n_columns, max(10, _turns(y) // 4)))
    tc, [(lo, hi, _)] = _column_stats(t, [y], windows)
    colour = style.get("color")
    label = style.get("label")
    z = {"zorder": style["zorder"]} if "zorder" in style else {}
    ax.fill_between(tc, lo, hi, color=colour, alpha=0.18, linewidth=0,
                    label=f"{label} (min–max envelope)" if label else None, **z)
    for edge in (lo, hi):
        ax.plot(tc, edge, color=colour, linewidth=1.0, linestyle=style.get("linestyle", "-"), **z)


def chatter_band(ax, t: np.ndarray, mid: np.ndarray, lo: np.ndarray | None, hi: np.ndarray | None,
                 n_columns: int, label: str, colour: str, linestyle: str = "-",
                 what: str = "range") -> None:
    """A chattering signal: the envelope of every control sample (``lo``, ``hi`` per output
    interval, or ``mid`` alone) per pixel column, shaded, and its moving mean over one column
    (of ``(lo + hi) / 2``), as a line; both in the legend."""
    lo = mid if lo is None else lo
    hi = mid if hi is None else hi
    if t.size < 2 * n_columns:
        tc, elo, ehi, mean = t, lo, hi, 0.5 * (lo + hi)
    else:
        tc, [(elo, _, _), (_, ehi, _), (_, _, mean)] = _column_stats(t, [lo, hi, 0.5 * (lo + hi)], n_columns)
    ax.fill_between(tc, elo, ehi, color=colour, alpha=0.2, linewidth=0, label=f"{label}: {what}")
    ax.plot(tc, mean, color=colour, linewidth=1.0, linestyle=linestyle, label=f"{label}: moving mean")


def legend_above(fig: Figure, axes: Sequence | None = None, ncols: int | None = None) -> None:
    """One legend for the figure, above its panels (off the data): every distinct label of
    ``axes`` (all axes by default), in order."""
    seen: dict[str, object] = {}
    for ax in axes if axes is not None else fig.axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab and not lab.startswith("_") and lab not in seen:
                seen[lab] = h
    if seen:
        labels = list(seen)
        width_px = fig.get_size_inches()[0] * 100
        chars = max(10, int((width_px - 60) / _LEGEND_CHAR_PX))
        labels = [textwrap.fill(lab, chars) if _shown_length(lab) > chars else lab for lab in labels]
        n = ncols or next(k for k in range(min(len(labels), 4), 0, -1)
                          if k == 1 or _legend_width(labels, k) <= width_px)
        fig.legend(list(seen.values()), labels, loc="outside upper center", ncols=n, frameon=False,
                   fontsize=9)


#: A legend's 9 pt text, about 6.3 px a character at 100 px/in, and each column's handle and gap.
_LEGEND_CHAR_PX, _LEGEND_COLUMN_PX = 6.3, 45


def _shown_length(label: str) -> int:
    """About how many characters ``label`` shows (mathtext's ``$``, ``_``, ``^``, ``\\`` and
    braces draw none), its longest line."""
    return max(len(line) - sum(line.count(c) for c in "$_^{}\\") for line in label.splitlines())


def _legend_width(labels: list[str], ncols: int) -> float:
    """About how wide [px at 100 px/in] a legend of ``labels`` in ``ncols`` columns is: the
    entries go down the columns (as matplotlib fills them), each column as wide as its longest."""
    per = -(-len(labels) // ncols)
    columns = [labels[i:i + per] for i in range(0, len(labels), per)]
    return sum(max(_shown_length(lab) for lab in col) * _LEGEND_CHAR_PX + _LEGEND_COLUMN_PX
               for col in columns)


def _finish(ax) -> None:
    ax.grid(True, color="#e4e7eb", linewidth=0.6)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)


def rates(r: Drawable) -> dict[str, np.ndarray]:
    """``xdot = u cos theta`` and ``ydot = u sin theta`` (the kinematics of the model)."""
    u, th = r.states[Idx.u], r.states[Idx.theta]
    return {"x": u * np.cos(th), "y": u * np.sin(th),
            "theta": r.states[Idx.theta_dot], "gamma": r.states[Idx.gamma_dot]}


def _monotonic(x: np.ndarray) -> int:
    """+1 if ``x`` never decreases, -1 if it never increases, 0 otherwise."""
    d = np.diff(x[np.isfinite(x)])
    return 1 if np.all(d >= 0) else (-1 if np.all(d <= 0) else 0)


def fig4_path(results: Sequence[Drawable]) -> Figure:
    """Fig. 4: the path of the axle midpoint in the horizontal plane."""
    fig = _new(6.4, 5.6)
    ax = fig.add_subplot()
    for r, st in zip(results, _style(results)):
        ax.plot(r.states[Idx.x], r.states[Idx.y], linewidth=0.9, **st)
        ax.plot(r.states[Idx.x][-1], r.states[Idx.y][-1], "o", color=st["color"], markersize=4)
    ax.plot(0, 0, "k+", markersize=9, label="start")
    ax.plot([], [], "o", color="#5b6675", markersize=4, label="end")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    legend_above(fig)
    _finish(ax)
    return fig


_FIG5 = (
    ("a", "time", "x", "x [m]"), ("b", "phase", "x", r"$\dot x$ [m/s]"),
    ("c", "time", "y", "y [m]"), ("d", "phase", "y", r"$\dot y$ [m/s]"),
    ("e", "time", "theta", r"$\theta$ [rad]"), ("f", "phase", "theta", r"$\dot\theta$ [rad/s]"),
    ("g", "time", "gamma", r"$\gamma$ [rad]"), ("h", "phase-MM", "gamma", r"$\dot\gamma$ [rad/s]"),
    ("k", "phase-CM", "gamma", r"$\dot\gamma$ [rad/s]"),
)
_AXIS_LABEL = {"x": "x [m]", "y": "y [m]", "theta": r"$\theta$ [rad]", "gamma": r"$\gamma$ [rad]"}


def fig5_panels(results: Sequence[Drawable]) -> Figure:
    """Fig. 5 a-k: x, y, theta, gamma against time and their phase portraits (3 x 3 grid).

    Panels h and k are the gamma portraits of MM and CM alone, as in the paper, when both
    models are drawn; of one model only, h is the gamma portrait of every case and there is no
    k (it would be an empty panel). Time panels and portraits over a monotonic coordinate
    (theta that keeps growing) are drawn by :func:`dense_line`: their envelope when they
    oscillate faster than the pixels resolve.
    """
    fig = _new(WIDE, 9.6)
    axes = fig.subplots(3, 3)
    styles = _style(results)
    n_col = columns(fig, 3)
    panels = _FIG5
    if not {r.model for r in results} >= {Model.MODIFIED, Model.CONVENTIONAL}:
        panels = _FIG5[:7] + (("h", "phase", "gamma", _FIG5[7][3]),)
        fig.delaxes(axes.flat[8])
    for ax, (letter, kind, key, ylabel) in zip(axes.flat, panels):
        for r, st in zip(results, styles):
            if kind == "phase-MM" and r.model is not Model.MODIFIED:
                continue
            if kind == "phase-CM" and r.model is not Model.CONVENTIONAL:
                continue
            q = r.states[Idx[key]]
            if kind == "time":
                dense_line(ax, r.t, q, n_col, **st)
            else:
                rate = rates(r)[key]
                way = _monotonic(q)
                if way:
                    dense_line(ax, q[::way], rate[::way], n_col, linewidth=0.5, **st)
                else:
                    ax.plot(q, rate, linewidth=0.5, **st)
        ax.set_xlabel("t [s]" if kind == "time" else _AXIS_LABEL[key])
        ax.set_ylabel(ylabel)
        title = {"time": "against time", "phase": "phase portrait",
                 "phase-MM": "phase portrait, MM", "phase-CM": "phase portrait, CM"}[kind]
        ax.set_title(f"({letter}) {_AXIS_LABEL[key].split(' [')[0]} {title}", loc="left", fontsize=10)
        _finish(ax)
    legend_above(fig)
    return fig


def fig5_zoom(results: Sequence[Drawable], span: float = ZOOM_S) -> Figure:
    """The time panels of Fig. 5 (x, y, theta, gamma) over the first ``span`` seconds, as lines."""
    fig = _new(WIDE, 3.4)
    axes = fig.subplots(1, 4)
    for r, st in zip(results, _style(results)):
        sel = r.t <= r.t[0] + span
        for ax, key in zip(axes, ("x", "y", "theta", "gamma")):
            ax.plot(r.t[sel], r.states[Idx[key]][sel], linewidth=1.0, **st)
    for ax, key, letter in zip(axes, ("x", "y", "theta", "gamma"), "aceg"):
        ax.set_xlabel("t [s]")
        ax.set_ylabel(_AXIS_LABEL[key])
        ax.set_title(f"({letter}) first {span:g} s", loc="left", fontsize=10)
        _finish(ax)
    legend_above(fig)
    return fig


def energy_drift_absolute(results: Sequence[Drawable]) -> bool:
    """Whether Fig. 6 (b) draws the absolute drift ``|E - E0|`` [J]: when no case has a relative
    one (every E0 = 0, e.g. at rest hanging straight down), instead of an empty panel."""
    return all(r.energy_series[0] == 0 for r in results)


def fig6_energy(results: Sequence[Drawable]) -> Figure:
    """Fig. 6: total energy against time, and ``|E - E0| / |E0|`` on a log axis."""
    fig = _new(WIDE, 4.0)
    ax_e, ax_d = fig.subplots(1, 2)
    n_col = columns(fig, 2)
    absolute = energy_drift_absolute(results)
    for r, st in zip(results, _style(results)):
        # MM drawn above CM: its flat line would otherwise hide under CM's oscillation.
        z = 3 if r.model is Model.MODIFIED else 2
        dense_line(ax_e, r.t, r.energy_series, n_col, linewidth=1.4 if z == 3 else 0.7, zorder=z, **st)
        drift = np.abs(r.energy_series - r.energy_series[0])
        if not absolute:
            if r.energy_series[0] == 0:  # E0 = 0: no relative drift (the page says so)
                continue
            drift = drift / abs(r.energy_series[0])
        dense_line(ax_d, r.t, np.maximum(drift, DRIFT_FLOOR), n_col, linewidth=0.7, zorder=z, **st)
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel("E = T + U [J]")
    ax_e.set_title("(a) total energy", loc="left", fontsize=10)
    ax_d.set_yscale("log")
    ax_d.set_xlabel("t [s]")
    if absolute:
        ax_d.set_ylabel(r"$|E - E_0|$ [J]")
        ax_d.set_title(f"(b) drift, E0 = 0 (floor {DRIFT_FLOOR:.0e} J)", loc="left", fontsize=10)
    else:
        ax_d.set_ylabel(r"$|E - E_0| / E_0$")
        ax_d.set_title(f"(b) relative drift (floor {DRIFT_FLOOR:.0e})", loc="left", fontsize=10)
    legend_above(fig)
    for ax in (ax_e, ax_d):
        _finish(ax)
    return fig


def torque_figure(results: Sequence) -> Figure:
    """A driven open loop: (a) the torques ``tau1`` (solid) and ``tau2`` (dotted) [N m],
    (b) the motors' work ``W`` and the energy change ``E - E0`` [J], (c) the work-energy
    residual ``|E - E0 - W| / |E0|`` on a log axis; a colour a case, named in one legend above
    the panels. Each result needs ``trajectory.extra`` with ``tau1``, ``tau2``, ``work``
    (:func:`twbr_cli.sim.open_loop.simulate_open_loop`)."""
    fig = _new(WIDE, 4.0)
    ax_t, ax_w, ax_r = fig.subplots(1, 3)
    styles = _style(results)
    # line styles say which quantity (tau1 solid, tau2 dotted; W solid, E - E0 dashed), so each
    # case needs a colour of its own: the model's when each model has one case, else a palette
    models = [r.model for r in results]
    if len(set(models)) < len(models):
        palette = mcolors.TABLEAU_COLORS
        colours = [variant(list(palette.values())[i % len(palette)], 4 * (i // len(palette)))["color"]
                   for i in range(len(results))]
    else:
        colours = [st["color"] for st in styles]
    for r, st, colour in zip(results, styles, colours):
        ex = r.trajectory.extra
        ax_t.plot(r.t, ex["tau1"], color=colour, linewidth=1.0)
        ax_t.plot(r.t, ex["tau2"], color=colour, linewidth=1.0, linestyle=":")
        ax_w.plot(r.t, ex["work"], color=colour, linewidth=1.2)
        ax_w.plot(r.t, r.energy_series - r.energy_series[0], color=colour, linewidth=0.8, linestyle="--")
        res = np.abs(r.energy_series - r.energy_series[0] - ex["work"]) / (abs(r.energy_series[0]) or 1.0)
        ax_r.plot(r.t, np.maximum(res, DRIFT_FLOOR), linewidth=0.7, color=colour, label=st["label"])
    ax_t.set_ylabel("τ [N m]")
    ax_t.set_title("(a) motor torques (τ1 solid, τ2 dotted)", loc="left", fontsize=10)
    ax_w.set_ylabel("[J]")
    ax_w.set_title("(b) motor work W and E − E0 (dashed)", loc="left", fontsize=10)
    ax_r.set_yscale("log")
    ax_r.set_ylabel(r"$|E - E_0 - W| / E_0$")
    ax_r.set_title(f"(c) work-energy residual (floor {DRIFT_FLOOR:.0e})", loc="left", fontsize=10)
    for ax in (ax_t, ax_w, ax_r):
        ax.set_xlabel("t [s]")
        _finish(ax)
    legend_above(fig, [ax_r])  # one entry a case, in its colour, for all three panels, off the data
    return fig


def contact_figure(results: Sequence, t_max: float | None = None) -> Figure:
    """Normal forces ``N1`` (wheel 1, left) and ``N2`` (wheel 2, right) against time, one panel a case.

    Each result needs ``case_id``, ``model``, ``t``, ``contact_forces``
    (:class:`twbr_cli.dynamics.contact.ContactForces`) and ``contact``
    (:func:`twbr_cli.sim.metrics.contact_summary`).
    Below the zero line the ground would have to pull: a vertical line marks the first lift.
    ``t_max`` limits the time axis (the whole run by default, drawn by :func:`dense_line`).
    """
    n = len(results)
    fig = _new(WIDE, 3.1 * ((n + 1) // 2) + 0.5)
    axes = np.atleast_1d(fig.subplots((n + 1) // 2, 2 if n > 1 else 1, squeeze=False)).ravel()
    n_col = columns(fig, 2 if n > 1 else 1)
    dense = lifted = False
    for ax, r in zip(axes, results):
        colour = MODEL_COLOURS[r.model]
        cf = r.contact_forces
        sel = slice(None) if t_max is None else r.t <= r.t[0] + t_max
        t = r.t[sel]
        for N, ls in ((cf.N1, "-"), (cf.N2, ":")):
            N = np.asarray(N)[sel]
            dense |= is_dense(t, N, n_col)
            dense_line(ax, t, N, n_col, color=colour, linestyle=ls)
        ax.axhline(0.0, color="#444444", linewidth=0.8)
        lift = r.contact.get("first_lift_time")
        if lift is not None and (t_max is None or lift <= r.t[0] + t_max):
            ax.axvline(lift, color="#b00020", linewidth=0.9, linestyle="--")
            lifted = True
        ax.set_xlabel("t [s]")
        ax.set_ylabel("normal force [N]")
        if t_max is not None and r.t[-1] > r.t[0]:  # (a run that failed at once has one sample)
            ax.set_xlim(r.t[0], min(t_max, r.t[-1]))
        label = f"{r.case_id} ({r.model.short})" if r.case_id != r.model.short else r.case_id
        title = f"{label}: ground normal forces"
        if lift is not None:
            title += f"; wheel {r.contact['first_lift_wheel']} lifts at {lift:.3f} s"
        ax.set_title(title, loc="left", fontsize=10)
        _finish(ax)
    for ax in axes[n:]:
        ax.set_visible(False)
    # The panel titles name the case (and its colour); the legend names the line styles.
    grey = "#5b6675"
    ax = axes[0]
    ax.plot([], [], color=grey, linestyle="-", label=r"$N_1$ (wheel 1, left)")
    ax.plot([], [], color=grey, linestyle=":", label=r"$N_2$ (wheel 2, right)")
    if dense:
        ax.fill_between([], [], [], color=grey, alpha=0.25, linewidth=0,
                        label="min–max envelope per pixel column")
    if lifted:
        ax.plot([], [], color="#b00020", linestyle="--", label="first lift (N < 0)")
    legend_above(fig)
    return fig


class Embedded(str):
    """A figure as the page embeds it (a ``data:`` URI or SVG markup), with the size it is drawn
    for: ``width`` x ``height`` CSS px (figure inches x :data:`CSS_PX_PER_INCH`), so that the
    page shows it at that size and its text keeps the size it was drawn with."""

    width: int
    height: int


#: CSS px per figure inch: figures are drawn at their display size (a 10 pt label is 13.9 px).
CSS_PX_PER_INCH = 100
#: PNG pixels per figure inch (1.1 image px per CSS px; sharper than 1:1, lighter than 2:1).
PNG_DPI = 110


def embed(fig: Figure, fmt: str = "png") -> Embedded:
    """The figure as an inline ``data:`` URI (``png``, :func:`twbr_cli.report.raster.png_bytes`
    at :data:`PNG_DPI`) or as SVG markup (``svg``, every sample kept: a vector can be zoomed),
    drawn now, in process. A page draws through :func:`draw` and :func:`collect` instead."""
    return draw(fig, fmt, parallel=False).result()


class Pending:
    """A figure being drawn for a page (:func:`draw`); :meth:`result` is its :class:`Embedded`."""

    def __init__(self, drawing: pool.Drawing | None, done: Embedded | None) -> None:
        self._drawing, self._done = drawing, done

    def result(self) -> Embedded:
        if self._done is None:
            png = self._drawing.result()
            self._done = Embedded("data:image/png;base64," + base64.b64encode(png).decode("ascii"))
            self._done.width, self._done.height = _css_size(self._drawing.size)
            self._drawing = None
        return self._done


def _css_size(inches: Sequence[float]) -> tuple[int, int]:
    w, h = inches
    return round(w * CSS_PX_PER_INCH), round(h * CSS_PX_PER_INCH)


def draw(fig: Figure | Callable[[], Figure], fmt: str = "png", parallel: bool = True) -> Pending:
    """Start embedding ``fig`` (as :func:`embed`): a PNG goes to the workers of the current
    :func:`twbr_cli.report.pool.figure_pool` when ``parallel`` (else, and for SVG, it is drawn
    now). Build all of a page's figures with it, then :func:`collect` them: the workers draw
    while the next figure is built. ``fig`` must not change afterwards.

    ``fig`` may be the function that builds the figure (``make() -> Figure``, e.g. ``lambda:
    fig5_panels(cases)``): on the pool the workers then build it too (:func:`twbr_cli.report.pool.submit`),
    which is what a page should do whenever nothing else needs the figure built here."""
    if fmt == "svg":
        fig = fig if isinstance(fig, Figure) else fig()
        buf = io.BytesIO()
        fig.savefig(buf, format="svg")
        text = buf.getvalue().decode("utf-8")
        out = Embedded(text[text.index("<svg"):])
        out.width, out.height = _css_size(fig.get_size_inches())
        return Pending(None, out)
    # laid out and drawn once, dense lines reduced (raster.png_bytes), here or in a worker
    if not parallel:
        fig = fig if isinstance(fig, Figure) else fig()
        drawing = pool.Drawing(None, fig, PNG_DPI, png=raster.png_bytes(fig, PNG_DPI))
    else:
        drawing = pool.submit(fig, PNG_DPI)
    return Pending(drawing, None)


def start_drawing() -> None:
    """The figures :func:`draw` was given so far start drawing now (:func:`twbr_cli.report.pool.start`):
    call it once a page's figures are submitted, compute the rest of the page, then
    :func:`collect`."""
    pool.start()


def collect(value: Any) -> Any:
    """``value`` with every :class:`Pending` in it (at any depth of dicts, lists and tuples)
    replaced by its :class:`Embedded`, waiting for the workers; raises what drawing raised."""
    if isinstance(value, Pending):
        return value.result()
    if isinstance(value, dict):
        return {k: collect(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return type(value)(collect(v) for v in value)
    return value
