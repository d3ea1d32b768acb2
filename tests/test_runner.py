"""The runner: the paper regression (CI's check on the energy drift), the paper comparison,
failed checks, atomic report folders, and ``reproduce_paper``'s index."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from twbr_cli import kinds
from twbr_cli.analysis import paper as analysis_paper
from twbr_cli.cli.terminal import describe_scenario
from twbr_cli.config.scenario import load_scenario, parse_scenario
from twbr_cli.errors import InputError
from twbr_cli.kinds import open_loop as kinds_open_loop
from twbr_cli.run import files as run_files
from twbr_cli.run import paper as run_paper
from twbr_cli.run import scenario as run_scenario
from twbr_cli.sim.settings import SimulationError

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).with_name("data")

SHORT = """\
name: {name}
title: A short test study
params: {{base: eq14}}
initial_state: {{x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}}
integration: {{t_end: 2, sample_dt: 0.05}}
paper: {{initial_kinetic: 57.57, initial_potential: 9.78, initial_total: 67.35}}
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


def short_scenario(folder: Path, name: str = "short", cm_expect: str = "not-conserved") -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(SHORT.format(name=name, cm_expect=cm_expect))
    return path


@pytest.mark.slow
@pytest.mark.xdist_group("paper-open-loop")
def test_paper_regression(shipped_run) -> None:
    """scenarios/paper-open-loop.yaml against tests/data/paper-open-loop.json (see its tolerances)."""
    golden = json.loads((DATA / "paper-open-loop.json").read_text())
    tol = golden["tolerances"]
    result = shipped_run("paper-open-loop")  # run_scenario_file, once per session (conftest)
    assert result.passed
    summary = json.loads((result.out_dir / "summary.json").read_text())
    assert summary["scenario"] == golden["scenario"] and summary["passed"] is True
    assert set(summary["cases"]) == set(golden["cases"])
    for cid, want in golden["cases"].items():
        got = summary["cases"][cid]
        assert got["model"] == want["model"]
        for key in ("initial_kinetic", "initial_potential", "initial_total"):
            assert got["energy"][key] == pytest.approx(want["energy"][key], rel=tol["initial_rel"])
        for key, value in want["final_state"].items():
            assert got["final_state"][key] == pytest.approx(value, abs=tol["final_abs"], rel=tol["final_rel"]), (cid, key)
        contact = want["contact"]
        assert got["contact"]["first_lift_wheel"] == contact["first_lift_wheel"], cid
        for key in ("min_N1", "min_N2", "first_lift_time", "max_friction_ratio"):
            if contact[key] is None:
                assert got["contact"][key] is None, (cid, key)
            else:
                assert got["contact"][key] == pytest.approx(contact[key], abs=tol["contact_abs"]), (cid, key)
    # the paper's MM free response lifts wheel 1 (left, inside the turn) early; CM keeps both down
    assert summary["cases"]["MM"]["contact"]["first_lift_wheel"] == 1
    assert summary["cases"]["CM"]["contact"]["first_lift_time"] is None
    mm, cm = summary["cases"]["MM"]["energy"], summary["cases"]["CM"]["energy"]
    # MM: integrator error only; may not regress
    assert 0 < mm["max_rel_drift"] <= tol["mm_drift_factor"] * golden["cases"]["MM"]["energy"]["max_rel_drift"]
    assert mm["max_rel_drift"] <= 1e-8
    # CM: the physical drift, reproduced
    assert cm["max_abs_drift"] == pytest.approx(golden["cases"]["CM"]["energy"]["max_abs_drift"], rel=tol["cm_drift_rel"])
    assert cm["max_rel_drift"] > 1e5 * mm["max_rel_drift"]


def test_paper_comparison_eq14() -> None:
    rows = {r["key"]: r for r in analysis_paper.paper_comparison(load_scenario(ROOT / "scenarios/paper-open-loop.yaml"))}
    t, u, e = rows["initial_kinetic"], rows["initial_potential"], rows["initial_total"]
    assert t["paper"] == 57.57 and u["paper"] == 9.78 and e["paper"] == 67.35
    assert t["ours"] == pytest.approx(57.5531, abs=1e-4) and abs(t["difference"]) < 0.02
    assert t["status"] == "explained" and "I_1w = m_w r_w²/2" in t["explanation"] and "50.63" in t["explanation"]
    assert u["ours"] == pytest.approx(3.99 * 9.81 * 0.2, rel=1e-12) and u["status"] == "unexplained"
    assert e["status"] == "unexplained"
    # the hypothesis h = 0.25 m, computed in the run
    assert u["hypothesis_h_eq14"] == pytest.approx(9.785475, rel=1e-12)
    assert t["hypothesis_h_eq14"] == pytest.approx(57.5753, abs=1e-4)
    assert math.floor(t["hypothesis_h_eq14"] * 100) / 100 == 57.57
    assert math.floor(u["hypothesis_h_eq14"] * 100) / 100 == 9.78


def test_paper_comparison_table5_blames_the_wheel_inertia() -> None:
    rows = {r["key"]: r for r in analysis_paper.paper_comparison(load_scenario(ROOT / "scenarios/paper-open-loop-table5.yaml"))}
    t = rows["initial_kinetic"]
    assert t["ours"] == pytest.approx(50.63, abs=0.01)
    assert t["status"] == "explained" and "57.553" in t["explanation"]
    assert rows["initial_potential"]["status"] == "unexplained"


def test_paper_comparison_h025_hypothesis_matches_by_truncation() -> None:
    """scenarios/paper-open-loop-h025.yaml (h = 0.25 m): every printed energy is this run's,
    truncated to two decimals; the total as the paper forms it, from the truncated parts."""
    scenario = load_scenario(ROOT / "scenarios/paper-open-loop-h025.yaml")
    assert scenario.params.h == 0.25
    rows = {r["key"]: r for r in analysis_paper.paper_comparison(scenario)}
    assert [rows[k]["status"] for k in ("initial_kinetic", "initial_potential", "initial_total")] == [
        "matches", "matches", "matches"]
    assert "truncated" in rows["initial_kinetic"]["explanation"]
    assert "57.57 + 9.78 = 67.35" in rows["initial_total"]["explanation"]
    assert "Hypothesis" not in rows["initial_potential"]["explanation"]  # it is this scenario


def test_truncation_is_not_a_free_pass() -> None:
    """The eq. (14) scenario (h = 0.2 m) does not match by truncation: 57.553 J -> 57.55."""
    rows = {r["key"]: r for r in analysis_paper.paper_comparison(load_scenario(ROOT / "scenarios/paper-open-loop.yaml"))}
    assert all(r["status"] != "matches" for r in rows.values())


def test_no_paper_section_no_comparison() -> None:
    text = SHORT.format(name="x", cm_expect="not-conserved").replace(
        "paper: {initial_kinetic: 57.57, initial_potential: 9.78, initial_total: 67.35}\n", "")
    assert analysis_paper.paper_comparison(parse_scenario(text)) == []


def test_report_contents(tmp_path: Path) -> None:
    result = run_scenario.run_scenario_file(short_scenario(tmp_path), tmp_path / "out")
    assert result.passed
    folder = tmp_path / "out" / "short"
    assert sorted(p.name for p in folder.iterdir()) == [
        ".twbr-report", "index.html", "summary.json", "trajectory-CM.csv", "trajectory-MM.csv"]
    html = (folder / "index.html").read_text()
    for needle in ("Fig. 4", "Fig. 5", "Fig. 6", "Paper vs this run", "57.57", "9.78", "67.35", "unexplained",
                   "hypothesis", "Errata", "wheel-spin-inertia", "initial-potential-energy", "numpy", "scipy",
                   "gamma: pi/2", "Checks: all passed (2 cases)", "Whether the paper reproduces is a separate question"):
        assert needle in html, needle
    # Figs. 4, 5, 6 and the normal forces; a 2 s run gets no close-ups of its first 10 s and 5 s
    assert html.count("data:image/png;base64,") == 4
    assert "Wheel contact" in html and "no-lift assumption" in html
    assert "http://" not in html and "https://" not in html  # opens from disk, no network
    from twbr_cli.analysis import errata

    for e in errata.ERRATA:  # every field of every erratum is rendered
        for value in (e.id, e.where, e.test, e.status):
            assert value in html
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["passed"] is True
    for case in summary["cases"].values():
        assert set(case["energy"]) >= {"initial_kinetic", "initial_potential", "initial_total",
                                       "max_abs_drift", "max_rel_drift"}
        assert set(case["final_state"]) == {"x", "y", "theta", "gamma", "u", "theta_dot", "gamma_dot"}
        assert case["model"] in ("modified", "conventional")
        assert set(case["contact"]) == {"min_N1", "min_N2", "first_lift_time", "first_lift_wheel",
                                        "max_friction_ratio"}
    csv = np.loadtxt(folder / "trajectory-MM.csv", delimiter=",", skiprows=1)
    assert csv.shape == (41, 18)  # the common columns, tau1, tau2, work, N1, N2, phi1, phi2
    np.testing.assert_allclose(csv[:, 10], csv[:, 8] + csv[:, 9], rtol=1e-14)
    assert summary["cases"]["MM"]["final_state"]["theta"] == csv[-1, 3]


def test_failed_check_still_writes_report(tmp_path: Path) -> None:
    result = run_scenario.run_scenario_file(short_scenario(tmp_path, cm_expect="conserved"), tmp_path / "out")
    assert not result.passed
    assert [c.passed for c in result.cases] == [True, False]
    assert "FAIL  CM" in describe_scenario(result) and "FAILED" in describe_scenario(result)
    folder = tmp_path / "out" / "short"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["passed"] is False and summary["cases"]["CM"]["passed"] is False
    assert "tolerance 1.0e-06" in summary["cases"]["CM"]["checks"][0]["message"]
    html = (folder / "index.html").read_text()
    assert "FAILED: CM" in html


def test_previous_report_survives_a_failed_write(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    run_scenario.run_scenario_file(short_scenario(tmp_path), out)
    before = {p.name: p.read_bytes() for p in (out / "short").iterdir()}

    def broken(*args, **kwargs):
        raise RuntimeError("renderer crashed")

    monkeypatch.setattr(kinds.KINDS["open_loop"], "render", broken)
    with pytest.raises(RuntimeError, match="renderer crashed"):
        run_scenario.run_scenario_file(short_scenario(tmp_path), out)
    assert {p.name: p.read_bytes() for p in (out / "short").iterdir()} == before
    # no temporary folders left (index.html: the folder's index, written by the first run)
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "short"]


def test_simulation_error_is_kept_as_a_failed_case(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A simulator that keeps nothing of the run: the case is failed at the error's time with
    its initial state alone, and the other case and every file are still written."""
    real = kinds_open_loop.simulate_open_loop

    def failing(model, params, x0, settings, tau=(0.0, 0.0), label="case", drive=None):
        if label == "MM":
            raise SimulationError(f"case {label!r}: state became non-finite at t = 1.25 s", t_fail=1.25)
        return real(model, params, x0, settings, tau, label, drive=drive)

    monkeypatch.setattr(kinds_open_loop, "simulate_open_loop", failing)
    result = run_scenario.run_scenario_file(short_scenario(tmp_path), tmp_path / "out")
    assert result.simulation_failed and not result.passed
    mm, cm = result.cases
    assert mm.failure == {"message": "case 'MM': state became non-finite at t = 1.25 s", "t": 1.25}
    assert mm.t.size == 1 and cm.failure is None and cm.t.size > 1
    folder = tmp_path / "out" / result.scenario.name
    assert sorted(p.name for p in folder.iterdir()) == [
        ".twbr-report", "index.html", "summary.json", "trajectory-CM.csv", "trajectory-MM.csv"]


def test_replace_dir_swaps_and_cleans(tmp_path: Path) -> None:
    final, new = tmp_path / "r", tmp_path / "new"
    final.mkdir()
    (final / "index.html").write_text("old")
    run_files.write_marker(final, "study")
    new.mkdir()
    (new / "index.html").write_text("new")
    run_files._replace_dir(new, final)
    assert (final / "index.html").read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["r"]


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
def test_reproduce_paper_index(tmp_path: Path) -> None:
    scen = tmp_path / "scenarios"
    scen.mkdir()
    short_scenario(scen, "paper-a")
    short_scenario(scen, "paper-b", cm_expect="conserved")
    short_scenario(scen, "other")  # not paper-*: not run
    out = tmp_path / "reports"
    assert run_paper.reproduce_paper(scen, out) is False
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "ledger.json", "paper-a", "paper-b"]
    index = (out / "index.html").read_text()
    assert 'href="paper-a/index.html"' in index and 'href="paper-b/index.html"' in index
    assert "1 of 2 studies FAILED" in index
    rows = index.split('<h2 id="studies">Studies</h2>')[1].split("<tr>")[2:]
    assert "paper-a" in rows[0] and "checks passed" in rows[0]
    assert "paper-b" in rows[1] and "checks failed" in rows[1]
    # the checks and the paper, apart, each in its own colour
    assert '<span class="bad">checks: 1 of 2 studies FAILED</span> · <span class="' in index
    assert '">paper: ' in index


def test_reproduce_paper_validates_everything_first(tmp_path: Path) -> None:
    scen = tmp_path / "scenarios"
    scen.mkdir()
    short_scenario(scen, "paper-a")
    (scen / "paper-z.yaml").write_text(SHORT.format(name="paper-z", cm_expect="nope"))
    with pytest.raises(InputError) as info:
        run_paper.reproduce_paper(scen, tmp_path / "reports")
    assert "paper-z.yaml:14: cases[1].expect: must be one of conserved, not-conserved" in str(info.value)
    assert not (tmp_path / "reports").exists()
    with pytest.raises(InputError, match="no paper-"):
        run_paper.reproduce_paper(tmp_path, tmp_path / "reports")


def test_every_case_kind_has_a_parser_runner_and_report() -> None:
    """Adding a case kind means one entry in each registry (scenario, runner, report)."""


    for name, kind in kinds.KINDS.items():
        assert kind.name == name
        sweeps = ("sweep_metric_names", "sweep_single", "sweep_batch") if kind.sweepable else ()
        for method in ("parse", "run", "describe", "render", *sweeps):
            assert getattr(type(kind), method) is not getattr(kinds.base.CaseKind, method), (name, method)
