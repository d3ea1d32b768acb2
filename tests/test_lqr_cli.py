"""``twbr linearize`` and the sweep ``compare:`` key (two controllers' maps side by side)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.config.scenario import load_scenario
from twbr_cli.config.sweep import load_sweep
from twbr_cli.control import linearize as lin
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.errors import InputError
from twbr_cli.run import sweep as run_sweep

SCENARIO = """\
name: two-laws
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.2, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 0.2, sample_dt: 0.01}
controller: {model: modified, theta_dot_d: 1, u_d: 0.5, gains: {k1: 2}}
cases:
  - {id: SMC, kind: closed_loop, model: modified, controller: {law: sliding_mode}}
  - {id: LQR, kind: closed_loop, model: modified, controller: {law: lqr, design: discrete}}
"""


def _sweep(name: str, case: str, extra: str = "", num: int = 3) -> str:
    return (f"name: {name}\nbase: s.yaml\ncase: {case}\n{extra}"
            f"grid:\n  initial_state.gamma: {{start: -0.3, stop: 0.3, num: {num}}}\n"
            "  initial_state.gamma_dot: [0, 0.5]\nsuccess: balanced\n"
            "report:\n  heatmaps:\n    - {x: initial_state.gamma, y: initial_state.gamma_dot, value: max_abs_gamma}\n")


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    (tmp_path / "s.yaml").write_text(SCENARIO)
    return tmp_path


def test_linearize_prints_the_controllers_linearisation(folder: Path) -> None:
    res = CliRunner().invoke(app, ["linearize", str(folder / "s.yaml"), "--case", "LQR", "--about", "turn"])
    assert res.exit_code == 0, res.output
    assert "A =" in res.output and "LQR (discrete Riccati)" in res.output and "u = 0.5 m/s" in res.output
    res = CliRunner().invoke(app, ["linearize", str(folder / "s.yaml"), "--about", "turn", "--json"])
    d = json.loads(res.output)
    p = RobotParams.eq14()
    A, B = lin.state_space(p, "MM", lin.reference_equilibrium(p, "MM", "turn", 1.0, 0.0))  # SMC: u(0) = 0
    assert np.array_equal(np.array(d["A"]), A) and np.array_equal(np.array(d["B"]), B)
    assert d["source"] == "controller" and "lqr" not in d


def test_linearize_follows_the_cases_own_about_and_says_so(folder: Path) -> None:
    """Without --about an LQR case is linearised about its controller's own ``about`` (here the
    default, turn): the gain printed is the one its run uses. Given --about elsewhere, the text
    says that gain is not the run's."""
    config = next(c for c in load_scenario(folder / "s.yaml").cases if c.id == "LQR").controller
    assert config.about == "turn"
    res = CliRunner().invoke(app, ["linearize", str(folder / "s.yaml"), "--case", "LQR", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert (d["about"], d["about_from"], d["lqr"]["about"], d["lqr"]["run_about"]) == ("turn", "controller",
                                                                                      "turn", "turn")
    assert np.allclose(np.array(d["lqr"]["K"]), config.gain, rtol=1e-12, atol=0)  # the run's gain
    text = CliRunner().invoke(app, ["linearize", str(folder / "s.yaml"), "--case", "LQR"]).output
    assert text.splitlines()[0].endswith("linearised about the steady turn u = 0.5 m/s, theta_dot = 1 rad/s "
                                         "(its controller's about: turn)")
    assert "not the gain" not in text
    other = CliRunner().invoke(app, ["linearize", str(folder / "s.yaml"), "--case", "LQR", "--about", "upright"])
    assert other.exit_code == 0, other.output
    assert "about the upright at rest (--about upright)" in other.output.splitlines()[0]
    assert "note: not the gain the case's run uses (its controller's about: turn" in other.output
    smc = json.loads(CliRunner().invoke(app, ["linearize", str(folder / "s.yaml"), "--json"]).output)
    assert (smc["about"], smc["about_from"]) == ("upright", "default")  # no about: of its own


@pytest.mark.parametrize("args,message", [(["--case", "nope"], "no case 'nope'"),
                                          (["--about", "sideways"], "must be one of upright, turn")])
def test_linearize_bad_options_exit_2(folder: Path, args: list[str], message: str) -> None:
    res = CliRunner().invoke(app, ["linearize", str(folder / "s.yaml"), *args])
    assert res.exit_code == 2 and message in res.output


def test_compare_draws_both_maps_and_reuses_current_results(folder: Path) -> None:
    (folder / "smc.yaml").write_text(_sweep("roa-smc", "SMC"))
    (folder / "lqr.yaml").write_text(_sweep("roa-lqr", "LQR", "compare: smc.yaml\n"))
    out = folder / "out"
    run_sweep.run_sweep_file(folder / "lqr.yaml", out, workers=1)
    smc_summary = out / "roa-smc" / "summary.json"
    summary = json.loads((out / "roa-lqr" / "summary.json").read_text())
    theirs = run_sweep.read_csv(out / "roa-smc" / "results.csv")
    assert summary["compare"] == {"sweep": "roa-smc", "samples": 6, "passed": int(np.sum(theirs["passed"] == 1))}
    page = (out / "roa-lqr" / "index.html").read_text()
    assert "Compared with roa-smc" in page and page.count("data:image/png") == 2
    mine = run_sweep.read_csv(out / "roa-lqr" / "results.csv")
    assert not np.array_equal(mine["max_abs_gamma"], theirs["max_abs_gamma"])  # two controllers
    stamp = smc_summary.stat().st_mtime_ns
    run_sweep.run_sweep_file(folder / "lqr.yaml", out, workers=1)
    assert smc_summary.stat().st_mtime_ns == stamp  # up to date: read, not re-run


BALANCED_MAP = "    - {x: initial_state.gamma, y: initial_state.gamma_dot, value: balanced}\n"


def _compare_pair(folder: Path, mine: str = "", theirs: str = "", maps: str = BALANCED_MAP) -> str:
    """Run roa-lqr, which compares roa-smc (``mine``, ``theirs``: more of each file's top keys;
    ``maps``: more heatmaps of both), and return roa-lqr's page."""
    (folder / "smc.yaml").write_text(_sweep("roa-smc", "SMC", theirs) + maps)
    (folder / "lqr.yaml").write_text(_sweep("roa-lqr", "LQR", "compare: smc.yaml\n" + mine) + maps)
    run_sweep.run_sweep_file(folder / "lqr.yaml", folder / "out", workers=1)
    return (folder / "out" / "roa-lqr" / "index.html").read_text()


def _twin_captions(page: str) -> tuple[list[str], list[str]]:
    """The captions under this sweep's maps and under the compared sweep's, of a compare page."""
    def panels(which: str) -> list[str]:
        return re.findall(rf"<figcaption><b>[^<]*</b> \({which}\)</figcaption>.*?</figure>", page, flags=re.S)

    mine, theirs = panels("this sweep"), panels("compare:")
    assert mine and len(mine) == len(theirs)
    return mine, theirs


def test_compare_captions_say_each_sweeps_own_t_end(folder: Path) -> None:
    """The compared sweep's maps read "at t_end = 2 s" when it ran 2 s, not this sweep's 1 s (they
    said this sweep's span: a reader took the twin's red cells for runs cut as short)."""
    page = _compare_pair(folder, mine="simulation: {t_end: 1}\n", theirs="simulation: {t_end: 2}\n")
    mine, theirs = _twin_captions(page)
    assert "|gamma| &lt; 0.01 rad at t_end = 1 s." in mine[1] and "t_end = 2 s" not in mine[1]
    assert "|gamma| &lt; 0.01 rad at t_end = 2 s." in theirs[1] and "t_end = 1 s" not in theirs[1]


@pytest.mark.slow  # (a whole page with its figures: 2-4 s; CI runs it)
@pytest.mark.parametrize("outcome_map", [False, True])
def test_a_balanced_caption_points_to_the_outcome_map_only_when_the_page_has_one(
    folder: Path, outcome_map: bool
) -> None:
    """"the outcome map tells them apart" was said under every balanced map, outcome map or none."""
    maps = BALANCED_MAP + (BALANCED_MAP.replace("value: balanced", "value: outcome") if outcome_map else "")
    page = _compare_pair(folder, maps=maps)
    mine, theirs = _twin_captions(page)
    for caption in (mine[1], theirs[1]):  # the balanced maps, of both sweeps
        assert "runs settled at a small offset and runs that fell" in caption
        assert ("the outcome map tells them apart" in caption) is outcome_map


def test_each_progress_bar_carries_its_own_sweeps_name(folder: Path) -> None:
    """The compared sweep runs first; its bar was labelled with this sweep's name too."""
    (folder / "smc.yaml").write_text(_sweep("roa-smc", "SMC"))
    (folder / "lqr.yaml").write_text(_sweep("roa-lqr", "LQR", "compare: smc.yaml\n"))
    res = CliRunner().invoke(app, ["sweep", str(folder / "lqr.yaml"), "--out", str(folder / "out"),
                                   "--workers", "1"])
    assert res.exit_code == 0, res.output
    bars = [line.split()[0] for line in res.stderr.splitlines() if "6/6" in line]
    assert bars == ["roa-smc", "roa-lqr"], res.stderr


@pytest.mark.parametrize("other,message", [
    (_sweep("roa-smc", "SMC", num=4), "does not draw the same samples"),
    (_sweep("roa-lqr", "SMC"), "would collide"),
    (_sweep("roa-smc", "SMC", "compare: lqr.yaml\n"), "one level only"),
    (_sweep("roa-smc", "nope"), "does not load"),
])
def test_compare_problems_are_located(folder: Path, other: str, message: str) -> None:
    (folder / "smc.yaml").write_text(other)
    (folder / "lqr.yaml").write_text(_sweep("roa-lqr", "LQR", "compare: smc.yaml\n"))
    with pytest.raises(InputError) as info:
        load_sweep(folder / "lqr.yaml")
    assert any(message in p and ":4: compare:" in p for p in info.value.problems), info.value.problems


def test_sweeping_a_sliding_mode_gain_on_an_lqr_base_is_refused(folder: Path) -> None:
    (folder / "g.yaml").write_text(_sweep("g", "LQR").replace(
        "  initial_state.gamma_dot: [0, 0.5]\n", "  controller.gains.k1: [1, 2]\n").split("report:")[0])
    with pytest.raises(InputError, match="not an option of the base case's lqr controller"):
        run_sweep.run_sweep_file(folder / "g.yaml", folder / "out", workers=1)


SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def test_shipped_lqr_roa_sweep_is_on_sweep_roas_grid() -> None:
    spec = load_sweep(SCENARIOS / "sweep-roa-lqr.yaml")
    roa = load_sweep(SCENARIOS / "sweep-roa.yaml")
    assert spec.base.controller.law == "lqr" and spec.compare is not None and spec.compare.name == roa.name
    assert set(spec.samples) == set(roa.samples)
    assert all(np.array_equal(spec.samples[k], roa.samples[k]) for k in roa.samples)
    assert spec.simulation == roa.simulation
    # the same task: plant, start, references and control rate as the sliding-mode base
    a, b = spec.base, roa.base
    assert a.model == b.model and a.params == b.params and np.array_equal(a.x0, b.x0)
    assert (a.controller.rate_hz, a.controller.theta_dot_d) == (b.controller.rate_hz, b.controller.theta_dot_d)


def test_the_compared_maps_cross_is_at_the_compared_sweeps_own_base_case(folder: Path, monkeypatch) -> None:
    """The compared sweep's map drew its 'base case' cross at this sweep's base values: a twin on
    a base scenario that starts elsewhere had its cross in the wrong place."""
    from twbr_cli.report import sweep as report_sweep

    (folder / "s2.yaml").write_text(SCENARIO.replace("gamma: 0.2", "gamma: 0.1"))
    (folder / "smc.yaml").write_text(_sweep("roa-smc", "SMC").replace("base: s.yaml", "base: s2.yaml"))
    (folder / "lqr.yaml").write_text(_sweep("roa-lqr", "LQR", "compare: smc.yaml\n"))
    marks = []
    real = report_sweep.heatmap_maker
    monkeypatch.setattr(report_sweep, "heatmap_maker",
                        lambda *args, **kw: marks.append(kw.get("mark")) or real(*args, **kw))
    run_sweep.run_sweep_file(folder / "lqr.yaml", folder / "out", workers=1)
    assert marks == [(0.1, 0.0), (0.2, 0.0), (0.1, 0.0)]  # the twin's page, this page, the twin's map here
