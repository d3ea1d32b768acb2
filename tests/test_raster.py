"""Figures to PNG (twbr_cli.report.raster): drawn once, the same pixels as savefig; dense lines
reduced to their per-column extremes, drawn (nearly) the same as the full lines."""

from __future__ import annotations

import io

import matplotlib
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from twbr_cli.report import figures, raster


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _lay_out(fig: Figure) -> None:
    fig.set_dpi(figures.PNG_DPI)
    FigureCanvasAgg(fig)
    fig.get_layout_engine().execute(fig)


def _nasty() -> Figure:
    """A report-sized figure of what reduction can get wrong: a chattering held torque with
    noise, a chirp up to several periods a pixel, a decaying signal with a gap on a log axis,
    and a curve that is not a function of x."""
    rng = np.random.default_rng(12)
    t = np.linspace(0.0, 30.0, 30_001)
    held = np.repeat(np.sign(rng.standard_normal(3_001)), 10)[: t.size]  # switches every 10 samples
    torque = 0.3 * held + 0.02 * np.sin(2 * np.pi * 0.2 * t) + 0.01 * rng.standard_normal(t.size)
    chirp = np.sin(2 * np.pi * (0.05 + 0.5 * t) * t)
    gap = np.cos(2 * np.pi * 3 * t) * np.exp(-t / 10)
    gap[12_000:12_500] = np.nan
    fig = Figure(figsize=(figures.WIDE, 4.2), dpi=100, layout="constrained")
    a, b = fig.subplots(1, 2)
    a.plot(t, torque, linewidth=0.8, color="#1b6ca8", label="chattering torque")
    a.plot(t, chirp, linewidth=0.9, color="#d95f02", label="chirp")
    b.plot(t, np.abs(gap) + 1e-8, linewidth=0.7, color="#1b6ca8", label="decaying, with a gap")
    b.plot(15 + 15 * chirp[::-1], t, linewidth=0.5, color="k", label="not a function of x")
    b.set_yscale("log")
    figures.legend_above(fig)
    return fig


def test_column_extremes_keeps_each_runs_first_last_min_max():
    rng = np.random.default_rng(3)
    px = np.sort(rng.uniform(0, 40, 5_000))
    y = rng.standard_normal(px.size)
    y[1_000] = np.nan
    keep = raster.column_extremes(px, y, subcolumns=1)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] == px.size - 1
    assert 1_000 in keep  # the gap stays a gap
    assert keep.size <= 4 * 42 + 3
    col = np.floor(px)
    for c in np.unique(col):
        for part in (np.flatnonzero((col == c) & (np.arange(px.size) < 1_000)),
                     np.flatnonzero((col == c) & (np.arange(px.size) > 1_000))):
            if part.size == 0:
                continue
            kept = np.intersect1d(part, keep)
            assert part[0] in kept and part[-1] in kept
            assert y[kept].min() == y[part].min() and y[kept].max() == y[part].max()


def test_column_extremes_of_any_path_and_of_few_samples():
    # a path that revisits columns (a phase portrait): each visit is a run of its own
    px = np.r_[np.linspace(0, 10, 500), np.linspace(10, 0, 500)]
    y = np.sin(np.linspace(0, 60, 1_000))
    keep = raster.column_extremes(px, y, subcolumns=1)
    assert set(np.flatnonzero(np.diff(np.floor(px)) != 0)) <= set(keep)  # every column's exit
    assert raster.column_extremes(px[:3], y[:3]).tolist() == [0, 1, 2]
    # finer columns keep more: four per pixel keep at least what one does
    assert set(keep) <= set(raster.column_extremes(px, y, subcolumns=4))


def test_png_bytes_draws_once_what_savefig_draws():
    fig = _nasty()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=figures.PNG_DPI)
    engine, line = fig.get_layout_engine(), fig.axes[0].lines[0]
    once = raster.png_bytes(fig, figures.PNG_DPI, reduce=False)
    assert np.array_equal(_pixels(once), _pixels(buf.getvalue()))
    assert Image.open(io.BytesIO(once)).mode == "RGB"  # a report figure is opaque: no alpha written
    # the figure is left as it was (dpi, layout engine, full data)
    assert fig.dpi == 100 and fig.get_layout_engine() is engine and len(line.get_xdata()) == 30_001
    raster.png_bytes(fig, figures.PNG_DPI)
    assert len(line.get_xdata()) == 30_001


@pytest.mark.parametrize("simplify", [pytest.param(False, marks=pytest.mark.slow), True])
def test_reduced_drawing_matches_the_full_one(simplify):
    """The nasty figure at the report's size and dpi, full and reduced, with matplotlib's path
    simplification as the pages draw (on) and off. Measured (matplotlib 3.11; on / off): pixels
    that differ at all 8.8 % / 7.7 %, nearly all by a few levels of anti-aliasing; by more than
    32 of 255 levels 0.17 % / 0.12 %; largest difference 80 / 120 levels, a faint pixel shaded
    fainter or darker, never a pixel turned on or off outright. Bounds: 12 %, 0.4 %, 160."""
    fig = _nasty()
    with matplotlib.rc_context({"path.simplify": simplify}):
        full = _pixels(raster.png_bytes(fig, figures.PNG_DPI, reduce=False))
        _lay_out(fig)
        with raster.reduced_lines(fig) as n:
            kept = [len(ln.get_xdata()) for ax in fig.axes for ln in ax.lines]
        fig.set_dpi(100)
        reduced = _pixels(raster.png_bytes(fig, figures.PNG_DPI))
    assert n == 3 and max(kept[:3]) < 10_000 and kept[3] == 30_001  # the vertical curve is kept whole
    d = np.abs(full - reduced).max(axis=2)
    assert full.shape == reduced.shape
    assert np.count_nonzero(d) <= 0.12 * d.size
    assert np.count_nonzero(d > 32) <= 0.004 * d.size
    assert d.max() <= 160


def test_dashed_and_marked_lines_are_not_reduced():
    t = np.linspace(0, 10, 20_001)
    fig = Figure(figsize=(6, 3), layout="constrained")
    ax = fig.add_subplot()
    dashed, = ax.plot(t, np.sin(40 * t), "--")
    marked, = ax.plot(t, np.cos(40 * t), marker=".")
    solid, = ax.plot(t, np.sin(41 * t))
    _lay_out(fig)
    with raster.reduced_lines(fig) as n:
        assert n == 1
        assert len(dashed.get_xdata()) == len(marked.get_xdata()) == 20_001
        assert len(solid.get_xdata()) < 20_001 * raster.WORTH_IT
    assert len(solid.get_xdata()) == 20_001


@pytest.mark.parametrize("alpha", [255, 128])
def test_encode_png_is_a_png_of_exactly_the_pixels(alpha):
    """The writer's PNG, read back by Pillow: the same pixels, RGB for an opaque image (its
    alpha was all 255) and RGBA otherwise, the dpi in its pHYs chunk."""
    rng = np.random.default_rng(5)
    rgba = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    rgba[..., 3] = 255
    rgba[:5, :7, 3] = alpha
    image = Image.open(io.BytesIO(raster.encode_png(rgba, dpi=110)))
    image.load()  # decoding checks every chunk's CRC and the zlib stream
    assert image.size == (53, 37) and image.mode == ("RGB" if alpha == 255 else "RGBA")
    back = np.asarray(image)
    assert np.array_equal(back, rgba[..., :3] if alpha == 255 else rgba)
    assert image.info["dpi"] == pytest.approx((110, 110), abs=0.01)
    with pytest.raises(ValueError, match="uint8"):
        raster.encode_png(rgba.astype(float))

