"""A figure to PNG at its display size, laid out once, its dense lines reduced to what their
pixels show.

Two costs of ``Figure.savefig`` are avoidable without changing the picture:

- With a layout engine (every report figure is ``layout="constrained"``), ``savefig`` draws the
  whole figure twice: once with drawing switched off, only to lay it out, then for real.
  :func:`png_bytes` runs the layout engine itself, at the PNG's dpi (what the first pass does),
  and draws once.
- A line of 10 000-30 000 samples spans a few hundred pixel columns. Rasterised, a run of
  consecutive samples inside one pixel column paints that column from the run's lowest to its
  highest sample, entered at the first sample and left at the last. :func:`column_extremes`
  keeps exactly those four samples of each run (the "M4" reduction: first, min, max, last per
  column), so the reduced line crosses the same pixels; :func:`reduced_lines` applies it to
  every plain line of a laid-out figure, in the pixel columns of the final raster (split in
  :data:`SUBCOLUMNS`, for anti-aliasing).

What the reduction may change: anti-aliased coverage, where the dropped samples of a run sat at
other sub-pixel x positions than the kept ones or crossed the column more often; the runs are
therefore taken in quarter-pixel columns (:data:`SUBCOLUMNS`), and tests/test_raster.py renders
chattering and chirped signals both ways and bounds the difference. Lines it leaves
alone: dashed or dotted ones (their dash pattern follows the arc length, which the reduction
shortens), lines with markers, steps, path effects or sketch, and lines it would not shorten.

What it saves (benchmarks/bench_figures.py): on the shipped pages a few per cent of the drawing
time. Agg already simplifies long paths in C++, and most of a report figure's time is
matplotlib's layout and text (ticks, tick labels, mathtext; about half in the constrained layout),
which neither change touches. The reduction pays on long lines: four lines of 10^6 samples
drew in 1.64 s against savefig's 1.93 s (the reduction itself about 0.1 s per 10^6 samples).

The PNG itself is written here (:func:`encode_png`), not by Pillow as ``savefig`` does: Pillow
picks a PNG filter row by row and compresses at zlib level 6, 56 ms a figure on the shipped
pages, which is more than the PNG needs. A report figure is mostly flat colour: rows left
unfiltered, at zlib level :data:`ZLIB_LEVEL`, drop the alpha channel of an opaque figure and
take 10 ms, and the file is 10 % smaller (the 28 figures of ``reproduce-paper``: 1.57 against
0.27 CPU s, 3.85 against 3.46 MB). The pixels are the Agg canvas's, exactly.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from contextlib import contextmanager

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

#: Columns per device pixel of :func:`column_extremes`. The reduction is exact for a one-pixel
#: aliased line; an anti-aliased stroke also shades by *where* in its pixel column it passes and
#: how often it crosses, so the columns are narrower than a pixel. Measured on a chattering torque
#: and a chirp (tests/test_raster.py) at 1, 2, 4, 8 columns a pixel: pixels off by more than 32
#: of 255 levels 4.8 %, 1.0 %, 0.17 %, 0.001 %; largest difference 226, 156, 80, 82 levels; samples
#: kept of 30 001: 1 873, 3 645, 6 980, 13 045. Four keeps at most 16 samples a pixel column.
SUBCOLUMNS = 4
#: A line is reduced only when the reduction keeps less than this fraction of its samples.
WORTH_IT = 0.5
#: zlib level of :func:`encode_png`: on the shipped pages' figures (unfiltered rows) levels 1, 3,
#: 6 took 0.23, 0.27, 0.65 CPU s for 3.61, 3.46, 3.25 MB; 3 is nearly 1's time at 6's size.
ZLIB_LEVEL = 3
_SOLID = ("-", "solid")
_NO_MARKER = (None, "None", "none", "", " ")


def column_extremes(px: np.ndarray, y: np.ndarray, subcolumns: int = SUBCOLUMNS) -> np.ndarray:
    """Indices (ascending) of the samples that cross the same pixel columns, over the same
    spans, as the whole polyline (an anti-aliased drawing of them: see :data:`SUBCOLUMNS`).

    ``px`` is each sample's horizontal position in device pixels (any order: a time series, a
    phase portrait), ``y`` its vertical value (data or pixels: only its order within a run is
    used). A *run* is a maximal stretch of consecutive finite samples inside one column
    ``floor(px * subcolumns)`` (``subcolumns`` columns per pixel); of each run the first, the
    last, the lowest and the highest sample are kept. A non-finite sample (a gap in the line)
    is kept and ends the run before it.
    """
    px = np.asarray(px, dtype=float)
    y = np.asarray(y, dtype=float)
    n = px.size
    if n <= 4:
        return np.arange(n)
    finite = np.isfinite(px) & np.isfinite(y)
    gaps = not finite.all()
    col = np.floor((np.where(finite, px, 0.0) if gaps else px) * subcolumns)
    starts_run = np.empty(n, dtype=bool)
    starts_run[0] = True
    np.not_equal(col[1:], col[:-1], out=starts_run[1:])
    if gaps:
        starts_run[1:] |= ~finite[1:] | ~finite[:-1]
        y = np.where(finite, y, 0.0)  # a non-finite sample is a run of its own, kept as its first
    first = np.flatnonzero(starts_run)
    last = np.r_[first[1:] - 1, n - 1]
    length = np.diff(np.r_[first, n])
    keep = [first, last]
    for extreme in (np.minimum, np.maximum):
        at = np.flatnonzero(y == np.repeat(extreme.reduceat(y, first), length))  # O(n), no sort
        run = np.searchsorted(first, at, side="right")
        keep.append(at[np.r_[True, run[1:] != run[:-1]]])  # the first such sample of each run
    return np.unique(np.concatenate(keep))


def _reducible(line: Line2D) -> bool:
    return (line.get_visible() and line.get_linestyle() in _SOLID and line.get_marker() in _NO_MARKER
            and line.get_drawstyle() == "default" and not line.get_path_effects()
            and line.get_sketch_params() is None and len(line.get_xydata()) > 8)


def _pixel_x(ax: Axes, line: Line2D, xy: np.ndarray) -> np.ndarray:
    """Device x [px] of each sample: on a linear x axis of a plain axes, a line in data
    coordinates maps x affinely (two points give the map); else through the line's transform.
    (Only the order of y within a run matters, so y stays in data units: any scale is monotonic.)"""
    if line.get_transform() is ax.transData and ax.name == "rectilinear" and ax.get_xscale() == "linear":
        (p0, _), (p1, _) = (ax.transLimits + ax.transAxes).transform([[0.0, 0.0], [1.0, 0.0]])
        return p0 + (p1 - p0) * xy[:, 0]
    return line.get_transform().transform(xy)[:, 0]


@contextmanager
def reduced_lines(fig: Figure) -> Iterator[int]:
    """Within the block, every plain line of the laid-out ``fig`` holds only the samples of
    :func:`column_extremes` in the pixel columns of ``fig``'s current size and dpi; the full data
    is put back after. Yields the number of lines reduced. Lay the figure out first (its axes'
    positions and limits must be final), on an Agg canvas (as :func:`png_bytes` does)."""
    saved: list[tuple[Line2D, object, object]] = []
    try:
        for ax in fig.axes:
            locator = ax.get_axes_locator()
            # an equal-aspect axes settles its limits here, as its draw does
            ax.apply_aspect(locator(ax, fig.canvas.get_renderer()) if locator else None)
            ax.viewLim  # noqa: B018 (reading it applies pending autoscaling)
            for line in ax.get_lines():
                if not _reducible(line):
                    continue
                xy = line.get_xydata()
                keep = column_extremes(_pixel_x(ax, line, xy), xy[:, 1])
                if keep.size >= WORTH_IT * len(xy):
                    continue
                x0, y0 = line.get_xdata(orig=True), line.get_ydata(orig=True)
                saved.append((line, x0, y0))
                line.set_data(np.asarray(x0)[keep], np.asarray(y0)[keep])
        yield len(saved)
    finally:
        for line, x0, y0 in saved:
            line.set_data(x0, y0)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind)))


def encode_png(rgba: np.ndarray, dpi: float | None = None) -> bytes:
    """An 8-bit RGBA image (rows top to bottom, shape (height, width, 4)) as PNG: RGB when every
    pixel is opaque, RGBA otherwise; rows unfiltered (PNG filter type 0), zlib at
    :data:`ZLIB_LEVEL`; ``dpi`` [dots per inch] recorded in a pHYs chunk (pixels per metre)."""
    rgba = np.asarray(rgba)
    if rgba.dtype != np.uint8 or rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"encode_png wants an (height, width, 4) uint8 array, not {rgba.dtype} "
                         f"{rgba.shape}")
    height, width = rgba.shape[:2]
    opaque = bool(np.all(rgba[..., 3] == 255))
    pixels = rgba[..., :3] if opaque else rgba
    rows = np.empty((height, 1 + width * pixels.shape[2]), dtype=np.uint8)
    rows[:, 0] = 0  # filter type 0 (none) for every row
    rows[:, 1:] = pixels.reshape(height, -1)
    header = struct.pack(">IIBBBBB", width, height, 8, 2 if opaque else 6, 0, 0, 0)
    parts = [b"\x89PNG\r\n\x1a\n", _chunk(b"IHDR", header)]
    if dpi is not None:
        per_metre = round(dpi / 0.0254)
        parts.append(_chunk(b"pHYs", struct.pack(">IIB", per_metre, per_metre, 1)))
    parts += [_chunk(b"IDAT", zlib.compress(rows.tobytes(), ZLIB_LEVEL)), _chunk(b"IEND", b"")]
    return b"".join(parts)


def _drawn_png(fig: Figure, dpi: float) -> bytes:
    """What ``fig.savefig(format="png", dpi=dpi)`` draws (on the Agg canvas ``fig`` has, at
    ``fig.dpi == dpi``, no layout engine left to run), written by :func:`encode_png`."""
    fig.canvas.draw()
    return encode_png(np.asarray(fig.canvas.buffer_rgba()), dpi)


def png_bytes(fig: Figure, dpi: float, reduce: bool = True) -> bytes:
    """``fig`` as PNG at ``dpi``: laid out once at that dpi, drawn once, dense lines reduced
    (:func:`reduced_lines`) unless ``reduce`` is false, written by :func:`encode_png`. ``fig`` is
    left as it was (its dpi, canvas, layout engine and line data)."""
    engine, canvas, fig_dpi = fig.get_layout_engine(), fig.canvas, fig.dpi
    FigureCanvasAgg(fig)
    try:
        fig.dpi = dpi
        if engine is not None:
            engine.execute(fig)  # what savefig's first, undrawn pass would do
            with matplotlib.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
                fig.set_layout_engine(None)  # no engine: savefig draws once
        if reduce:
            with reduced_lines(fig):
                return _drawn_png(fig, dpi)
        return _drawn_png(fig, dpi)
    finally:
        if engine is not None:
            fig.set_layout_engine(engine)
        fig.dpi = fig_dpi
        fig.set_canvas(canvas)
