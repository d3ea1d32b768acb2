"""A failed simulation keeps the rest: the other cases, summary.json, the CSVs and the report
are written, the failed case shows what failed and when, and the exit code (3) differs from
a failed check's (1). Sweeps: failed samples are data (exit 0) unless --strict (exit 3)."""

from __future__ import annotations

import csv
import json
import math
import textwrap
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.errors import EXIT_CHECK_FAILED, EXIT_OK, EXIT_SIMULATION_FAILED
from twbr_cli.sim import open_loop
from twbr_cli.sim.settings import IntegrationSettings, SimulationError

# A sliding-mode gain far too large for a 100 Hz loop: the sampled loop diverges within a few
# control periods and the state leaves the finite numbers (at t = 0.05 s).
SCENARIO = """\
name: mixed
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.3, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 0.5, sample_dt: 0.01}
controller: {model: modified, rate_hz: 100}
cases:
  - id: steady
    kind: closed_loop
    model: modified
  - id: diverges
    kind: closed_loop
    model: modified
    controller: {gains: {k2: 100000}}
    initial_state: {gamma: 1.4, gamma_dot: 4}
  - id: free
    model: modified
    expect: conserved
    tolerance: 1.0e-6
"""


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("tolerance", ["1.0e-6", "1.0e-30"])
def test_failed_case_keeps_the_rest(tmp_path: Path, tolerance: str) -> None:
    """A failed simulation exits 3, also when another case fails its check (1e-30)."""
    path = _write(tmp_path, "s.yaml", SCENARIO.replace("1.0e-6", tolerance))
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == EXIT_SIMULATION_FAILED, res.output
    assert "FAIL  diverges     simulation failed at t = 0.05 s" in res.output
    folder = tmp_path / "out" / "mixed"
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    assert summary["passed"] is False and summary["simulation_failed"] is True
    failed = summary["cases"]["diverges"]
    assert failed["status"] == "simulation failed" and failed["passed"] is False
    assert failed["failure"]["t"] == pytest.approx(0.05)
    assert "non-finite at t = 0.05 s" in failed["failure"]["message"]
    assert summary["cases"]["free"]["status"] == ("passed" if tolerance == "1.0e-6" else "check failed")
    assert summary["cases"]["steady"]["status"] == "passed"
    # the failed case's trajectory stops before the failure, every value finite
    rows = _rows(folder / "trajectory-diverges.csv")
    assert 1 <= len(rows) and float(rows[-1]["t"]) < 0.05
    assert all(math.isfinite(float(v)) for r in rows for v in r.values())
    assert len(_rows(folder / "trajectory-steady.csv")) == 51
    assert len(_rows(folder / "trajectory-free.csv")) == 51
    html = (folder / "index.html").read_text(encoding="utf-8")
    assert "diverges: the simulation failed at t = 0.05 s" in html


def test_check_failure_alone_exits_1(tmp_path: Path) -> None:
    text = SCENARIO
    text = text[:text.index("  - id: diverges")] + text[text.index("  - id: free"):]
    text = text.replace("tolerance: 1.0e-6", "tolerance: 1.0e-30")
    res = CliRunner().invoke(app, ["run", str(_write(tmp_path, "s.yaml", text)), "--out", str(tmp_path)])
    assert res.exit_code == EXIT_CHECK_FAILED, res.output


def test_open_loop_failure_keeps_the_run_up_to_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """An integrator failure (a right-hand side that blows up at t = 1.05: u' = u^2, u(0) = 1/1.05)
    raises with its time and the run up to it, samples and motor work included (the scipy path:
    the compiled one hands its failures to it, ``tests/test_dop853.py``)."""

    def blow_up(params, tau=(0.0, 0.0), model=None, drive=None):
        def fun(t: float, x: np.ndarray) -> np.ndarray:
            out = np.zeros(7)
            out[4] = x[4] * x[4]
            return out
        return fun

    monkeypatch.setattr(open_loop, "scalar_rhs", blow_up)
    x0 = np.array([0.0, 0.0, 0.0, 0.1, 1.0 / 1.05, 0.0, 0.0])
    with pytest.raises(SimulationError) as err:
        open_loop.simulate_open_loop("modified", RobotParams.table5(), x0,
                                     IntegrationSettings(t_end=2.0, sample_dt=0.1), tau=(0.1, 0.0),
                                     engine="scipy")  # the patched right-hand side is scipy's
    e = err.value
    assert e.t_fail is not None and 1.0 < e.t_fail <= 1.05 + 1e-6
    traj = e.trajectory
    assert traj is not None and traj.t[-1] == pytest.approx(1.0) and traj.t.size == 11
    assert np.allclose(traj.states[4], 1.0 / (1.05 - traj.t), rtol=1e-6)
    assert set(traj.extra) == {"tau1", "tau2", "work"} and traj.extra["work"].size == traj.t.size


BASE = """\
name: base
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.3, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 0.2, sample_dt: 0.01}
controller: {model: modified, rate_hz: 100}
cases:
  - id: CL
    kind: closed_loop
    model: modified
"""

SWEEP = """\
name: gains
base: base.yaml
case: CL
simulation: {path: single}
grid:
  controller.gains.k2: [1, 100000]
success: {metric: balanced}
"""


def test_open_loop_failing_in_its_first_step_keeps_x0_and_its_columns(tmp_path: Path) -> None:
    """A torque of 1e300 N m from t = 0 (past the soft limits with --force) fails DOP853 in its
    first step: exit 3, one line, and the failed case's CSV holds x0 with every column (the
    torques at t = 0, W = 0), not an internal error."""
    scenario = _write(tmp_path, "first-step.yaml", """\
        name: first-step
        params: {base: table5}
        initial_state: {x: 0, y: 0, theta: 0, gamma: 0.3, u: 0, theta_dot: 0, gamma_dot: 0}
        integration: {t_end: 1, sample_dt: 0.01}
        tau: {tau1: {step: {at: 0.5, before: 1.0e300, after: 0}}, tau2: 0}
        cases:
          - id: MM
            model: modified
            expect: work-energy
            tolerance: 1.0e-6
        """)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(scenario), "--out", str(out), "--force", "-q"])
    assert res.exit_code == EXIT_SIMULATION_FAILED, res.output
    assert "Traceback" not in res.output and "internal error" not in res.output
    rows = _rows(out / "first-step" / "trajectory-MM.csv")
    assert len(rows) == 1 and float(rows[0]["t"]) == 0.0
    assert float(rows[0]["tau1"]) == 1.0e300 and float(rows[0]["work"]) == 0.0
    summary = json.loads((out / "first-step" / "summary.json").read_text())
    assert summary["cases"]["MM"]["status"] == "simulation failed"


@pytest.mark.parametrize(("flags", "code"), [([], EXIT_OK), (["--strict"], EXIT_SIMULATION_FAILED)])
def test_sweep_failed_samples_are_data_unless_strict(tmp_path: Path, flags: list[str], code: int) -> None:
    _write(tmp_path, "base.yaml", BASE)
    spec = _write(tmp_path, "sweep.yaml", SWEEP)
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1",
                                   *flags])
    assert res.exit_code == code, res.output
    assert "1 failed to integrate" in res.output
    rows = _rows(tmp_path / "out" / "gains" / "results.csv")
    assert [r["failed"] for r in rows] == ["0", "1"]
    assert (tmp_path / "out" / "gains" / "index.html").exists()


@pytest.mark.slow  # (4-7 s: make test-all runs it)
def test_reproduce_paper_exits_3_when_a_study_fails(tmp_path: Path) -> None:
    folder = tmp_path / "scenarios"
    folder.mkdir()
    _write(folder, "paper-mixed.yaml", SCENARIO)
    res = CliRunner().invoke(app, ["reproduce-paper", "--scenarios", str(folder), "--out", str(tmp_path / "o")])
    assert res.exit_code == EXIT_SIMULATION_FAILED, res.output
    assert (tmp_path / "o" / "index.html").exists()
    assert (tmp_path / "o" / "mixed" / "trajectory-steady.csv").exists()


def test_help_documents_the_exit_codes() -> None:
    for command in ("run", "sweep", "reproduce-paper"):
        out = CliRunner().invoke(app, [command, "--help"]).output
        assert "Exit codes" in out and "3" in out, command
