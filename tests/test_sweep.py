"""twbr sweep: sweep-file validation, sampling, chunked resumable runs, workers and Dask."""

from __future__ import annotations

import csv
import dataclasses
import json
import re
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.config import sweep as config_sweep
from twbr_cli.control import sliding_mode as control_sliding_mode
from twbr_cli.dynamics.models import Model
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.errors import InputError
from twbr_cli.kinds.closed_loop import ClosedLoopChecks, ClosedLoopOptions
from twbr_cli.records import Case
from twbr_cli.run import sweep as run_sweep
from twbr_cli.sim import metrics as sim_metrics

BASE = """\
name: base
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
integration: {t_end: 0.5, sample_dt: 0.01}
cases:
  - id: MM
    model: modified
"""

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
  heatmaps: [{x: initial_state.gamma, y: model, value: energy_max_rel_drift}]
  success: [{x: initial_state.gamma}]
  curves: [{x: initial_state.gamma, y: energy_max_rel_drift, group: model, logy: true}]
"""


def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture()
def folder(tmp_path: Path) -> Path:
    write(tmp_path, "base.yaml", BASE)
    return tmp_path


def test_grid_sweep_writes_csv_and_report(folder: Path) -> None:
    spec = write(folder, "grid.yaml", GRID)
    res = run_sweep.run_sweep_file(spec, folder / "out", workers=1, )
    rows = read_csv(folder / "out" / "grid" / "results.csv")
    assert len(rows) == 10 == res.n_samples
    assert {"initial_state.gamma", "model", "energy_max_rel_drift", "passed", "final_gamma"} <= set(rows[0])
    # MM conserves energy (passes), CM does not: the criterion separates the two models
    for r in rows:
        expected = "1" if r["model"] == "modified" else "0"
        assert r["passed"] == expected or float(r["initial_state.gamma"]) == 0.0
    html = (folder / "out" / "grid" / "index.html").read_text()
    assert html.count("data:image/png;base64,") == 3
    assert "path <code>batch</code> (fixed-step RK4, h = 0.001 s; backend auto);" in html  # no control period
    assert "A cell holds" not in html  # one sample a cell: the map shows every sample
    assert not list((folder / "out").glob(".grid*")), "partial and temporary folders are removed"


def test_results_do_not_depend_on_workers_or_chunks(folder: Path) -> None:
    spec = write(folder, "grid.yaml", GRID)
    run_sweep.run_sweep_file(spec, folder / "a", workers=1, )
    write(folder, "grid.yaml", GRID.replace("chunk_size: 4", "chunk_size: 3"))
    run_sweep.run_sweep_file(spec, folder / "b", workers=2, )
    a = (folder / "a" / "grid" / "results.csv").read_text()
    b = (folder / "b" / "grid" / "results.csv").read_text()
    assert a == b


def test_interrupted_sweep_resumes(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = write(folder, "grid.yaml", GRID)
    real = run_sweep.run_chunk
    calls = {"n": 0}

    def flaky(chunk):
        calls["n"] += 1
        if calls["n"] > 2:
            raise KeyboardInterrupt
        return real(chunk)

    monkeypatch.setattr(run_sweep, "run_chunk", flaky)
    with pytest.raises(run_sweep.Interrupted, match="2 of 3 chunks kept"):
        run_sweep.run_sweep_file(spec, folder / "out", workers=1, )
    assert not (folder / "out" / "grid").exists(), "no half-written report"
    kept = list((folder / "out" / ".grid.partial" / "chunks").glob("chunk-*.npz"))
    assert len(kept) == 2  # two chunks finished before the interruption
    monkeypatch.setattr(run_sweep, "run_chunk", real)
    res = run_sweep.run_sweep_file(spec, folder / "out", workers=1, )
    assert res.resumed_chunks == 2
    run_sweep.run_sweep_file(spec, folder / "fresh", workers=1, )
    assert (folder / "out" / "grid" / "results.csv").read_text() == \
        (folder / "fresh" / "grid" / "results.csv").read_text()


def test_changed_sweep_file_discards_old_chunks(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = write(folder, "grid.yaml", GRID)
    partial = folder / "out" / ".grid.partial" / "chunks"
    partial.mkdir(parents=True)
    (partial.parent / "config_sweep.json").write_text('{"digest": "stale"}')
    np.savez(partial / "chunk-00000.npz", energy_max_rel_drift=np.full(4, 99.0))
    run_sweep.run_sweep_file(spec, folder / "out", workers=1, )
    rows = read_csv(folder / "out" / "grid" / "results.csv")
    assert all(float(r["energy_max_rel_drift"]) < 1 for r in rows)


RANDOM = """\
name: rnd
base: base.yaml
case: MM
simulation: {dt: 0.001, chunk_size: 16}
random:
  seed: 11
  samples: 40
  vary:
    initial_state.u: {uniform: [0, 2]}
    params.h: {relative: {uniform: [-0.1, 0.1]}}
  relative_errors:
    size: {uniform: [0, 0.3]}
    keys: [params.m_ch, params.I_yy]
success: {metric: energy_max_rel_drift, below: 1.0e-6}
report:
  success: [{x: error_size, bins: 4}]
  heatmaps: [{x: initial_state.u, y: error_size, value: passed, bins: 5}]
"""


def test_random_samples_are_seeded_and_relative(folder: Path) -> None:
    path = write(folder, "rnd.yaml", RANDOM)
    a, b = config_sweep.load_sweep(path), config_sweep.load_sweep(path)
    for k in a.samples:
        assert np.array_equal(a.samples[k], b.samples[k])
    s = a.samples
    assert np.all((s["initial_state.u"] >= 0) & (s["initial_state.u"] <= 2))
    assert np.allclose(s["params.h"], 0.2 * (1 + s["rel.params.h"]))
    assert np.all(np.abs(s["rel.params.m_ch"]) <= s["error_size"])
    assert np.allclose(s["params.m_ch"], 3.99 * (1 + s["rel.params.m_ch"]))
    res = run_sweep.run_sweep(a, folder / "out", workers=1, )
    rows = read_csv(folder / "out" / "rnd" / "results.csv")
    assert len(rows) == 40 and res.n_passed == 40  # MM conserves energy for every parameter set


BAD_BASE = BASE.replace("params: {base: eq14}", "params: {base: eq14, m_ch: -1, h: 0}")


@pytest.mark.parametrize(
    ("text", "messages"),
    [
        (GRID.replace("case: MM", "case: XX"), ["bad.yaml:3: case: no case 'XX' in {folder}/base.yaml"]),
        (GRID.replace("initial_state.gamma:", "initial_state.gama:"),
         ["bad.yaml:6: grid.initial_state.gama: unknown state 'gama'"]),
        (GRID.replace("num: 5", "num: -5"),
         ["bad.yaml:6: grid.initial_state.gamma.num: must be a positive whole number, got int (-5)"]),
        (GRID.replace("path: batch", "path: fast"),
         ["bad.yaml:4: simulation.path: must be one of batch, single, got 'fast'"]),
        (GRID.replace("model: [modified, conventional]", "model: [modified, bogus]"),
         ["bad.yaml:7: grid.model[1]: unknown model 'bogus'"]),
        (GRID.replace("y: model", "y: params.h"),
         ["bad.yaml:10: report.heatmaps[0].y: 'params.h' is not a varied column"]),
        (GRID + "extra: 1\n", ["bad.yaml:13: extra: unknown key"]),
        (GRID.replace("  model: [modified, conventional]\n", "  controller.gains.k1: [1, 2]\n"),
         ["bad.yaml:7: grid.controller.gains.k1: the base case is open loop"]),
        (GRID.replace("base: base.yaml", "base: nothere.yaml"),
         ["bad.yaml:2: base: the base scenario nothere.yaml does not load (1 problem, below)",
          "{folder}/nothere.yaml: no such file"]),
        (GRID.replace("model: [modified, conventional]", "integration.rtol: [1.0e-6]"),
         ["bad.yaml:4: simulation.path: integration.rtol varies only with path: single"]),
        ("name: [1\n", ["bad.yaml:2: not valid YAML"]),
        (GRID.replace("metric: energy_max_rel_drift, below", "metric: energy_drift, below"),
         ["bad.yaml:8: success.metric: unknown metric 'energy_drift'"]),
        (GRID.replace("value: energy_max_rel_drift}", "value: nope}"),
         ["bad.yaml:10: report.heatmaps[0].value: unknown metric 'nope'"]),
        # success without below names a yes/no metric (a number passed when it equalled 1)
        (GRID.replace("success: {metric: energy_max_rel_drift, below: 1.0e-6}", "success: energy_max_rel_drift"),
         ["bad.yaml:8: success: 'energy_max_rel_drift' is not a yes/no metric (failed); for a number give "
          "{{metric: energy_max_rel_drift, below: VALUE}}"]),
        (GRID.replace("success: {metric: energy_max_rel_drift, below: 1.0e-6}", "success: passed"),
         ["bad.yaml:8: success: 'passed' is the column success sets; name a metric (one of energy_initial, "]),
        (GRID.replace("dt: 0.001", "dt: 0.003"),
         ["bad.yaml:2: base: the base case's integration.t_end = 0.5 s is not a whole number of steps"]),
        # duplicate keys are refused, not silently overwritten
        (GRID.replace("case: MM", "case: MM\ncase: MM"), ["bad.yaml:4: case: duplicate key"]),
        # every problem of the base scenario, each on its own line, after the sweep key that named it
        (GRID.replace("base: base.yaml", "base: bad-base.yaml"),
         ["bad.yaml:2: base: the base scenario bad-base.yaml does not load (2 problems, below)",
          "{folder}/bad-base.yaml:2: params.m_ch: must be positive, got -1",
          "{folder}/bad-base.yaml:2: params.h: must be positive, got 0"]),
        (GRID.replace("base: base.yaml", "base: sub"),
         ["bad.yaml:2: base: the base scenario sub does not load (1 problem, below)",
          "{folder}/sub: is a folder, not a scenario file"]),
        (RANDOM.replace("seed: 11", "seed: -1").replace("uniform: [0, 2]", "uniform: [2, 0]"),
         ["bad.yaml:6: random.seed: must be a whole number >= 0, got int (-1)",
          "bad.yaml:9: random.vary.initial_state.u.uniform: low must not exceed high"]),
        # values the case refuses, at their key (they were internal errors once the sweep ran)
        (GRID.replace("model: [modified, conventional]", "params.h: [0.2, -0.1]"),
         ["bad.yaml:7: grid.params.h: parameter h must be positive, got -0.1"]),
        (RANDOM.replace("size: {uniform: [0, 0.3]}", "size: {uniform: [0, 3]}"),
         ["bad.yaml:13: random.relative_errors.keys[0]: parameter m_ch must be positive, got -"]),
        # a figure that needs numbers, of a column of names: at load, not a ValueError once all had run
        (GRID.replace("value: energy_max_rel_drift}", "value: model}"),
         ["bad.yaml:10: report.heatmaps[0].value: 'model' holds names (conventional, modified), not numbers: "
          "a map colours numbers"]),
        (GRID.replace("y: energy_max_rel_drift, group: model, logy: true", "y: model"),
         ["bad.yaml:12: report.curves[0].y: 'model' holds names (conventional, modified), not numbers"]),
        (GRID.replace("{x: initial_state.gamma, y: energy_max_rel_drift, group: model, logy: true}",
                      "{x: model, y: energy_max_rel_drift, logx: true}"),
         ["bad.yaml:12: report.curves[0].x: 'model' holds names (conventional, modified), not numbers"]),
        (GRID + "  scatter: [{x: initial_state.gamma, y: model}]\n",
         ["bad.yaml:13: report.scatter[0].y: 'model' holds names (conventional, modified), not numbers"]),
    ],
)
def test_bad_sweep_files_exit_2_and_write_nothing(folder: Path, text: str, messages: list[str]) -> None:
    """Every problem is one line ``FILE:LINE: key.path: message`` and all of them are shown."""
    write(folder, "bad-base.yaml", BAD_BASE)
    (folder / "sub").mkdir()
    spec = write(folder, "bad.yaml", text)
    out = folder / "out"
    result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = [line.removeprefix("error: ") for line in result.output.splitlines()]
    expected = [m.format(folder=folder) if m.startswith("{") else f"{folder}/{m.format(folder=folder)}"
                for m in messages]
    for message in expected:
        assert any(line.startswith(message) for line in lines), result.output
    assert all(re.match(rf"{re.escape(str(folder))}/\S+?(:\d+)?: ", line) for line in lines), result.output
    assert not out.exists() or not any(out.iterdir())


def test_a_folder_as_the_sweep_file_is_one_line(folder: Path) -> None:
    result = CliRunner().invoke(app, ["sweep", str(folder), "--out", str(folder / "out")])
    assert result.exit_code == 2
    assert result.output.strip() == f"error: {folder}: is a folder, not a sweep file"
    with pytest.raises(InputError, match="no such file"):
        config_sweep.load_sweep(folder / "missing.yaml")


def test_a_scenario_as_the_sweep_file_is_one_line(folder: Path) -> None:
    result = CliRunner().invoke(app, ["sweep", str(folder / "base.yaml"), "--out", str(folder / "out")])
    assert result.exit_code == 2
    line = BASE.splitlines().index("cases:") + 1
    assert result.output.splitlines() == [f"error: {folder / 'base.yaml'}:{line}: this is a scenario file "
                                          "(cases:, no base:, grid: or random:), not a sweep file: run it "
                                          "with twbr run"]
    assert not (folder / "out").exists()


def test_cli_runs_a_sweep(folder: Path) -> None:
    spec = write(folder, "grid.yaml", GRID)
    result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(folder / "out"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "10 samples, 5 passed" in result.output


def _closed_loop_base() -> Case:
    p = RobotParams.eq14()
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=p)
    x0 = np.array([0, 0, 0, np.pi / 4, 0, 0, 0.0])
    from twbr_cli.sim.settings import IntegrationSettings

    settings = IntegrationSettings(t_end=2.0, sample_dt=0.01)
    return Case(id="base", kind="closed_loop", model=Model.MODIFIED, params=p, x0=x0, settings=settings,
                controller=cfg, checks=ClosedLoopChecks(), options=ClosedLoopOptions())


CLOSED = """\
name: cl
base: base.yaml
case: MM
simulation: {t_end: 1.0, chunk_size: 3}
grid:
  controller.params.m_ch: [3.0, 5.0]
  controller.gains.k2: [2.0, 4.0]
  controller.model: [modified, conventional]
  initial_state.gamma: [0.1, 0.3]
  controller.rate_hz: [500, 1000]
success: {metric: final_abs_gamma, below: 0.5}
"""


def test_closed_loop_sweep_varies_controller_separately(
    folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Controller parameters, gains and model vary apart from the plant; rows equal direct batch runs."""
    base = _closed_loop_base()
    monkeypatch.setattr(config_sweep, "_load_base", lambda path, case: (base, "closed"))
    spec = config_sweep.load_sweep(write(folder, "cl.yaml", CLOSED))
    assert spec.n_samples == 32
    run_sweep.run_sweep(spec, folder / "out", workers=1, )
    rows = read_csv(folder / "out" / "cl" / "results.csv")
    from twbr_cli.sim import batch

    for r in (rows[0], rows[7], rows[13], rows[30]):
        cfg = base.controller.replace(
            model=r["controller.model"], params=base.params.replace(m_ch=float(r["controller.params.m_ch"])),
            gains=control_sliding_mode.Gains(k2=float(r["controller.gains.k2"])), rate_hz=float(r["controller.rate_hz"]))
        x0 = base.x0.copy()
        x0[3] = float(r["initial_state.gamma"])
        direct = batch.simulate_closed_loop_batch("MM", base.params, x0, cfg, 1.0)
        assert float(r["final_abs_gamma"]) == direct.metrics["final_abs_gamma"][0]
    # the RK4 steps count each sample at its own rate: 16 samples at 500 Hz, 16 at 1 kHz, 1 s each
    summary = json.loads((folder / "out" / "cl" / "summary.json").read_text())
    assert summary["rk4_steps"] == 16 * 500 + 16 * 1000
    html = (folder / "out" / "cl" / "index.html").read_text()
    assert "path <code>batch</code> (fixed-step RK4, 1 step per control period (1/rate_hz, varied), " in html


def test_sweep_pages_say_the_batch_scheme_of_their_kind() -> None:
    from twbr_cli.kinds import kind_of

    cl = _closed_loop_base()
    assert kind_of(cl).sweep_scheme(cl, 1e-3, 2, ("initial_state.gamma",)) == (
        "fixed-step RK4, 2 steps of h = 0.0005 s per control period of 0.001 s, torques held")
    assert kind_of(cl).sweep_rk4_steps(cl, 3.0, 1e-3, 2, {"initial_state.gamma": np.zeros(5)}) == 5 * 3000 * 2
    ol = dataclasses.replace(cl, kind="open_loop", controller=None)
    assert kind_of(ol).sweep_scheme(ol, 2e-3, 1, ()) == "fixed-step RK4, h = 0.002 s"
    assert kind_of(ol).sweep_rk4_steps(ol, 3.0, 2e-3, 1, {"model": np.array(["modified"] * 4)}) == 4 * 1500


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_results(folder: Path) -> None:
    distributed = pytest.importorskip("distributed", reason="needs the dask extra: pip install 'twbr[dask]' (the Makefile installs it)")
    spec = write(folder, "grid.yaml", GRID)
    run_sweep.run_sweep_file(spec, folder / "local", workers=1, )
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cl:
        res = run_sweep.run_sweep_file(spec, folder / "dask", scheduler=cl.scheduler_address, )
    assert res.n_samples == 10
    assert (folder / "local" / "grid" / "results.csv").read_text() == \
        (folder / "dask" / "grid" / "results.csv").read_text()


SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def test_shipped_tolerance_sweep_loads() -> None:
    spec = config_sweep.load_sweep(SCENARIOS / "sweep-tolerance.yaml")
    assert spec.grid_shape == (2, 9, 1) and spec.simulation.path == "single"


@pytest.mark.parametrize("name", ["sweep-roa.yaml", "sweep-mismatch.yaml"])
def test_shipped_closed_loop_sweeps_load(name: str) -> None:
    if not (SCENARIOS / "paper-closed-loop.yaml").exists():
        pytest.skip("scenarios/paper-closed-loop.yaml (the closed-loop base) is not in this checkout yet")
    spec = config_sweep.load_sweep(SCENARIOS / name)
    assert spec.base.kind == "closed_loop"
    assert spec.base.controller.model.value == "modified" and spec.base.controller.rate_hz == 1000.0
    if name == "sweep-roa.yaml":
        assert spec.grid_shape == (100, 100) and spec.n_samples == 10_000 and spec.simulation.t_end == 10
    else:
        assert spec.n_samples == 2000 and "error_size" in spec.samples


def test_closed_loop_periods_are_checked(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A varied rate that does not divide t_end is said once, at the rate's key, with how many
    samples have such a rate: 300 random rates gave 300 lines, one a rate, at simulation.t_end."""
    monkeypatch.setattr(config_sweep, "_load_base", lambda path, case: (_closed_loop_base(), "closed"))
    text = CLOSED.replace("controller.rate_hz: [500, 1000]", "controller.rate_hz: [300.5, 1000]")
    with pytest.raises(InputError) as err:
        config_sweep.load_sweep(write(folder, "cl.yaml", text))
    assert str(err.value).splitlines() == [
        f"{folder}/cl.yaml:10: grid.controller.rate_hz: t_end = 1 s is not a whole number of control periods "
        "at 300.5 Hz (16 of 32 samples)"]
    text = ("name: cl\nbase: base.yaml\ncase: MM\nsimulation: {t_end: 1}\n"
            "random: {seed: 1, samples: 300, vary: {controller.rate_hz: {uniform: [500, 1000]}}}\n")
    with pytest.raises(InputError) as err:
        config_sweep.load_sweep(write(folder, "cl.yaml", text))
    rates = np.sort(np.random.default_rng(1).uniform(500, 1000, 300))
    assert str(err.value).splitlines() == [
        f"{folder}/cl.yaml:5: random.vary.controller.rate_hz: t_end = 1 s is not a whole number of control "
        f"periods at the rates of 300 of 300 samples (e.g. {rates[0]:g} Hz, {rates[1]:g} Hz)"]
    # the base case's rate, not varied: at the key that set t_end, as before
    with pytest.raises(InputError, match="cl.yaml:4: simulation.t_end: t_end = 0.0015 s is not a whole number "
                                         "of control periods at 1000 Hz$"):
        config_sweep.load_sweep(write(folder, "cl.yaml", CLOSED.replace(
            "t_end: 1.0", "t_end: 0.0015").replace("  controller.rate_hz: [500, 1000]\n", "")))


def test_controller_values_the_controller_refuses_are_the_files_errors(
    folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A boundary layer or torque limit of 0 (a controller takes neither: null is sgn, or no
    limit) was an internal error of the batch and single paths; now it is a line of the file."""
    monkeypatch.setattr(config_sweep, "_load_base", lambda path, case: (_closed_loop_base(), "closed"))
    text = CLOSED.replace("controller.gains.k2: [2.0, 4.0]", "controller.boundary_layer: [0, 0.05]").replace(
        "controller.params.m_ch: [3.0, 5.0]", "controller.torque_limit: [5, 0]")
    with pytest.raises(InputError) as err:
        config_sweep.load_sweep(write(folder, "cl.yaml", text))
    assert str(err.value).splitlines() == [
        f"{folder}/cl.yaml:6: grid.controller.torque_limit: torque_limit must be positive or None, got 0.0",
        f"{folder}/cl.yaml:7: grid.controller.boundary_layer: boundary_layer must be positive or None, got 0.0"]


def test_random_draws_of_a_name_or_a_null_are_the_files_errors(
    folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A relative change of a key the base case leaves null (no torque limit, no boundary layer)
    or of a model name, and a distribution over a model name, were a TypeError or ValueError of
    the drawing (an internal error, exit 70); now each is a line of the file at its key."""
    monkeypatch.setattr(config_sweep, "_load_base", lambda path, case: (_closed_loop_base(), "closed"))
    text = """\
        name: rnd
        base: base.yaml
        case: MM
        simulation: {t_end: 1.0}
        random:
          seed: 1
          samples: 3
          vary:
            controller.torque_limit: {relative: {uniform: [0, 0.5]}}
            model: {relative: {uniform: [0, 0.5]}}
            controller.model: {uniform: [0, 1]}
            controller.gains.k1: {relative: {uniform: [0, 0.5]}}
          relative_errors:
            size: {uniform: [0, 0.5]}
            keys: [controller.boundary_layer, controller.model, params.h]
        """
    with pytest.raises(InputError) as err:
        config_sweep.load_sweep(write(folder, "rnd.yaml", text))
    name = "not a number: random draws cannot set it (a grid varies it over a list of names)"
    null = "is null: there is no value to change by a relative amount (draw its values instead, e.g. random.vary"
    assert str(err.value).splitlines() == [
        f"{folder}/rnd.yaml:9: random.vary.controller.torque_limit: the base case's controller.torque_limit "
        f"{null}: {{controller.torque_limit: {{uniform: [LOW, HIGH]}}}})",
        f"{folder}/rnd.yaml:10: random.vary.model: model is a name ('modified' in the base case), {name}",
        f"{folder}/rnd.yaml:11: random.vary.controller.model: controller.model is a name ('modified' in the "
        f"base case), {name}",
        f"{folder}/rnd.yaml:15: random.relative_errors.keys[0]: the base case's controller.boundary_layer "
        f"{null}: {{controller.boundary_layer: {{uniform: [LOW, HIGH]}}}})",
        f"{folder}/rnd.yaml:15: random.relative_errors.keys[1]: controller.model is a name ('modified' in the "
        f"base case), {name}"]


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
def test_closed_loop_single_path_matches_batch(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """path: single runs sim_closed_loop.simulate_closed_loop per case; the batch path agrees with it."""
    base = _closed_loop_base()
    monkeypatch.setattr(config_sweep, "_load_base", lambda path, case: (base, "closed"))
    text = CLOSED.replace("chunk_size: 3}", "chunk_size: 3, path: PATH}")
    rows = {}
    for path in ("single", "batch"):
        spec_text = text.replace("PATH", path).replace("name: cl", f"name: {path}")
        spec = config_sweep.load_sweep(write(folder, f"{path}.yaml", spec_text))
        run_sweep.run_sweep(spec, folder / "out", workers=1, )
        rows[path] = read_csv(folder / "out" / path / "results.csv")
    for a, b in zip(rows["single"], rows["batch"]):
        assert float(a["final_gamma"]) == pytest.approx(float(b["final_gamma"]), abs=1e-9)
        assert float(a["peak_abs_tau1"]) == pytest.approx(float(b["peak_abs_tau1"]), rel=1e-9)
        assert a["passed"] == b["passed"]


def test_bad_workers_or_scheduler_exit_2_and_write_nothing(folder: Path) -> None:
    spec = write(folder, "grid.yaml", GRID)
    out = folder / "out"
    result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "0"])
    assert result.exit_code == 2 and "--workers must be at least 1" in result.output
    assert not out.exists(), "a refused command leaves no --out behind"


def test_colour_scale_is_log_for_values_spanning_decades() -> None:
    from twbr_cli.report.sweep import colour_scale

    assert colour_scale(np.array([1e-5, 1e-3, 400.0, np.nan]))[0] == "log"
    assert colour_scale(np.array([0.05, 2.0, 10.0]))[0] == "linear"  # under three decades (a settle time)
    assert colour_scale(np.array([0.0, 1e-5, 400.0]))[0] == "linear"  # not all positive


def test_heatmaps_say_their_scale_and_mark_non_finite_cells() -> None:
    from twbr_cli.report.sweep import heatmap

    table = {"a": np.repeat([0.0, 1.0, 2.0], 3), "b": np.tile([0.0, 1.0, 2.0], 3),
             "final_abs_gamma": np.array([1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1, 10, 400, np.nan]),
             "outcome": np.array([3, 3, 3, 2, 2, 1, 0, 0, 0.0])}
    notes: list[str] = []
    fig = heatmap(table, "a", "b", "final_abs_gamma", bins=10_000, notes=notes)
    assert "Log colour scale" in notes[0] and "7.6 decades" in notes[0]
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["no finite value (the state left the numbers): 1 samples"]
    fig = heatmap(table, "a", "b", "outcome", bins=10_000)
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == ["balanced (3)", "recovering (2)", "offset (1)", "lost (3)"]


def test_closed_loop_report_counts_outcomes(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    base = _closed_loop_base()
    monkeypatch.setattr(config_sweep, "_load_base", lambda path, case: (base, "closed"))
    maps = [f"    - {{x: initial_state.gamma, y: controller.params.m_ch, value: {v}}}\n"
            for v in ("outcome", "balanced")]
    text = CLOSED + "report:\n  heatmaps:\n" + "".join(maps)
    spec = config_sweep.load_sweep(write(folder, "cl.yaml", text))
    run_sweep.run_sweep(spec, folder / "out", workers=1, )
    rows = read_csv(folder / "out" / "cl" / "results.csv")
    counts = {name: sum(float(r["outcome"]) == i for r in rows) for i, name in enumerate(sim_metrics.OUTCOMES)}
    html = (folder / "out" / "cl" / "index.html").read_text()
    assert "How the runs ended" in html and html.count("data:image/png;base64,") == 2
    for name, n in counts.items():
        assert f'<code>{name}</code></td><td class="num">{n}</td>' in html
    assert "Red means only that |gamma| is not yet inside 0.01 rad" in html
    # the lost runs' split, only when there are lost runs, and a sentence apart ("recovers.Of" once)
    assert ".Of the" not in html
    assert (f" Of the {counts['lost']} <code>lost</code> runs" in html) == (counts["lost"] > 0)


@pytest.mark.parametrize("t_end", [0.002, 1.0])
def test_outcomes_of_a_run_shorter_than_the_window_claim_no_settling(
    folder: Path, monkeypatch: pytest.MonkeyPatch, t_end: float
) -> None:
    """A run of 2 ms was an ``offset`` that "held within 10 % over the last 1 s ... settled at a
    tilt offset": a second never run. Shorter than the window, the page says what was compared
    (its end with its start); the codes, and a run of the window or longer, are unchanged."""
    monkeypatch.setattr(config_sweep, "_load_base", lambda path, case: (_closed_loop_base(), "closed"))
    text = (f"name: cl\nbase: base.yaml\ncase: MM\nsimulation: {{t_end: {t_end}}}\n"
            "grid:\n  initial_state.gamma: [0.1, 0.3]\n")
    run_sweep.run_sweep(config_sweep.load_sweep(write(folder, "cl.yaml", text)), folder / "out", workers=1)
    rows = read_csv(folder / "out" / "cl" / "results.csv")
    html = (folder / "out" / "cl" / "index.html").read_text()
    settled = "over the last 1 s outside 0.01 rad: settled at a tilt offset"
    if t_end < sim_metrics.OUTCOME_WINDOW:
        assert [r["outcome"] for r in rows] == ["1.0", "1.0"]  # (classed as before)
        assert float(rows[0]["prior_abs_gamma"]) == 0.1  # |gamma(0)|
        assert settled not in html and "over the last 1 s" not in html
        assert "|γ| changed by less than 10 % over the whole run, outside 0.01 rad: too short a run to tell " \
               "whether it settled" in html
        assert "The run (t_end = 0.002 s) is shorter than the 1 s window" in html
    else:
        assert settled in html and "shorter than the 1 s window" not in html


def test_a_heatmap_of_two_of_three_varied_columns_says_what_else_its_cells_hold() -> None:
    from twbr_cli.report.sweep import heatmap_maker

    table = {"a": np.repeat([0.0, 1.0], 4), "b": np.tile([0.0, 0.0, 1.0, 1.0], 2),
             "model": np.array(["modified", "conventional"] * 4, dtype=object), "energy_max_rel_drift": np.arange(1.0, 9.0)}
    _, notes = heatmap_maker(table, "a", "b", "energy_max_rel_drift", bins=10_000, others=("model",))
    assert "A cell holds up to 2 samples, which differ also in model." in notes
    assert "Each cell shows the median of its samples' finite values of energy_max_rel_drift." in notes  # none left out
    table["energy_max_rel_drift"][0] = np.nan
    _, notes = heatmap_maker(table, "a", "b", "energy_max_rel_drift", bins=10_000)
    assert notes[0].endswith("energy_max_rel_drift; 1 non-finite samples are not in it.")
    _, notes = heatmap_maker(table, "a", "model", "energy_max_rel_drift", bins=10_000, others=("b",))
    assert "A cell holds up to 2 samples, which differ also in b." in notes
    many = ("c1", "c2", "c3", "c4", "c5")
    _, notes = heatmap_maker(table, "a", "b", "energy_max_rel_drift", bins=10_000, others=many)
    assert "A cell holds up to 2 samples, which differ also in c1, c2, c3 and 2 more columns." in notes


def test_scatter_of_a_table_without_outcomes_has_no_empty_legend() -> None:
    """An open-loop sweep's table has no outcome: its scatter names nothing, so it draws no
    legend (matplotlib warned "No artists with labels found" on the user's terminal)."""
    from twbr_cli.report.sweep import scatter

    table = {"initial_state.u": np.array([0.0, 2.0, 4.0]), "energy_max_rel_drift": np.array([1e-9, 1e-3, 2e-2])}
    assert scatter(table, "initial_state.u", "energy_max_rel_drift", logy=True).axes[0].get_legend() is None
    table["outcome"] = np.array([0.0, 3.0, 3.0])
    legend = scatter(table, "initial_state.u", "energy_max_rel_drift").axes[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["lost (1)", "offset (0)", "recovering (0)", "balanced (2)"]


def test_heatmap_axis_over_decades_is_logarithmic() -> None:
    from twbr_cli.report.sweep import heatmap

    table = {"integration.rtol": np.tile(np.logspace(-12, -4, 9), 2),
             "model": np.array(["modified"] * 9 + ["conventional"] * 9, dtype=object),
             "energy_max_rel_drift": np.logspace(-11, -3, 18)}
    ax = heatmap(table, "integration.rtol", "model", "energy_max_rel_drift", bins=10_000).axes[0]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "linear"


def test_heatmap_cell_medians_are_numpys_median_per_cell() -> None:
    """The heat maps' cell medians, computed for every cell at once, against ``np.median`` of
    each cell's values: random cells, values over six decades, NaN and infinities mixed in."""
    from twbr_cli.report import sweep as report_sweep

    rng = np.random.default_rng(1)
    for trial in range(200):
        n, shape = int(rng.integers(1, 300)), (int(rng.integers(1, 8)), int(rng.integers(1, 8)))
        z = rng.standard_normal(n) * 10 ** rng.uniform(-3, 3, n)
        for every, special in ((3, np.nan), (5, np.inf), (7, -np.inf)):
            if trial % every == 0:
                z[rng.random(n) < 0.05] = special
        iy, ix = rng.integers(0, shape[0], n), rng.integers(0, shape[1], n)
        expected = np.full(shape, np.nan)
        with np.errstate(all="ignore"):
            for cell in set(zip(iy.tolist(), ix.tolist())):
                expected[cell] = np.median(z[(iy == cell[0]) & (ix == cell[1])])
            got = report_sweep._cell_medians(z, iy, ix, shape)
        assert np.array_equal(got, expected, equal_nan=True), trial


def test_count_diverged_is_diverged_counted() -> None:
    from twbr_cli.report.quantities import COUNTS, DIVERGED_ABOVE, count_diverged, diverged

    v = np.array([0.0, -1.0, DIVERGED_ABOVE, np.nextafter(DIVERGED_ABOVE, np.inf), -2 * DIVERGED_ABOVE,
                  np.inf, -np.inf, np.nan])
    for key in ("final_abs_gamma", next(iter(COUNTS))):
        assert count_diverged(v, key) == sum(diverged(x, key) for x in v)


def test_a_results_csv_that_cannot_be_written_fails_the_sweep_and_keeps_the_previous_report(
        folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """results.csv is written on a thread while the page draws: an error there is the sweep's
    error all the same, and the previous report stays as it was."""
    spec = write(folder, "grid.yaml", GRID)
    run_sweep.run_sweep_file(spec, folder / "out", workers=1)
    before = {p.name: p.read_bytes() for p in (folder / "out" / "grid").iterdir()}

    def full(path: Path, table) -> None:
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(run_sweep, "write_csv", full)
    with pytest.raises(OSError, match="No space left"):
        run_sweep.run_sweep_file(write(folder, "grid.yaml", GRID.replace("num: 5", "num: 3")), folder / "out",
                                 workers=1)
    assert {p.name: p.read_bytes() for p in (folder / "out" / "grid").iterdir()} == before


def test_results_csv_cells(tmp_path: Path) -> None:
    """Numbers round-trip (repr), the sample number and the 0/1 flags are integers, a flag
    that is not finite is nan, text is as is."""
    table = {"sample": np.array([0.0, 1.0, 2.0]), "model": np.array(["modified", "conventional", "modified"]),
             "initial_state.gamma": np.array([0.1, 1 / 3, -np.inf]), "passed": np.array([1.0, 0.0, np.nan]),
             "final_gamma": np.array([np.nan, 1e-300, 2.5])}
    run_sweep.write_csv(tmp_path / "r.csv", table)
    assert (tmp_path / "r.csv").read_text().splitlines() == [
        "sample,model,initial_state.gamma,passed,final_gamma",
        "0,modified,0.1,1,nan",
        f"1,conventional,{1 / 3!r},0,1e-300",
        "2,modified,-inf,nan,2.5",
    ]


@pytest.mark.parametrize("out", ["a-file", "/dev/null"])
def test_out_that_is_not_a_folder_is_an_input_error(folder: Path, out: str) -> None:
    """--out at a file was 'error: FILE/.grid.partial: Not a directory', exit 4 (twbr run: exit 2)."""
    write(folder, "base.yaml", BASE)
    spec = write(folder, "grid.yaml", GRID)
    target = folder / out if out == "a-file" else Path(out)
    if out == "a-file":
        target.write_text("mine")
    result = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(target)])
    assert result.exit_code == 2 and result.output.strip() == f"error: --out: {target}: exists and is not a folder"


def test_a_driven_open_loop_sweep_means_the_same_on_both_paths(folder: Path) -> None:
    """With torques, the batch path's energy_max_rel_drift was |E - E0 - W| (the work-energy
    residual, 3e-10) and the single path's |E - E0| (0.06): one column, two meanings, and other
    pass counts. Now both are |E - E0| (the energy the motors put in), and the residual has its
    own column, work_energy_residual, on both."""
    write(folder, "base.yaml", BASE)
    rows = {}
    for path in ("batch", "single"):
        text = (f"name: {path}\nbase: base.yaml\ncase: MM\nsimulation: {{path: {path}, dt: 0.001}}\n"
                "grid: {tau1: [0.0, 0.2]}\nsuccess: {metric: work_energy_residual, below: 1.0e-6}\n")
        run_sweep.run_sweep(config_sweep.load_sweep(write(folder, f"{path}.yaml", text)), folder / "out", workers=1)
        rows[path] = read_csv(folder / "out" / path / "results.csv")
    for idle, driven in (rows["batch"], rows["single"]):
        assert float(idle["energy_max_rel_drift"]) < 1e-8  # no torque: the energy is conserved
        assert float(driven["energy_max_rel_drift"]) > 1e-3  # the motors' work
        assert float(driven["work_energy_residual"]) < 1e-6  # ... which MM's energy accounts for
        assert idle["passed"] == driven["passed"] == "1"
    assert float(rows["batch"][1]["energy_max_rel_drift"]) == pytest.approx(
        float(rows["single"][1]["energy_max_rel_drift"]), rel=1e-6)


def test_the_success_figure_and_table_follow_the_values_swept() -> None:
    """An rtol grid of 1e-10, 1e-7, 1e-4 was drawn on a linear axis (two points on top of each
    other) and binned '-4.985e-08 .. 5.005e-08' (a negative rtol); boundary layers 0, 0.02 and
    0.05 read '-0.01 .. 0.01'. A bin a value now shows the value, and a log-spaced column gets a
    log axis and bins equal in log."""
    from twbr_cli.report import sweep as report_sweep

    table = {"integration.rtol": np.repeat([1e-10, 1e-7, 1e-4], 2), "passed": np.array([1, 1, 1, 0, 0, 0.0])}
    make, rows = report_sweep.success_maker(table, "integration.rtol")
    assert [(r["x"], r["n"], r["rate"]) for r in rows] == [("1e-10", 2, 1.0), ("1e-07", 2, 0.5), ("0.0001", 2, 0.0)]
    assert make().axes[0].get_xscale() == "log"
    table = {"controller.boundary_layer": np.array([0, 0.02, 0.05]), "passed": np.array([0, 1, 1.0])}
    make, rows = report_sweep.success_maker(table, "controller.boundary_layer")
    assert [r["x"] for r in rows] == ["0", "0.02", "0.05"]
    assert make().axes[0].get_xscale() == "linear"
    many = {"initial_state.u": np.linspace(0, 1, 500), "passed": np.ones(500)}
    assert report_sweep.success_maker(many, "initial_state.u", 10)[1][0]["x"] == "0 .. 0.1"  # binned: ranges


def test_sweep_figures_of_undefined_or_repeated_values_say_what_they_show() -> None:
    """A tracking metric of a 2 s run (measured from 5 s on) was a grey map labelled 'the state
    left the numbers'; a settling time of 0 s in one sample was drawn as a yes/no fraction; a
    curve of only NaN was an empty frame; a log scatter with no positive value warned and drew
    nothing; a curve through samples that differ in another varied column zig-zagged."""
    from matplotlib.text import Text

    from twbr_cli.report import sweep as report_sweep

    n = 4
    table = {"initial_state.gamma": np.array([-0.2, -0.2, 0.2, 0.2]), "controller.gains.k3": np.array([1, 2, 1, 2.0]),
             "max_abs_theta_dot_error": np.full(n, np.nan), "settle_time_gamma": np.array([0.0, np.nan, np.nan, np.nan]),
             "final_gamma": np.zeros(n), "final_abs_gamma": np.array([0.1, 0.3, 0.2, 0.4])}
    assert report_sweep.nonfinite_meaning("max_abs_theta_dot_error", table, 2.0).startswith("not measured (tracking")
    assert report_sweep.nonfinite_meaning("settle_time_gamma", table, 2.0) == "never settled within the run (NaN)"
    table_lost = dict(table, final_gamma=np.full(n, np.nan))
    assert report_sweep.nonfinite_meaning("settle_time_gamma", table_lost, 2.0).endswith("(the state left the numbers)")
    fig = report_sweep.heatmap(table, "initial_state.gamma", "controller.gains.k3", "settle_time_gamma")
    assert not any("fraction" in ax.get_ylabel() for ax in fig.axes)  # a time, not a yes/no
    empty = report_sweep.curve(table, "initial_state.gamma", "max_abs_theta_dot_error")
    assert any(t.get_text().startswith("no sample has a finite") for t in empty.findobj(Text))
    zig = report_sweep.curve(table, "initial_state.gamma", "final_abs_gamma")
    (line,) = [ln for ln in zig.axes[0].get_lines() if ln.get_linestyle() == "-"]
    assert list(line.get_ydata()) == [0.2, 0.30000000000000004]  # the median at each x
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = report_sweep.scatter(dict(table, outcome=np.zeros(n)), "initial_state.gamma", "settle_time_gamma",
                                   logy=True)
    assert fig.axes[0].get_yscale() == "linear"


def test_a_log_spaced_grid_gets_a_log_axis_in_the_maps() -> None:
    """k3 over {log: [0.01, 10], num: 5} (three decades, not more) was a linear axis 0-14: three
    of five cells in a sliver under 1."""
    from twbr_cli.report import sweep as report_sweep

    k3 = np.geomspace(0.01, 10, 5)
    assert report_sweep.log_axis(k3) and not report_sweep.log_axis(np.linspace(0.01, 10, 5))
    assert not report_sweep.log_axis(np.array([0.0, 0.1, 1.0]))  # a zero: no log axis
    table = {"controller.gains.k3": np.repeat(k3, 2), "initial_state.gamma": np.tile([-0.1, 0.1], 5),
             "final_abs_gamma": np.linspace(0.1, 1, 10)}
    fig = report_sweep.heatmap(table, "controller.gains.k3", "initial_state.gamma", "final_abs_gamma")
    assert fig.axes[0].get_xscale() == "log" and fig.axes[0].get_yscale() == "linear"


def test_a_log_curve_says_how_many_samples_it_cannot_draw() -> None:
    """The one sample that balanced exactly (final |gamma| = 0) fell off a log axis unsaid."""
    from twbr_cli.report import sweep as report_sweep

    table = {"initial_state.gamma": np.array([-0.2, 0.0, 0.2]), "final_abs_gamma": np.array([0.3, 0.0, 0.3])}
    fig = report_sweep.curve(table, "initial_state.gamma", "final_abs_gamma", logy=True)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "not drawn: 1 not positive (log axis)" in labels


def test_a_cell_without_samples_is_grey_and_named_not_white() -> None:
    """A random sweep's empty bins were white, the colour of 0.5 on the balanced map's scale."""
    from matplotlib.patches import Patch

    from twbr_cli.report import sweep as report_sweep

    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 1, 30), rng.uniform(0, 1, 30)
    keep = ~((x > 0.5) & (y > 0.5))  # a quarter of the plane without samples
    table = {"a": x[keep], "b": y[keep], "balanced": (x[keep] < 0.3).astype(float)}
    fig = report_sweep.heatmap(table, "a", "b", "balanced", bins=4)
    labels = [h.get_label() for h in fig.axes[0].get_legend().legend_handles if isinstance(h, Patch)]
    assert any(lab.startswith("no sample in the cell: ") for lab in labels)
