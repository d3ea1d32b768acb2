"""twbr_cli.process.exit_promptly: a command's process ends with the status, output and atexit
handlers of ``sys.exit``, without the interpreter's finalization, and falls back to
``sys.exit`` itself where something still runs."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

PRELUDE = """
import atexit, sys, threading, time
from pathlib import Path
from twbr_cli.process import exit_promptly
mark = Path(sys.argv[1])
atexit.register(lambda: mark.write_text(mark.read_text() + "atexit;") if mark.exists() else mark.write_text("atexit;"))
sys.stdout.write("buffered, no newline")  # still in the buffer when exit_promptly is called
"""
#: stdout buffered as for a user (CI and this machine may set PYTHONUNBUFFERED).
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}


def _run(tmp_path: Path, body: str) -> tuple[subprocess.CompletedProcess, str]:
    mark = tmp_path / "mark"
    mark.unlink(missing_ok=True)
    proc = subprocess.run([sys.executable, "-c", PRELUDE + body, str(mark)], capture_output=True, text=True,
                          timeout=60, env=ENV)
    return proc, mark.read_text() if mark.exists() else ""


@pytest.mark.parametrize("code, status", [(None, 0), (0, 0), (3, 3), (130, 130), (True, 1)])
def test_the_status_output_and_atexit_handlers_are_sys_exits(tmp_path: Path, code: object, status: int) -> None:
    proc, mark = _run(tmp_path, f"exit_promptly({code!r})")
    assert proc.returncode == status
    assert proc.stdout == "buffered, no newline" and proc.stderr == ""
    assert mark == "atexit;"


def test_a_message_goes_to_stderr_with_status_1(tmp_path: Path) -> None:
    proc, mark = _run(tmp_path, "exit_promptly('error: something, said once')")
    assert proc.returncode == 1 and proc.stderr == "error: something, said once\n" and mark == "atexit;"


def test_finalization_is_skipped(tmp_path: Path) -> None:
    """An object freed only by the interpreter's finalization is not: that is the time saved."""
    body = ("class Late:\n"
            "    def __del__(self):\n"
            "        mark.write_text(mark.read_text() + 'finalized;')\n"
            "keep = Late()\n"
            "exit_promptly(0)\n")
    proc, mark = _run(tmp_path, body)
    assert proc.returncode == 0 and mark == "atexit;"
    proc, mark = _run(tmp_path, body.replace("exit_promptly(0)", "sys.exit(0)"))
    assert proc.returncode == 0 and mark == "atexit;finalized;"  # what sys.exit would have done


def test_a_thread_still_running_is_waited_for_as_sys_exit_does(tmp_path: Path) -> None:
    body = ("def late():\n"
            "    time.sleep(0.5)\n"
            "    mark.write_text('thread;')\n"
            "threading.Thread(target=late).start()\n"
            "exit_promptly(4)\n")
    proc, mark = _run(tmp_path, body)
    assert proc.returncode == 4 and mark == "thread;atexit;" and proc.stdout == "buffered, no newline"


def test_a_closed_stdout_ends_as_a_writer_killed_by_sigpipe(tmp_path: Path) -> None:
    """stdout a pipe already closed by its reader: the flush fails; the process ends with 141
    (128 + SIGPIPE, what a shell reports for such a writer), not a silent 0, and without
    Python's "Exception ignored ... BrokenPipeError" (status 120) on stderr; atexit has run."""
    from twbr_cli.errors import EXIT_BROKEN_PIPE

    mark = tmp_path / "mark"
    code = PRELUDE + "time.sleep(0.5)\nexit_promptly(0)\n"
    proc = subprocess.Popen([sys.executable, "-c", code, str(mark)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=ENV)
    proc.stdout.close()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_BROKEN_PIPE and err == b"", err
    assert mark.read_text() == "atexit;"


def test_the_cli_keeps_its_exit_codes_and_messages(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "twbr_cli", "run", str(tmp_path / "none.yaml")],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().endswith("none.yaml: no such file") and len(proc.stderr.splitlines()) == 1
    proc = subprocess.run([sys.executable, "-m", "twbr_cli", "--version"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith("twbr ")


def _worker_view() -> tuple[bool, bool, int]:
    import gc
    import os
    import signal

    return signal.getsignal(signal.SIGINT) == signal.SIG_IGN, gc.get_freeze_count() > 0, os.getppid()


@pytest.mark.skipif(not __import__("twbr_cli.process").process.fork_available(), reason="no fork here")
def test_a_forked_pools_workers_leave_ctrl_c_to_us_and_skip_the_inherited_heap() -> None:
    """Every worker pool twbr starts (figures, sweep chunks, long cases) is made one way."""
    import os

    from twbr_cli.process import forked_pool, kill_workers, usable_cpus

    assert 1 <= usable_cpus() <= (os.cpu_count() or 1)
    threads_before = set(threading.enumerate())
    pool = forked_pool(2)
    try:
        assert pool.submit(_worker_view).result(timeout=60) == (True, True, os.getpid())
        pids = [p.pid for p in pool._processes.values()]
    finally:
        kill_workers(pool)
    # the pool's own thread has ended too: nothing of it is left for the interpreter's exit
    assert not [t for t in set(threading.enumerate()) - threads_before if type(t).__name__ == "_ExecutorManagerThread"]
    # gone from the system (a worker the pool's own thread reaped first reads "started" to
    # multiprocessing, which then cannot wait for it: look at /proc, not at is_alive)
    deadline = time.monotonic() + 10
    while any(Path(f"/proc/{pid}").exists() for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(pids) == 2 and not any(Path(f"/proc/{pid}").exists() for pid in pids)


@pytest.mark.skipif(not __import__("twbr_cli.process").process.fork_available(), reason="no fork here")
def test_a_pool_forks_its_workers_at_once_with_the_interrupts_held(monkeypatch: pytest.MonkeyPatch) -> None:
    """A Ctrl-C reaching a child between its fork and its initializer was printed there as
    "Exception ignored": forked_pool forks every worker when it is made, inside
    deferred_interrupts, so the child's SIGINT handler is the holding one, not Python's."""
    import signal
    from concurrent.futures import ProcessPoolExecutor

    from twbr_cli.process import forked_pool, kill_workers

    seen = []
    real = ProcessPoolExecutor.submit

    def submit(self, fn, *args, **kwargs):
        seen.append(signal.getsignal(signal.SIGINT))
        return real(self, fn, *args, **kwargs)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", submit)
    pool = forked_pool(2)
    try:
        assert len(pool._processes) == 2, "forked when made, before any task of the caller's"
        assert seen and seen[0] is not signal.default_int_handler and callable(seen[0])
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored after
    finally:
        kill_workers(pool)


INTERRUPT_IN = """
import sys
class Interrupt:  # a Ctrl-C at the moment {module} is imported
    def find_spec(self, name, path=None, target=None):
        if name == {module!r}:
            raise KeyboardInterrupt
sys.meta_path.insert(0, Interrupt())
{patch}
sys.argv = ["twbr", "run", "none.yaml"]
from twbr_cli.__main__ import main
main()
"""


@pytest.mark.parametrize("moment", ["the CLI imports typer", "typer parses the command line"])
def test_a_ctrl_c_before_the_command_starts_is_one_line(moment: str) -> None:
    """The first ~0.2 s of every command: importing the CLI, then typer's own parsing (which
    turns a KeyboardInterrupt into exit 130 without a word). Both end as every later
    interruption does: one line, exit code 130, no traceback."""
    if moment == "the CLI imports typer":
        code = INTERRUPT_IN.format(module="typer", patch="")
    else:
        patch = ("import twbr_cli.cli as cli\n"
                 "def parse_args(self, ctx, args):\n"
                 "    raise KeyboardInterrupt\n"
                 "cli._OneErrorPath.parse_args = parse_args\n")
        code = INTERRUPT_IN.format(module="never imported", patch=patch)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=ENV)
    assert (proc.returncode, proc.stderr, proc.stdout) == (130, "interrupted: nothing was written\n", "")


SIGNAL_WHILE_TYPER_BUILDS = """
import os, signal, sys
import typer.main
real = typer.main.get_command
def get_command(app):  # a real SIGINT while typer builds the command line
    os.kill(os.getpid(), signal.SIGINT)
    sum(range(100_000))  # bytecode: a KeyboardInterrupt raised now would end the build here
    print("built", file=sys.stderr)
    return real(app)
typer.main.get_command = get_command
sys.argv = ["twbr", "scenarios"]
from twbr_cli.__main__ import main
main()
"""


def test_a_signal_while_typer_builds_the_command_line_waits_for_the_command() -> None:
    """Part of typer's building and converting runs in C (pydantic-core), where a Ctrl-C that
    lands in a Python callback is printed as "Exception ignored" and lost. The CLI holds the
    signals until the command starts: the build finishes, then the command ends at once with the
    one line, exit 130, before it does anything (``twbr scenarios`` would list the scenarios)."""
    proc = subprocess.run([sys.executable, "-c", SIGNAL_WHILE_TYPER_BUILDS], capture_output=True, text=True,
                          timeout=60, env=ENV)
    assert (proc.returncode, proc.stderr, proc.stdout) == (130, "built\ninterrupted: nothing was written\n", "")


HELD = """
import os, signal, sys, threading, time
from twbr_cli.sim.jit import compiling
threading.Timer({at}, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
try:
    with compiling():  # stands for a kernel call: numba compiling ({lasts} s), or a cached kernel
        time.sleep({lasts})
    print("ran to the end")
except KeyboardInterrupt:
    print("interrupted when the call returned")
"""


@pytest.mark.parametrize("lasts, notice", [(1.5, True), (0.2, False)])
def test_a_ctrl_c_held_over_a_compile_says_what_it_waits_for(lasts: float, notice: bool) -> None:
    """A Ctrl-C during a kernel call is delivered when the call returns; when that takes long
    (numba compiling, a first run), one line says why nothing happens yet."""
    from twbr_cli.sim.jit import HELD_NOTICE

    proc = subprocess.run([sys.executable, "-c", HELD.format(at=0.05, lasts=lasts)], capture_output=True,
                          text=True, timeout=60)
    assert proc.stdout == "interrupted when the call returned\n"
    assert proc.stderr == (HELD_NOTICE + "\n" if notice else ""), proc.stderr


def test_an_interrupted_command_says_so_once(tmp_path: Path) -> None:
    """The command's own interruption line (what it kept) is the only one: the fallback line
    for a Ctrl-C before any command started is not added after it."""
    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "paper-open-loop.yaml"
    code = ("import sys\n"
            "import twbr_cli.run.scenario as run\n"
            "def interrupted(*args, **kwargs):\n"
            "    raise KeyboardInterrupt\n"
            "run.run_scenario = interrupted\n"
            f"sys.argv = ['twbr', 'run', {str(scenario)!r}, '--out', {str(tmp_path / 'out')!r}, '--quiet']\n"
            "from twbr_cli.__main__ import main\n"
            "main()\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=ENV)
    assert proc.returncode == 130
    assert proc.stderr.splitlines() == [f"interrupted: nothing written to {tmp_path / 'out' / 'paper-open-loop'}"]


def _nap(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def test_exit_waits_for_the_threads_of_pools_shutting_down_and_not_for_pools_in_use() -> None:
    """A pool whose shutdown has begun (its worker still busy) keeps its own thread alive for a
    moment: exit_promptly waits for that thread (else the exit was left to Python, whose exit
    races it in 3.11: "Bad file descriptor"); a pool still in use is not waited for."""
    from concurrent.futures.process import _ExecutorManagerThread

    from twbr_cli.process import POOL_THREADS_WAIT_S, _join_pool_threads, forked_pool

    def manager_threads() -> list[threading.Thread]:
        return [t for t in threading.enumerate() if isinstance(t, _ExecutorManagerThread) and t.is_alive()]

    in_use = forked_pool(1)
    in_use.submit(_nap, 0.0).result()
    stopping = forked_pool(1)
    stopping.submit(_nap, 0.6)
    time.sleep(0.2)  # (the nap is on the worker)
    stopping.shutdown(wait=False)
    assert len(manager_threads()) == 2
    start = time.monotonic()
    _join_pool_threads()
    waited = time.monotonic() - start
    assert waited > 0.2  # for the nap to end
    assert waited < POOL_THREADS_WAIT_S  # not for the pool in use (it would have taken the whole wait)
    assert len(manager_threads()) == 1
    in_use.shutdown(wait=True)
    assert manager_threads() == []
