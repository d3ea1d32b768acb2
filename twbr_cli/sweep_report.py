"""HTML report of a sweep: heat maps over two varied quantities, success rate against one, curves.

Figures use matplotlib's object API and are embedded inline (``data:`` PNG), so the report
opens from disk with no network; the page is a jinja2 template (``templates/sweep.html``) with
autoescape on.
"""

from __future__ import annotations

import html
import math
from typing import TYPE_CHECKING, Any

import jinja2
import numpy as np
from matplotlib.figure import Figure

from .figures import embed

if TYPE_CHECKING:  # pragma: no cover
    from .sweep import SweepResult, SweepSpec

_env = jinja2.Environment(
    loader=jinja2.PackageLoader("twbr_cli", "templates"),
    autoescape=jinja2.select_autoescape(["html", "xml"], default_for_string=True),
)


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


def heatmap(table: dict[str, np.ndarray], x: str, y: str, value: str, bins: int = 25,
            mark: tuple[float, float] | None = None) -> Figure:
    """Mean of ``value`` over cells of ``(x, y)``; a grid sweep gets one cell per grid point.

    ``mark``: the base case's ``(x, y)``, drawn as a cross (e.g. the paper's own start).
    """
    labels: dict[str, list[str]] = {}

    def axis(k: str) -> np.ndarray:
        v = table[k]
        if _numeric(v):
            return np.asarray(v, float)
        labels[k] = sorted(set(v.tolist()))
        return np.array([labels[k].index(s) for s in v], float)

    xv, yv = axis(x), axis(y)
    zv = np.asarray(table[value], float)
    _, ex = _edges(xv, bins)
    _, ey = _edges(yv, bins)
    ix, iy = _bin(xv, ex), _bin(yv, ey)
    ok = np.isfinite(zv)
    total = np.zeros((ey.size - 1, ex.size - 1))
    count = np.zeros_like(total)
    np.add.at(total, (iy[ok], ix[ok]), zv[ok])
    np.add.at(count, (iy[ok], ix[ok]), 1.0)
    with np.errstate(invalid="ignore"):
        mean = total / count
    fig = Figure(figsize=(6.4, 5.0), layout="constrained")
    ax = fig.add_subplot()
    boolean = set(np.unique(zv[ok])).issubset({0.0, 1.0})
    mesh = ax.pcolormesh(ex, ey, np.ma.masked_invalid(mean), cmap="RdYlGn" if boolean else "viridis",
                         vmin=0 if boolean else None, vmax=1 if boolean else None, shading="flat")
    fig.colorbar(mesh, ax=ax, label=(f"fraction {value}" if boolean else f"mean {value}"))
    if mark is not None and x not in labels and y not in labels:
        ax.plot([mark[0]], [mark[1]], marker="x", color="black", markersize=10, mew=2, ls="none",
                label="base case")
        ax.legend(loc="upper right", frameon=True)
    if x in labels:
        ax.set_xticks(range(len(labels[x])), labels[x])
    if y in labels:
        ax.set_yticks(range(len(labels[y])), labels[y])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{value} over {x} and {y}")
    return fig


def success_curve(
    table: dict[str, np.ndarray], x: str, bins: int = 10
) -> tuple[Figure, list[dict[str, Any]]]:
    """Success rate (fraction of ``passed``) against one varied quantity, per value or per bin."""
    passed = np.asarray(table["passed"], float)
    xv = table[x]
    rows: list[dict[str, Any]] = []
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.add_subplot()
    if not _numeric(xv):
        labels = sorted(set(xv.tolist()))
        rates = [float(np.mean(passed[xv == v])) for v in labels]
        ax.bar(labels, rates, color="#1b6ca8")
        rows = [{"x": v, "n": int(np.sum(xv == v)), "rate": r} for v, r in zip(labels, rates)]
    else:
        xv = np.asarray(xv, float)
        centres, edges = _edges(xv, bins)
        idx = _bin(xv, edges)
        n = np.bincount(idx, minlength=centres.size)
        k = np.bincount(idx, weights=passed, minlength=centres.size)
        with np.errstate(invalid="ignore"):
            rate = k / n
        # 95 % Wilson interval per bin
        z = 1.96
        with np.errstate(invalid="ignore", divide="ignore"):
            mid = (rate + z * z / (2 * n)) / (1 + z * z / n)
            half = z * np.sqrt(rate * (1 - rate) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        ax.fill_between(centres, mid - half, mid + half, color="#1b6ca8", alpha=0.2, label="95 % interval")
        ax.plot(centres, rate, "o-", color="#1b6ca8", label="success rate")
        ax.legend(frameon=False)
        rows = [{"x": f"{edges[i]:.4g} .. {edges[i + 1]:.4g}", "n": int(n[i]),
                 "rate": float(rate[i]) if n[i] else math.nan} for i in range(centres.size)]
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel(x)
    ax.set_ylabel("success rate")
    ax.grid(alpha=0.3)
    return fig, rows


def curve(table: dict[str, np.ndarray], x: str, y: str, group: str | None = None,
          logx: bool = False, logy: bool = False) -> Figure:
    """``y`` against ``x``, one line per value of ``group`` (e.g. energy drift against rtol per model)."""
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    groups = sorted(set(table[group].tolist())) if group else [None]
    for gval in groups:
        sel = np.ones(len(table[x]), bool) if gval is None else (table[group] == gval)
        xs = np.asarray(table[x], float)[sel]
        ys = np.asarray(table[y], float)[sel]
        order = np.argsort(xs)
        ax.plot(xs[order], ys[order], "o-", label=str(gval) if gval is not None else y)
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.grid(alpha=0.3, which="both")
    ax.legend(frameon=False, title=group)
    return fig


def _base_point(spec: SweepSpec, x: str, y: str) -> tuple[float, float] | None:
    """The base case's value of two varied keys (``rel.*`` and ``error_size``: 0), if numeric."""
    from .sweep import base_value

    def one(key: str) -> float | None:
        if key.startswith("rel.") or key == "error_size":
            return 0.0
        try:
            v = base_value(key, spec.base)
        except (AttributeError, KeyError):
            return None
        return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None

    px, py = one(x), one(y)
    return None if px is None or py is None else (px, py)


def render_report(spec: SweepSpec, table: dict[str, np.ndarray], result: SweepResult) -> str:
    """The sweep's ``index.html``."""
    from . import __version__

    figures: list[dict[str, Any]] = []
    for h in spec.report.get("heatmaps", []):
        # a grid sweep: one cell per grid point unless bins are given
        fig = heatmap(table, h["x"], h["y"], h["value"], h.get("bins", 10_000 if spec.grid_shape else 25),
                      mark=_base_point(spec, h["x"], h["y"]))
        figures.append({"title": f"{h['value']} over {h['x']} and {h['y']}", "src": embed(fig), "rows": None})
    for s in spec.report.get("success", []):
        fig, rows = success_curve(table, s["x"], s.get("bins", 10))
        figures.append({"title": f"success rate against {s['x']}", "src": embed(fig), "rows": rows})
    for c in spec.report.get("curves", []):
        fig = curve(table, c["x"], c["y"], c.get("group"), bool(c.get("logx")), bool(c.get("logy")))
        figures.append({"title": f"{c['y']} against {c['x']}", "src": embed(fig), "rows": None})
    metric, below = spec.success
    criterion = f"{metric} < {below:g}" if below is not None else f"{metric} is true"
    metric_cols = [k for k in table if k not in spec.samples and k not in ("sample",)]
    stats = []
    for k in metric_cols:
        v = np.asarray(table[k], float)
        f = v[np.isfinite(v)]
        stats.append({"name": k, "n": int(f.size), "min": float(f.min()) if f.size else math.nan,
                      "median": float(np.median(f)) if f.size else math.nan,
                      "max": float(f.max()) if f.size else math.nan})
    inputs = []
    for k in spec.samples:
        v = spec.samples[k]
        if _numeric(v):
            desc = f"{np.min(v):.6g} .. {np.max(v):.6g} ({np.unique(v).size} values)"
            inputs.append({"name": k, "desc": desc})
        else:
            inputs.append({"name": k, "desc": ", ".join(sorted(set(v.tolist())))})
    template = _env.get_template("sweep.html")
    return template.render(
        spec=spec, result=result, figures=figures, criterion=criterion, stats=stats, inputs=inputs,
        sweep_text=spec.text, version=__version__,
        rate=(result.n_passed / spec.n_samples if spec.n_samples else 0),
        grid=" x ".join(str(s) for s in spec.grid_shape) if spec.grid_shape else None,
        html=html,
    )
