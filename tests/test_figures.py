"""The report figures as drawn: at most the card's width, no text under 8 pt (11 CSS px at
display size), legends above the panels (none on an axes), and long dense runs as envelopes."""

from __future__ import annotations

from pathlib import Path

import matplotlib.figure
import numpy as np
import pytest
from matplotlib.text import Text

from twbr_cli.report import figures, figures_closed

ROOT = Path(__file__).resolve().parents[1]


def _check(fig) -> None:
    fig.draw_without_rendering()  # lays out and makes the tick labels
    w, _ = fig.get_size_inches()
    assert w <= figures.WIDE + 1e-9
    sizes = [t.get_fontsize() for t in fig.findobj(Text) if t.get_text().strip() and t.get_visible()]
    assert sizes and min(sizes) >= figures.MIN_FONT_PT
    assert all(ax.get_legend() is None for ax in fig.axes)  # legends sit above, off the data
    assert fig.legends, "a figure legend"


@pytest.mark.slow
@pytest.mark.xdist_group("paper-open-loop")
def test_open_loop_figures(shipped_run):
    res = shipped_run("paper-open-loop")
    for make in (figures.fig4_path, figures.fig5_panels, figures.fig5_zoom, figures.fig6_energy,
                 figures.contact_figure):
        _check(make(res.cases))
    fig = figures.fig5_panels(res.cases)
    # (g) gamma over 100 s swings ~100 times: drawn as an envelope, labelled so
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("envelope" in s for s in labels)


@pytest.mark.slow
@pytest.mark.xdist_group("paper-closed-loop")
def test_closed_loop_figures(shipped_run):
    res = shipped_run("paper-closed-loop")
    for make in figures_closed.FIGURES.values():
        _check(make(res.cases))
    fig = figures_closed.fig_torques(res.cases)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("moving mean" in s for s in labels) and any("range of every control sample" in s for s in labels)


def test_dense_line_envelope_only_for_fast_oscillation():
    t = np.linspace(0, 100, 10_001)
    fast, slow = np.sin(2 * np.pi * t), np.sin(2 * np.pi * t / 50)
    assert figures.is_dense(t, fast, 300) and not figures.is_dense(t, slow, 300)
    assert not figures.is_dense(t, 65.38 + 1e-9 * fast, 300)  # flat to a part in a million
    ax = matplotlib.figure.Figure().add_subplot()
    figures.dense_line(ax, t, fast, 300, color="k", label="fast")
    (lo_line, hi_line) = ax.lines
    assert np.min(hi_line.get_ydata()) > 0.95 and np.max(lo_line.get_ydata()) < -0.95
    assert ax.get_legend_handles_labels()[1] == ["fast (min–max envelope)"]


def test_embedded_figure_carries_its_display_size():
    fig = matplotlib.figure.Figure(figsize=(6.4, 4.0))
    fig.add_subplot().plot([0, 1], [0, 1])
    out = figures.embed(fig)
    assert out.startswith("data:image/png;base64,") and (out.width, out.height) == (640, 400)


def test_matplotlibs_own_fonts_are_used_whatever_its_font_cache_lists() -> None:
    """A font cache written while matplotlib was half installed lists the system's fonts only:
    the figures then drew mathtext in a fallback font and logged "findfont: ... not found" for
    each family. register_bundled_fonts adds matplotlib's own fonts that a manager lacks."""
    from matplotlib import font_manager

    stale = font_manager.FontManager.__new__(font_manager.FontManager)  # a cache with nothing in it
    stale.ttflist, stale.afmlist = [], []
    added = figures.register_bundled_fonts(stale)
    assert {"DejaVuSans.ttf", "STIXGeneral.ttf", "cmr10.ttf", "cmmi10.ttf"} <= set(added)
    assert {font.name for font in stale.ttflist} >= {"DejaVu Sans", "STIXGeneral", "cmr10"}
    assert figures.register_bundled_fonts(stale) == []  # once is enough
    # the manager the figures use knows them (importing the figures module saw to it)
    found = font_manager.fontManager.findfont(font_manager.FontProperties(family="STIXGeneral"),
                                              fallback_to_default=False)
    assert Path(found).name.startswith("STIXGeneral")


def test_up_to_sixteen_cases_of_one_model_are_told_apart() -> None:
    """Ten MM cases were drawn in four line styles of one blue: MM1, MM5 and MM9 looked the same."""
    from types import SimpleNamespace

    from twbr_cli.dynamics.models import Model

    results = [SimpleNamespace(case_id=f"MM{i}", model=Model.MODIFIED) for i in range(16)]
    looks = [(s["color"], s["linestyle"]) for s in figures._style(results)]
    assert len(set(looks)) == 16
    assert looks[0] == (figures.MODEL_COLOURS[Model.MODIFIED], "-")  # the first four as before


def test_a_legend_of_long_case_ids_stays_on_the_figure() -> None:
    """Case ids of 48-92 characters ran the figure legend off the image (three of eight cases
    gone, two cut): the columns follow the labels' length and a label too long is wrapped."""
    fig = figures._new(6.4, 5.6)
    ax = fig.subplots()
    for i in range(8):
        ax.plot([0, 1], [0, i], label=f"case-{i}-" + "with-a-very-long-identifier-" * 3 + f"{i}")
    figures.legend_above(fig)
    fig.draw_without_rendering()
    (legend,) = fig.legends
    box, frame = legend.get_window_extent(), fig.bbox
    assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1 + 1
    assert len(legend.get_texts()) == 8


def test_the_torque_figure_tells_every_driven_case_apart() -> None:
    """Three driven MM cases had one blue each in the torque figure (line styles there mean tau1
    and tau2), panel (c) had no legend and the legends of (a) and (b) covered the data."""
    from types import SimpleNamespace

    from twbr_cli.dynamics.models import Model

    t = np.linspace(0, 1, 50)

    def case(cid: str, model: Model, k: float) -> SimpleNamespace:
        extra = {"tau1": k * t, "tau2": -k * t, "work": k * t**2}
        return SimpleNamespace(case_id=cid, model=model, t=t, energy_series=1.0 + k * t**2 + 1e-9 * t,
                               trajectory=SimpleNamespace(extra=extra))

    fig = figures.torque_figure([case("a", Model.MODIFIED, 1), case("b", Model.MODIFIED, 2),
                                 case("c", Model.MODIFIED, 3), case("d", Model.CONVENTIONAL, 4)])
    _check(fig)
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["a (MM)", "b (MM)", "c (MM)", "d (CM)"]
    colours = {line.get_color() for line in fig.axes[0].get_lines()}
    assert len(colours) == 4


def test_a_run_no_longer_than_the_close_up_has_one_row_of_chatter_panels() -> None:
    """A 1 s closed loop drew 'whole run' and 'first 1 s' panels that repeated each other."""
    from twbr_cli.config.scenario import parse_scenario
    from twbr_cli.run.scenario import run_scenario

    text = """\
name: short-loop
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.2, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: T_END, sample_dt: 0.01}
controller: {model: modified, theta_dot_d: 1}
cases:
  - {id: SMC, kind: closed_loop, model: modified}
"""
    for t_end, n_axes in (("0.5", 2), ("2.5", 4)):
        cases = list(run_scenario(parse_scenario(text.replace("T_END", t_end))).cases)
        fig = figures_closed.fig_torques(cases)
        assert len(fig.axes) == n_axes and figures_closed.chatter_one_row(cases) == (n_axes == 2)
        assert fig.axes[0].get_title(loc="left").endswith("whole run")
