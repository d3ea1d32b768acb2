"""HTML report of a sweep: heat maps over two varied quantities, success rate against one, curves.

Figures use matplotlib's object API and are embedded inline (``data:`` PNG), so the report
opens from disk with no network; the page is a jinja2 template (``templates/sweep.html``) with
autoescape on.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .. import __version__
from ..records import SweepResult, SweepSpec
from ..sim.metrics import FLAG_METRICS, GAMMA_TOL, OUTCOME_HELD, OUTCOME_WINDOW, OUTCOMES, TRACKING_FROM
from .common import generated, render_page, stylesheet
from .figures import collect, draw, start_drawing
from .quantities import DIVERGED_ABOVE, count_diverged, diverged, label, name


def _numeric(v: np.ndarray) -> bool:
    return v.dtype != object


def _edges(v: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """Cell centres and edges of a column: its distinct values when few, else ``bins`` equal bins."""
    u = np.unique(v[np.isfinite(v)])
    if u.size <= max(bins, 1) * 2 and u.size > 1 or u.size == 1:
        mids = (u[1:] + u[:-1]) / 2 if u.size > 1 else np.array([])
        first = u[0] - (mids[0] - u[0] if mids.size else 0.5)
        last = u[-1] + (u[-1] - mids[-1] if mids.size else 0.5)
        return u, np.concatenate([[first], mids, [last]])
    e = np.linspace(u[0], u[-1], bins + 1)
    return (e[1:] + e[:-1]) / 2, e


def _bin(v: np.ndarray, edges: np.ndarray) -> np.ndarray:
    return np.clip(np.searchsorted(edges, v, side="right") - 1, 0, edges.size - 2)


#: Colours of the outcome codes (control.OUTCOMES order: lost, offset, recovering, balanced).
OUTCOME_COLOURS: tuple[str, ...] = ("#d73027", "#fdae61", "#a6d96a", "#1a9850")
#: Colour of a cell whose samples have no finite value of the metric.
NONFINITE_COLOUR = "#3b3b3b"
#: Colour of a cell no sample fell in (random samples binned): a light grey, not a value's colour.
UNSAMPLED_COLOUR = "#d5d9de"
#: What a non-finite value of a metric means (legend text), when the run's state stayed finite.
NONFINITE_MEANING = {"settle_time_gamma": "never settled within the run (NaN)"}
#: The metrics measured from t = TRACKING_FROM on: undefined in a shorter run.
TRACKING_METRICS = frozenset({"max_abs_theta_dot_error", "rms_theta_dot_error"})


def nonfinite_meaning(value: str, table: dict[str, np.ndarray], t_end: float | None) -> str:
    """What the grey cells of a map of ``value`` mean: the state left the numbers (every such
    sample's final state is not finite), or the metric is not defined for the run (tracking
    measured from 5 s on in a shorter run; a settling time of a run that never settled)."""
    z = np.asarray(table[value], float)
    final = np.asarray(table.get("final_gamma", np.full(z.shape, np.nan)), float)
    if np.all(~np.isfinite(final[~np.isfinite(z)])):
        return "no finite value (the state left the numbers)"
    if value in TRACKING_METRICS and t_end is not None and t_end <= TRACKING_FROM:
        return f"not measured (tracking counts from t = {TRACKING_FROM:g} s, after this run's end)"
    return NONFINITE_MEANING.get(value, "no value (not defined for the run, or the state left the numbers)")
#: A positive metric whose finite values span more decades than this is drawn on a log scale.
LOG_DECADES = 3.0


def _cell_medians(z: np.ndarray, iy: np.ndarray, ix: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Median of ``z`` per cell ``(iy, ix)``; NaN where a cell has no value or holds a NaN.

    ``np.median`` of each cell's values, all cells at once: sorted by cell then value (NaN
    last), the middle value of an odd count, the mean of the two middle ones of an even count
    (``(a + b) / 2``, as ``np.median`` computes it)."""
    out = np.full(shape, np.nan)
    z = np.asarray(z, dtype=float)
    if z.size == 0:
        return out
    key = iy * shape[1] + ix
    order = np.lexsort((z, key))
    zs, ks = z[order], key[order]
    cells, starts, counts = np.unique(ks, return_index=True, return_counts=True)
    lo, hi = starts + (counts - 1) // 2, starts + counts // 2
    with np.errstate(invalid="ignore", over="ignore"):
        med = np.where(lo == hi, zs[lo], (zs[lo] + zs[hi]) / 2)
    med[np.isnan(zs[starts + counts - 1])] = np.nan  # a NaN sorts last: np.median gives NaN
    out.flat[cells] = med
    return out


def scatter(table: dict[str, np.ndarray], x: str, y: str, logy: bool = False) -> Figure:
    """``y`` against ``x``, one point per sample, coloured by outcome when the table has one."""
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    xv = np.asarray(table[x], float)
    yv = np.asarray(table[y], float)
    # a log axis only with a positive value to show (matplotlib warned, and drew nothing)
    use_log = logy and bool(np.any(np.isfinite(yv) & (yv > 0)))
    if "outcome" in table:
        oc = np.asarray(table["outcome"], float)
        for i, (outcome, colour) in enumerate(zip(OUTCOMES, OUTCOME_COLOURS)):
            sel = (oc == i) & np.isfinite(yv)
            ax.plot(xv[sel], yv[sel], "o", ms=3, alpha=0.7, color=colour,
                    label=f"{outcome} ({int(np.sum(oc == i))})")
        nonfinite = int(np.sum(~np.isfinite(yv)))
        off_log = int(np.sum(np.isfinite(yv) & (yv <= 0))) if use_log else 0
        parts = ([f"{nonfinite} non-finite"] if nonfinite else []) + ([f"{off_log} not positive (log axis)"]
                                                                        if off_log else [])
        if parts:
            ax.plot([], [], "o", color="none", label="not drawn: " + ", ".join(parts))
        if logy and not use_log:
            ax.plot([], [], "o", color="none", label="linear axis: no positive value to draw on a log one")
    else:
        ax.plot(xv, yv, "o", ms=3, alpha=0.7, color="#1b6ca8")
    if y == "final_abs_gamma":
        ax.axhline(GAMMA_TOL, color="black", ls="--", lw=1, label=f"{GAMMA_TOL:g} rad (balanced below)")
    if use_log:
        ax.set_yscale("log")
    ax.set_xlabel(label(x))
    ax.set_ylabel(label(y))
    ax.grid(alpha=0.3, which="both")
    if ax.get_legend_handles_labels()[0]:  # (an open-loop table: no outcome, nothing to name)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3, frameon=False, fontsize="small")
    return fig


def colour_scale(values: np.ndarray) -> tuple[str, float, float]:
    """``("log" | "linear", vmin, vmax)`` for a heat map of ``values`` (finite ones count).

    Log when every finite value is positive and they span more than :data:`LOG_DECADES`
    decades (e.g. a final tilt from 1e-5 rad to 400 rad), so that one outlier does not flatten
    the map into one colour.
    """
    f = values[np.isfinite(values)]
    if f.size == 0:
        return "linear", 0.0, 1.0
    lo, hi = float(f.min()), float(f.max())
    if lo > 0 and math.log10(hi / lo) > LOG_DECADES:
        return "log", lo, hi
    return "linear", lo, hi


def heatmap(table: dict[str, np.ndarray], x: str, y: str, value: str, bins: int = 25,
            mark: tuple[float, float] | None = None, notes: list[str] | None = None,
            t_end: float | None = None) -> Figure:
    """``value`` over cells of ``(x, y)``; a grid sweep gets one cell per grid point.

    ``value == "outcome"``: the most common outcome of each cell, one colour per
    ``control.OUTCOMES`` entry (legend with counts). Boolean metrics: the fraction true, red
    to green. Other metrics: the median of the finite values (robust to the few diverged
    runs a cell may hold, which would dominate a mean), on a log colour scale when
    :func:`colour_scale` says so; cells whose samples have no finite value are drawn in
    :data:`NONFINITE_COLOUR` (legend). ``mark``: the base case's ``(x, y)``, drawn as a cross.
    ``notes``: receives a sentence on the scale used, for the caption.
    """
    make, said = heatmap_maker(table, x, y, value, bins, mark, t_end)
    if notes is not None:
        notes.extend(said)
    return make()


def heatmap_maker(table: dict[str, np.ndarray], x: str, y: str, value: str, bins: int = 25,
                  mark: tuple[float, float] | None = None, t_end: float | None = None,
                  others: tuple[str, ...] = (), outcome_map: bool = False,
                  ) -> tuple[Callable[[], Figure], list[str]]:
    """:func:`heatmap` in two steps: the cells are computed now, and returned with the caption's
    sentences and the function that draws the figure from them (``make() -> Figure``, which a
    figure worker can call: :func:`twbr_cli.report.figures.draw`). ``others``: the sweep's
    other varied columns; where a cell holds several samples the caption says they differ in
    those too (a grid over three columns mapped on two of them). ``outcome_map``: the page also
    has a map of ``outcome`` (only then does a ``balanced`` caption point the reader to it)."""
    labels: dict[str, list[str]] = {}

    def axis(k: str) -> np.ndarray:
        v = table[k]
        if _numeric(v):
            return np.asarray(v, float)
        labels[k] = sorted(set(v.tolist()))
        return np.array([labels[k].index(s) for s in v], float)

    xv, yv = axis(x), axis(y)
    zv = np.asarray(table[value], float)
    # an axis over many decades (e.g. a log-spaced rtol grid): cells equal in log, a log axis
    logx = x not in labels and log_axis(xv)
    logy = y not in labels and log_axis(yv)
    _, ex = _edges(np.log10(xv) if logx else xv, bins)
    _, ey = _edges(np.log10(yv) if logy else yv, bins)
    ix, iy = _bin(np.log10(xv) if logx else xv, ex), _bin(np.log10(yv) if logy else yv, ey)
    ex, ey = (10.0**ex if logx else ex), (10.0**ey if logy else ey)
    ok = np.isfinite(zv)
    shape = (ey.size - 1, ex.size - 1)
    total = np.zeros(shape)
    count = np.zeros(shape)
    samples = np.zeros(shape)
    np.add.at(total, (iy[ok], ix[ok]), zv[ok])
    np.add.at(count, (iy[ok], ix[ok]), 1.0)
    np.add.at(samples, (iy, ix), 1.0)
    with np.errstate(invalid="ignore"):
        mean = total / count
    notes: list[str] = []
    boolean = value in FLAG_METRICS  # (a settling time of 0 s in one sample is no yes/no)
    when = f" at t_end = {t_end:g} s" if t_end is not None else ""
    if value == "outcome":
        votes = np.zeros((len(OUTCOMES),) + shape)
        for code in range(len(OUTCOMES)):
            sel = ok & (zv == code)
            np.add.at(votes[code], (iy[sel], ix[sel]), 1.0)
        cells = np.where(votes.sum(axis=0) > 0, np.argmax(votes, axis=0), np.nan)
        outcome_counts = [int(np.sum(zv == i)) for i in range(len(OUTCOMES))]
        if bins < 10_000 and np.any(votes.sum(axis=0) > 1):
            notes.append("Each cell shows the most common outcome of its samples.")
    elif boolean:
        cells = mean
        if value == "balanced":
            notes.append(f"Green: |gamma| < 0.01 rad{when}. Red means only that |gamma| is not yet inside "
                         "0.01 rad at the end of the run: it includes runs still converging, runs "
                         "settled at a small offset and runs that fell"
                         + ("; the outcome map tells them apart." if outcome_map else "."))
    else:
        cells = _cell_medians(zv[ok], iy[ok], ix[ok], shape)
        scale, lo, hi = colour_scale(cells)
        if np.any(count > 1):
            n_out = int(np.sum(~ok))
            notes.append(f"Each cell shows the median of its samples' finite values of {value}"
                         + (f"; {n_out} non-finite samples are not in it." if n_out else "."))
        if scale == "log":
            notes.append(f"Log colour scale: the finite values of {value} span {lo:.2g} .. {hi:.2g} "
                         f"({math.log10(hi / lo):.1f} decades).")
    if others and samples.max() > 1:
        shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more columns" if len(others) > 3 else "")
        notes.append(f"A cell holds up to {int(samples.max())} samples, which differ also in {shown}.")
    empty = (samples > 0) & (count == 0)
    unsampled = samples == 0
    n_nonfinite = int(np.sum(~ok))
    meaning = nonfinite_meaning(value, table, t_end) if n_nonfinite else ""

    def make() -> Figure:
        from matplotlib.colors import BoundaryNorm, ListedColormap, LogNorm
        from matplotlib.patches import Patch

        fig = Figure(figsize=(6.4, 5.0), layout="constrained")
        ax = fig.add_subplot()
        handles = []
        if value == "outcome":
            cmap = ListedColormap(list(OUTCOME_COLOURS))
            norm = BoundaryNorm(np.arange(len(OUTCOMES) + 1) - 0.5, cmap.N)
            ax.pcolormesh(ex, ey, np.ma.masked_invalid(cells), cmap=cmap, norm=norm, shading="flat")
            handles = [Patch(color=c, label=f"{name} ({n})")
                       for name, c, n in zip(OUTCOMES, OUTCOME_COLOURS, outcome_counts)][::-1]
        elif boolean:
            mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(cells), cmap="RdYlGn", vmin=0, vmax=1,
                                 shading="flat")
            fig.colorbar(mesh, ax=ax, label=f"fraction {value}{when}")
        else:
            norm = LogNorm(lo, hi) if scale == "log" else None
            mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(cells), cmap="viridis", norm=norm,
                                 shading="flat")
            log_note = " (log scale)" if scale == "log" else ""
            if np.any(np.isfinite(cells)):  # (every cell grey: a colour bar would scale nothing)
                fig.colorbar(mesh, ax=ax, label=f"median {label(value)}{log_note}")
        if np.any(unsampled):  # (white is the colour scale's middle: a random sweep's empty bins)
            ax.pcolormesh(ex, ey, np.ma.masked_where(~unsampled, np.ones(shape)),
                          cmap=ListedColormap([UNSAMPLED_COLOUR]), vmin=0, vmax=1, shading="flat")
            handles.append(Patch(color=UNSAMPLED_COLOUR,
                                 label=f"no sample in the cell: {int(unsampled.sum())} cells"))
        if np.any(empty):
            ax.pcolormesh(ex, ey, np.ma.masked_where(~empty, np.ones(shape)),
                          cmap=ListedColormap([NONFINITE_COLOUR]), vmin=0, vmax=1, shading="flat")
            handles.append(Patch(color=NONFINITE_COLOUR, label=f"{meaning}: {n_nonfinite} samples"))
        if mark is not None and x not in labels and y not in labels:
            (h,) = ax.plot([mark[0]], [mark[1]], marker="x", color="black", markersize=10, mew=2, ls="none",
                           label="base case")
            handles.append(h)
        if handles:  # below the axes, so that it hides no cell
            ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2,
                      frameon=False, fontsize="small")
        if logx:
            ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
        if x in labels:
            ax.set_xticks(range(len(labels[x])), labels[x])
        if y in labels:
            ax.set_yticks(range(len(labels[y])), labels[y])
        ax.set_xlabel(label(x))
        ax.set_ylabel(label(y))
        ax.set_title(f"{name(value)}{when}", fontsize="medium", wrap=True)
        return fig

    return make, notes


def success_maker(
    table: dict[str, np.ndarray], x: str, bins: int = 10
) -> tuple[Callable[[], Figure], list[dict[str, Any]]]:
    """Success rate (fraction of ``passed``) against one varied quantity, per value or per bin:
    the table's rows now, with the function that draws the figure from them (``make() ->
    Figure``, as :func:`heatmap_maker`)."""
    passed = np.asarray(table["passed"], float)
    xv = table[x]
    rows: list[dict[str, Any]] = []
    if not _numeric(xv):
        labels = sorted(set(xv.tolist()))
        rates = [float(np.mean(passed[xv == v])) for v in labels]
        rows = [{"x": v, "n": int(np.sum(xv == v)), "rate": r} for v, r in zip(labels, rates)]
    else:
        xv = np.asarray(xv, float)
        logx = log_axis(xv)  # a log-spaced rtol: bins equal in log, a log axis
        scaled = np.log10(xv) if logx else xv
        centres, edges = _edges(scaled, bins)
        idx = _bin(scaled, edges)
        distinct = np.unique(scaled[np.isfinite(scaled)]).size == centres.size  # a bin a value
        if logx:
            centres, edges = 10.0**centres, 10.0**edges
        n = np.bincount(idx, minlength=centres.size)
        k = np.bincount(idx, weights=passed, minlength=centres.size)
        with np.errstate(invalid="ignore"):
            rate = k / n
        # 95 % Wilson interval per bin
        z = 1.96
        with np.errstate(invalid="ignore", divide="ignore"):
            mid = (rate + z * z / (2 * n)) / (1 + z * z / n)
            half = z * np.sqrt(rate * (1 - rate) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        # a bin a value: the value (its edges are midpoints, the outer ones made up: "-0.01 .. 0.03"
        # of a boundary layer of 0 to 0.05); else the bin's range
        rows = [{"x": f"{centres[i]:.4g}" if distinct else f"{edges[i]:.4g} .. {edges[i + 1]:.4g}",
                 "n": int(n[i]), "rate": float(rate[i]) if n[i] else math.nan} for i in range(centres.size)]
        if "outcome" in table:  # how the samples of each bin ended, not only whether they passed
            oc = np.asarray(table["outcome"], float)
            for i, r in enumerate(rows):
                r["outcomes"] = [int(np.sum((idx == i) & (oc == c))) for c in range(len(OUTCOMES))]

    def make() -> Figure:
        fig = Figure(figsize=(6.4, 3.8), layout="constrained")
        ax = fig.add_subplot()
        if not _numeric(xv):
            ax.bar(labels, rates, color="#1b6ca8")
        else:
            ax.fill_between(centres, mid - half, mid + half, color="#1b6ca8", alpha=0.2,
                            label="95 % interval")
            ax.plot(centres, rate, "o-", color="#1b6ca8", label="success rate")
            ax.legend(frameon=False)
            if logx:
                ax.set_xscale("log")
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel(label(x))
        ax.set_ylabel("success rate")
        ax.grid(alpha=0.3)
        return fig

    return make, rows


def curve(table: dict[str, np.ndarray], x: str, y: str, group: str | None = None,
          logx: bool = False, logy: bool = False) -> Figure:
    """``y`` against ``x``, one line per value of ``group`` (e.g. energy drift against rtol per model).

    Where a line has several samples at one ``x`` (the sweep varies another column too) its
    samples are points and the line joins their median at each ``x``, said in the legend: a
    line through every sample zig-zagged between them. With no finite ``y`` at all the panel
    says so instead of being empty."""
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    groups = sorted(set(table[group].tolist())) if group else [None]
    any_finite = False
    for gval in groups:
        sel = np.ones(len(table[x]), bool) if gval is None else (table[group] == gval)
        xs = np.asarray(table[x], float)[sel]
        ys = np.asarray(table[y], float)[sel]
        any_finite |= bool(np.any(np.isfinite(ys)))
        name_ = str(gval) if gval is not None else y
        ux = np.unique(xs[np.isfinite(xs)])
        if ux.size < np.sum(np.isfinite(xs)):
            (pts,) = ax.plot(xs, ys, "o", ms=3, alpha=0.45)
            with np.errstate(all="ignore"):
                med = np.array([np.nanmedian(ys[xs == u]) if np.any(np.isfinite(ys[xs == u])) else np.nan
                                for u in ux])
            ax.plot(ux, med, "-", color=pts.get_color(),
                    label=f"{name_}: median of the {int(round(xs.size / ux.size))} samples at each x")
        else:
            order = np.argsort(xs)
            ax.plot(xs[order], ys[order], "o-", label=name_)
    if logx:
        ax.set_xscale("log")
    yall = np.asarray(table[y], float)
    if logy and any_finite and np.any(yall > 0):
        ax.set_yscale("log")
        off_log = int(np.sum(np.isfinite(yall) & (yall <= 0)))
        if off_log:  # (a final |gamma| of exactly 0 fell off the axis without a word)
            ax.plot([], [], "o", color="none", label=f"not drawn: {off_log} not positive (log axis)")
    ax.set_xlabel(label(x))
    ax.set_ylabel(label(y))
    ax.grid(alpha=0.3, which="both")
    if not any_finite:
        ax.text(0.5, 0.5, f"no sample has a finite {y}", transform=ax.transAxes, ha="center", va="center",
                color="#555555")
    else:
        ax.legend(frameon=False, title=name(group) if group else None, fontsize="small")
    return fig


def log_axis(values: np.ndarray) -> bool:
    """Whether a varied column is drawn on a log axis: its values span more than
    :data:`LOG_DECADES` decades (:func:`colour_scale`), or they are a log-spaced grid (three or
    more positive values, each the same factor above the last: ``{log: [0.01, 10], num: 5}``,
    which on a linear axis put three of five cells in a sliver)."""
    if colour_scale(values)[0] == "log":
        return True
    u = np.unique(values[np.isfinite(values)])
    if u.size < 3 or u[0] <= 0:
        return False
    ratios = u[1:] / u[:-1]
    return bool(ratios[0] > 1.5 and np.allclose(ratios, ratios[0], rtol=1e-6))


def _base_point(result: SweepResult, x: str, y: str) -> tuple[float, float] | None:
    """The base case's value of two varied keys, if both are numeric."""
    px, py = result.base_values.get(x), result.base_values.get(y)
    return None if px is None or py is None else (px, py)


def _sliding_gains(controller: Any) -> dict[str, float | None]:
    """``k3``, ``c2`` of a sliding-mode base controller (the outcome note quotes them); None otherwise."""
    gains = getattr(controller, "gains", None)
    if gains is None:
        return {"k3": None, "c2": None}
    return {"k3": float(gains.k3), "c2": float(gains.c2)}


def _t_end(spec: SweepSpec) -> float:
    """The span [s] of every sample of a sweep: its ``simulation.t_end``, else its base case's."""
    return spec.simulation.t_end or spec.base.settings.t_end


def render_report(spec: SweepSpec, table: dict[str, np.ndarray], result: SweepResult,
                  compared: dict[str, np.ndarray] | None = None,
                  meanwhile: Callable[[], None] | None = None, scheme: str = "fixed-step RK4",
                  compared_base: dict[str, float] | None = None) -> str:
    """The sweep's ``index.html``; with ``compared`` (the ``compare:`` sweep's results table) each
    heatmap is drawn beside the compared sweep's map of the same value, its cross at the compared
    sweep's own base case (``compared_base``: its base values; none given, no cross). ``meanwhile()``, when
    given, is called once the figures are drawing (the CSV is written then). ``scheme``: the
    batch path's integration in words (the case kind's ``sweep_scheme``)."""
    t_end = _t_end(spec)
    figures: list[dict[str, Any]] = []
    outcome_map = any(h["value"] == "outcome" for h in spec.report.get("heatmaps", []))
    for h in spec.report.get("heatmaps", []):
        # a grid sweep: one cell per grid point unless bins are given
        # the cells and captions computed here, the figures built and drawn by the figure workers
        bins = h.get("bins", 10_000 if spec.grid_shape else 25)
        others = tuple(k for k in spec.samples if k not in (h["x"], h["y"]))
        make, notes = heatmap_maker(table, h["x"], h["y"], h["value"], bins,
                                    mark=_base_point(result, h["x"], h["y"]),
                                    t_end=t_end if "outcome" in table else None, others=others,
                                    outcome_map=outcome_map)
        entry = {"title": f"{name(h['value'])} over {name(h['x'])} and {name(h['y'])}",
                 "short": f"map of {h['value']}", "src": draw(make), "rows": None,
                 "notes": " ".join(notes), "compare_src": None}
        if compared is not None and spec.compare is not None and h["value"] in compared:
            their_t_end = _t_end(spec.compare)  # the twin's own span: it may run longer or shorter
            theirs = compared_base or {}
            their_mark = ((theirs[h["x"]], theirs[h["y"]]) if h["x"] in theirs and h["y"] in theirs
                          else None)  # (its base case may start elsewhere than this one's)
            other, other_notes = heatmap_maker(compared, h["x"], h["y"], h["value"], bins,
                                               mark=their_mark,
                                               t_end=their_t_end if "outcome" in compared else None,
                                               others=others,
                                               outcome_map=outcome_map and "outcome" in compared)
            entry.update(compare_src=draw(other), compare_name=spec.compare.name,
                         compare_notes=" ".join(other_notes))
        figures.append(entry)
    for s in spec.report.get("success", []):
        make, rows = success_maker(table, s["x"], s.get("bins", 10))
        figures.append({"title": f"success rate against {name(s['x'])}", "short": f"success by {s['x']}",
                        "src": draw(make), "rows": rows, "x_label": label(s["x"]),
                        "notes": "", "compare_src": None})
    for c in spec.report.get("curves", []):
        figures.append({"title": f"{name(c['y'])} against {name(c['x'])}", "short": f"{c['y']} by {c['x']}",
                        "src": draw(lambda c=c: curve(table, c["x"], c["y"], c.get("group"),
                                                      bool(c.get("logx")), bool(c.get("logy")))),
                        "rows": None, "notes": "", "compare_src": None})
    for c in spec.report.get("scatter", []):
        figures.append({"title": f"{name(c['y'])} against {name(c['x'])}, one point per sample",
                        "short": f"{c['y']} vs {c['x']}",
                        "src": draw(lambda c=c: scatter(table, c["x"], c["y"], bool(c.get("logy")))),
                        "rows": None, "notes": "", "compare_src": None})
    start_drawing()  # all submitted above: drawn on the figure pool while the rest is done here
    if meanwhile is not None:
        meanwhile()
    metric, below = spec.success
    criterion = f"{metric} < {below:g}" if below is not None else f"{metric} is true"
    metric_cols = [k for k in table if k not in spec.samples and k not in ("sample",)]
    stats = []
    for k in metric_cols:
        v = np.asarray(table[k], float)
        f = v[np.isfinite(v)]
        stats.append({"name": k, "label": label(k), "n": int(f.size),
                      "n_diverged": count_diverged(f, k),
                      "min": float(f.min()) if f.size else math.nan,
                      "median": float(np.median(f)) if f.size else math.nan,
                      "max": float(f.max()) if f.size else math.nan})
    inputs = []
    for k in spec.samples:
        v = spec.samples[k]
        if _numeric(v):
            desc = f"{np.min(v):.6g} .. {np.max(v):.6g} ({np.unique(v).size} values)"
            inputs.append({"name": k, "label": label(k), "desc": desc})
        else:
            inputs.append({"name": k, "label": label(k), "desc": ", ".join(sorted(set(v.tolist())))})
    outcomes = None
    if "outcome" in table:
        oc = np.asarray(table["outcome"], float)
        outcomes = {"t_end": t_end, "tol": GAMMA_TOL, "window": OUTCOME_WINDOW, "held": 100 * OUTCOME_HELD,
                    "short": t_end < OUTCOME_WINDOW,  # |gamma(t_end)| judged against |gamma(0)|
                    "rows": [{"name": name, "n": int(np.sum(oc == i)), "colour": OUTCOME_COLOURS[i]}
                             for i, name in reversed(list(enumerate(OUTCOMES)))],
                    **_sliding_gains(spec.base.controller),
                    "fell_back": int(np.sum((oc == 0) & (np.asarray(table.get("balanced", oc * 0)) == 1.0)))}
        if "max_abs_gamma" in table:  # split "lost": fell past horizontal and came back, or not
            g1 = np.asarray(table["final_abs_gamma"], float)
            g0 = np.asarray(table["prior_abs_gamma"], float)
            gmax = np.asarray(table["max_abs_gamma"], float)
            with np.errstate(invalid="ignore"):
                settling = (g1 < GAMMA_TOL) | (g1 < (1 - OUTCOME_HELD) * g0)
                came_back = (oc == 0) & (gmax >= math.pi / 2) & settling
                outcomes["lost_split"] = {"nonfinite": int(np.sum((oc == 0) & ~np.isfinite(g1))),
                                          "came_back": int(np.sum(came_back)),
                                          "other": int(np.sum((oc == 0) & np.isfinite(g1) & ~came_back))}
    comparison = None
    if compared is not None and spec.compare is not None:
        theirs = np.asarray(compared["passed"], float) == 1.0
        comparison = {"name": spec.compare.name, "title": spec.compare.title,
                      "samples": spec.compare.n_samples, "passed": int(np.sum(theirs)),
                      "both": int(np.sum(theirs & (table["passed"] == 1.0)))}
    figures = collect(figures)
    for i, f in enumerate(figures):
        f["anchor"] = f"fig-{i + 1}"
    return render_page(
        "sweep.html", css=stylesheet(), generated=generated(),
        spec=spec, result=result, figures=figures, criterion=criterion, stats=stats, inputs=inputs,
        sweep_text=spec.text, version=__version__, outcomes=outcomes, outcome_names=OUTCOMES,
        rate=(result.n_passed / spec.n_samples if spec.n_samples else 0),
        grid=" x ".join(str(s) for s in spec.grid_shape) if spec.grid_shape else None,
        html=html, diverged=diverged, diverged_above=DIVERGED_ABOVE, comparison=comparison,
        scheme=scheme,
    )
