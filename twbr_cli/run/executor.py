"""Where a sweep's chunks run: in this process, on local worker processes (forked, so they
inherit the compiled kernels), or on a Dask distributed cluster (``--scheduler ADDRESS``).

Lifetime of local workers: they die with the sweep's main process, however it ends. Each
worker asks the kernel to kill it when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``,
so a SIGKILL of the parent takes the workers along at once) and also watches its parent
from a thread (``os.getppid()`` changes when the parent is gone: the fallback elsewhere).
Workers ignore SIGINT (a Ctrl-C at the terminal reaches the whole process group; the parent
alone decides) and take the default action on SIGTERM and SIGHUP. After an interruption or
an error the parent kills its workers before it returns.

Interruptions: while a sweep runs, :class:`Interruptions` turns SIGTERM and SIGHUP into the
same ``KeyboardInterrupt`` as SIGINT, so every way of stopping a sweep ends in the same
resume message; :func:`interrupted_by` recognises a ``KeyboardInterrupt`` that a compiled
kernel wrapped in a ``SystemError`` (numba's dispatcher returns with the signal's exception
set, when Ctrl-C lands inside a kernel run in this process).
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures import as_completed as cf_completed
from typing import Any

from ..errors import InputError
from ..process import INTERRUPT_SIGNALS, forked_pool, kill_workers, usable_cpus

#: The one line ``--scheduler`` prints when Dask is not installed (it is an optional extra).
DASK_MISSING = "--scheduler needs Dask distributed, which is not installed: pip install 'twbr[dask]'"


def _distributed() -> Any:
    """The ``distributed`` module, or an :class:`InputError` (exit 2) naming the extra to install."""
    try:
        import distributed
    except ImportError:
        raise InputError(DASK_MISSING) from None
    return distributed


class Executor:
    """Local processes (``concurrent.futures``) or a Dask distributed client.

    A scheduler is connected to, and the worker count checked, when the executor is made (so
    a bad ``--scheduler`` or ``--workers`` fails before anything is written); local worker
    processes start on the first :meth:`map_unordered` (after the caller compiled the kernels,
    which the forked workers then inherit).
    """

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        self.client = None
        self.pool: ProcessPoolExecutor | None = None
        #: Items of the local workers' last map whose results the caller has not had yet.
        self._unyielded: dict[Future, Any] = {}
        if scheduler is not None:
            Client = _distributed().Client
            try:
                self.client = Client(scheduler, timeout="10s")
            except Exception as err:  # noqa: BLE001 - any failure to connect is the address's
                reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
                raise InputError(f"--scheduler {scheduler}: cannot connect: {reason}") from None
            self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        else:
            self.workers = workers if workers is not None else usable_cpus()
            if self.workers < 1:
                raise InputError(f"--workers must be at least 1, got {self.workers}")

    def _local_pool(self) -> ProcessPoolExecutor:
        if self.pool is None:
            # fork: workers inherit the compiled kernels (warmed up before), no re-import.
            self.pool = forked_pool(self.workers, watch=True)
        return self.pool

    def map_unordered(self, fn: Any, items: list[Any],
                      meanwhile: Callable[[], None] | None = None) -> Iterator[tuple[Any, Any]]:
        """Yield ``(item, result)`` as each finishes. ``meanwhile()``, when given, is called once
        every item is handed to the workers (before the first result; in process: first), for
        work of this process that can overlap theirs."""
        meanwhile = meanwhile or (lambda: None)
        if self.client is not None:
            as_completed = _distributed().as_completed
            futures = {self.client.submit(fn, it, pure=False): it for it in items}
            meanwhile()
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        elif self.workers > 1:
            pool = self._local_pool()
            futures = {pool.submit(fn, it): it for it in items}
            self._unyielded = dict(futures)
            try:
                meanwhile()
                for fut in cf_completed(futures):
                    yield futures[fut], fut.result()
                    self._unyielded.pop(fut, None)  # (asked for the next: the caller is done with it)
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        else:
            meanwhile()
            for it in items:
                yield it, fn(it)

    def finished(self) -> list[tuple[Any, Any]]:
        """``(item, result)`` of every item of the last :meth:`map_unordered` on local workers
        that a worker finished without error and that the caller has not been through: what an
        interruption would otherwise lose, when it lands while ``meanwhile()`` runs (a sweep's
        report import, 0.4-0.8 s of its first chunks) or while the caller keeps one result and
        others come in. The one being kept when it landed is among them. Empty on a Dask cluster
        (fetching results from it after an interruption could wait on the network) and in
        process (nothing runs beside the caller)."""
        out = [(item, fut.result()) for fut, item in self._unyielded.items()
               if fut.done() and not fut.cancelled() and fut.exception() is None]
        self._unyielded = {}
        return out

    def close(self, kill: bool = False) -> None:
        """Release the workers; ``kill``: stop them now (after an interruption or an error)."""
        if self.pool is not None:
            if kill:
                kill_workers(self.pool)
            else:
                self.pool.shutdown(wait=True)
            self.pool = None
        if self.client is not None:
            with contextlib.suppress(Exception):  # closing a client that lost its scheduler
                self.client.close()
            self.client = None


def interrupted_by(err: BaseException) -> bool:
    """Whether ``err`` is, or was caused by, an interruption (``KeyboardInterrupt``)."""
    seen: set[int] = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            return True
        seen.add(id(e))
        e = e.__cause__ or e.__context__
    return False


class Interruptions:
    """While active (``with``), SIGTERM and SIGHUP raise ``KeyboardInterrupt`` as SIGINT does.

    :attr:`signum` is the first stop signal received (``None``: none); another one within
    :attr:`GRACE_S` of it is ignored, so the caller's clean-up (killing the workers) finishes.
    Outside the main thread (where Python cannot install handlers) nothing is changed.
    """

    #: Seconds after the first stop signal during which further ones are ignored (the clean-up).
    GRACE_S = 10.0

    def __init__(self) -> None:
        self.signum: int | None = None
        self._first = 0.0
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is not None and time.monotonic() - self._first < self.GRACE_S:
            return  # already stopping: let the clean-up run
        if self.signum is None:
            self.signum, self._first = signum, time.monotonic()
        raise KeyboardInterrupt

    def __enter__(self) -> Interruptions:
        if threading.current_thread() is threading.main_thread():
            for sig in INTERRUPT_SIGNALS:
                prev = signal.getsignal(sig)
                if sig == signal.SIGINT and prev is not signal.default_int_handler:
                    continue  # someone else (a caller, a test runner) handles Ctrl-C: keep theirs
                self._previous[sig] = prev
                signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, prev in self._previous.items():
            signal.signal(sig, prev if prev is not None else signal.SIG_DFL)
        self._previous.clear()
