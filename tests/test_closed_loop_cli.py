"""The closed-loop study end to end: scenario loading (closed_loop cases, the controller
section, line-numbered errors), ``twbr run`` (exit 0 / 1 / 2, CSV columns, summary.json,
the report) and the shipped ``scenarios/paper-closed-loop.yaml``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.config.scenario import load_scenario, parse_scenario
from twbr_cli.control import sliding_mode as control_sliding_mode
from twbr_cli.dynamics.models import Model
from twbr_cli.errors import InputError
from twbr_cli.kinds.base import CSV_COLUMNS
from twbr_cli.kinds.closed_loop import CSV_EXTRA
from twbr_cli.sim import metrics as sim_metrics
from twbr_cli.sim.wheels import WHEEL_COLUMNS

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """\
name: cl-demo
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi/4, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 2, sample_dt: 0.01}
controller:
  rate_hz: 1000
  gains: {k1: 2, k2: 4, k3: 0.4, k4: 0.2, k5: 0.4, k6: 0.2, c1: 0.4, c2: 0.4, c3: 0.4}
  theta_dot_d: 1
cases:
  - id: MM-controller
    kind: closed_loop
    model: modified
    controller: {model: modified}
    checks: {work_energy_tolerance: 1.0e-6, balanced: {mm_balanced}}
  - id: CM-controller
    kind: closed_loop
    model: modified
    controller: {model: conventional, boundary_layer: 0.05, torque_limit: 2.5, params: {h: 0.22}}
"""


def write(folder: Path, text: str | None = None, mm_balanced: str = "false") -> Path:
    path = folder / "cl.yaml"
    path.write_text(text if text is not None else SCENARIO.replace("{mm_balanced}", mm_balanced))
    return path


def test_loader_builds_controller_configs(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path))
    mm, cm = s.cases
    assert mm.kind == cm.kind == "closed_loop"
    assert mm.model is cm.model is Model.MODIFIED  # the plant
    assert isinstance(mm.controller, control_sliding_mode.ControllerConfig)
    assert mm.controller.model is Model.MODIFIED and cm.controller.model is Model.CONVENTIONAL
    assert mm.controller.params == mm.params  # by default the controller knows the plant
    assert cm.controller.params == cm.params.replace(h=0.22) and cm.params.h == 0.2
    assert cm.controller.boundary_layer == 0.05 and cm.controller.torque_limit == 2.5
    assert mm.controller.boundary_layer is None and mm.controller.gains == control_sliding_mode.Gains()
    assert mm.checks.work_energy_tolerance == 1e-6 and mm.checks.balanced is False
    assert cm.checks.balanced is None
    assert mm.options.plant_integrator == "rk4" and mm.options.substeps == 1
    text = SCENARIO.replace("{mm_balanced}", "false").replace(
        "  theta_dot_d: 1\n", "  theta_dot_d: 1\n  plant_integrator: solve_ivp\n  substeps: 2\n")
    opts = parse_scenario(text).cases[1].options
    assert opts.plant_integrator == "solve_ivp" and opts.substeps == 2


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("controller: {model: modified}", "controller: {model: modfied}",
         "13: cases[0].controller.model: must be modified or conventional (MM, CM), got 'modfied'"),
        ("k3: 0.4", "k3: -0.4", "7: controller.gains.k3: must be non-negative, got -0.4"),
        ("k3: 0.4", "k9: 0.4", "7: controller.gains.k9: unknown key"),
        ("rate_hz: 1000", "rate_hz: 0", "6: controller.rate_hz: must be positive, got 0"),
        ("boundary_layer: 0.05", "boundary_layer: -1",
         "18: cases[1].controller.boundary_layer: must be positive"),
        ("checks: {work_energy_tolerance: 1.0e-6,", "checks: {tolerance: 1.0e-6,",
         "14: cases[0].checks.tolerance: unknown key"),
        ("controller: {model: modified}", "controller: {}",
         "10: cases[0].controller.model: missing"),
        ("rate_hz: 1000", "rate_hz: 333", "whole multiples of the control period"),
        ("theta_dot_d: 1", "substeps: 0", "8: controller.substeps: must be a positive whole number"),
        ("theta_dot_d: 1", "plant_integrator: euler",
         "8: controller.plant_integrator: must be one of rk4, solve_ivp, got 'euler'"),
        ("    checks:", "    expect: conserved\n    tolerance: 1.0e-8\n    checks:",
         "14: cases[0].expect: open-loop energy check"),
        ("balanced: {mm_balanced}", "tracks: true",
         "14: cases[0].checks.tracks: tracking is measured after 5 s: needs integration.t_end > 5"),
    ],
)
def test_bad_closed_loop_input_names_key_and_line(tmp_path: Path, old: str, new: str, message: str) -> None:
    assert old in SCENARIO
    path = write(tmp_path, SCENARIO.replace(old, new, 1).replace("{mm_balanced}", "false"))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert any(message in line for line in info.value.problems), info.value.problems


def test_a_shared_section_problem_is_one_line(tmp_path: Path) -> None:
    """The top-level controller: serves every case; its problem is reported once, not per case."""
    text = SCENARIO.replace("  theta_dot_d: 1\n", "  theta_dot_d: 1\n  params: {h: -1}\n")
    with pytest.raises(InputError) as info:
        load_scenario(write(tmp_path, text.replace("{mm_balanced}", "false")))
    assert len(info.value.problems) == 1, info.value.problems
    assert "9: controller.params.h: must be positive, got -1" in info.value.problems[0]


@pytest.mark.slow  # (4-7 s: make test-all runs it)
def test_run_writes_closed_loop_report(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(write(tmp_path)), "--out", str(out)])
    assert res.exit_code == 0, res.output
    folder = out / "cl-demo"
    assert sorted(p.name for p in folder.iterdir()) == [
        ".twbr-report", "index.html", "summary.json", "trajectory-CM-controller.csv", "trajectory-MM-controller.csv"]
    header = (folder / "trajectory-MM-controller.csv").read_text().splitlines()[0].split(",")
    assert header == [*CSV_COLUMNS, *CSV_EXTRA, *WHEEL_COLUMNS]  # the wheel angles always last
    assert header[: len(CSV_COLUMNS)] == list(CSV_COLUMNS)
    assert header[len(CSV_COLUMNS): len(CSV_COLUMNS) + 5] == ["tau1", "tau2", "s1", "s2", "s3"]
    table = np.loadtxt(folder / "trajectory-CM-controller.csv", delimiter=",", skiprows=1)
    assert table.shape == (201, len(header))
    assert np.max(np.abs(table[:, header.index("tau1")])) <= 2.5  # the torque limit

    summary = json.loads((folder / "summary.json").read_text())
    mm = summary["cases"]["MM-controller"]
    cm = summary["cases"]["CM-controller"]
    assert mm["model"] == cm["model"] == "modified"
    assert mm["controller_model"] == "modified" and cm["controller_model"] == "conventional"
    assert cm["controller"]["params"]["h"] == 0.22 and cm["controller"]["boundary_layer"] == 0.05
    for key in sim_metrics.METRIC_KEYS:
        assert key in mm["metrics"]
    assert mm["metrics"]["work_energy_residual"] < 1e-6
    assert mm["metrics"]["settle_time_gamma"] is None  # 2 s is too short to settle: null, not NaN
    assert mm["passed"] is True

    html = (folder / "index.html").read_text()
    for anchor in ("fig7", "fig8", "fig9", "fig10", "torques", "sliding", "work", "contact", "choices"):
        assert f'id="{anchor}"' in html
    assert "Torque split" in html and "τ1 = (τ_v + τ_w)/2" in html
    assert html.count("data:image/png;base64,") == 8  # Figs. 7-10, torques, sliding, work, contact


def test_failed_closed_loop_check_exit_1(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(write(tmp_path, mm_balanced="true")), "--out", str(out)])
    assert res.exit_code == 1, res.output
    assert "FAIL  MM-controller" in res.output and "balanced expected True" in res.output
    # t_end 2 s: no tracking window, said in words (the metric is NaN; it was printed "nan rad/s")
    assert "max |thetadot - thetadot_d| after 5 s not measured (t_end 2 s)" in res.output
    assert "nan" not in res.output
    assert "FAILED: MM-controller" in (out / "cl-demo" / "index.html").read_text()


def test_bad_closed_loop_input_exit_2_nothing_written(tmp_path: Path) -> None:
    out = tmp_path / "out"
    path = write(tmp_path, SCENARIO.replace("{mm_balanced}", "false").replace("k1: 2", "k1: two"))
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(out)])
    assert res.exit_code == 2
    assert res.stderr.splitlines() == [f"error: {path}:7: controller.gains.k1: must be a number or an "
                                       f"expression like pi/2: only numbers, pi, + - * / and parentheses "
                                       f"are allowed, got 'two'"]
    assert not out.exists()


def test_shipped_paper_closed_loop_scenario() -> None:
    s = load_scenario(ROOT / "scenarios/paper-closed-loop.yaml")
    assert s.settings.t_end >= 30
    assert s.x0[3] == pytest.approx(math.pi / 4) and not np.any(np.delete(s.x0, 3))
    models = {c.controller.model for c in s.cases}
    assert models == {Model.MODIFIED, Model.CONVENTIONAL}
    for c in s.cases:
        assert c.model is Model.MODIFIED and c.controller.gains == control_sliding_mode.Gains()
        assert c.controller.theta_dot_d == 1.0 and c.controller.params == c.params
    assert [c.controller.boundary_layer for c in s.cases[:2]] == [None, None]  # sgn as printed


@pytest.mark.slow
@pytest.mark.xdist_group("paper-closed-loop")
def test_paper_closed_loop_end_to_end(shipped_run) -> None:
    """The shipped study (``twbr run``'s code path, run once per session by the conftest fixture):
    every check passes (exit code 0), both controllers balance, only the MM-based one tracks."""
    result = shipped_run("paper-closed-loop")
    assert result.passed and not result.simulation_failed  # what `twbr run` turns into exit 0
    tmp_path = result.out_dir.parent
    summary = json.loads((tmp_path / "paper-closed-loop" / "summary.json").read_text())
    mm, cm = summary["cases"]["MM-controller"]["metrics"], summary["cases"]["CM-controller"]["metrics"]
    assert mm["balanced"] and cm["balanced"]
    assert mm["max_abs_theta_dot_error"] < 0.1 < 0.5 < cm["max_abs_theta_dot_error"]
    html = (tmp_path / "paper-closed-loop" / "index.html").read_text()
    assert "Balance: reproduced" in html and "Path: reproduced" in html


def test_parse_scenario_keeps_open_loop_working() -> None:
    text = """\
name: ol
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.1, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 1, sample_dt: 0.1}
cases:
  - {id: MM, model: modified}
"""
    s = parse_scenario(text)
    assert s.cases[0].kind == "open_loop" and s.cases[0].controller is None


def test_a_run_shorter_than_the_chatter_close_up_titles_it_by_its_length(tmp_path: Path) -> None:
    """The torque and sliding figures' lower row shows the first 2 s; a 1 s run has one row, the
    whole run (a "first 1 s" row repeated the "whole run" one above it)."""
    from twbr_cli.report import figures_closed
    from twbr_cli.run.scenario import run_scenario

    text = SCENARIO.replace("{mm_balanced}", "false").replace("t_end: 2", "t_end: 1")
    cases = run_scenario(parse_scenario(text, "cl.yaml")).cases
    assert figures_closed.chatter_zoom(cases) == 1.0
    titles = [ax.get_title(loc="left") for ax in figures_closed.fig_torques(cases).axes]
    assert titles == ["(a) τ1 (wheel 1, left), whole run", "(b) τ2 (wheel 2, right), whole run"]
    long = run_scenario(parse_scenario(text.replace("t_end: 1", "t_end: 3"), "cl.yaml")).cases
    assert figures_closed.chatter_zoom(long) == figures_closed.CHATTER_ZOOM_S
