"""numba for every compiled kernel of :mod:`twbr_cli.sim`: one place that says whether numba
imports and how a kernel is compiled.

:func:`njit` is ``numba.njit`` with its disk cache (next to the kernel's module, or where numba
falls back when the install is read-only: ``NUMBA_CACHE_DIR``, else the user's cache directory).
Where no cache location is writable at all, numba refuses ``cache=True`` when the module is
imported; the kernel is then compiled in each process instead (a few seconds a run) rather
than the import failing. numba itself is imported on the first decoration, so this module is
light to import (:func:`numba_available` asks without compiling anything).
"""

from __future__ import annotations

import contextlib
import importlib.machinery
import importlib.util
import os
import sys
from collections.abc import Iterator
from typing import Any

from ..process import deferred_interrupts

#: scipy's Cython BLAS wrappers, the module numba takes its BLAS functions from.
BLAS_WRAPPERS = "scipy.linalg.cython_blas"


def load_blas_wrappers() -> None:
    """Load :data:`BLAS_WRAPPERS` without running the package ``scipy.linalg`` (what numba's
    BLAS check needs, at a twentieth of its cost).

    When numba's CPU target first loads (a process's first compiled call), ``numba.np.arraymath``
    checks that BLAS is there for ``np.dot`` by importing ``scipy.linalg.cython_blas``; the
    kernels' ``np.dot`` calls later take their function pointers from that module's
    ``__pyx_capi__``. Importing it the usual way first runs ``scipy.linalg/__init__.py``, which
    imports the rest of ``scipy.linalg`` and through scipy's array-API layer most of numpy's
    submodules (``numpy.ma``, ``numpy.testing``, ``numpy.f2py``...): 0.14-0.3 s here, on the
    path to a compiled case's first result. The extension module alone takes 0.01 s: it is
    loaded from its file and registered in ``sys.modules`` under its full name, where every
    later ``import scipy.linalg.cython_blas`` (numba's, or the package's own once something
    imports ``scipy.linalg``) finds it. The same module, the same BLAS: the numbers do not
    change.

    Does nothing when the module or ``scipy.linalg`` is loaded already, and leaves the usual
    import to numba when anything here fails (scipy missing, another layout). One difference is
    left: a ``scipy.linalg`` imported later has no ``cython_blas`` attribute. ``from scipy.linalg
    import cython_blas`` and ``import scipy.linalg.cython_blas as m`` find the module all the
    same; only the attribute itself (``scipy.linalg.cython_blas`` after a plain ``import``
    statement) is missing, which nothing in twbr or numba uses."""
    if BLAS_WRAPPERS in sys.modules or "scipy.linalg" in sys.modules:
        return
    try:
        scipy_spec = importlib.util.find_spec("scipy")
        if scipy_spec is None or not scipy_spec.submodule_search_locations:
            return
        linalg = [os.path.join(d, "linalg") for d in scipy_spec.submodule_search_locations]
        found = importlib.machinery.PathFinder.find_spec("cython_blas", linalg)
        if found is None or not isinstance(found.loader, importlib.machinery.ExtensionFileLoader):
            return
        loader = importlib.machinery.ExtensionFileLoader(BLAS_WRAPPERS, found.origin)
        spec = importlib.util.spec_from_file_location(BLAS_WRAPPERS, found.origin, loader=loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[BLAS_WRAPPERS] = module
        try:
            loader.exec_module(module)
        except BaseException:
            del sys.modules[BLAS_WRAPPERS]
            raise
    except Exception:  # pragma: no cover - numba then imports it the usual way
        return


def _import_numba() -> Any:
    load_blas_wrappers()
    import numba

    return numba


def numba_available() -> bool:
    """Whether numba imports (it is a dependency; the numpy and scipy paths run without it)."""
    try:
        _import_numba()
    except ImportError:  # pragma: no cover - numba is a dependency
        return False
    return True


def njit(fn: Any = None, **options: Any) -> Any:
    """``numba.njit(fn, cache=True, **options)``, or without the cache where numba can put it
    nowhere. Used as ``@njit`` or ``@njit(fastmath=..., inline=...)``."""
    numba = _import_numba()

    options.pop("cache", None)

    def compile_(f: Any) -> Any:
        try:
            return numba.njit(cache=True, **options)(f)
        except RuntimeError:  # "cannot cache function ...: no locator available for file ..."
            return numba.njit(**options)(f)

    return compile_ if fn is None else compile_(fn)


def _one(x: float) -> float:
    return x + 1.0


def warm_up() -> None:
    """Import numba and load one trivial kernel from the disk cache (compiling it the first
    time): numba's one-time set-up of a process, importing its CPU target's registries, about
    0.6 s of a warm compiled case's first run here, against 0.03 s for each kernel loaded
    after it. :mod:`twbr_cli.run.engine` does it on a worker while the command reads the
    scenario and imports the report's packages."""
    njit(_one)(1.0)


#: Seconds a held Ctrl-C waits before :data:`HELD_NOTICE` is printed (a compiled kernel
#: returns within milliseconds; only a compile takes longer).
HELD_NOTICE_S = 0.5
#: What a user who pressed Ctrl-C during a compile reads while it finishes.
HELD_NOTICE = ("interrupt received: stopping as soon as numba has compiled the kernel it is compiling "
               "(only the first run after install compiles; up to about 30 s)")


@contextlib.contextmanager
def compiling() -> Iterator[None]:
    """Hold Ctrl-C, SIGTERM and SIGHUP over a short call of a compiled kernel from Python (its
    first call compiles it, or loads it from the cache), and deliver them when it returns.

    While LLVM compiles, numba runs Python callbacks through ctypes (the object cache's notify);
    a ``KeyboardInterrupt`` raised in one is printed as "Exception ignored" with a traceback and
    lost, and the run went on to the end (one Ctrl-C in six at random moments of a first run,
    measured). Held, the signal ends the command as soon as the kernel returns. Only for calls
    that return within a moment once compiled (a single case, a sweep's warm-up), never around
    a sweep's chunks. A signal still held after :data:`HELD_NOTICE_S` (the kernel is being
    compiled: the first run after install) says so on stderr, :data:`HELD_NOTICE`."""
    with deferred_interrupts(held_long=(HELD_NOTICE_S, HELD_NOTICE)):
        yield
