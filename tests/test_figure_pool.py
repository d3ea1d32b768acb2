"""The figure pool (twbr_cli/report/pool.py): a page drawn on worker processes carries the same
PNG bytes as one drawn in process, an error while drawing in a worker is the serial path's
error, ``TWBR_SERIAL_FIGURES=1`` draws in process, and no worker outlives its block."""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import signal
from pathlib import Path

import pytest
from matplotlib.figure import Figure

from twbr_cli.config.scenario import load_scenario
from twbr_cli.report import figures, pool
from twbr_cli.run.scenario import run_scenario

ROOT = Path(__file__).resolve().parents[1]

needs_fork = pytest.mark.skipif(not pool.parallel_possible(), reason="no fork start method, or forced serial")


def _short_paper_study():
    """The shipped open-loop paper study, 1 s instead of 100 s (the same figures, drawn faster)."""
    s = load_scenario(ROOT / "scenarios" / "paper-open-loop.yaml")
    short = dataclasses.replace(s.settings, t_end=1.0)
    s = dataclasses.replace(s, settings=short,
                            cases=tuple(dataclasses.replace(c, settings=short) for c in s.cases))
    return run_scenario(s)


def _small_figure() -> Figure:
    """A fresh figure each call (a figure laid out once lays out slightly otherwise again)."""
    fig = Figure(figsize=(2, 1), layout="constrained")
    fig.add_subplot().plot([0, 1], [1, 0])
    return fig


def _bad_figure() -> Figure:
    fig = Figure(figsize=(2, 1), layout="constrained")
    fig.add_subplot().set_title(r"$\frac{$")  # unbalanced mathtext: fails when drawn
    return fig


@needs_fork
def test_study_figures_drawn_on_workers_have_the_serial_bytes() -> None:
    cases = _short_paper_study().cases
    makers = (figures.fig4_path, figures.fig6_energy, figures.contact_figure)  # the lighter ones
    serial = [figures.embed(make(cases)) for make in makers]
    with pool.figure_pool(workers=2):
        parallel = figures.collect({make.__name__: figures.draw(make(cases)) for make in makers})
        started = pool._active.executor is not None
        processes = list(pool._active.executor._processes.values()) if started else []
    assert started, "the figures went to the workers"
    assert list(parallel.values()) == serial and all(s.startswith("data:image/png") for s in serial)
    assert [(p.width, p.height) for p in parallel.values()] == [(s.width, s.height) for s in serial]
    assert processes and not any(p.is_alive() for p in processes)  # stopped with the block


@needs_fork
def test_worker_error_is_the_serial_error() -> None:
    with pytest.raises(ValueError) as serial:
        figures.embed(_bad_figure())
    with pytest.raises(ValueError) as parallel, pool.figure_pool(workers=2):
        drawn = [figures.draw(_bad_figure()), figures.draw(_bad_figure())]
        assert pool._active.executor is not None
        figures.collect(drawn)
    assert str(parallel.value) == str(serial.value)
    assert pool._active is None  # the block ended on the error, its pool with it


def test_env_var_draws_in_process(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(pool.SERIAL_ENV, "1")
    assert not pool.parallel_possible()
    with pool.figure_pool(workers=2):
        assert pool._active is None
        drawn = [figures.draw(_small_figure()), figures.draw(_small_figure())]
        assert all(d._drawing._png is not None for d in drawn)  # drawn already, here
        assert figures.collect(drawn) == [figures.embed(_small_figure())] * 2


@needs_fork
def test_lone_figure_drawn_in_process() -> None:
    with pool.figure_pool(workers=2):
        one = figures.collect({"only": figures.draw(_small_figure())})
        assert pool._active.executor is None  # no process started for one figure
    assert one == {"only": figures.embed(_small_figure())} and one["only"].width == 200


_BUILT: list[int] = []


def _small_made() -> Figure:
    """:func:`_small_figure`, noting the process that built it."""
    _BUILT.append(os.getpid())
    return _small_figure()


@needs_fork
def test_figures_the_workers_build_have_the_serial_bytes_and_sizes() -> None:
    """A page's figures given as the functions that build them: built and drawn by the workers
    (this process builds none), the PNGs and sizes of building and drawing here, the batch's
    workers gone with the block."""
    cases = _short_paper_study().cases
    makers = (figures.fig4_path, figures.fig6_energy, figures.contact_figure)
    serial = [figures.embed(make(cases)) for make in makers]
    _BUILT.clear()
    with pool.figure_pool(workers=2):
        pending = [figures.draw(lambda make=make: (_BUILT.append(os.getpid()), make(cases))[1]) for make in makers]
        assert not pool._active.batches, "nothing forked before a PNG is asked for"
        made = figures.collect(pending)
        assert len(pool._active.batches) == 1 and pool._active.executor is None  # nothing pickled
    assert _BUILT == [], "built in the workers, not here"
    assert made == serial and [(m.width, m.height) for m in made] == [(s.width, s.height) for s in serial]
    assert multiprocessing.active_children() == []  # the batch's workers ended with the block


@needs_fork
def test_start_drawing_forks_the_batch_before_the_page_collects_it() -> None:
    """A page that calls start_drawing() once its figures are submitted has them drawing while
    it computes the rest: the batch is forked then, each figure already on a worker, and
    collecting gives the bytes of drawing them here; start_drawing() with nothing waiting (or
    outside a pool) does nothing."""
    cases = _short_paper_study().cases
    serial = [figures.embed(figures.fig4_path(cases)), figures.embed(figures.fig6_energy(cases))]
    figures.start_drawing()  # no pool: nothing to do
    with pool.figure_pool(workers=2):
        pending = [figures.draw(lambda: figures.fig4_path(cases)), figures.draw(lambda: figures.fig6_energy(cases))]
        figures.start_drawing()
        assert len(pool._active.batches) == 1 and all(p._drawing._future is not None for p in pending)
        figures.start_drawing()  # again: no second batch
        assert len(pool._active.batches) == 1
        assert figures.collect(pending) == serial
    assert multiprocessing.active_children() == []


@needs_fork
def test_a_lone_figure_to_build_is_built_here() -> None:
    _BUILT.clear()
    with pool.figure_pool(workers=2):
        one = figures.collect(figures.draw(_small_made))
        assert not pool._active.batches
    assert _BUILT == [os.getpid()] and one == figures.embed(_small_figure()) and one.width == 200


@needs_fork
def test_a_figure_the_workers_fail_to_build_is_the_serial_error() -> None:
    with pytest.raises(ValueError) as serial:
        figures.embed(_bad_figure())
    with pytest.raises(ValueError) as parallel, pool.figure_pool(workers=2):
        figures.collect([figures.draw(_bad_figure), figures.draw(_small_made)])
    assert str(parallel.value) == str(serial.value) and pool._active is None


def test_figures_to_build_outside_a_pool_are_built_here() -> None:
    _BUILT.clear()
    made = figures.collect([figures.draw(_small_made), figures.draw(_small_made, "svg")])
    assert _BUILT == [os.getpid()] * 2
    assert made[0] == figures.embed(_small_figure()) and made[1].startswith("<svg") and made[1].width == 200


def _stop_signalled(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """``_Pool.close`` with a SIGINT arriving in its middle; returns what happened, in order."""
    real, seen = pool._Pool.close, []

    def close(self) -> None:
        os.kill(os.getpid(), signal.SIGINT)
        seen.append("signalled")
        real(self)
        seen.append("stopped")

    monkeypatch.setattr(pool._Pool, "close", close)
    return seen


@needs_fork
def test_a_signal_while_the_workers_stop_comes_after_they_have_stopped(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _stop_signalled(monkeypatch)
    with pytest.raises(KeyboardInterrupt), pool.figure_pool(workers=2):
        pool.submit(_small_figure(), 50), pool.submit(_small_figure(), 50)
        executor = pool._active.executor
    assert seen == ["signalled", "stopped"] and executor._shutdown_thread and pool._active is None


@needs_fork
def test_a_signal_while_the_workers_stop_after_an_error_leaves_the_error(monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _stop_signalled(monkeypatch)
    with pytest.raises(ValueError, match="the block's own"), pool.figure_pool(workers=2):
        pool.submit(_small_figure(), 50), pool.submit(_small_figure(), 50)
        raise ValueError("the block's own")
    assert seen == ["signalled", "stopped"]


def test_closed_loop_pages_draw_every_figure_once() -> None:
    """The closed-loop page's costliest-first order names each of its figures exactly once."""
    from twbr_cli.report.figures_closed import DRAW_ORDER, FIGURES

    assert sorted(DRAW_ORDER) == sorted(FIGURES)


@needs_fork
def test_an_interrupted_page_leaves_no_figure_worker_behind() -> None:
    """Ctrl-C while a page's workers build and draw its figures: the block ends with the
    interruption, and every worker of the batch is gone with it."""
    with pytest.raises(KeyboardInterrupt), pool.figure_pool(workers=2):
        pending = [figures.draw(_small_made) for _ in range(4)]
        pool._active.dispatch()
        assert multiprocessing.active_children(), "the batch's workers run"
        raise KeyboardInterrupt
    assert pending and pool._active is None and multiprocessing.active_children() == []
