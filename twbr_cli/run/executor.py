"""Where a sweep's chunks run: in this process, on local worker processes (forked, so they
inherit the compiled kernels), or on a Dask distributed cluster (``--scheduler ADDRESS``)."""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as cf_completed
from typing import Any

from ..errors import InputError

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
    """Local processes (``concurrent.futures``) or a Dask distributed client."""

    def __init__(self, scheduler: str | None, workers: int | None) -> None:
        self.client = None
        self.pool = None
        if scheduler is not None:
            Client = _distributed().Client
            try:
                self.client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as err:
                raise InputError(f"--scheduler {scheduler}: cannot connect: {err}") from None
            self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        else:
            self.workers = workers if workers is not None else (os.cpu_count() or 1)
            if self.workers < 1:
                raise InputError(f"--workers must be at least 1, got {self.workers}")
            if self.workers > 1:
                # fork: workers inherit the compiled kernels (warmed up before), no re-import.
                self.pool = ProcessPoolExecutor(self.workers, mp_context=multiprocessing.get_context("fork"))

    def map_unordered(self, fn: Any, items: list[Any]):
        """Yield ``(item, result)`` as each finishes."""
        if self.client is not None:
            as_completed = _distributed().as_completed
            futures = {self.client.submit(fn, it, pure=False): it for it in items}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        elif self.pool is not None:
            futures = {self.pool.submit(fn, it): it for it in items}
            try:
                for fut in cf_completed(futures):
                    yield futures[fut], fut.result()
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        else:
            for it in items:
                yield it, fn(it)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)
        if self.client is not None:
            self.client.close()
