"""What a twbr process does with interrupts and with the worker processes it starts.

A command is interrupted by Ctrl-C (SIGINT), SIGTERM or SIGHUP alike (:data:`INTERRUPT_SIGNALS`;
the CLI turns the last two into ``KeyboardInterrupt`` as Python does the first). Two things
need to be held against them, and live here because layers far apart share them:

- :func:`deferred_interrupts`: a short block that must finish once begun (a report folder's
  swap and its bookkeeping; stopping a pool of workers) holds the signals and delivers them
  after it, or drops them when the command is already ending by an exception;
- :func:`die_with_parent`: the initializer of every worker process twbr forks (figure drawing,
  sweep chunks, long cases): Ctrl-C is left to the parent, which alone decides what is kept;
  the other signals take their default action again (fork copied the parent's Python
  handlers); and on Linux the kernel kills the worker when its parent dies
  (``prctl(PR_SET_PDEATHSIG)``), with a watching thread where that is not available, so a
  killed ``twbr`` leaves no process behind.

Every such pool is made by :func:`forked_pool` (sized by :func:`usable_cpus` unless the user
says otherwise) and, after an interruption or an error, stopped by :func:`kill_workers`
(:func:`stopped_at_end` does both ends for a pool that lives for one block).

And one thing every command does last: :func:`exit_promptly` ends the process without tearing
the interpreter down, once nothing is left running.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import gc
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import NoReturn

from .errors import EXIT_BROKEN_PIPE

#: The signals that interrupt a command like Ctrl-C (the CLI turns them into KeyboardInterrupt).
INTERRUPT_SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))
#: ``prctl`` option: the signal the kernel sends a process when its parent dies (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: Seconds between a worker's looks at its parent (the watch, where prctl is not available).
PARENT_POLL_S = 0.5


@contextlib.contextmanager
def deferred_interrupts(deliver: bool = True, held_long: tuple[float, str] | None = None) -> Iterator[None]:
    """Hold SIGINT, SIGTERM and SIGHUP for the block, then deliver the first that came (as if it
    came then), or, with ``deliver=False`` (the command is already ending by an exception that
    says what was kept), drop it. Outside the main thread, where handlers cannot be set,
    nothing is held.

    ``held_long = (seconds, line)``: when a signal has been held that long and the block still
    runs, ``line`` goes to stderr once (what the user is waiting for, and why)."""
    pending: list[int] = []
    timer: threading.Timer | None = None

    def hold(signum: int, frame: object) -> None:
        nonlocal timer
        pending.append(signum)
        if held_long is not None and timer is None:
            timer = threading.Timer(held_long[0], lambda: print(held_long[1], file=sys.stderr, flush=True))
            timer.daemon = True
            timer.start()

    try:
        old = {s: signal.signal(s, hold) for s in INTERRUPT_SIGNALS}
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        if timer is not None:
            timer.cancel()
        for s, handler in old.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        if pending and deliver:
            signal.raise_signal(pending[0])


def _stopped(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(signal.Signals(signum).name)


def stop_on_signals() -> None:
    """SIGTERM and SIGHUP stop a command as Ctrl-C (SIGINT) does: a ``KeyboardInterrupt``, so the
    run layer removes its temporary files, keeps the previous report and says so in one line,
    exit code :data:`twbr_cli.errors.EXIT_INTERRUPTED`. Set by the console entry before it imports
    the CLI (on a loaded machine that took a second, and a SIGTERM then killed twbr, 143) and by
    the CLI's own entry."""
    for name in ("SIGTERM", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), _stopped)


def die_with_parent(parent: int, watch: bool = False) -> None:
    """Worker initializer: leave Ctrl-C to ``parent``, take the default action on SIGTERM and
    SIGHUP, and end when ``parent`` ends: the kernel's SIGKILL on Linux, and with ``watch`` (or
    where prctl is missing) a daemon thread that looks at the parent every
    :data:`PARENT_POLL_S` seconds."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in INTERRUPT_SIGNALS:
        if sig != signal.SIGINT:
            signal.signal(sig, signal.SIG_DFL)
    asked = False
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            asked = ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    if os.getppid() != parent:  # the parent died before the request above was made
        os._exit(1)
    if watch or not asked:
        def look() -> None:
            while os.getppid() == parent:
                time.sleep(PARENT_POLL_S)
            os._exit(1)

        threading.Thread(target=look, name="twbr-parent-watch", daemon=True).start()


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the system has one: a CI job
    pinned to 2 cores of a larger machine gets 2), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def fork_available() -> bool:
    """Whether worker processes can be forked here (they inherit the imported modules and the
    compiled kernels; a ``spawn`` worker would import and load everything again)."""
    return "fork" in multiprocessing.get_all_start_methods()


#: The niceness of a background worker (:func:`forked_pool`'s ``background``): the lowest
#: priority, so that it computes only on a CPU that nothing else of the command wants.
BACKGROUND_NICE = 19


def _forked_worker(parent: int, watch: bool, background: bool) -> None:
    gc.freeze()  # the inherited heap: the worker's collections skip it (no scans, no page copies)
    die_with_parent(parent, watch)
    if background:
        with contextlib.suppress(OSError, AttributeError):
            os.nice(BACKGROUND_NICE)


def _started() -> None:
    """A pool's first task: submitting it forks every worker (a fork pool starts them all then)."""


def forked_pool(workers: int, watch: bool = False, background: bool = False) -> ProcessPoolExecutor:
    """``workers`` processes forked from this one, now, each dying with it (:func:`die_with_parent`;
    ``watch`` adds the watching thread even where prctl works). ``background``: the workers run
    at the lowest priority (:data:`BACKGROUND_NICE`): work started ahead of when it is needed,
    which takes only the CPU time the rest of the command leaves idle. The caller checks
    :func:`fork_available` first.

    The workers are forked with the interrupt signals held (:func:`deferred_interrupts`): a
    Ctrl-C at the terminal reaches every process of the group, and one landing in a child
    between its fork and its initializer (which ignores it) was printed there as "Exception
    ignored in: <function _after_fork ...>" (seen in 2 of 50 Ctrl-Cs at 0.04-0.29 s of a run).
    Held, the child's copy of the holding handler just records it, and this process gets its
    own after the fork."""
    pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                               initializer=_forked_worker, initargs=(os.getpid(), watch, background))
    with deferred_interrupts():
        pool.submit(_started)
    return pool


def kill_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's worker processes now (what they were computing is lost), reap them, and
    wait for the pool's own thread to end.

    That last wait matters at exit: a pool whose thread still runs keeps the process from
    ending at once (:func:`exit_promptly` leaves it to Python), and Python's exit then wakes the
    thread through a pipe the thread may be closing at that moment (``concurrent.futures``'
    ``_python_exit`` does not take the pool's lock in Python 3.11): "Exception ignored ...
    OSError: Bad file descriptor" after the one interrupted line (seen once in a CI run of
    tests/test_safe_writes.py's signals at random moments). With the workers dead, the
    thread ends at once."""
    thread = getattr(pool, "_executor_manager_thread", None)  # (shutdown forgets it)
    kill = getattr(pool, "kill_workers", None)  # Python >= 3.14
    if kill is not None:
        kill()
    else:
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError):
                p.kill()
        for p in procs:
            with contextlib.suppress(OSError, ValueError, AttributeError, AssertionError):
                p.join(5.0)
    if thread is not None and thread is not threading.current_thread():
        thread.join(5.0)  # it has seen the workers die and closes its pipes


@contextlib.contextmanager
def stopped_at_end(pool: ProcessPoolExecutor) -> Iterator[ProcessPoolExecutor]:
    """``pool`` for the block; at its end the workers are shut down (waiting for what they
    compute), or, when the block ends by an exception (Ctrl-C, an error), killed at once."""
    try:
        yield pool
    except BaseException:
        kill_workers(pool)
        raise
    pool.shutdown(wait=True)


def silence_stdout() -> None:
    """Point the standard output at the null device: its reader went away (``twbr ... | head``),
    and what is still buffered, and Python's own flush at exit, would raise BrokenPipeError
    again (printed as "Exception ignored ..." at exit)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


#: Seconds :func:`exit_promptly` waits, in all, for process pools' own threads to end.
POOL_THREADS_WAIT_S = 5.0


def _join_pool_threads() -> None:
    """Wait (up to :data:`POOL_THREADS_WAIT_S`) for the threads of process pools that are
    shutting down, so that the process does not end with one still closing its pipes.

    A pool stopped just before the command ends (an interruption kills its workers) may have
    its thread still at work; it is not a daemon, so the exit would be left to Python, and in
    Python 3.11 Python's exit wakes that thread through a pipe it may be closing at that moment
    (``concurrent.futures``' ``_python_exit`` takes no lock there): "Exception ignored ...
    OSError: Bad file descriptor" after the one interrupted line (seen again in a CI run of the
    random-moment signal tests, after :func:`kill_workers` had learnt to wait for the thread of
    the pool it kills; which pool's thread was alive then is not known). A pool still in use is
    not shut down and its thread is left alone: only threads of pools whose shutdown has begun
    are waited for."""
    futures_process = sys.modules.get("concurrent.futures.process")
    manager = getattr(futures_process, "_ExecutorManagerThread", None)
    if manager is None:
        return
    deadline = time.monotonic() + POOL_THREADS_WAIT_S
    for t in threading.enumerate():
        executor = getattr(t, "executor_reference", None)
        pool = executor() if callable(executor) else None
        stopping = pool is None or getattr(pool, "_shutdown_thread", False)
        if isinstance(t, manager) and t.is_alive() and stopping:
            t.join(max(0.0, deadline - time.monotonic()))


def exit_promptly(code: object) -> NoReturn:
    """End the process as ``sys.exit(code)`` would (the same status, message and ``atexit``
    handlers), but without the interpreter's finalization when nothing is left running.

    Finalizing a process that has loaded numba, scipy and matplotlib frees every module's
    objects one by one: 0.3-0.4 s of a 2.5 s ``twbr run`` (measured with and without this), of
    which the user sees only the prompt coming back late. Everything a command writes is
    written, closed and swapped in before it returns; what is left to do at exit is ``atexit``'s
    (run here, in its own order) and the flush of stdout and stderr. Where a non-daemon thread
    or a child process still runs, or the flush fails (a closed pipe), it is left to Python's
    own exit, which waits for them or reports the failure as usual.
    """
    message = None if code is None or isinstance(code, int) else code  # sys.exit("..."): on stderr, status 1
    status = 1 if message is not None else int(code or 0)
    _join_pool_threads()
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and not t.daemon]
    mp = sys.modules.get("multiprocessing")
    if others or (mp is not None and mp.active_children()):
        raise SystemExit(code)
    atexit._run_exitfuncs()  # the registered handlers, last registered first; then cleared
    try:
        if message is not None:
            print(message, file=sys.stderr)
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
    except BrokenPipeError:  # the reader of stdout went away while the output was still buffered
        silence_stdout()
        os._exit(EXIT_BROKEN_PIPE)
    except (OSError, ValueError):
        raise SystemExit(code) from None
    os._exit(status & 0xFF)
