"""Shared test factories: random states and parameters over the ranges a test asks for, and
scenario or sweep files written into the test's own temporary folder; and the expensive
outputs several tests read, made once per session.

Factories are fixtures (``make_states``, ``make_params``, ``write_file``) so a test names what
it builds; each takes its generator or seed explicitly, so every test stays reproducible.

How the suite is run (Makefile): ``make test`` is every test not marked ``slow``, ``make
test-all`` every test; both on every core with pytest-xdist and ``--dist loadgroup``. A test
that takes more than a few seconds gets ``@pytest.mark.slow`` (it still runs in CI, which runs
``make test-all``). Session fixtures here (``shipped_run``, ``installed_wheel``) are made once
per worker: tests that share one carry ``@pytest.mark.xdist_group(NAME)`` with the name given
in the fixture's docstring, so they land on the same worker and it is made once in all.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import sysconfig
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from twbr_cli.dynamics.params import PARAM_KEYS, RobotParams
from twbr_cli.dynamics.state import N_STATE, Idx
from twbr_cli.records import ScenarioResult
from twbr_cli.run.scenario import run_scenario_file

ROOT = Path(__file__).resolve().parents[1]

# The tests that stop a command with Ctrl-C send SIGINT to it and expect its one interrupted line.
# A shell without job control starts a background job (``pytest ... &`` in a script) with SIGINT
# ignored, every process it starts inherits that, and Python keeps an ignored SIGINT ignored: the
# commands under test would then run to the end (exit 0) whatever the signal, and those tests fail
# for a reason that is not twbr's. Here SIGINT gets Python's own handler back; a handler is not
# inherited across exec, so every command a test starts begins with the default, as at a terminal.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

#: Default ranges of :func:`random_states` (uniform), by state component [SI units, rad].
STATE_RANGES: dict[str, tuple[float, float]] = {
    "x": (-5.0, 5.0), "y": (-5.0, 5.0), "theta": (-10.0, 10.0), "gamma": (-2 * np.pi, 2 * np.pi),
    "u": (-5.0, 5.0), "theta_dot": (-4.0, 4.0), "gamma_dot": (-8.0, 8.0),
}


def random_states(rng: np.random.Generator, n: int, **ranges: tuple[float, float]) -> np.ndarray:
    """A batch ``(7, n)`` of states, each component uniform over its range (``STATE_RANGES``,
    overridden by keyword; a range ``(0, 0)`` fixes the component at zero)."""
    spans = {**STATE_RANGES, **ranges}
    x = np.empty((N_STATE, n))
    for i in Idx:
        lo, hi = spans[i.name]
        x[i] = rng.uniform(lo, hi, n) if hi > lo else lo
    return x


def random_params(rng: np.random.Generator, n: int, spread: tuple[float, float] = (0.5, 1.5),
                  base: RobotParams | None = None) -> RobotParams:
    """Parameters ``(n,)`` each scaled by a factor uniform over ``spread`` around ``base``
    (Table 5 by default), drawn in :data:`PARAM_KEYS` order."""
    base = base if base is not None else RobotParams.table5()
    return base.replace(**{k: getattr(base, k) * rng.uniform(*spread, n) for k in PARAM_KEYS})


@pytest.fixture
def make_states() -> Callable[..., np.ndarray]:
    return random_states


@pytest.fixture
def make_params() -> Callable[..., RobotParams]:
    return random_params


@pytest.fixture
def write_file(tmp_path: Path) -> Callable[[str, str], Path]:
    """``write_file(name, text)``: a file of the test's temporary folder (a scenario, a sweep)."""

    def write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture(scope="session")
def shipped_run(tmp_path_factory: pytest.TempPathFactory) -> Callable[[str], ScenarioResult]:
    """``shipped_run("paper-closed-loop")``: ``twbr run scenarios/<name>.yaml`` (in process, by
    :func:`run_scenario_file`: the result and the written folder ``result.out_dir``), run at
    most once per session and worker. Readers must not change the result or the files. Tests
    using a scenario carry ``@pytest.mark.xdist_group("<name>")``."""
    runs: dict[str, ScenarioResult] = {}

    def run(name: str) -> ScenarioResult:
        if name not in runs:
            runs[name] = run_scenario_file(ROOT / "scenarios" / f"{name}.yaml", tmp_path_factory.mktemp(name))
        return runs[name]

    return run


@pytest.fixture(scope="session")
def installed_wheel(tmp_path_factory: pytest.TempPathFactory) -> SimpleNamespace:
    """twbr built as a wheel and installed alone into a new venv whose dependencies come from
    this environment's site-packages (no network, no editable checkout on the path), then
    ``twbr scenarios`` and ``twbr reproduce-paper --out reports -q`` run in an empty folder.

    Returns ``site`` (the venv's site-packages), ``where`` (``twbr_cli.__file__`` as the venv
    imports it), ``listed`` and ``reproduced`` (the two finished processes) and ``reports``
    (the folder reproduce-paper wrote). Group: ``xdist_group("installed-wheel")``.
    """
    tmp = tmp_path_factory.mktemp("wheel")
    wheels = tmp / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-q", "-w", str(wheels)],
                   check=True, capture_output=True, timeout=600)
    wheel = next(wheels.glob("twbr-*.whl"))
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    site = Path(subprocess.run([str(venv / "bin" / "python"), "-c",
                                "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    # The dependencies: this environment's site-packages as a plain path entry (its .pth files,
    # the editable install's finder among them, are not processed from there).
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install",
                    "--no-deps", "-q", str(wheel)], check=True, capture_output=True, timeout=600)
    work = tmp / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    twbr = str(venv / "bin" / "twbr")
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import twbr_cli; print(twbr_cli.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True, check=True).stdout
    listed = subprocess.run([twbr, "scenarios"], cwd=work, env=env, capture_output=True, text=True, timeout=120)
    reproduced = subprocess.run([twbr, "reproduce-paper", "--out", "reports", "-q"], cwd=work, env=env,
                                capture_output=True, text=True, timeout=1200)
    return SimpleNamespace(site=site, where=where, listed=listed, reproduced=reproduced,
                           reports=work / "reports")
