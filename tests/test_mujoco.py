r"""twbr's equations are MuJoCo's, and the MuJoCo plant kind.

**The projection.** MuJoCo's model (:mod:`twbr_cli.sim.mjcf`) has 8 speeds: the chassis' free
joint (the axle midpoint's velocity in world axes, the angular velocity in chassis axes) and
the two wheel hinges. Rolling without side slip and without lift (the holonomic constraints
``z = r_w``, roll 0; the nonholonomic ones ``v_O . e_lateral = 0``,
``r_w phi_i_dot = u -+ l thetadot``) leaves twbr's 3 speeds ``v = (u, thetadot, gammadot)``::

    qvel = J v,   J = [[cos th, 0, 0], [sin th, 0, 0], [0, 0, 0],
                       [0, -sin g, 0], [0, 0, 1], [0, cos g, 0],
                       [1/r_w, -l/r_w, -1], [1/r_w, l/r_w, -1]]

MuJoCo's ``M_mj qacc + qfrc_bias = qfrc_actuator + J_c^T lambda`` with ``qacc = J vdot + Jdot v``;
the rolling constraints' forces ``J_c^T lambda`` do no work on any motion ``J v``
(``J_c J = 0``), so premultiplying by ``J^T`` eliminates them (Kane's / the Maggi projection)::

    (J^T M_mj J) vdot = J^T (qfrc_actuator - qfrc_bias - M_mj Jdot v)

and this must be MM's ``M vdot = f`` entry by entry (``mj_fullM`` for ``M_mj``). CM's forcing
differs from it exactly by ``+ m_ch h thetadot u sin(gamma)`` in the yaw row. Skipped without
mujoco; the tests that need no mujoco (the export, the parser, the missing-extra message) run
always.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.config.scenario import parse_scenario
from twbr_cli.dynamics import models
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.errors import InputError
from twbr_cli.kinds.base import CSV_COLUMNS
from twbr_cli.kinds.mujoco import CSV_EXTRA
from twbr_cli.sim import mjcf
from twbr_cli.sim.wheels import WHEEL_COLUMNS, wheel_angles

SCENARIO = """\
name: mj-demo
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
integration: {t_end: 0.2, sample_dt: 0.01}
mujoco: {timestep: 2.0e-4, timeconst: 0.002}
cases:
  - {id: MM, model: modified}
  - {id: MJ, model: mujoco}
"""


def _mujoco():
    return pytest.importorskip("mujoco")


def _random_state(rng: np.random.Generator) -> np.ndarray:
    return np.array([rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(-np.pi, np.pi),
                     rng.uniform(-np.pi, np.pi), rng.uniform(-5, 5), rng.uniform(-4, 4), rng.uniform(-8, 8)])


def _one_params(rng: np.random.Generator, make_params) -> RobotParams:
    """Random parameters of a physical robot (principal inertias a rigid body can have)."""
    while True:
        batch = make_params(rng, 1)
        p = batch.replace(**{k: float(v[0]) for k, v in batch.as_dict().items()})
        if not mjcf.inertia_problems(p):
            return p


def _projected(mujoco, p: RobotParams, x: np.ndarray, tau: tuple[float, float]):
    from twbr_cli.sim import mujoco_plant

    model, data = mujoco_plant.build(p, mjcf.MujocoSettings())
    mujoco_plant.set_state(model, data, x, p, tau)
    mujoco.mj_forward(model, data)
    M = mujoco_plant.full_mass_matrix(model, data)
    J = mjcf.rolling_jacobian(x[3], x[2], p)
    f = J.T @ (data.qfrc_actuator + data.qfrc_passive - data.qfrc_bias - M @ mjcf.rolling_jacobian_rate(x))
    return J.T @ M @ J, f, data


def test_mm_is_mujoco_and_cm_differs_by_the_modified_term(make_params) -> None:
    mujoco = _mujoco()
    rng = np.random.default_rng(11)
    for _ in range(40):
        p = _one_params(rng, make_params)
        x = _random_state(rng)
        tau = tuple(rng.uniform(-3, 3, 2))
        M_mj, f_mj, _ = _projected(mujoco, p, x, tau)
        M = models.mass_matrix(x, p)
        f_mm = np.array(models.forcing(x, p, *tau, model="modified"))
        f_cm = np.array(models.forcing(x, p, *tau, model="conventional"))
        scale_M, scale_f = np.max(np.abs(M)), 1.0 + np.max(np.abs(f_mm))
        assert np.max(np.abs(M_mj - M)) <= 1e-13 * scale_M
        assert np.max(np.abs(f_mj - f_mm)) <= 1e-12 * scale_f
        diff = f_cm - f_mj
        assert np.max(np.abs(diff - [0.0, models.modified_term(x, p), 0.0])) <= 1e-12 * scale_f
        assert abs(models.modified_term(x, p)) > 1e-9  # the test could tell CM from MM here


def test_state_mapping_round_trip_and_energy() -> None:
    mujoco = _mujoco()
    from twbr_cli.sim import mujoco_plant

    rng = np.random.default_rng(3)
    p = RobotParams.eq14()
    model, data = mujoco_plant.build(p, mjcf.MujocoSettings())
    for _ in range(20):
        x = _random_state(rng)
        mujoco_plant.set_state(model, data, x, p, (0.0, 0.0))
        mujoco.mj_forward(model, data)
        back, roll, z = mujoco_plant.read_state(data)
        assert np.allclose(back, x, rtol=0, atol=1e-12)
        assert abs(roll) < 1e-14 and z == pytest.approx(p.r_w, abs=1e-15)
        kinetic, potential = data.energy[1], data.energy[0] - mjcf.potential_offset(p)
        assert kinetic == pytest.approx(models.kinetic_energy(x, p), rel=1e-12, abs=1e-12)
        assert potential == pytest.approx(models.potential_energy(x, p), rel=1e-12, abs=1e-10)


def test_run_writes_the_common_columns_and_the_contacts(tmp_path: Path) -> None:
    _mujoco()
    path = tmp_path / "mj.yaml"
    path.write_text(SCENARIO)
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    folder = tmp_path / "out" / "mj-demo"
    header = (folder / "trajectory-MJ.csv").read_text().splitlines()[0]
    assert header == ",".join(CSV_COLUMNS + CSV_EXTRA + WHEEL_COLUMNS)
    table = np.loadtxt(folder / "trajectory-MJ.csv", delimiter=",", skiprows=1)
    mm = np.loadtxt(folder / "trajectory-MM.csv", delimiter=",", skiprows=1)
    assert table.shape == mm.shape[:1] + (len(CSV_COLUMNS + CSV_EXTRA + WHEEL_COLUMNS),)
    # before the lift, the MuJoCo robot follows MM (the contact is stiff, 0.2 s)
    assert np.max(np.abs(table[:, 4] - mm[:, 4])) < 1e-3
    # once the contacts carry the load, the normal forces hold the robot up (MM's are 28 and 43 N)
    columns = header.split(",")
    n1, n2 = table[-1, columns.index("N1")], table[-1, columns.index("N2")]
    assert np.all(table[:, columns.index("tau1")] == 0) and np.all(table[:, columns.index("tau2")] == 0)
    assert n1 > 0 and n2 > 0
    page = (folder / "index.html").read_text()
    assert "Error against MuJoCo before the first lift" in page and "MJ (MuJoCo, timeconst 0.002 s)" in page


@pytest.mark.slow
def test_paper_start_lifts_the_inner_wheel_near_twbrs_prediction() -> None:
    _mujoco()
    from twbr_cli.kinds import kind_of

    scenario = parse_scenario(SCENARIO.replace("t_end: 0.2", "t_end: 0.8").replace("timeconst: 0.002",
                                                                                   "timeconst: 0.0005"))
    results = {c.id: kind_of(c).run(c) for c in scenario.cases}
    mm, mj = results["MM"].contact, results["MJ"].contact
    assert mm["first_lift_wheel"] == mj["first_lift_wheel"] == 1
    assert abs(mj["first_lift_time"] - mm["first_lift_time"]) < 0.01


def test_export_mjcf_needs_no_mujoco_and_loads_in_mujoco(tmp_path: Path) -> None:
    path = tmp_path / "mj.yaml"
    path.write_text(SCENARIO)
    out = tmp_path / "robot.xml"
    result = CliRunner().invoke(app, ["export", "mjcf", str(path), "--case", "MM", "-o", str(out)])
    assert result.exit_code == 0, result.output
    text = out.read_text()
    for needle in ('mass="3.99"', 'diaginertia="0.068 0.043 0.044"', 'type="sphere" size="0.3"',
                   'timestep="0.0002"', 'solref="0.002 1.0"', '<flag energy="enable"/>', "<freejoint"):
        assert needle in text
    bad = CliRunner().invoke(app, ["export", "mjcf", str(path), "--case", "nope", "-o", str(tmp_path / "x.xml")])
    assert bad.exit_code == 2 and not (tmp_path / "x.xml").exists()
    # --out, as run, sweep, reproduce-paper and animate name where they write, does the same
    same = CliRunner().invoke(app, ["export", "mjcf", str(path), "--case", "MM", "--out", str(tmp_path / "o.xml")])
    assert same.exit_code == 0 and (tmp_path / "o.xml").read_text() == text
    try:
        import mujoco
    except ImportError:
        return
    model = mujoco.MjModel.from_xml_path(str(out))
    assert (model.nq, model.nv, model.nu, model.nkey) == (9, 8, 2, 1)
    assert model.body("chassis").mass[0] == pytest.approx(3.99)
    assert model.body("wheel1").inertia[1] == pytest.approx(RobotParams.eq14().I_1w)


@pytest.mark.parametrize("edit, message", [
    ("mujoco: {timestep: 2.0e-4, timeconst: 0.002}", None),
    ("mujoco: {timestep: 2.0e-4, timeconst: 0.0003}", "mujoco.timeconst: 0.0003 s is below 2 timestep"),
    ("mujoco: {timestep: 3.0e-3, timeconst: 0.02}", "integration.t_end: 0.2 s is not a whole number of mujoco.timestep"),
    ("mujoco: {timestep: 2.0e-4, stiff: 1}", "mujoco.stiff: unknown key"),
    ("mujoco: {timestep: 2.0e-4, integrator: leapfrog}", "mujoco.integrator: must be one of"),
    ("mujoco: {timestep: 2.0e-4, noslip_iterations: -1}", "mujoco.noslip_iterations: must be a whole number"),
])
def test_mujoco_section_is_validated(edit: str, message: str | None) -> None:
    text = SCENARIO.replace("mujoco: {timestep: 2.0e-4, timeconst: 0.002}", edit)
    if message is None:
        scenario = parse_scenario(text)
        assert scenario.cases[1].kind == "mujoco"
        return
    with pytest.raises(InputError) as err:
        parse_scenario(text, "s.yaml")
    assert any(message in line and line.startswith("s.yaml:") for line in err.value.problems), err.value.problems


def test_without_mujoco_a_mujoco_case_stops_with_one_line_exit_2(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)  # ``import mujoco`` now fails
    monkeypatch.delitem(sys.modules, "twbr_cli.sim.mujoco_plant", raising=False)
    import twbr_cli.sim

    monkeypatch.delattr(twbr_cli.sim, "mujoco_plant", raising=False)  # as if never imported
    path = tmp_path / "mj.yaml"
    path.write_text(SCENARIO)
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and "pip install 'twbr[mujoco]'" in lines[0]
    assert not (tmp_path / "out" / "mj-demo").exists()


def test_nothing_imports_mujoco_at_import_time() -> None:
    code = ("import sys, twbr_cli.cli, twbr_cli.run.scenario, twbr_cli.run.paper, twbr_cli.run.export, "
            "twbr_cli.kinds, twbr_cli.analysis.ledger; print('mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_beyond_rows_say_not_run_without_mujoco(monkeypatch) -> None:
    from twbr_cli.analysis import ledger

    monkeypatch.setitem(sys.modules, "mujoco", None)
    book = ledger.ledger({})
    assert [r["id"] for r in book["beyond"]] == [c.id for c in ledger.BEYOND_CLAIMS]
    assert all(r["status"] == ledger.NOT_CHECKED and r["evidence"].startswith("not run (mujoco not installed")
               for r in book["beyond"])
    assert len(book["claims"]) == len(ledger.CLAIMS)  # the paper's rows do not change


CROSS = """\
name: xc
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: "pi - 0.4", u: 1, theta_dot: 0.5, gamma_dot: 0}
integration: {t_end: 0.4, sample_dt: 0.01}
mujoco: {timestep: 2.0e-4}
cases:
  - {id: MM, model: modified}
  - {id: CM, model: conventional}
  - {id: mj-soft, model: mujoco, mujoco: {timeconst: 0.02}}
  - {id: mj-stiff, model: mujoco, mujoco: {timeconst: 0.001}}
"""


def test_crosscheck_claims_are_computed_from_the_run() -> None:
    _mujoco()
    from twbr_cli.analysis import ledger
    from twbr_cli.run.scenario import run_scenario, summary_dict

    result = run_scenario(parse_scenario(CROSS))
    record = ledger.study_record(summary_dict(result, []), result)
    (start,) = record["crosscheck"]
    assert [m["case"] for m in start["mujoco"]] == ["mj-soft", "mj-stiff"]  # softest first
    rows = {r["id"]: r for r in ledger.claim_rows({ledger.CROSSCHECK: record}, ledger.BEYOND_CLAIMS)}
    assert rows["mujoco-mm-before-lift"]["status"] == ledger.REPRODUCES, rows["mujoco-mm-before-lift"]
    assert rows["mujoco-lift-time"]["status"] == ledger.REPRODUCES  # the hanging start lifts nothing
    assert rows["mujoco-after-lift"]["status"] == ledger.NOT_CHECKED
    errors = [m["errors"]["MM"]["1"]["pos"] for m in start["mujoco"]]
    assert (rows["mujoco-stiffening"]["status"] == ledger.REPRODUCES) == (errors[1] < errors[0])
    # the same record without its MuJoCo cases is not a cross-check: the claims say what is missing
    assert "crosscheck" not in ledger.study_record({"cases": {}}, None)


def test_a_mujoco_case_is_refused_as_a_sweep_base(tmp_path: Path) -> None:
    from twbr_cli.config.sweep import load_sweep

    (tmp_path / "base.yaml").write_text(SCENARIO)
    (tmp_path / "s.yaml").write_text("name: s\nbase: base.yaml\ncase: MJ\n"
                                     "grid:\n  params.h: {start: 0.1, stop: 0.2, num: 2}\n")
    with pytest.raises(InputError) as err:
        load_sweep(tmp_path / "s.yaml")
    assert any("case: case 'MJ' is a mujoco case" in line for line in err.value.problems), err.value.problems


DRIVEN = SCENARIO.replace("  - {id: MJ, model: mujoco}\n", """\
  - {id: MJ, model: mujoco}
  - {id: MJ-step, model: mujoco, tau: {tau1: {step: {at: 0.1, before: 0, after: 0.5}}, tau2: 0}}
  - {id: MJ-const, model: mujoco, tau: [0.3, -0.2]}
  - {id: MJ-const-profile, model: mujoco, tau: {tau1: 0.3, tau2: {ramp: {start: 0, end: 1, from: -0.2, to: -0.2}}}}
""")


def test_a_torque_profile_drives_a_mujoco_case() -> None:
    """The profile is held over each MuJoCo step from its start: a step at 0.1 s leaves the run
    exactly the free one before it and not after; a profile that is constant is the constant case."""
    _mujoco()
    from twbr_cli.kinds import kind_of
    from twbr_cli.run.scenario import csv_header, trajectory_table

    scenario = parse_scenario(DRIVEN)
    runs = {c.id: kind_of(c).run(c) for c in scenario.cases if c.kind == "mujoco"}
    free, step = runs["MJ"], runs["MJ-step"]
    before, after = step.t <= 0.1 + 1e-12, step.t > 0.1 + 1e-12
    assert np.array_equal(step.states[:, before], free.states[:, before])
    assert np.max(np.abs(step.states[:, after] - free.states[:, after])) > 1e-6
    header = csv_header(step)
    table = trajectory_table(step)
    assert np.array_equal(table[:, header.index("tau1")], np.where(step.t >= 0.1, 0.5, 0.0))
    assert np.all(table[:, header.index("tau2")] == 0)
    np.testing.assert_array_equal(runs["MJ-const-profile"].states, runs["MJ-const"].states)


def test_a_mujoco_run_that_fails_is_a_failed_case() -> None:
    """A MuJoCo run whose state went non-finite before any sample is kept: the start, NaN forces,
    ``failure`` set, a CSV row all the same (runs without mujoco)."""
    from twbr_cli.kinds import kind_of
    from twbr_cli.run.scenario import case_summary, csv_header, trajectory_table
    from twbr_cli.sim.settings import SimulationError

    case = parse_scenario(SCENARIO).cases[1]
    result = kind_of(case).failed(case, SimulationError("MuJoCo blew up", t_fail=0.05), 0.0)
    assert result.failure == {"message": "MuJoCo blew up", "t": 0.05} and result.status == "simulation failed"
    table = trajectory_table(result)
    assert table.shape == (1, len(csv_header(result)))
    np.testing.assert_array_equal(table[0, 1:8], case.x0)
    assert np.isnan(table[0, csv_header(result).index("N1")])
    assert case_summary(result)["metrics"]["outcome"] == "simulation failed"
    # the cross-check page and summary.json of a study with it (beside a twbr case that ran)
    import json

    from twbr_cli.records import ScenarioResult
    from twbr_cli.run.scenario import render_scenario, summary_dict

    scenario = parse_scenario(SCENARIO)
    mm = kind_of(scenario.cases[0]).run(scenario.cases[0])
    study = ScenarioResult(scenario=scenario, cases=[mm, result])
    html = render_scenario(study, [])
    assert "MJ: the simulation failed at t = 0.05 s" in html and "the simulation failed</b> at t = 0.05 s" in html
    summary = json.loads(json.dumps(summary_dict(study, []), allow_nan=False))
    assert summary["simulation_failed"] and summary["cases"]["MJ"]["status"] == "simulation failed"


def test_linearize_refuses_a_mujoco_case(tmp_path: Path) -> None:
    """MuJoCo's plant is not one of twbr's equations: linearising it is refused, exit 2 (no mujoco needed)."""
    path = tmp_path / "mj.yaml"
    path.write_text(SCENARIO)
    res = CliRunner().invoke(app, ["linearize", str(path), "--case", "MJ"])
    assert res.exit_code == 2 and "'MJ' is a MuJoCo case" in res.output
    assert CliRunner().invoke(app, ["linearize", str(path), "--case", "MM"]).exit_code == 0


def test_wheel_angles_are_mujocos_hinges_and_roll_while_the_wheels_roll() -> None:
    """phi1, phi2 of a MuJoCo case are its hinge angles plus the chassis tilt (no rolling assumed);
    with both wheels down (0.2 s of the paper's start, before the lift at 0.57 s) they agree
    with the rolling quadrature of MuJoCo's own state, to the slip the stiff contact allows."""
    _mujoco()
    from twbr_cli.kinds import kind_of

    scenario = parse_scenario(SCENARIO, "mj.yaml")
    case = next(c for c in scenario.cases if c.id == "MJ")
    kind = kind_of(case)
    result = kind.run(case)
    phi1, phi2 = kind.wheel_angles(result)
    roll1, roll2 = wheel_angles(result.t, result.states, case.params)
    assert phi1[0] == phi2[0] == 0.0
    scale = np.max(np.abs(roll1)) + np.max(np.abs(roll2))
    assert scale > 1.0  # the wheels turned through more than a radian
    assert np.max(np.abs(phi1 - roll1)) < 1e-3 * scale
    assert np.max(np.abs(phi2 - roll2)) < 1e-3 * scale
    # and a sign error would show: the wheels turn opposite ways in the chassis frame of a spin
    assert not np.allclose(phi1, phi2)


def test_long_cases_on_workers_give_the_serial_numbers_in_order() -> None:
    """``twbr run``'s case workers (MuJoCo cases forked off, the others here): every array and
    the order of the start and finish calls are those of the serial run."""
    _mujoco()
    from twbr_cli.run.scenario import case_workers, run_scenario

    scenario = parse_scenario(CROSS)
    assert case_workers(scenario, 2) == 2 and case_workers(scenario, 1) == 0
    calls: list[tuple[str, str]] = []
    serial = run_scenario(scenario)
    parallel = run_scenario(scenario, on_case=lambda r: calls.append(("end", r.case.id)),
                            on_case_start=lambda c, i, n: calls.append(("start", c.id)), workers=2)
    ids = [c.id for c in scenario.cases]
    assert calls == [(what, i) for i in ids for what in ("start", "end")]
    for a, b in zip(serial.cases, parallel.cases):
        assert a.case.id == b.case.id
        assert np.array_equal(a.t, b.t) and np.array_equal(a.states, b.states, equal_nan=True)
        assert np.array_equal(a.energy_series, b.energy_series, equal_nan=True)
        assert a.energy == b.energy and a.checks == b.checks


def _proc_state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/status").read_text().split("State:")[1].split("\n")[0].lower()
    except (OSError, IndexError):
        return "zombie"  # gone


def test_an_interrupted_run_kills_its_case_workers() -> None:
    """Ctrl-C while the MuJoCo cases run on the workers: they are killed (SIGKILL, not left
    to finish their cases) before the interruption goes on."""
    _mujoco()
    import multiprocessing
    import signal

    from twbr_cli.run.scenario import run_scenario

    workers: list[multiprocessing.Process] = []

    def stop(case, index, total) -> None:
        if index == 2:  # the MuJoCo cases are running on the workers by now
            workers.extend(multiprocessing.active_children())
            raise KeyboardInterrupt

    slow = CROSS.replace("t_end: 0.4", "t_end: 20")  # ~10 s a MuJoCo case: still running when stopped
    with pytest.raises(KeyboardInterrupt):
        run_scenario(parse_scenario(slow), on_case_start=stop, workers=2)
    for w in workers:
        w.join(10.0)
    assert len(workers) == 2
    # none finished its case (exit 0): SIGKILL, or gone with its status already collected by the
    # pool's own thread (multiprocessing then reports it "started" with no exit code)
    assert all(w.exitcode in (-signal.SIGKILL, None) for w in workers)
    assert -signal.SIGKILL in [w.exitcode for w in workers]
    assert not any(os.path.exists(f"/proc/{w.pid}") and "zombie" not in _proc_state(w.pid) for w in workers)


def test_the_api_gives_the_cross_check_pages_figures() -> None:
    """A study with MuJoCo cases: figures() has each kind's own and the page's comparisons
    over all its cases (one per start), as the report draws them."""
    _mujoco()
    from twbr_cli import run_scenario as api_run

    study = api_run(CROSS)
    keys = set(study.figures())
    assert "start0" in keys and {"fig4", "fig5"} <= keys, keys
    (fig,) = study.figures("start0").values()
    assert len(fig.axes) == 4
    labels = {line.get_label() for line in fig.axes[0].get_lines()}
    assert {"MM (MM)", "CM (CM)"} <= labels and any("mj-soft" in lab for lab in labels), labels


def test_the_time_step_loops_normal_forces_are_wheel_forces_vertical_components() -> None:
    """``wheel_normals`` (the lift-off test of every time step) is ``wheel_forces(...)[:, 2]``
    to the bit, at every step of a run on which a wheel lifts, lands and rocks."""
    mujoco = _mujoco()
    from twbr_cli.config.scenario import load_scenario
    from twbr_cli.sim import mujoco_plant as mp

    s = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "crosscheck-mujoco.yaml")
    case = next(c for c in s.cases if c.id == "paper-mj-soft")  # lifts at 0.62 s, rocks after
    model, data = mp.build(case.params, case.options.settings)
    mp.set_state(model, data, case.x0, case.params, case.tau)
    geoms = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"wheel{w}") for w in (1, 2))
    f6, seen = np.zeros(6), set()
    for _ in range(12_000):  # 1.2 s
        mujoco.mj_step(model, data)
        full = mp.wheel_forces(model, data, geoms)[:, 2]
        fast = mp.wheel_normals(model, data, geoms, f6)
        assert fast[0] == full[0] and fast[1] == full[1], (data.time, fast, full)
        seen.add((full[0] > 0, full[1] > 0))
    assert {(True, True), (False, True)} <= seen  # both down, and wheel 1 off the ground


def test_long_cases_started_ahead_in_the_background_are_the_serial_numbers() -> None:
    """reproduce-paper's MuJoCo cases started at once on background workers (the lowest priority):
    collected by run_scenario with the numbers, order and callbacks of a serial run; a study with
    no long case has none started, and a set of studies without any starts no worker."""
    _mujoco()
    from twbr_cli.run.scenario import run_scenario, start_long_cases

    scenario = parse_scenario(CROSS)
    plain = parse_scenario(CROSS.split("  - {id: mj-soft")[0])  # MM and CM only
    assert start_long_cases([plain]) == (None, [{}])
    pool, started = start_long_cases([scenario, plain])
    assert pool is not None
    try:
        assert sorted(started[0]) == [2, 3] and started[1] == {}
        workers = list(pool._processes)
        deadline = time.monotonic() + 30.0  # each worker lowers its priority as it starts
        while (not all(os.getpriority(os.PRIO_PROCESS, pid) == 19 for pid in workers)
               and time.monotonic() < deadline):
            time.sleep(0.01)
        assert len(workers) == 2 and all(os.getpriority(os.PRIO_PROCESS, pid) == 19 for pid in workers)
        calls: list[tuple[str, str]] = []
        ahead = run_scenario(scenario, on_case=lambda r: calls.append(("end", r.case.id)),
                             on_case_start=lambda c, i, n: calls.append(("start", c.id)), started=started[0])
    finally:
        pool.shutdown(wait=True)
    assert calls == [(what, c.id) for c in scenario.cases for what in ("start", "end")]
    serial = run_scenario(scenario)
    for a, b in zip(serial.cases, ahead.cases):
        assert a.case.id == b.case.id and np.array_equal(a.states, b.states, equal_nan=True)
        assert a.energy == b.energy and a.checks == b.checks and a.contact == b.contact


def test_twbr_animate_names_a_mujoco_case_by_its_plant(tmp_path: Path, monkeypatch) -> None:
    """twbr animate titled every frame of a MuJoCo case "(MM)" (the model it is checked against),
    where the study page's player says "(MuJoCo, timeconst ... s)": both use player_styles."""
    _mujoco()
    from twbr_cli.run import animate as run_animate

    seen = []
    real = run_animate.animation_data
    monkeypatch.setattr(run_animate, "animation_data",
                        lambda cases, styles: seen.append(styles) or real(cases, styles))
    path = tmp_path / "s.yaml"
    path.write_text(SCENARIO)
    run_animate.animate_scenario(path, out=tmp_path / "a.gif")
    (styles,) = seen
    assert [s["label"] for s in styles] == ["MM (MM)", "MJ (MuJoCo, timeconst 0.002 s)"]
    assert styles[1]["color"] != styles[0]["color"]


@pytest.mark.slow  # (a MuJoCo page with its figures: ~4 s)
def test_a_start_that_lifts_nothing_has_no_lift_line_in_its_caption(tmp_path: Path) -> None:
    """Every start's figure caption promised 'the dashed red line: the stiffest MuJoCo run's first
    lift', also for a start where no MuJoCo run lifts a wheel (and the figure has no such line)."""
    _mujoco()
    from twbr_cli.run.scenario import run_scenario, write_outputs

    folder = write_outputs(run_scenario(parse_scenario(CROSS)), tmp_path)  # the hanging start lifts nothing
    page = (folder / "index.html").read_text(encoding="utf-8")
    assert "No MuJoCo run of this start lifts a wheel." in page and "dashed red line" not in page
    assert "<th>torques</th>" not in page  # no case is driven: no column


@pytest.mark.slow  # (a MuJoCo page with its figures: ~4 s)
def test_a_driven_cross_check_says_its_torques_and_what_its_drift_means(tmp_path: Path) -> None:
    """A cross-check of driven cases left their torques out of the page but the collapsed file,
    and showed max |E - E0| / E0 (the motors' work) as if it were drift."""
    _mujoco()
    from twbr_cli.run.scenario import run_scenario, write_outputs

    folder = write_outputs(run_scenario(parse_scenario(DRIVEN)), tmp_path)
    page = (folder / "index.html").read_text(encoding="utf-8")
    assert "<th>torques</th>" in page and "tau1 = " in page
    assert "A driven case's energy changes by the motors' work" in page
