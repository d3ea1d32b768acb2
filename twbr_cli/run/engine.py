"""The case engine: one worker process, forked as a command starts, that runs its compiled cases.

A compiled case's first run in a process is mostly numba's own set-up (importing numba and its
CPU target's registries: :func:`twbr_cli.sim.jit.warm_up`, about 0.6 s here), against
0.03-0.07 s for the case itself. In one process that set-up comes after reading the scenario and
importing the report's packages (matplotlib, jinja2, scipy: about 0.6 s more), one after the
other. Within :func:`case_engine` (the CLI holds one for ``twbr run`` and ``twbr
reproduce-paper``) a worker is forked at the block's start, before those imports, and does
numba's set-up at once; :func:`twbr_cli.run.scenario.run_scenario` sends it the cases that
run in process otherwise (:func:`submit`), in the scenario's order, and collects their
results, pickled back, while this process imports what the report needs. The numbers are the
same (each case is computed alone, by :func:`twbr_cli.kinds.run_case`, in a copy of this
process). The worker lives for the block: a second study of ``reproduce-paper`` finds it warm.

No engine (the cases run in process, as before): outside the block (library use, the API,
tests), with ``TWBR_SERIAL_CASES=1`` (:data:`SERIAL_CASES_ENV`), where
``fork`` is not a start method, on a single CPU (nothing to overlap), or when numba is already
loaded here. A worker that dies (killed, out of memory) is not fatal: the case it was given, and
every later one, runs in process (:func:`result`). Like every twbr worker it leaves Ctrl-C to
this process and dies with it (:func:`twbr_cli.process.forked_pool`); an interruption or an
error ending the block kills it (:func:`twbr_cli.process.stopped_at_end`).

This module imports nothing heavy at its top: the CLI enters the block before it imports the
rest of the command. The console script starts the worker even earlier, before it imports the
CLI (:func:`prestart`, from :mod:`twbr_cli.__main__`: typer and its adapters take 0.15-0.2 s
to import and build the command line), and :func:`case_engine` adopts it; a worker started so
that no block adopts (a usage error) is killed when the command ends (:func:`abandon`).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from ..process import fork_available, forked_pool, kill_workers, stopped_at_end, usable_cpus

#: Set to ``1`` to run every case of ``twbr run`` in its process (no case workers, no engine).
SERIAL_CASES_ENV = "TWBR_SERIAL_CASES"

_active: list[ProcessPoolExecutor] = []
#: The worker :func:`prestart` forked, until :func:`case_engine` adopts it.
_prestarted: list[ProcessPoolExecutor] = []
#: The futures :func:`submit` gave out and :func:`result` has not collected yet.
_ours: set[Future] = set()


def cases_may_fork() -> bool:
    """Whether a command's cases may run on forked workers at all (the engine, the long-case
    workers): ``fork`` is a start method and ``TWBR_SERIAL_CASES=1`` is not set."""
    return os.environ.get(SERIAL_CASES_ENV, "") != "1" and fork_available()


def wanted() -> bool:
    """Whether :func:`case_engine` starts a worker here (module docstring: when it does not)."""
    return cases_may_fork() and usable_cpus() >= 2 and "numba" not in sys.modules


def _warm_up() -> None:
    """In the worker, first: what unpickling a case needs, then numba's set-up."""
    from ..kinds import KINDS  # noqa: F401 (the kinds' modules: a case's options are theirs)
    from ..sim.jit import warm_up

    warm_up()


def _started_engine() -> ProcessPoolExecutor:
    pool = forked_pool(1)
    pool.submit(_warm_up)  # (forked_pool forked the worker already: it warms up from now)
    return pool


def prestart() -> None:
    """Fork the engine's worker now, for the :func:`case_engine` block the command will enter
    (when :func:`wanted`). Called by the console script before it imports the CLI."""
    if not _prestarted and not _active and wanted():
        _prestarted.append(_started_engine())


def abandon() -> None:
    """Kill the worker of :func:`prestart` if no block adopted it (the command did not run)."""
    while _prestarted:
        kill_workers(_prestarted.pop())


@contextlib.contextmanager
def case_engine() -> Iterator[None]:
    """Within the block, :func:`submit` runs cases on the engine's worker (when :func:`wanted`),
    forked and warming up from the block's start, or from :func:`prestart`. Nested blocks share
    the outer one's worker."""
    if _active or not (_prestarted or wanted()):
        yield
        return
    with stopped_at_end(_prestarted.pop() if _prestarted else _started_engine()) as pool:
        _active.append(pool)
        try:
            yield
        finally:
            _active.clear()
            _ours.clear()


def submit(case: Any) -> Future | None:
    """Start ``case`` (a :class:`twbr_cli.records.Case`) on the engine's worker; None when there
    is no engine (run it in process)."""
    if not _active:
        return None
    from ..kinds import run_case

    try:
        future = _active[0].submit(run_case, case)
    except BrokenProcessPool:  # the worker died before: the cases run in process from now on
        _active.clear()
        return None
    _ours.add(future)
    return future


def result(future: Future | None, case: Any) -> Any:
    """The case's :class:`~twbr_cli.records.CaseResult`: the one ``future`` computes on a worker
    (the engine's, or another pool's; waiting for it), or computed in process when there is no
    future or its worker died."""
    from ..kinds import run_case

    if future is not None:
        try:
            return future.result()
        except BrokenProcessPool:
            if future in _ours:  # the engine's worker died: no more cases go to it
                _active.clear()
        finally:
            _ours.discard(future)
    return run_case(case)
