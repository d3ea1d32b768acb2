"""``twbr run`` and ``twbr reproduce-paper`` end to end: exit codes 0 / 1 / 2, the files
written, and nothing clobbered by a bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from twbr_cli import load_scenario
from twbr_cli.cli import app
from twbr_cli.errors import InputError
from twbr_cli.kinds.base import CSV_COLUMNS
from twbr_cli.run.animate import animate_scenario
from twbr_cli.run.export import export_mjcf
from twbr_cli.run.paper import reproduce_paper
from twbr_cli.sim.wheels import WHEEL_COLUMNS

SCENARIO = """\
name: cli-demo
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
integration: {t_end: 1, sample_dt: 0.1}
cases:
  - id: MM
    model: modified
    expect: conserved
    tolerance: 1.0e-8
  - id: CM
    model: conventional
    expect: {cm_expect}
    tolerance: 1.0e-6
"""

HEADER = "t,x,y,theta,gamma,u,theta_dot,gamma_dot,kinetic,potential,energy"


def write(folder: Path, cm_expect: str = "not-conserved", text: str | None = None) -> Path:
    path = folder / "demo.yaml"
    path.write_text(text if text is not None else SCENARIO.replace("{cm_expect}", cm_expect))
    return path


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_run_ok_exit_0(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(write(tmp_path)), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "PASS  MM" in res.output and "PASS  CM" in res.output
    assert f"report: {out / 'cli-demo' / 'index.html'}" in res.output
    folder = out / "cli-demo"
    assert sorted(p.name for p in folder.iterdir()) == [
        ".twbr-report", "index.html", "summary.json", "trajectory-CM.csv", "trajectory-MM.csv"]
    for cid in ("MM", "CM"):
        lines = (folder / f"trajectory-{cid}.csv").read_text().splitlines()
        # the common columns, the open-loop ones (torques, motor work, normal forces), the wheel angles
        assert lines[0] == HEADER + ",tau1,tau2,work,N1,N2," + ",".join(WHEEL_COLUMNS)
        assert HEADER == ",".join(CSV_COLUMNS)
        assert len(lines) == 1 + 11


def test_failed_check_exit_1_report_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(write(tmp_path, cm_expect="conserved")), "--out", str(out)])
    assert res.exit_code == 1, res.output
    assert "FAIL  CM" in res.output and "failed: energy conserved: max relative drift" in res.output
    assert "Checks FAILED: CM" in (out / "cli-demo" / "index.html").read_text()


def test_bad_input_exit_2_nothing_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    bad = SCENARIO.replace("{cm_expect}", "conserved").replace("base: table5", "base: table5, h: -1").replace(
        "model: conventional", "model: conventionl")
    path = write(tmp_path, text=bad)
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(out)])
    assert res.exit_code == 2
    assert res.stderr.splitlines() == [
        f"error: {path}:2: params.h: must be positive, got -1",
        f"error: {path}:11: cases[1].model: must be modified or conventional (MM, CM), got 'conventionl'",
    ]
    assert not out.exists()


def test_bad_input_does_not_clobber_previous_report(tmp_path: Path) -> None:
    out = tmp_path / "out"
    path = write(tmp_path)
    assert CliRunner().invoke(app, ["run", str(path), "--out", str(out)]).exit_code == 0
    before = snapshot(out)
    path.write_text(SCENARIO.replace("{cm_expect}", "maybe"))
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(out)])
    assert res.exit_code == 2 and "cases[1].expect: must be one of" in res.stderr
    assert snapshot(out) == before
    res = CliRunner().invoke(app, ["run", str(tmp_path / "missing.yaml"), "--out", str(out)])
    assert res.exit_code == 2 and "no such file" in res.stderr
    assert snapshot(out) == before


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
def test_reproduce_paper_command(tmp_path: Path) -> None:
    scen = tmp_path / "scenarios"
    scen.mkdir()
    (scen / "paper-demo.yaml").write_text(SCENARIO.replace("{cm_expect}", "not-conserved").replace("cli-demo", "paper-demo"))
    out = tmp_path / "reports"
    res = CliRunner().invoke(app, ["reproduce-paper", "--scenarios", str(scen), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "index.html").exists() and (out / "paper-demo" / "index.html").exists()
    (scen / "paper-demo.yaml").write_text(SCENARIO.replace("{cm_expect}", "conserved").replace("cli-demo", "paper-demo"))
    res = CliRunner().invoke(app, ["reproduce-paper", "--scenarios", str(scen), "--out", str(out)])
    assert res.exit_code == 1
    assert "FAILED" in (out / "index.html").read_text()


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
def test_console_entry_point_subprocess(tmp_path: Path) -> None:
    """``python -m twbr_cli run`` as a real process: exit code and files."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "twbr_cli", "run", str(write(tmp_path)), "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (out / "cli-demo" / "summary.json").exists()


SWEEP = """\
name: a-sweep
base: demo.yaml
case: MM
grid:
  initial_state.gamma: [0.5, 1.0]
success: {metric: energy_max_rel_drift, below: 1.0}
"""


@pytest.mark.parametrize("command", [["run"], ["linearize"], ["animate", "--out", "{tmp}/a.gif"],
                                     ["export", "mjcf"], ["reproduce-paper"]])
def test_a_sweep_file_where_a_scenario_is_expected_is_one_line(tmp_path: Path, command: list[str]) -> None:
    """Not a line for each of its keys (base: unknown key, ..., cases: missing): one line saying
    what the file is and which command runs it."""
    write(tmp_path)
    folder = tmp_path / "papers"
    folder.mkdir()
    spec = folder / "paper-sweep.yaml"  # also what reproduce-paper globs
    spec.write_text(SWEEP)
    args = [a.replace("{tmp}", str(tmp_path)) for a in command]
    args += ["--scenarios", str(folder)] if command == ["reproduce-paper"] else [str(spec)]
    if command[0] in ("run", "reproduce-paper"):
        args += ["--out", str(tmp_path / "out")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2, res.output
    assert res.output.splitlines() == [f"error: {spec}:2: this is a sweep file (base: with grid: or random:, "
                                       "no cases:), not a scenario: run it with twbr sweep"]
    assert not (tmp_path / "out").exists() and not (tmp_path / "a.gif").exists()


def test_reproduce_paper_says_what_is_wrong_with_its_scenarios_folder(tmp_path: Path) -> None:
    """A missing folder, a file and a folder without paper-*.yaml: three messages, not one."""
    (tmp_path / "afile").write_text("x")
    (tmp_path / "empty").mkdir()
    for given, why in (("missing", "no such folder"), ("afile", "not a folder"),
                       ("empty", "no paper-*.yaml scenario files")):
        res = CliRunner().invoke(app, ["reproduce-paper", "--scenarios", str(tmp_path / given),
                                       "--out", str(tmp_path / "out")])
        assert res.exit_code == 2, res.output
        assert res.output.splitlines() == [f"error: --scenarios: {tmp_path / given}: {why}"]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("args", [["run", ""], ["run", "{demo}", "--out", ""], ["linearize", ""],
                                  ["animate", "{demo}", "--out", ""], ["export", "mjcf", "{demo}", "-o", ""],
                                  ["reproduce-paper", "--scenarios", ""], ["sweep", ""],
                                  ["scenarios", "copy", "paper-open-loop", ""]])
def test_an_empty_path_is_named_as_empty(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                         args: list[str]) -> None:
    """'' (an unset "$DIR") is a usage error saying so, never '.', the folder Path('') makes of it
    (".: exists and is a folder", ".: is a folder", or a report written into the current folder)."""
    monkeypatch.chdir(tmp_path)
    demo = str(write(tmp_path))
    before = snapshot(tmp_path)
    res = CliRunner().invoke(app, [demo if a == "{demo}" else a for a in args])
    assert res.exit_code == 2, res.output
    assert "'' is an empty path" in res.output and ".:" not in res.output
    assert snapshot(tmp_path) == before


def test_an_empty_path_given_to_the_library_is_named_as_empty(tmp_path: Path) -> None:
    demo = write(tmp_path)
    for call, line in ((lambda: load_scenario(""), "'': an empty path, not a scenario file"),
                       (lambda: export_mjcf(demo, None, ""), "--output: '': an empty path, not a file name"),
                       (lambda: animate_scenario(demo, None, ""), "--out: '': an empty path, not a file name"),
                       (lambda: reproduce_paper("", tmp_path / "out"), "--scenarios: '': an empty path, not a folder")):
        with pytest.raises(InputError) as info:
            call()
        assert info.value.problems == [line]
    assert not (tmp_path / "out").exists()
