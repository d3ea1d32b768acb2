"""A page's figures drawn to PNG on a few worker processes, the same bytes as drawn in process.

Drawing is most of what a report costs once the simulations are compiled (the open-loop page's
six figures about 2.9 s of a 4.2 s run: constrained layout and the Agg draw,
:func:`twbr_cli.report.raster.png_bytes`), and it is serial: one figure after another on one
core. Within :func:`figure_pool` (the CLI holds one for each command that writes reports),
:func:`submit` pickles the figure (matplotlib figures pickle, lines, texts, layout engine and
all), hands it to a worker forked from this process (matplotlib already imported there) that
unpickles it and returns its :func:`~twbr_cli.report.raster.png_bytes`; the caller goes on
building the next figure meanwhile, and :meth:`Drawing.result` waits for the bytes. A figure
drawn in a worker is byte for byte the one drawn here (tests/test_figure_pool.py).

A page that needs nothing of its figures here submits the function that builds each one instead
(``make() -> Figure``; the study pages do). Those are built by the workers too: at the first of
their PNGs asked for, workers are forked for the batch (every such figure submitted since the
last batch), inherit what the figures are built from, build and draw them in the order given,
and send back only the PNG and the figure's size. Neither building nor pickling a figure then
holds this process up (Fig. 5's nine panels: 0.1-0.3 s to build, 6 MB pickled, up to 0.2 s to
unpickle), and every worker starts drawing the moment it is forked.

Drawn in process instead, with the same result: outside :func:`figure_pool` (library use, the
API, tests); when ``TWBR_SERIAL_FIGURES=1`` (:data:`SERIAL_ENV`); where ``fork`` is not a start
method (a fresh ``spawn`` worker would import matplotlib again, which costs more than a figure);
and a page's lone figure (the first figure is held, and the pool started only for a second).

The workers: ``min(4, usable CPUs)`` (:func:`default_workers`), started on the second figure and
kept for the command (a batch's: until the next batch), stopped when the :func:`figure_pool`
block ends, however it ends (an exception, Ctrl-C: figures not yet started are cancelled, the
ones drawing are waited for).
They leave Ctrl-C to the parent and die with it (:func:`twbr_cli.process.die_with_parent`), so a
killed ``twbr`` leaves none behind. Stopping them is not cut short by Ctrl-C, SIGTERM or SIGHUP
(:func:`twbr_cli.process.deferred_interrupts`): a signal during it is delivered after it, or
dropped when the block already ends by an exception (an interruption saying what was kept).
An error raised while drawing in a worker is raised again
from :meth:`Drawing.result`: the same exception type and arguments as the serial path (the
worker's traceback is chained as its cause).
"""

from __future__ import annotations

import os
import pickle
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from typing import TYPE_CHECKING

from ..process import deferred_interrupts, fork_available, forked_pool, usable_cpus

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Set to ``1`` to draw every figure in process (debugging, profiling, a platform where forking
#: a process that has loaded numba's or MuJoCo's threads misbehaves).
SERIAL_ENV = "TWBR_SERIAL_FIGURES"
#: Most workers, whatever the machine: a page has about seven figures.
MAX_WORKERS = 4


def default_workers() -> int:
    """Workers of a pool: the CPUs this process may use, at most :data:`MAX_WORKERS`."""
    return min(MAX_WORKERS, usable_cpus())


def parallel_possible() -> bool:
    """Whether figures may go to workers: ``fork`` available and :data:`SERIAL_ENV` not ``1``."""
    return os.environ.get(SERIAL_ENV, "") != "1" and fork_available()


def _draw(payload: bytes, dpi: float) -> bytes:
    """In a worker: the pickled figure's PNG."""
    return _raster().png_bytes(pickle.loads(payload), dpi)


def _raster():  # noqa: ANN202
    """:mod:`.raster`, imported on the first figure: it imports matplotlib (0.35-0.6 s), which a
    sweep imports only once its workers compute (:func:`twbr_cli.run.sweep.run_sweep`)."""
    from . import raster

    return raster


#: The figures a batch of workers builds (:meth:`_Pool.dispatch`), set while they are forked.
_BATCH: list[tuple[Callable[[], Figure], float]] = []


def made_png(make: Callable[[], Figure], dpi: float) -> tuple[bytes, tuple[float, float]]:
    """``make()``'s PNG and its size in inches (built and drawn here)."""
    fig = make()
    return _raster().png_bytes(fig, dpi), tuple(fig.get_size_inches())


def _draw_made(index: int) -> tuple[bytes, tuple[float, float]]:
    """In a worker of a batch: build the batch's ``index``-th figure from what the worker
    inherited at its fork, and return its PNG and size."""
    return made_png(*_BATCH[index])


class Drawing:
    """A figure's PNG, drawn now (serial), held (a page's first figure), waiting for its batch
    (a figure the workers build) or drawing in a worker. :meth:`result` is the PNG;
    :attr:`size` the figure's size in inches once known."""

    def __init__(self, pool: _Pool | None, fig: Figure | None, dpi: float,
                 future: Future | None = None, png: bytes | None = None,
                 make: Callable[[], Figure] | None = None) -> None:
        self._pool, self._fig, self._dpi, self._future, self._png = pool, fig, dpi, future, png
        self._make = make
        self.size: tuple[float, float] | None = None if fig is None else tuple(fig.get_size_inches())

    def _send(self, pool: _Pool) -> None:
        """Hand a held figure to the workers."""
        fig, self._fig = self._fig, None
        self._future = pool.submit_bytes(pickle.dumps(fig, pickle.HIGHEST_PROTOCOL), self._dpi)

    def result(self) -> bytes:
        """The PNG (waits for a worker; raises what drawing raised)."""
        if self._png is None:
            if self._make is not None and self._future is None and self._pool is not None:
                self._pool.dispatch()  # this figure's batch: forked now, unless it was alone
            if self._future is not None:
                out = self._future.result()
                if self._make is not None:
                    self._png, self.size = out
                else:
                    self._png = out
            elif self._make is not None:  # alone in its batch, or no pool: built and drawn here
                self._png, self.size = made_png(self._make, self._dpi)
            else:  # held and never sent: the page's only figure, drawn here
                if self._pool is not None and self._pool.held is self:
                    self._pool.held = None
                fig, self._fig = self._fig, None
                self._png = _raster().png_bytes(fig, self._dpi)
            self._future, self._make = None, None
        return self._png


class _Pool:
    """The worker processes of one :func:`figure_pool` block: one executor for the figures built
    here (pickled to it, started on the second figure), and one per batch of figures the workers
    build (forked when the batch's first PNG is asked for)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.executor: ProcessPoolExecutor | None = None
        self.held: Drawing | None = None
        self.batch: list[Drawing] = []
        self.batches: list[ProcessPoolExecutor] = []

    def submit_bytes(self, payload: bytes, dpi: float) -> Future:
        if self.executor is None:
            self.executor = forked_pool(self.workers)
        return self.executor.submit(_draw, payload, dpi)

    def submit(self, fig: Figure, dpi: float) -> Drawing:
        drawing = Drawing(self, fig, dpi)
        if self.executor is None and self.held is None:
            self.held = drawing  # maybe the page's only figure: no process for it
            return drawing
        if self.held is not None:
            held, self.held = self.held, None
            held._send(self)
        drawing._send(self)
        return drawing

    def submit_made(self, make: Callable[[], Figure], dpi: float) -> Drawing:
        drawing = Drawing(self, None, dpi, make=make)
        self.batch.append(drawing)
        return drawing

    def dispatch(self) -> None:
        """Fork workers for the figures waiting to be built (they inherit what the figures are
        built from: nothing is pickled to them, only the PNGs back), in the order they were
        submitted; a lone figure is left to be drawn in process. The workers of the batches
        before are stopped first (their pages collected them: they are idle), so that no more
        than one batch's workers live at a time; :meth:`close` stops the last."""
        global _BATCH
        batch, self.batch = self.batch, []
        if len(batch) < 2:
            return
        while self.batches:
            self.batches.pop().shutdown(wait=True)
        _BATCH = [(d._make, d._dpi) for d in batch]
        try:
            executor = forked_pool(min(self.workers, len(batch)))
            self.batches.append(executor)
            for i, d in enumerate(batch):  # (forked_pool forked the workers with _BATCH set)
                d._future = executor.submit(_draw_made, i)
        finally:
            _BATCH = []

    def close(self) -> None:
        self.held = None
        self.batch = []
        for executor in [*self.batches, *([self.executor] if self.executor is not None else [])]:
            executor.shutdown(wait=True, cancel_futures=True)
        self.executor, self.batches = None, []


_active: _Pool | None = None


@contextmanager
def figure_pool(workers: int | None = None) -> Iterator[None]:
    """Within the block, :func:`submit` draws on worker processes (when :func:`parallel_possible`
    and ``workers`` (default :func:`default_workers`) is above 1); the workers are stopped at its
    end, however it ends. Nested blocks share the outer block's pool."""
    global _active
    n = default_workers() if workers is None else workers
    if _active is not None or n < 2 or not parallel_possible():
        yield
        return
    _active = pool = _Pool(n)
    try:
        yield
    except BaseException:
        _active = None
        with deferred_interrupts(deliver=False):  # the command already ends, saying what was kept
            pool.close()
        raise
    _active = None
    with deferred_interrupts():  # stopping the workers is not cut short: a signal comes after it
        pool.close()


def start() -> None:
    """Fork the workers for the figures submitted so far as ``make`` functions now, rather than
    when the first of their PNGs is asked for: a page with more to compute than its figures
    submits them all, calls this, and computes the rest while they draw. Nothing outside a
    :func:`figure_pool` block or with no such figure waiting."""
    if _active is not None:
        _active.dispatch()


def submit(fig: Figure | Callable[[], Figure], dpi: float) -> Drawing:
    """Start drawing ``fig`` as PNG at ``dpi`` (:func:`~twbr_cli.report.raster.png_bytes`): on the
    workers of the current :func:`figure_pool`, else now. Do not change ``fig`` afterwards: a held
    or queued figure is drawn as it is when it is sent.

    ``fig`` may instead be a function that builds the figure (``make() -> Figure``): the workers
    build it themselves, from their copy of this process (:meth:`_Pool.dispatch`), so that
    neither building nor pickling it holds this process up. Its batch (every such figure
    submitted since the last batch) is forked when one of their PNGs is first asked for: submit
    all of a page's figures, then collect them. What ``make`` reads must be in place when it is
    submitted and not change until then."""
    from matplotlib.figure import Figure  # loaded already: ``fig`` or what ``make`` builds is one

    if isinstance(fig, Figure):
        if _active is None:
            return Drawing(None, fig, dpi, png=_raster().png_bytes(fig, dpi))
        return _active.submit(fig, dpi)
    if _active is None:
        return Drawing(None, None, dpi, make=fig)
    return _active.submit_made(fig, dpi)
