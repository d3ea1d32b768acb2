"""Where a sweep's chunks run (twbr_cli.run.executor), and what this process does meanwhile:
``map_unordered(..., meanwhile=...)`` calls ``meanwhile`` once every chunk is handed out, and a
sweep imports its report (matplotlib) only then, not before its workers start."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from test_sweep import BASE, GRID, write

from twbr_cli.process import fork_available
from twbr_cli.run.executor import Executor

ROOT = Path(__file__).resolve().parents[1]


def _square(x: int) -> int:
    return x * x


@pytest.mark.parametrize("workers", [1, 2])
def test_meanwhile_is_called_once_after_every_item_is_handed_out(workers):
    if workers > 1 and not fork_available():
        pytest.skip("local workers are forked")
    events: list[str] = []
    executor = Executor(None, workers)
    try:
        for item, result in executor.map_unordered(_square, [1, 2, 3, 4], meanwhile=lambda: events.append("started")):
            events.append(f"{item}:{result}")
    finally:
        executor.close()
    assert events[0] == "started" and events.count("started") == 1
    assert sorted(events[1:]) == ["1:1", "2:4", "3:9", "4:16"]


@pytest.mark.skipif(not fork_available(), reason="local workers are forked")
def test_a_sweep_imports_matplotlib_only_once_its_workers_compute(tmp_path):
    """The real command, in its own process: at the moment the chunk workers are forked,
    matplotlib is not loaded (it is imported while they compute), and the report is written."""
    write(tmp_path, "base.yaml", BASE)
    write(tmp_path, "grid.yaml", GRID)
    probe = textwrap.dedent(f"""\
        import sys
        from twbr_cli import cli
        from twbr_cli.run import executor
        make_pool = executor.Executor._local_pool
        def local_pool(self):
            print("matplotlib loaded when the workers fork:", "matplotlib" in sys.modules, flush=True)
            return make_pool(self)
        executor.Executor._local_pool = local_pool
        sys.argv = ["twbr", "sweep", {str(tmp_path / 'grid.yaml')!r}, "--out", {str(tmp_path / 'out')!r},
                    "-q", "--workers", "2"]
        cli.main()
        """)
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "matplotlib loaded when the workers fork: False" in done.stdout
    assert (tmp_path / "out" / "grid" / "index.html").is_file()


def _all_done(executor: Executor) -> None:
    """Wait (at most 60 s) until the workers have finished every item of the executor's map."""
    deadline = time.monotonic() + 60
    while not all(f.done() for f in executor._unyielded) and time.monotonic() < deadline:
        time.sleep(0.01)


@pytest.mark.skipif(not fork_available(), reason="local workers are forked")
def test_an_interruption_during_meanwhile_leaves_the_finished_items_to_keep():
    """Ctrl-C while ``meanwhile()`` runs (a sweep importing its report): the items the workers
    finished meanwhile are still there for the caller to keep, not lost with the map."""
    executor = Executor(None, 2)

    def interrupted() -> None:
        _all_done(executor)
        raise KeyboardInterrupt

    try:
        with pytest.raises(KeyboardInterrupt):
            for _ in executor.map_unordered(_square, [1, 2, 3, 4], meanwhile=interrupted):
                raise AssertionError("nothing is yielded before meanwhile returns")
        assert sorted(executor.finished()) == [(1, 1), (2, 4), (3, 9), (4, 16)]
        assert executor.finished() == []  # (handed over once)
    finally:
        executor.close(kill=True)


@pytest.mark.skipif(not fork_available(), reason="local workers are forked")
def test_an_interruption_while_the_caller_keeps_a_result_leaves_it_and_the_rest():
    """Ctrl-C while the caller is keeping one result: that one (the caller may not have kept it
    whole) and every other finished one are handed over; the ones it went through are not."""
    executor = Executor(None, 2)
    kept = []
    try:
        with pytest.raises(KeyboardInterrupt):
            for item, result in executor.map_unordered(_square, [1, 2, 3, 4], meanwhile=lambda: _all_done(executor)):
                if len(kept) == 2:
                    raise KeyboardInterrupt
                kept.append((item, result))
        rest = executor.finished()
        assert len(rest) == 2 and sorted(kept + rest) == [(1, 1), (2, 4), (3, 9), (4, 16)]
    finally:
        executor.close(kill=True)
