"""Where a sweep's chunks run (twbr_cli.run.executor), and what this process does meanwhile:
``map_unordered(..., meanwhile=...)`` calls ``meanwhile`` once every chunk is handed out, and a
sweep imports its report (matplotlib) only then, not before its workers start."""

from __future__ import annotations

import subprocess
import sys
import textwrap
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
