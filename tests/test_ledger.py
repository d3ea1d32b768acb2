"""The paper ledger (twbr_cli/analysis/ledger.py): every claim's check gives the right status on small
fabricated records, for the outcome that reproduces the paper and for one that does not (so no
claim can only pass); a missing study is "not checked"; the index renders the rows; and (slow)
``reproduce_paper`` on the shipped scenarios writes a row for every claim."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from twbr_cli.analysis import ledger
from twbr_cli.analysis.ledger import DIFFERS, FAILS, NOT_CHECKED, REPRODUCES
from twbr_cli.records import IndexEntry
from twbr_cli.report import index as report_index

ROOT = Path(__file__).resolve().parents[1]


def _open_case(model: str, drift: float, theta: float, x: float = 0.0) -> dict[str, Any]:
    return {"kind": "open_loop", "model": model, "passed": True,
            "energy": {"max_rel_drift": drift},
            "final_state": {"x": x, "y": 0.0, "theta": theta, "gamma": 1.5},
            "contact": {"min_N1": 1.0, "min_N2": 20.0, "first_lift_time": None, "first_lift_wheel": None}}


def _comparison(statuses: dict[str, str], ours: dict[str, float]) -> list[dict[str, Any]]:
    return [{"key": k, "paper": ledger.PAPER_ENERGIES[k], "ours": ours[k],
             "difference": ours[k] - ledger.PAPER_ENERGIES[k], "status": statuses[k]}
            for k in ("initial_kinetic", "initial_potential", "initial_total")]


def _shape(f_peak: float, depth: float) -> dict[str, Any]:
    return {"turns": 20.0, "depth": depth, "f_peak": f_peak, "P3": 0.3, "tri": 0.2}


def _closed_case(controller: str, err: float, final_err: float, bl: float | None = None,
                 balanced: bool = True) -> dict[str, Any]:
    return {"kind": "closed_loop", "model": "modified", "controller_model": controller,
            "controller": {"boundary_layer": bl},
            "contact": {"min_N1": -5.0, "min_N2": 30.0, "first_lift_time": 2.0, "first_lift_wheel": 1},
            "metrics": {"balanced": balanced, "settle_time_gamma": 11.0 if balanced else None,
                        "final_abs_gamma": 1e-4 if balanced else 1.0, "max_abs_theta_dot_error": err,
                        "final_abs_theta_dot_error": final_err, "max_abs_heading_error": 10 * err}}


def records() -> dict[str, dict[str, Any]]:
    """Records of a run in which every claim reproduces (the paper's outcome)."""
    exact = dict(ledger.PAPER_ENERGIES)
    open_loop = {
        "cases": {"MM": _open_case("modified", 1e-9, 130.0), "CM": _open_case("conventional", 5e-3, 70.0, 4.0)},
        "paper_comparison": _comparison(dict.fromkeys(exact, "matches"), exact),
        "path_shape": {"MM": _shape(3.05, 0.5), "CM": _shape(13.0, 0.1)},
    }
    return {
        ledger.OPEN: open_loop,
        ledger.OPEN_H025: copy.deepcopy(open_loop),
        ledger.OPEN_TABLE5: copy.deepcopy(open_loop),
        ledger.CLOSED: {"cases": {"MM-controller": _closed_case("modified", 0.05, 1e-4),
                                  "CM-controller": _closed_case("conventional", 0.7, 0.5),
                                  "CM-controller-bl": _closed_case("conventional", 0.01, 1e-4, bl=0.1)}},
        ledger.DERIVE: {"residuals": {"mass_matrix": 1e-15, "forcing": 2e-15}, "tolerance": 1e-10, "samples": 10},
    }


def _set(study: str, *path: Any, value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(recs: dict[str, Any]) -> None:
        node = recs[study]
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return edit


def _comparison_edit(study: str, key: str, status: str) -> Callable[[dict[str, Any]], None]:
    def edit(recs: dict[str, Any]) -> None:
        for row in recs[study]["paper_comparison"]:
            if row["key"] == key:
                row["status"] = status

    return edit


#: ``(claim id, edit of the reproducing records, expected status)``: the failing outcomes.
BREAKS: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    ("energy-T0", _comparison_edit(ledger.OPEN, "initial_kinetic", "unexplained"), FAILS),
    ("energy-T0", _comparison_edit(ledger.OPEN, "initial_kinetic", "explained"), DIFFERS),
    ("energy-U0", _comparison_edit(ledger.OPEN, "initial_potential", "unexplained"), FAILS),
    ("energy-E0", _comparison_edit(ledger.OPEN, "initial_total", "unexplained"), FAILS),
    ("energy-E0", _comparison_edit(ledger.OPEN, "initial_total", "explained"), DIFFERS),
    ("energy-h025", _comparison_edit(ledger.OPEN_H025, "initial_potential", "unexplained"), FAILS),
    ("fig6-energy", _set(ledger.OPEN, "cases", "MM", "energy", "max_rel_drift", value=1e-3), FAILS),
    ("fig6-energy", _set(ledger.OPEN, "cases", "CM", "energy", "max_rel_drift", value=1e-9), FAILS),
    ("fig6-energy", _set(ledger.OPEN_TABLE5, "cases", "MM", "energy", "max_rel_drift", value=1e-2), FAILS),
    ("fig4-cm-circle", _set(ledger.OPEN, "path_shape", "CM", value=_shape(3.0, 0.6)), FAILS),
    ("fig4-cm-circle", _set(ledger.OPEN_H025, "path_shape", "CM", value=_shape(3.0, 0.6)), FAILS),
    ("fig4-mm-triangles", _set(ledger.OPEN, "path_shape", "MM", value=_shape(4.14, 0.5)), FAILS),
    ("fig4-mm-triangles", _set(ledger.OPEN, "path_shape", "MM", value=_shape(math.nan, math.nan)), FAILS),
    ("fig4-mm-triangles-h025", _set(ledger.OPEN_H025, "path_shape", "MM", value=_shape(2.2, 0.5)), FAILS),
    ("fig5-differ", _set(ledger.OPEN, "cases", "CM", "final_state",
                         value={"x": 0.1, "y": 0.0, "theta": 130.1, "gamma": 1.5}), FAILS),
    ("kane-lagrange", _set(ledger.DERIVE, "residuals", "forcing", value=1e-3), FAILS),
    ("fig10-balance", _set(ledger.CLOSED, "cases", "CM-controller",
                           value=_closed_case("conventional", 0.7, 0.5, balanced=False)), FAILS),
    ("fig7-8-tracking", _set(ledger.CLOSED, "cases", "MM-controller", "metrics", "max_abs_theta_dot_error",
                             value=0.5), FAILS),
    ("fig7-8-tracking", _set(ledger.CLOSED, "cases", "CM-controller", "metrics", "max_abs_theta_dot_error",
                             value=0.05), FAILS),
    ("fig7-8-tracking", _set(ledger.CLOSED, "cases", "CM-controller", "metrics", "final_abs_theta_dot_error",
                             value=1e-3), DIFFERS),
]

CLAIM_IDS = [c.id for c in ledger.CLAIMS]


def _verdict(claim_id: str, recs: dict[str, Any]) -> ledger.Verdict:
    return next(c for c in ledger.CLAIMS if c.id == claim_id).evaluate(recs)


@pytest.mark.parametrize("claim_id", CLAIM_IDS)
def test_claim_reproduces_on_the_papers_outcome(claim_id: str) -> None:
    v = _verdict(claim_id, records())
    assert v.status == REPRODUCES, v.evidence
    assert v.evidence


@pytest.mark.parametrize(("claim_id", "edit", "status"), BREAKS, ids=[f"{b[0]}-{i}" for i, b in enumerate(BREAKS)])
def test_claim_detects_the_other_outcome(claim_id: str, edit: Callable[[dict[str, Any]], None], status: str) -> None:
    recs = records()
    edit(recs)
    v = _verdict(claim_id, recs)
    assert v.status == status, v.evidence


def test_every_claim_has_a_failing_outcome_tested() -> None:
    assert {b[0] for b in BREAKS} == set(CLAIM_IDS)
    assert len(set(CLAIM_IDS)) == len(CLAIM_IDS)


@pytest.mark.parametrize("claim_id", CLAIM_IDS)
def test_missing_study_is_not_checked(claim_id: str) -> None:
    claim = next(c for c in ledger.CLAIMS if c.id == claim_id)
    recs = records()
    for s in claim.studies:
        del recs[s]
    v = claim.evaluate(recs)
    assert v.status == NOT_CHECKED and v.evidence


def test_study_without_the_needed_case_is_not_checked() -> None:
    recs = records()
    del recs[ledger.OPEN]["cases"]["CM"]
    assert _verdict("fig6-energy", recs).status == NOT_CHECKED
    recs = records()
    recs[ledger.OPEN]["paper_comparison"][0]["paper"] = 1.0  # not the paper's number
    assert _verdict("energy-T0", recs).status == NOT_CHECKED


@pytest.mark.parametrize("claim_id", [c.id for c in ledger.CLAIMS if c.declared])
def test_a_study_that_does_not_declare_a_claim_is_not_checked_for_it(claim_id: str) -> None:
    """A user's own paper-open-loop.yaml (two seconds, no paper: section) had the paper's Fig. 6
    marked "reproduces" on it: a claim is checked only on studies whose paper: claims list it."""
    claim = next(c for c in ledger.CLAIMS if c.id == claim_id)
    recs = records()
    for s in claim.studies:
        recs[s]["claims"] = [claim_id]
    assert claim.evaluate(recs).status == REPRODUCES
    recs[claim.studies[0]]["claims"] = []
    v = claim.evaluate(recs)
    assert v.status == NOT_CHECKED
    assert v.evidence == (f"study {claim.studies[0]} does not declare this claim (its paper: claims does not "
                          f"list {claim_id})")


def test_a_path_too_short_to_measure_is_said_so_not_a_python_error() -> None:
    """A path shape of None (too short, too straight) gave the evidence "this run's results lack
    unsupported format string passed to NoneType.__format__ for this claim"."""
    recs = records()
    recs[ledger.OPEN]["path_shape"] = {k: dict.fromkeys(("turns", "depth", "f_peak", "P3", "tri"))
                                       for k in ("MM", "CM")}
    for claim_id in ("fig4-cm-circle", "fig4-mm-triangles"):
        v = _verdict(claim_id, recs)
        assert v.status == FAILS and "not measurable" in v.evidence and "NoneType" not in v.evidence
    recs = records()
    recs[ledger.CLOSED]["cases"]["MM-controller"]["metrics"]["final_abs_gamma"] = None  # NaN in summary.json
    v = _verdict("fig10-balance", recs)
    assert v.status == NOT_CHECKED and v.evidence == "a value this claim needs is not a finite number in this run"


def test_evidence_carries_this_runs_numbers() -> None:
    recs = records()
    recs[ledger.OPEN]["path_shape"]["MM"] = _shape(4.14, 0.5)
    assert "4.14 corners per turn" in _verdict("fig4-mm-triangles", recs).evidence
    recs[ledger.CLOSED]["cases"]["CM-controller"]["metrics"]["max_abs_theta_dot_error"] = 0.738
    assert "0.738 rad/s" in _verdict("fig7-8-tracking", recs).evidence


def test_verdict_rejects_an_unknown_status() -> None:
    with pytest.raises(ValueError):
        ledger.Verdict("passes", "")


def test_study_record_measures_the_drawn_path() -> None:
    # A path of rotated rounded triangles: rho(phi) = 1 + 0.8 cos(3.1 phi) over 20 turns.
    phi = np.linspace(0.0, 40 * math.pi, 40000)
    rho = 1.0 + 0.8 * np.cos(3.1 * phi)
    d = phi[1] - phi[0]
    x = np.concatenate([[0.0], np.cumsum(rho[:-1] * np.cos(phi[:-1]) * d)])
    y = np.concatenate([[0.0], np.cumsum(rho[:-1] * np.sin(phi[:-1]) * d)])
    states = np.zeros((7, x.size))
    states[0], states[1] = x, y
    case = SimpleNamespace(case=SimpleNamespace(kind="open_loop"), case_id="MM", states=states)
    closed = SimpleNamespace(case=SimpleNamespace(kind="closed_loop"), case_id="C", states=states)
    rec = ledger.study_record({"cases": {}}, SimpleNamespace(cases=[case, closed]))
    assert set(rec["path_shape"]) == {"MM"}
    assert rec["path_shape"]["MM"]["f_peak"] == pytest.approx(3.1, abs=0.06)
    assert ledger.study_record({"cases": {}})["path_shape"] == {}


def test_derive_record_is_skipped_without_the_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TWBR_NO_CACHE", "1")
    assert ledger.derive_record() is None


@pytest.mark.slow  # builds the derivation cache when it is cold (sympy, tens of seconds)
def test_the_derivation_row_computed_on_a_worker_is_the_one_computed_here() -> None:
    """reproduce-paper checks the derivation on a forked worker while the studies run; the
    record is the one computed in process."""
    pytest.importorskip("sympy")
    from twbr_cli import derive
    from twbr_cli.run import paper

    derive._derived()  # the cache derive_record reads (computed once, under a lock, if absent)
    here = ledger.derive_record()
    assert here is not None and set(here["residuals"]) >= {"mass_matrix", "forcing", "energy"}
    with paper._derivation_checked() as record:
        assert record() == here
    with pytest.raises(KeyboardInterrupt), paper._derivation_checked():  # an interrupted command:
        raise KeyboardInterrupt  # the worker is killed, nothing waits for it


def test_index_renders_the_ledger() -> None:
    recs = records()
    recs[ledger.OPEN]["path_shape"]["MM"] = _shape(4.14, 0.5)
    del recs[ledger.CLOSED]
    book = ledger.ledger(recs)
    assert book["counts"][FAILS] == 1 and book["counts"][NOT_CHECKED] == 2
    assert [e["id"] for e in book["errata"]] == [e.id for e in ledger.errata.ERRATA]
    entry = IndexEntry(name=ledger.OPEN, title="open <loop>", href=f"{ledger.OPEN}/index.html", passed=True)
    html = report_index.render_index([entry], book)
    for cid in CLAIM_IDS:
        assert f"<code>{cid}</code>" in html
    assert 'class="badge st-does-not-reproduce"' in html and 'class="badge st-not-checked"' in html
    assert f'href="{ledger.OPEN}/index.html#fig4"' in html
    assert "hypothesis: h = 0.25 m" in html
    assert "open &lt;loop&gt;" in html  # autoescaped
    assert "docs/paper-notes.md" in html
    assert '<h2 id="studies">Studies</h2>' in html and 'badge st-' not in report_index.render_index([entry])
    assert "<h1>Ghaffari, Shariati &amp; Shamekhi, reproduced</h1>" in html
    assert "Every <code>paper-*.yaml</code> of the scenarios folder" in html
    # the folder reproduce-paper read, not "scenarios/" whatever --scenarios said
    mine = report_index.render_index([entry], dict(book, scenarios="/data/my-studies"))
    assert "Every <code>paper-*.yaml</code> of <code>/data/my-studies</code>, run by" in mine
    json.dumps(book)


def test_an_index_without_the_ledger_claims_no_reproduction() -> None:
    """A folder that reproduce-paper never wrote into (a user's studies, or sweeps only) is
    titled "twbr reports", not "Ghaffari, Shariati & Shamekhi, reproduced"; with sweeps only
    it has no empty Studies table and no "checks: all passed in 0 studies"."""
    study = IndexEntry(name="mine", title="my study", href="mine/index.html", passed=False)
    html = report_index.render_index([study])
    assert "<h1>twbr reports</h1>" in html and "reproduced" not in html.split("<h1>")[1].split("</h1>")[0]
    assert "checks: 1 of 1 studies FAILED" in html and '<h2 id="studies">Studies</h2>' in html
    sweep = IndexEntry(name="roa", title="a map", href="roa/index.html", passed=True, kind="sweep",
                       detail="3 of 4 samples pass")
    html = report_index.render_index([sweep])
    assert 'id="studies"' not in html and "0 studies" not in html and '<h2 id="sweeps">Sweeps</h2>' in html
    assert report_index.status_line([], None) == "."  # (nothing to say: the page shows no banner)


@pytest.mark.slow
@pytest.mark.xdist_group("installed-wheel")
def test_reproduce_paper_writes_a_row_for_every_claim(installed_wheel) -> None:
    """``twbr reproduce-paper`` of the shipped scenarios (run once, from the installed wheel, by
    the conftest fixture tests/test_shipped.py also reads): every claim has a row, and the
    findings the errata record."""
    assert installed_wheel.reproduced.returncode == 0, installed_wheel.reproduced.stderr  # every study passed
    out = installed_wheel.reports
    book = json.loads((out / "ledger.json").read_text())
    rows = {r["id"]: r for r in book["claims"]}
    assert list(rows) == CLAIM_IDS
    for cid, r in rows.items():
        assert r["status"] in ledger.STATUSES and r["evidence"], cid
        if r["studies"] != [ledger.DERIVE]:
            assert r["status"] != NOT_CHECKED, (cid, r["evidence"])
    # The findings of this run as the errata record them (fig4-triangle-path, initial-potential-energy).
    assert rows["fig4-mm-triangles"]["status"] == FAILS
    assert rows["fig4-mm-triangles-h025"]["status"] == REPRODUCES
    assert rows["energy-U0"]["status"] == FAILS and rows["energy-h025"]["status"] == REPRODUCES
    index = (out / "index.html").read_text()
    assert all(f"<code>{cid}</code>" in index for cid in CLAIM_IDS)
    assert len(book["notes"]) == sum(len(json.loads((out / s / "summary.json").read_text())["cases"])
                                     for s in (ledger.OPEN, ledger.OPEN_H025, ledger.OPEN_TABLE5, ledger.CLOSED))
