"""Time spent drawing the report figures.

    .venv/bin/python benchmarks/bench_figures.py figures scenarios/paper-open-loop.yaml [--repeat 3]
    .venv/bin/python benchmarks/bench_figures.py layout scenarios/paper-open-loop.yaml [--repeat 3]
    .venv/bin/python benchmarks/bench_figures.py cmd run scenarios/paper-open-loop.yaml
    .venv/bin/python benchmarks/bench_figures.py cmd reproduce-paper --scenarios scenarios

``figures``: runs the scenario once (nothing written), then draws each figure of its page both
ways, interleaved, best of ``--repeat``: as ``savefig(format="png", dpi=PNG_DPI)`` draws it
(lays the figure out in an undrawn pass, then draws it, every sample of every line) and as
:func:`twbr_cli.report.raster.png_bytes` does (laid out once, drawn once, dense lines reduced),
and says whether the two PNGs have the same pixels.

``layout``: what the constrained layout costs. Each figure drawn as the reports draw it
(:func:`twbr_cli.report.raster.png_bytes`: laid out, then drawn) against the same figure built
again with the axes placed where that layout put them and no layout engine (drawn only): the
second is the most any cheaper layout could save. Most of what the layout's passes do (creating
the ticks, laying out and measuring their labels, parsing mathtext) is work the draw needs
anyway, and then finds done.

``cmd``: runs a ``twbr`` command in this process and reports the time in ``Figure.savefig``
and in rendering the study pages (figures built, laid out, drawn, embedded, and the template).
"""

from __future__ import annotations

import argparse
import io
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from twbr_cli.api import run_scenario  # noqa: E402
from twbr_cli.kinds import kind_of  # noqa: E402
from twbr_cli.report import figures, raster  # noqa: E402
from twbr_cli.run import scenario as run_module  # noqa: E402


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def bench_figures(path: str, repeat: int) -> None:
    study = run_scenario(path)
    cases = list(study.result.cases)
    makers = dict(kind_of(cases[0].case).figures)
    print(f"{path}: {len(cases)} cases, {max(c.t.size for c in cases)} samples a case, "
          f"PNG at {figures.PNG_DPI} dpi, best of {repeat}")
    print(f"{'figure':14s} {'build':>7s} {'savefig':>8s} {'png_bytes':>10s}  pixels")
    total = np.zeros(3)
    for key, make in makers.items():
        best = np.full(3, np.inf)
        for _ in range(repeat):
            t0 = time.perf_counter()
            fig = make(cases)
            t1 = time.perf_counter()
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=figures.PNG_DPI)
            t2 = time.perf_counter()
            new = raster.png_bytes(make(cases), figures.PNG_DPI)
            t3 = time.perf_counter()
            best = np.minimum(best, [t1 - t0, t2 - t1, t3 - t2])
        d = np.abs(_pixels(buf.getvalue()) - _pixels(new)).max(axis=2)
        same = "identical" if not d.any() else f"{np.count_nonzero(d)} differ (max {d.max()}/255)"
        print(f"{key:14s} {best[0]:7.3f} {best[1]:8.3f} {best[2]:10.3f}  {same}")
        total += best
    print(f"{'total':14s} {total[0]:7.3f} {total[1]:8.3f} {total[2]:10.3f}  "
          f"(build + draw: {total[0] + total[1]:.2f} s -> {total[0] + total[2]:.2f} s)")


def _fixed_positions(make, cases) -> list:
    """The axes' positions the constrained layout gives ``make(cases)`` at the reports' dpi."""
    fig = make(cases)
    FigureCanvasAgg(fig)
    fig.dpi = figures.PNG_DPI
    fig.get_layout_engine().execute(fig)
    return [ax.get_position().frozen() for ax in fig.axes]


def _drawn_at(make, cases, positions) -> bytes:
    """``make(cases)`` drawn with its axes at ``positions`` and no layout engine."""
    fig = make(cases)
    fig.set_layout_engine(None)
    for ax, pos in zip(fig.axes, positions):
        ax.set_position(pos)
    return raster.png_bytes(fig, figures.PNG_DPI)


def bench_layout(path: str, repeat: int) -> None:
    study = run_scenario(path)
    cases = list(study.result.cases)
    makers = dict(kind_of(cases[0].case).figures)
    print(f"{path}: CPU seconds a figure (build, lay out, draw, encode), best of {repeat}")
    print(f"{'figure':14s} {'laid out':>9s} {'fixed':>7s}  ratio")
    total = np.zeros(2)
    for key, make in makers.items():
        positions = _fixed_positions(make, cases)
        best = np.full(2, np.inf)
        for _ in range(repeat):
            t0 = time.process_time()
            raster.png_bytes(make(cases), figures.PNG_DPI)
            t1 = time.process_time()
            _drawn_at(make, cases, positions)
            t2 = time.process_time()
            best = np.minimum(best, [t1 - t0, t2 - t1])
        total += best
        print(f"{key:14s} {best[0]:9.3f} {best[1]:7.3f}  {best[1] / best[0]:.2f}")
    print(f"{'total':14s} {total[0]:9.3f} {total[1]:7.3f}  {total[1] / total[0]:.2f}")


def bench_command(argv: list[str]) -> None:
    saves: list[float] = []
    pages: list[float] = []
    save, render = Figure.savefig, run_module.render_scenario

    def timed_save(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return save(self, *args, **kwargs)
        finally:
            saves.append(time.perf_counter() - t0)

    def timed_render(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return render(*args, **kwargs)
        finally:
            pages.append(time.perf_counter() - t0)

    Figure.savefig, run_module.render_scenario = timed_save, timed_render
    from twbr_cli import cli

    if "--out" not in argv:
        argv = [*argv, "--out", tempfile.mkdtemp(prefix="twbr-bench-figures-")]
    sys.argv = ["twbr", *argv, "--quiet"]
    t0 = time.perf_counter()
    cli.handle_signals()
    try:
        cli.app()  # not cli.main(): that ends the process (process.exit_promptly) before the print below
    except SystemExit:
        pass
    total = time.perf_counter() - t0
    print(f"twbr {' '.join(argv)}: {total:.2f} s in-process; study pages: {len(pages)}, {sum(pages):.2f} s "
          f"(figures + templates); savefig: {len(saves)} calls, {sum(saves):.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="what", required=True)
    f = sub.add_parser("figures")
    f.add_argument("scenario")
    f.add_argument("--repeat", type=int, default=3)
    lay = sub.add_parser("layout")
    lay.add_argument("scenario")
    lay.add_argument("--repeat", type=int, default=3)
    c = sub.add_parser("cmd")
    c.add_argument("argv", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    if args.what == "figures":
        bench_figures(args.scenario, args.repeat)
    elif args.what == "layout":
        bench_layout(args.scenario, args.repeat)
    else:
        bench_command(args.argv)


if __name__ == "__main__":
    main()
