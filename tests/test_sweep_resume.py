"""twbr sweep after any death: kept chunks are whole or recomputed, workers die with their
parent, planted links are not followed, every stop ends in the resume message, and resuming
gives the uninterrupted run's ``results.csv`` byte for byte.

The fast tests stop a sweep from inside (a chunk function that signals its own process); the
slow ones run ``twbr sweep`` in a subprocess and kill it from outside at random moments.
"""

from __future__ import annotations

import io
import os
import random
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import test_sweep
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.errors import EXIT_INTERRUPTED
from twbr_cli.process import fork_available
from twbr_cli.run import chunks as run_chunks
from twbr_cli.run import sweep as run_sweep
from twbr_cli.run.executor import Executor, Interruptions, interrupted_by

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"

BASE = textwrap.dedent(test_sweep.BASE)  # (the sweeps' base scenario, as tests/test_sweep.py writes it)

GRID = """\
name: grid
base: base.yaml
case: MM
simulation: {path: batch, dt: 0.001, chunk_size: 4}
grid:
  initial_state.gamma: {start: 0, stop: 1.5, num: 5}
  model: [modified, conventional]
success: {metric: energy_max_rel_drift, below: 1.0e-6}
report:
  success: [{x: initial_state.gamma}]
"""


@pytest.fixture()
def folder(tmp_path: Path) -> Path:
    (tmp_path / "base.yaml").write_text(BASE, encoding="utf-8")
    (tmp_path / "grid.yaml").write_text(GRID, encoding="utf-8")
    return tmp_path


def _interrupt_after(monkeypatch: pytest.MonkeyPatch, n: int, how: object = KeyboardInterrupt) -> None:
    """Make the sweep's chunk function stop the run at its call ``n + 1`` (``how``: an exception
    to raise, or a signal number this process sends itself)."""
    real = run_sweep.run_chunk
    calls = {"n": 0}

    def chunk(ch):
        calls["n"] += 1
        if calls["n"] > n:
            if isinstance(how, int):
                os.kill(os.getpid(), how)
                for _ in range(1000):  # the handler runs at the next bytecode boundary
                    time.sleep(0.001)
                raise AssertionError("the signal did not interrupt the sweep")
            raise how
        return real(ch)

    monkeypatch.setattr(run_sweep, "run_chunk", chunk)


def _interrupted_run(folder: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An out folder holding the resume folder of an interrupted ``grid`` (2 of 3 chunks kept)."""
    _interrupt_after(monkeypatch, 2)
    with pytest.raises(run_sweep.Interrupted, match="2 of 3 chunks kept"):
        run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=1)
    monkeypatch.undo()
    return folder / "out" / ".grid.partial" / "chunks"


def _fresh_csv(folder: Path) -> bytes:
    run_sweep.run_sweep_file(folder / "grid.yaml", folder / "fresh", workers=1)
    return (folder / "fresh" / "grid" / "results.csv").read_bytes()


def _resume_cli(folder: Path) -> tuple[int, list[str]]:
    res = CliRunner().invoke(app, ["sweep", str(folder / "grid.yaml"), "--out", str(folder / "out"),
                                   "--workers", "1"])
    assert "Traceback" not in res.output, res.output
    return res.exit_code, [ln for ln in res.stderr.splitlines() if ln.startswith("warning:")]


def _tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


# ---- the chunk file


def test_a_chunk_file_is_whole_and_this_chunk_or_rejected() -> None:
    values = {"initial_state.gamma": np.linspace(0, 1, 4), "model": np.array(["modified"] * 4)}
    ident = run_chunks.chunk_identity("abc123", 2, 8, values)
    assert (ident["start"], ident["stop"]) == (8, 12)
    cols = {"energy_max_rel_drift": np.array([1e-9, 2e-9, np.nan, 4.0]), "failed": np.zeros(4)}
    data = run_chunks.encode_chunk(ident, cols)
    back = run_chunks.decode_chunk(io.BytesIO(data), ident)
    assert set(back) == set(cols) and all(np.array_equal(back[k], cols[k], equal_nan=True) for k in cols)

    def reason(blob: bytes, identity: dict = ident) -> str:
        with pytest.raises(ValueError) as err:
            run_chunks.decode_chunk(io.BytesIO(blob), identity)
        return str(err.value)

    for cut in (0, 10, len(data) // 2, len(data) - 1):
        assert reason(data[:cut]).startswith("truncated or corrupt"), cut
    rejected = 0
    for at in range(len(data)):  # one flipped byte anywhere: rejected, or the same columns
        flipped = bytearray(data)
        flipped[at] ^= 0x55
        try:
            got = run_chunks.decode_chunk(io.BytesIO(bytes(flipped)), ident)
        except ValueError:
            rejected += 1
            continue
        assert set(got) == set(cols) and all(np.array_equal(got[k], cols[k], equal_nan=True) for k in cols), at
    assert rejected > len(data) // 2  # the bytes that carry data (the zip's dates and the like do not)
    assert reason(data, {**ident, "sweep": "other"}) == "from another sweep or another chunking"
    shifted = run_chunks.chunk_identity("abc123", 2, 8, {**values, "initial_state.gamma": values[
        "initial_state.gamma"] + 1e-16 + 1e-12})
    assert reason(data, shifted) == "from another sweep or another chunking"  # same bounds, other inputs
    buf = io.BytesIO()
    np.savez(buf, energy_max_rel_drift=np.zeros(4))  # an .npz of the old layout, no identity
    assert reason(buf.getvalue()) == "not a chunk file (no identity)"


def test_a_truncated_chunk_is_computed_again_with_one_warning(folder: Path, monkeypatch) -> None:
    chunks = _interrupted_run(folder, monkeypatch)
    f = chunks / "chunk-00001.npz"
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    code, warnings = _resume_cli(folder)
    assert code == 0
    assert len(warnings) == 1 and "chunk-00001.npz: truncated or corrupt" in warnings[0]
    assert warnings[0].endswith("computing that chunk again")
    assert (folder / "out" / "grid" / "results.csv").read_bytes() == _fresh_csv(folder)
    assert not (folder / "out" / ".grid.partial").exists()


def test_a_foreign_chunk_is_computed_again(folder: Path, monkeypatch) -> None:
    chunks = _interrupted_run(folder, monkeypatch)
    shutil.copy(chunks / "chunk-00000.npz", chunks / "chunk-00001.npz")  # another chunk's bounds
    with pytest.warns(run_sweep.ResumeWarning, match="chunk-00001.npz: from another sweep or another chunking"):
        res = run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=1)
    assert res.resumed_chunks == 1
    assert (folder / "out" / "grid" / "results.csv").read_bytes() == _fresh_csv(folder)


def test_leftover_temporary_chunk_files_are_removed(folder: Path, monkeypatch) -> None:
    chunks = _interrupted_run(folder, monkeypatch)
    (chunks / ".chunk-00002.npz.0123456789ab.tmp").write_bytes(b"half a chunk")  # a SIGKILL's leftover
    res = run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=1)
    assert res.resumed_chunks == 2
    assert (folder / "out" / "grid" / "results.csv").read_bytes() == _fresh_csv(folder)


# ---- links and files that are not ours


@pytest.mark.parametrize("planted", ["symlink", "file"])
def test_a_planted_partial_is_refused_and_left_alone(folder: Path, planted: str) -> None:
    out = folder / "out"
    out.mkdir()
    elsewhere = folder / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.txt").write_text("not twbr's")
    if planted == "symlink":
        (out / ".grid.partial").symlink_to(elsewhere, target_is_directory=True)
    else:
        (out / ".grid.partial").write_text("a user's file")
    res = CliRunner().invoke(app, ["sweep", str(folder / "grid.yaml"), "--out", str(out), "--workers", "1"])
    assert res.exit_code == 2, res.output
    assert res.stderr.splitlines() == [
        f"error: {out / '.grid.partial'}: {'a symlink' if planted == 'symlink' else 'not a folder'}, not the "
        "resume folder twbr makes; remove it (or choose another --out) to run this sweep"]
    assert _tree(elsewhere) == {"keep.txt": b"not twbr's"}
    assert sorted(p.name for p in out.iterdir()) == [".grid.partial"]
    if planted == "file":
        assert (out / ".grid.partial").read_text() == "a user's file"


def test_a_symlinked_chunks_folder_is_replaced_not_written_into(folder: Path, monkeypatch) -> None:
    chunks = _interrupted_run(folder, monkeypatch)
    elsewhere = folder / "elsewhere"
    shutil.move(chunks, elsewhere)  # the kept chunks, now behind a link
    chunks.symlink_to(elsewhere, target_is_directory=True)
    before = _tree(elsewhere)
    code, warnings = _resume_cli(folder)
    assert code == 0
    assert len(warnings) == 1 and "chunks: a symlink, not written by twbr; replaced" in warnings[0]
    assert _tree(elsewhere) == before, "nothing written into (or removed from) the link's target"
    assert (folder / "out" / "grid" / "results.csv").read_bytes() == _fresh_csv(folder)


# ---- every way of stopping ends in the resume message


@pytest.fixture()
def default_sigint():
    """SIGINT as in a twbr process (a test runner's worker may ignore it; Interruptions keeps that)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_stop_signals_end_like_ctrl_c(folder: Path, monkeypatch, default_sigint, sig: int) -> None:
    before = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)}
    _interrupt_after(monkeypatch, 2, sig)
    res = CliRunner().invoke(app, ["sweep", str(folder / "grid.yaml"), "--out", str(folder / "out"),
                                   "--workers", "1"])
    assert res.exit_code == EXIT_INTERRUPTED, res.output
    assert res.stderr.splitlines()[-1].endswith(f"interrupted: 2 of 3 chunks kept in "
                                                f"{folder / 'out' / '.grid.partial'}; run the same command "
                                                "to resume")
    assert {s: signal.getsignal(s) for s in before} == before, "the handlers are restored"
    monkeypatch.undo()
    assert run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=1).resumed_chunks == 2


def test_an_interrupt_a_compiled_kernel_wrapped_ends_in_the_resume_message(folder: Path, monkeypatch) -> None:
    """numba's dispatcher returns with the signal's KeyboardInterrupt set: Python raises a
    SystemError caused by it (the slow test below gets a real one)."""
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise SystemError("CPUDispatcher(<function closed_loop>) returned a result with an "
                              "exception set") from ki
    except SystemError as err:
        wrapped = err
    assert interrupted_by(wrapped) and not interrupted_by(SystemError("a real one"))
    _interrupt_after(monkeypatch, 1, wrapped)
    with pytest.raises(run_sweep.Interrupted, match="1 of 3 chunks kept") as err:
        run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=1)
    assert err.value.exit_code == EXIT_INTERRUPTED


def test_a_real_error_is_not_an_interruption(folder: Path, monkeypatch) -> None:
    _interrupt_after(monkeypatch, 1, RuntimeError("a bug"))
    with pytest.raises(RuntimeError, match="a bug"):
        run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=1)
    assert len(list((folder / "out" / ".grid.partial" / "chunks").glob("chunk-*.npz"))) <= 1


def test_interruptions_leave_other_sigint_handlers_alone() -> None:
    mine = signal.signal(signal.SIGINT, lambda *a: None)
    try:
        own = signal.getsignal(signal.SIGINT)
        with Interruptions():
            assert signal.getsignal(signal.SIGINT) is own
            assert signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL
        assert signal.getsignal(signal.SIGINT) is own
    finally:
        signal.signal(signal.SIGINT, mine)


def test_a_bad_scheduler_address_is_one_line_and_writes_nothing(folder: Path) -> None:
    pytest.importorskip("distributed")
    out = folder / "out"
    res = CliRunner().invoke(app, ["sweep", str(folder / "grid.yaml"), "--out", str(out),
                                   "--scheduler", "nonsense://nowhere:1"])
    assert res.exit_code == 2, res.output
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --scheduler nonsense://nowhere:1: cannot connect: ")
    assert not out.exists()


# ---- from outside: a subprocess killed at random moments

KILL_SWEEP = """\
name: kill
base: paper-closed-loop.yaml
case: MM-controller
simulation: {path: batch, t_end: 2, chunk_size: 6}
grid:
  initial_state.gamma: {start: -1.2, stop: 1.2, num: 12}
  initial_state.gamma_dot: {start: -3, stop: 3, num: 8}
success: balanced
report:
  heatmaps: [{x: initial_state.gamma, y: initial_state.gamma_dot, value: final_abs_gamma}]
"""
N_KILL_CHUNKS = 16  # 96 cases in chunks of 6


def _proc_stat(pid: int) -> list[str] | None:
    """Fields of ``/proc/PID/stat`` after the command name (state, ppid, ...), or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()


def _descendants(pid: int) -> list[object]:
    """Every process below ``pid``: psutil's processes, else ``(pid, start time)`` from /proc."""
    try:
        import psutil
    except ImportError:
        children: dict[int, list[int]] = {}
        for entry in Path("/proc").iterdir():
            st = _proc_stat(int(entry.name)) if entry.name.isdigit() else None
            if st is not None:
                children.setdefault(int(st[1]), []).append(int(entry.name))
        out, todo = [], [pid]
        while todo:
            for child in children.get(todo.pop(), []):
                st = _proc_stat(child)
                if st is not None:
                    out.append((child, st[19]))
                    todo.append(child)
        return out
    try:
        return list(psutil.Process(pid).children(recursive=True))
    except psutil.NoSuchProcess:
        return []


def _alive(procs: list[object]) -> list[int]:
    """The pids of ``procs`` still running (a zombie awaiting its reaper is not; a reused pid is not)."""
    alive = []
    for p in procs:
        if isinstance(p, tuple):
            st = _proc_stat(p[0])
            running = st is not None and st[0] not in ("Z", "X") and st[19] == p[1]
            pid = p[0]
        else:
            import psutil

            try:
                running = p.is_running() and p.status() not in (psutil.STATUS_ZOMBIE, psutil.STATUS_DEAD)
            except psutil.NoSuchProcess:
                running = False
            pid = p.pid
        if running:
            alive.append(pid)
    return alive


@pytest.fixture(scope="module")
def kill_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not (SCENARIOS / "paper-closed-loop.yaml").exists():
        pytest.skip("scenarios/paper-closed-loop.yaml (the closed-loop base) is not in this checkout")
    folder = tmp_path_factory.mktemp("kill")
    shutil.copy(SCENARIOS / "paper-closed-loop.yaml", folder)
    (folder / "kill.yaml").write_text(KILL_SWEEP, encoding="utf-8")
    return folder


def _sweep_cmd(folder: Path, out: Path, workers: int = 2) -> list[str]:
    return [sys.executable, "-m", "twbr_cli", "sweep", str(folder / "kill.yaml"), "--out", str(out),
            "--workers", str(workers)]


def _popen(cmd: list[str]) -> subprocess.Popen:
    """``cmd`` in a session of its own (as a shell's job: a Ctrl-C reaches its whole group), with
    SIGINT's default action (a test runner's worker may ignore it, and children inherit that)."""
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _partial(out: Path) -> Path:
    return out / ".kill.partial"


def _kept(out: Path) -> int:
    try:
        return sum(1 for p in (_partial(out) / "chunks").iterdir() if p.name.startswith("chunk-"))
    except OSError:
        return 0


def _sweeping(out: Path, pid: int) -> bool:
    """Whether process ``pid`` is in the sweep proper, its stop handlers in place: between the
    report's temporary folder ``.kill.tmp-<pid>-*`` made (:func:`twbr_cli.run.files.report_folder`,
    inside them) and its swap into place."""
    return any(out.glob(f".kill.tmp-{pid}-*"))


def _wait(proc: subprocess.Popen, until) -> None:
    while not until() and proc.poll() is None:
        time.sleep(0.002)


@pytest.fixture(scope="module")
def reference(kill_folder: Path) -> tuple[bytes, float, float]:
    """The uninterrupted run's results.csv, how long the command took and how long the sweep
    proper (its stop handlers in place) lasted [s]."""
    out = kill_folder / "reference"
    t0 = time.monotonic()
    proc = _popen(_sweep_cmd(kill_folder, out))
    _wait(proc, lambda: _sweeping(out, proc.pid))
    t1 = time.monotonic()
    _wait(proc, lambda: not _sweeping(out, proc.pid))
    t2 = time.monotonic()
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err
    return (out / "kill" / "results.csv").read_bytes(), time.monotonic() - t0, t2 - t1


def _start_and_stop(cmd: list[str], out: Path, sig: int, rng: random.Random, reference: tuple,
                    ) -> tuple[subprocess.Popen, list[object], str]:
    """Run ``cmd`` and send it ``sig`` at a random moment: half the time just after a random
    number of chunks are kept, else uniform over the whole command (SIGKILL) or over the sweep
    proper (SIGINT to the process group as a terminal's Ctrl-C, SIGTERM to the process).
    Returns the ended process, its descendants just before the signal, its stderr.

    SIGINT and SIGTERM are sent only while the sweep proper runs: Python's start-up (imports)
    and the CLI's last lines are not the sweep's to handle."""
    _, whole, sweep = reference
    proc = _popen(cmd)
    if rng.random() < 0.5:
        target = rng.randrange(0, N_KILL_CHUNKS)
        if sig != signal.SIGKILL:
            _wait(proc, lambda: _sweeping(out, proc.pid))
        _wait(proc, lambda: _kept(out) >= target)
        time.sleep(rng.uniform(0.0, 0.05))
    elif sig == signal.SIGKILL:
        deadline = time.monotonic() + rng.uniform(0.0, whole)
        _wait(proc, lambda: time.monotonic() >= deadline)
    else:
        _wait(proc, lambda: _sweeping(out, proc.pid))
        deadline = time.monotonic() + rng.uniform(0.0, sweep)
        _wait(proc, lambda: time.monotonic() >= deadline)
    kids = _descendants(proc.pid)
    if proc.poll() is None and (sig == signal.SIGKILL or _sweeping(out, proc.pid)):
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    return proc, kids, err


def _assert_no_worker_left(kids: list[object]) -> None:
    deadline = time.monotonic() + 10.0
    while _alive(kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(kids), f"worker processes outlived the sweep: {_alive(kids)}"


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "seed"), [(signal.SIGKILL, 1), (signal.SIGKILL, 2), (signal.SIGKILL, 3),
                                           (signal.SIGTERM, 4), (signal.SIGTERM, 5),
                                           (signal.SIGINT, 6), (signal.SIGINT, 7)])
def test_stopped_at_random_moments_the_sweep_resumes_byte_identical(kill_folder: Path, reference, sig: int,
                                                                    seed: int) -> None:
    """Two runs stopped at random moments, then one to the end: its results.csv is the
    uninterrupted run's, byte for byte; no worker outlives a stopped run; SIGINT and SIGTERM
    end in the resume message, without a traceback."""
    rng = random.Random(seed)
    out = kill_folder / f"out-{signal.Signals(sig).name}-{seed}"
    cmd = _sweep_cmd(kill_folder, out)
    for _ in range(2):
        proc, kids, err = _start_and_stop(cmd, out, sig, rng, reference)
        _assert_no_worker_left(kids)
        assert "Traceback" not in err, err
        if sig == signal.SIGKILL:
            assert proc.returncode in (0, -signal.SIGKILL), err
        elif proc.returncode != 0:  # 0: it finished before the moment came
            assert proc.returncode == EXIT_INTERRUPTED, err
            assert "run the same command to resume" in err.splitlines()[-1], err
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert (out / "kill" / "results.csv").read_bytes() == reference[0]
    assert not _partial(out).exists()


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_workers_die_with_the_sweep(kill_folder: Path, sig: int) -> None:
    out = kill_folder / f"orphans-{signal.Signals(sig).name}"
    proc = _popen(_sweep_cmd(kill_folder, out))
    while _kept(out) < 1 and proc.poll() is None:  # the workers are running
        time.sleep(0.002)
    kids = _descendants(proc.pid)
    assert proc.poll() is None and kids, "the sweep ended before it could be killed: make it longer"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    _assert_no_worker_left(kids)
    if sig == signal.SIGTERM:
        assert proc.returncode == EXIT_INTERRUPTED and err.rstrip().endswith("run the same command to resume"), err


@pytest.mark.slow
def test_ctrl_c_with_one_worker_inside_a_kernel_ends_in_the_resume_message(kill_folder: Path) -> None:
    """With --workers 1 the kernels run in the sweep's process: a SIGINT lands inside one."""
    out = kill_folder / "one-worker"
    proc = _popen(_sweep_cmd(kill_folder, out, workers=1))
    while _kept(out) < 2 and proc.poll() is None:
        time.sleep(0.001)
    assert proc.poll() is None, "the sweep ended before it could be interrupted: make it longer"
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "Traceback" not in err and "SystemError" not in err, err
    assert err.rstrip().endswith("run the same command to resume"), err


@pytest.mark.skipif(not fork_available(), reason="local workers are forked")
def test_ctrl_c_while_the_report_imports_keeps_the_chunks_finished_meanwhile(folder: Path, monkeypatch) -> None:
    """The sweep imports its report while the workers compute (``_report_imports``); a Ctrl-C
    landing there keeps every chunk they finished by then, and the next run computes none."""
    from test_executor import _all_done

    executors: list[Executor] = []

    class Recorded(Executor):
        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            executors.append(self)

    def interrupted_import() -> None:
        _all_done(executors[0])
        raise KeyboardInterrupt

    monkeypatch.setattr(run_sweep, "Executor", Recorded)
    monkeypatch.setattr(run_sweep, "_report_imports", interrupted_import)
    with pytest.raises(run_sweep.Interrupted, match="3 of 3 chunks kept"):
        run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=2)
    monkeypatch.undo()

    def not_again(ch):
        raise AssertionError(f"chunk {ch.index} was kept: it is not computed again")

    monkeypatch.setattr(run_sweep, "run_chunk", not_again)
    run_sweep.run_sweep_file(folder / "grid.yaml", folder / "out", workers=1)
    monkeypatch.undo()
    assert (folder / "out" / "grid" / "results.csv").read_bytes() == _fresh_csv(folder)
