"""The case engine (twbr_cli/run/engine.py): within its block a scenario's cases run on one
forked worker, with the numbers, order and callbacks of the in-process run; a dead worker is not
fatal; an interrupted block leaves no process behind; ``twbr run`` uses it and its parent never
loads numba."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import twbr_cli.kinds
from twbr_cli.config.scenario import load_scenario
from twbr_cli.process import fork_available
from twbr_cli.run import engine
from twbr_cli.run.scenario import run_scenario

ROOT = Path(__file__).resolve().parents[1]
needs_fork = pytest.mark.skipif(not fork_available(), reason="no fork start method")
_real_run_case = twbr_cli.kinds.run_case


def _short(name: str, t_end: float):
    s = load_scenario(ROOT / "scenarios" / name)
    short = dataclasses.replace(s.settings, t_end=t_end)
    return dataclasses.replace(s, settings=short,
                               cases=tuple(dataclasses.replace(c, settings=short) for c in s.cases))


def _where_run(case):
    """``kinds.run_case``, tagging the result with the process that computed it."""
    result = _real_run_case(case)
    result.seconds = -float(os.getpid())  # (a field the comparison below leaves out)
    return result


_where_run.__module__, _where_run.__qualname__ = "twbr_cli.kinds", "run_case"  # what the worker unpickles


@pytest.fixture
def engine_on(monkeypatch: pytest.MonkeyPatch):
    """The engine as the CLI starts it, though this test process has loaded numba already; its
    cases tagged with the pid that ran them."""
    monkeypatch.setattr(engine, "wanted", lambda: True)
    monkeypatch.setattr(twbr_cli.kinds, "run_case", _where_run)


def _same(a, b) -> None:
    assert [c.case.id for c in a.cases] == [c.case.id for c in b.cases]
    for x, y in zip(a.cases, b.cases):
        assert np.array_equal(x.t, y.t) and np.array_equal(x.states, y.states)
        assert np.array_equal(x.energy_series, y.energy_series)
        assert x.energy == y.energy and x.checks == y.checks
        assert x.metrics.keys() == y.metrics.keys()
        assert all(np.array_equal(x.metrics[k], y.metrics[k], equal_nan=True) for k in x.metrics)
        assert x.trajectory.extra.keys() == y.trajectory.extra.keys()
        assert all(np.array_equal(x.trajectory.extra[k], y.trajectory.extra[k]) for k in x.trajectory.extra)


@needs_fork
@pytest.mark.parametrize("name", ["paper-open-loop.yaml", "paper-closed-loop.yaml"])
def test_cases_on_the_engine_are_the_in_process_numbers(name: str, engine_on) -> None:
    scenario = _short(name, 2.0)
    here = run_scenario(scenario)
    calls: list[tuple[str, str]] = []
    with engine.case_engine():
        worker = next(iter(engine._active[0]._processes))
        there = run_scenario(scenario, on_case=lambda r: calls.append(("end", r.case.id)),
                             on_case_start=lambda c, i, n: calls.append(("start", c.id)))
    assert {c.seconds for c in here.cases} == {-float(os.getpid())}
    assert {c.seconds for c in there.cases} == {-float(worker)}, "every case ran on the engine's worker"
    assert calls == [(what, c.id) for c in scenario.cases for what in ("start", "end")]
    _same(here, there)


@needs_fork
def test_a_dead_engine_worker_leaves_the_cases_to_this_process(engine_on) -> None:
    scenario = _short("paper-open-loop.yaml", 1.0)
    with engine.case_engine():
        worker = next(iter(engine._active[0]._processes))
        os.kill(worker, signal.SIGKILL)
        result = run_scenario(scenario)
        assert not engine._active, "the broken engine was dropped"
    assert {c.seconds for c in result.cases} == {-float(os.getpid())}
    _same(run_scenario(scenario), result)


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0].lower()
    except (OSError, IndexError):
        return "gone"


@needs_fork
def test_an_interrupted_block_kills_the_engine_worker(engine_on) -> None:
    scenario = _short("paper-closed-loop.yaml", 1.0)
    with pytest.raises(KeyboardInterrupt), engine.case_engine():
        worker = next(iter(engine._active[0]._processes))

        def stop(case, index, total) -> None:
            raise KeyboardInterrupt

        run_scenario(scenario, on_case_start=stop)
    assert not engine._active
    assert _state(worker) in ("gone", "z (zombie)"), _state(worker)


def test_no_engine_where_it_cannot_help(monkeypatch: pytest.MonkeyPatch) -> None:
    """numba already loaded here (as in this test process), ``TWBR_SERIAL_CASES=1``: no worker;
    the block is then transparent."""
    import numba  # noqa: F401

    assert not engine.wanted()
    monkeypatch.delitem(sys.modules, "numba")
    monkeypatch.setenv(engine.SERIAL_CASES_ENV, "1")
    assert not engine.wanted()
    with engine.case_engine():
        assert not engine._active and engine.submit(None) is None


#: ``python -m twbr_cli ARGS`` as the console script runs it, reporting at exit whether numba was
#: loaded in this process and, for each case engine forked, whether typer was loaded by then.
_ENTRY_PROBE = ("import sys, atexit\n"
                "from twbr_cli.run import engine\n"
                "forks = []\n"
                "real = engine._started_engine\n"
                "def counted():\n"
                "    forks.append('typer' in sys.modules)\n"
                "    return real()\n"
                "engine._started_engine = counted\n"
                "atexit.register(lambda: print('numba loaded:', 'numba' in sys.modules, file=sys.stderr))\n"
                "atexit.register(lambda: print('engine forks (typer loaded):', forks, file=sys.stderr))\n"

                "from twbr_cli.__main__ import main\n"
                "sys.argv = ['twbr'] + sys.argv[1:]\n"
                "main()\n")


@pytest.mark.slow  # (4-7 s: make test-all runs it)
@needs_fork
def test_twbr_run_runs_its_cases_on_the_engine_and_never_loads_numba(tmp_path: Path) -> None:
    """The CLI's own process, entered as the console script enters it: the engine's worker is
    forked before typer is imported and the command adopts it (one fork); the cases' numbers
    come back from it, and numba (which only the engine's worker loads) is not in the parent's
    modules when the command ends."""
    text = (ROOT / "scenarios" / "paper-open-loop.yaml").read_text(encoding="utf-8")
    path = tmp_path / "s.yaml"
    path.write_text(text.replace("t_end: 100", "t_end: 2"), encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in (engine.SERIAL_CASES_ENV, "TWBR_SERIAL_FIGURES")}
    done = subprocess.run([sys.executable, "-c", _ENTRY_PROBE, "run", str(path), "--out", str(tmp_path / "a"), "-q"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "numba loaded: False" in done.stderr and "engine forks (typer loaded): [False]" in done.stderr
    serial = subprocess.run([sys.executable, "-m", "twbr_cli", "run", str(path), "--out", str(tmp_path / "b"), "-q"],
                            capture_output=True, text=True, env={**env, engine.SERIAL_CASES_ENV: "1"}, timeout=300)
    assert serial.returncode == 0, serial.stderr
    a, b = (json.loads((tmp_path / d / "paper-open-loop" / "summary.json").read_text()) for d in "ab")
    for case in a["cases"]:
        for key in ("energy", "final_state", "nfev", "samples", "checks"):
            assert a["cases"][case][key] == b["cases"][case][key], (case, key)
    for d in "ab":
        for case in ("MM", "CM"):
            assert (tmp_path / d / "paper-open-loop" / f"trajectory-{case}.csv").is_file()
    assert ((tmp_path / "a" / "paper-open-loop" / "trajectory-MM.csv").read_bytes()
            == (tmp_path / "b" / "paper-open-loop" / "trajectory-MM.csv").read_bytes())


@pytest.mark.slow  # (4-7 s: make test-all runs it)
@needs_fork
def test_a_failed_simulation_on_the_engine_is_the_in_process_failure(tmp_path: Path) -> None:
    """``twbr run`` as a user runs it (its own process, so the engine is used): a case whose
    simulation fails comes back as the failed result it is in process: exit 3, the same summary
    and the same CSVs as with ``TWBR_SERIAL_CASES=1``."""
    from test_failures import SCENARIO

    path = tmp_path / "mixed.yaml"
    path.write_text(SCENARIO, encoding="utf-8")
    env = {k: v for k, v in os.environ.items() if k not in (engine.SERIAL_CASES_ENV, "TWBR_SERIAL_FIGURES")}
    for folder, extra in (("a", {}), ("b", {engine.SERIAL_CASES_ENV: "1"})):
        done = subprocess.run([sys.executable, "-m", "twbr_cli", "run", str(path), "--out", str(tmp_path / folder),
                               "-q"], capture_output=True, text=True, env={**env, **extra}, timeout=300)
        assert done.returncode == 3, done.stderr
    a, b = (json.loads((tmp_path / d / "mixed" / "summary.json").read_text()) for d in "ab")
    assert a["simulation_failed"] and a["cases"]["diverges"]["failure"] == b["cases"]["diverges"]["failure"]
    for case in a["cases"]:
        for key in ("status", "energy", "final_state", "checks", "samples", "metrics"):
            assert a["cases"][case].get(key) == b["cases"][case].get(key), (case, key)
        assert ((tmp_path / "a" / "mixed" / f"trajectory-{case}.csv").read_bytes()
                == (tmp_path / "b" / "mixed" / f"trajectory-{case}.csv").read_bytes())


def test_the_console_script_starts_the_engine_only_for_commands_that_run_cases() -> None:
    from twbr_cli.__main__ import _engine_ahead

    assert _engine_ahead(["twbr", "run", "s.yaml"]) and _engine_ahead(["twbr", "reproduce-paper", "-q"])
    assert not _engine_ahead(["twbr", "run", "s.yaml", "--help"]) and not _engine_ahead(["twbr", "run", "-h"])
    assert not _engine_ahead(["twbr", "sweep", "s.yaml"]) and not _engine_ahead(["twbr"])


def _children() -> int:
    """Processes whose parent is this one (Linux /proc; -1 elsewhere)."""
    if not os.path.isdir("/proc"):
        return -1
    n = 0
    for d in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{d}/stat", encoding="ascii", errors="replace") as f:
                n += int(f.read().rsplit(")", 1)[1].split()[1]) == os.getpid()
        except (OSError, IndexError, ValueError):
            pass
    return n


@needs_fork
def test_a_prestarted_engine_is_adopted_by_the_block_or_killed_by_abandon(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(engine, "wanted", lambda: True)  # (this process may have loaded numba)
    before = _children()
    engine.prestart()
    assert len(engine._prestarted) == 1 and _children() in (before + 1, -1)
    engine.abandon()
    assert not engine._prestarted and _children() in (before, -1)
    engine.prestart()
    pool = engine._prestarted[0]
    with engine.case_engine():
        assert engine._active == [pool] and not engine._prestarted  # adopted, not forked again
    assert _children() in (before, -1)


@needs_fork
def test_an_engine_started_for_a_command_that_never_runs_is_killed(tmp_path: Path) -> None:
    """The console script forks the engine for ``run`` before it parses the command line; a
    command line that never reaches the engine's block (a missing file, an unknown option) still
    ends with its exit code (the worker is adopted and stopped, or killed by ``engine.abandon``)."""
    env = {k: v for k, v in os.environ.items() if k not in (engine.SERIAL_CASES_ENV, "TWBR_SERIAL_FIGURES")}
    path = tmp_path / "s.yaml"
    path.write_text((ROOT / "scenarios" / "paper-open-loop.yaml").read_text(encoding="utf-8"), encoding="utf-8")
    for argv in (["run", str(tmp_path / "missing.yaml")], ["run", str(path), "--no-such-option"]):
        ended = subprocess.run([sys.executable, "-c", _ENTRY_PROBE, *argv], capture_output=True, text=True,
                               env=env, timeout=60)
        assert ended.returncode == 2, ended.stderr
        assert "engine forks (typer loaded): [False]" in ended.stderr
