"""Report pages say what *this* run shows: captions and verdicts computed from the run, and the
paper's sections and wording only in a study that declares ``paper:``.

The user study of issue 9: a heavier robot (m_ch 6 kg, h 0.3 m) started near upright and driven
by opposite torques. Its path is made of cusps, its energy changes by the motors' work, and it
reproduces nothing of the paper, so its page must say none of the paper's things.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from twbr_cli.analysis.ledger import CLAIMS
from twbr_cli.analysis.pathshape import CIRCLE_DEPTH, path_words, reversals
from twbr_cli.config.scenario import load_scenario, parse_scenario
from twbr_cli.errors import InputError
from twbr_cli.run.scenario import run_scenario, write_outputs

ROOT = Path(__file__).resolve().parents[1]

USER = """\
name: heavy-robot
title: A heavier robot near upright, driven by opposite torques
params: {base: table5, m_ch: 6, h: 0.3}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.05, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 20, sample_dt: 0.02}
cases:
  - {id: MM, model: modified, tau: [0.1, -0.1]}
  - {id: CM, model: conventional, tau: [0.1, -0.1]}
"""

#: What only the paper's sections say (and the old hard-coded captions).
PAPER_WORDS = ("paper", "Paper", "errata", "Errata", "Fig. ", "Sect.", "eq. ", "triangle",
               "With no torque", "close to one circle", "orders of magnitude")


def _page(tmp_path: Path, text: str) -> str:
    result = run_scenario(parse_scenario(text, "user.yaml"))
    folder = write_outputs(result, tmp_path)
    return (folder / "index.html").read_text(encoding="utf-8")


def _prose(html: str) -> str:
    """The page without its stylesheet, embedded scenario file and inline images."""
    html = re.sub(r"<style>.*?</style>", "", html, flags=re.S)
    html = re.sub(r'<pre class="source">.*?</pre>', "", html, flags=re.S)
    return re.sub(r"<img [^>]*>", "", html)


def _dangling(html: str) -> set[str]:
    return set(re.findall(r'href="#([^"]+)"', html)) - set(re.findall(r'id="([^"]+)"', html))


@pytest.mark.slow  # (a whole page with its figures: 2-4 s; CI runs it)
def test_user_study_page_has_none_of_the_papers_sections(tmp_path: Path) -> None:
    html = _page(tmp_path, USER)
    prose = _prose(html)
    found = [w for w in PAPER_WORDS if w in prose]
    assert not found, found
    assert not _dangling(html)
    for section in ('id="paper"', 'id="errata"'):
        assert section not in html
    # what the page does say, computed: the path has cusps, the torques do work
    assert "cusp" in prose and "not a smooth curve such as a circle" in prose
    assert "MM is driven (tau1 = 0.1 N m, tau2 = -0.1 N m): the motors do work" in prose
    assert "No checks declared" in prose
    assert 'id="fig5-zoom"' in html and "over the first 5 s</b>" in html  # 20 s: close-ups of its start


@pytest.mark.slow  # (a whole page with its figures: 2-4 s; CI runs it)
def test_a_page_of_one_model_draws_and_says_nothing_of_the_other(tmp_path: Path) -> None:
    """Fig. 5's panels h and k are the gamma portraits of MM and of CM; with MM cases only, k
    was an empty panel titled "CM" and the captions spoke of CM. Now h is every case's gamma
    portrait, k is gone, and no caption names CM."""
    from twbr_cli.report import figures

    text = USER.replace("model: conventional", "model: modified").replace("id: CM", "id: MM2")
    result = run_scenario(parse_scenario(text, "user.yaml"))
    fig = figures.fig5_panels(result.cases)
    assert len(fig.axes) == 8 and fig.axes[7].get_title(loc="left") == r"(h) $\gamma$ phase portrait"
    assert len(fig.axes[7].lines) == 2  # both cases
    prose = _prose((write_outputs(result, tmp_path) / "index.html").read_text(encoding="utf-8"))
    assert not re.search(r"\bCM\b", prose), re.findall(r".{80}\bCM\b.{40}", prose)
    assert "(b, d, f, h) the phase portraits" in prose and "In (g, h), γ = π" in prose
    both = figures.fig5_panels(run_scenario(parse_scenario(USER, "user.yaml")).cases)
    assert [ax.get_title(loc="left") for ax in both.axes[7:]] == [r"(h) $\gamma$ phase portrait, MM",
                                                                 r"(k) $\gamma$ phase portrait, CM"]


def test_a_run_no_longer_than_a_close_up_gets_none(tmp_path: Path) -> None:
    """A close-up of the first 10 s (Fig. 5) or 5 s (the contact forces) of a 4 s run would only
    repeat the whole run (titled "first 10 s"): the page leaves them out and says what it shows."""
    html = _page(tmp_path, USER.replace("t_end: 20", "t_end: 4"))
    assert 'id="fig5-zoom"' not in html and "over the first" not in html
    assert "over the whole run</b>, one panel a case (the dashed red line marks" in html
    assert not _dangling(html)


@pytest.mark.slow
def test_paper_study_keeps_its_sections_and_links(tmp_path: Path) -> None:
    s = load_scenario(ROOT / "scenarios" / "paper-open-loop.yaml")
    short = dataclasses.replace(s.settings, t_end=5.0)
    s = dataclasses.replace(s, settings=short,
                            cases=tuple(dataclasses.replace(c, settings=short) for c in s.cases))
    folder = write_outputs(run_scenario(s), tmp_path)
    html = (folder / "index.html").read_text(encoding="utf-8")
    assert not _dangling(html)
    for text in ('id="paper"', 'id="errata"', "Paper vs this run", "Fig. 4 · ",
                 "Reproduces the paper's Sect. 2.4", "fig4-cm-circle"):
        assert text in html, text
    assert "with no torque MM conserves energy; the drift left" in html


@pytest.mark.slow
def test_closed_loop_paper_sections_follow_paper_key(tmp_path: Path) -> None:
    text = (ROOT / "scenarios" / "paper-closed-loop.yaml").read_text()
    text = re.sub(r"\n    checks: .*", "", text.replace("t_end: 30", "t_end: 0.2"))  # 0.2 s: no checks
    assert "t_end: 0.2" in text and "checks:" not in text
    with_paper = _page(tmp_path / "a", text)
    assert 'id="claim"' in with_paper and 'id="errata"' in with_paper and "Fig. 7 · " in with_paper
    assert "fig7-8-tracking" in with_paper and not _dangling(with_paper)
    start, end = text.index("\npaper:"), text.index("\ncases:")
    without = _page(tmp_path / "b", text[:start] + text[end:])
    assert 'id="claim"' not in without and 'id="errata"' not in without and "Fig. 7" not in without
    assert "How twbr implements the controller" in without and not _dangling(without)


def test_circle_words_only_for_a_circle() -> None:
    t = np.linspace(0, 6 * 2 * np.pi, 6000)
    circle = path_words(np.cos(t), np.sin(t), np.ones_like(t))
    assert circle.startswith("is close to one circle") and f"< {CIRCLE_DEPTH:g}" in circle
    # rounded triangles: radius of curvature 1 + 0.6 cos(3 phi) along the heading phi
    phi = np.linspace(0, 6 * 2 * np.pi, 20000)
    rho = 1 + 0.6 * np.cos(3 * phi)
    ds = rho[:-1] * np.diff(phi)
    x = np.concatenate([[0], np.cumsum(ds * np.cos(phi[:-1]))])
    y = np.concatenate([[0], np.cumsum(ds * np.sin(phi[:-1]))])
    tri = path_words(x, y, np.ones_like(x))
    assert tri.startswith("is not a circle") and "peaking 3.00 times a turn" in tri
    # the same circle driven back and forth: cusps, whatever the shape measure says
    u = np.cos(3 * t)
    assert reversals(u) == 36  # cos(3t) over six turns: 36 zeros
    assert path_words(np.cos(t), np.sin(t), u).startswith("reverses 36 times")
    assert "too few" in path_words(t, 0 * t, np.ones_like(t))  # a straight line never turns


def test_paper_key_validates_claims(tmp_path: Path) -> None:
    text = USER.replace("cases:", "paper:\n  reproduces: Sect. 2.4\n  claims: [fig4-cm-circle, no-such-claim]\ncases:")
    with pytest.raises(InputError) as err:
        parse_scenario(text, "user.yaml")
    assert err.value.problems == [
        f"user.yaml:8: paper.claims[1]: must be one of {', '.join(c.id for c in CLAIMS)}, got 'no-such-claim'"]
    ok = parse_scenario(text.replace(", no-such-claim", ""), "user.yaml")
    assert ok.paper_declared and ok.reproduces == "Sect. 2.4" and ok.claims == ("fig4-cm-circle",)
    assert not parse_scenario(USER, "user.yaml").paper_declared


def test_shipped_paper_studies_declare_the_ledger_claims_checked_on_them() -> None:
    """Each paper-*.yaml lists exactly the ledger claims whose first study it is."""
    for path in sorted((ROOT / "scenarios").glob("paper-*.yaml")):
        s = load_scenario(path)
        assert s.paper_declared, path.name
        assert set(s.claims) == {c.id for c in CLAIMS if c.studies[0] == s.name}, path.name


LQR_ONLY = """\
name: lqr-only
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.1, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 0.2, sample_dt: 0.01}
controller: {model: modified, rate_hz: 1000, theta_dot_d: 0.5, q: [1, 100, 100, 1, 100, 1], r: [0.04, 0.04]}
cases:
  - {id: LQR, kind: closed_loop, model: modified, controller: {law: lqr}}
"""


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
def test_lqr_page_has_no_sliding_mode_words(tmp_path: Path) -> None:
    """A study of LQR cases alone: no sliding-variables figure, no sliding-mode implementation
    table, no "nothing regulates u"; with a sliding-mode case beside it they come back."""
    html = _page(tmp_path / "a", LQR_ONLY)
    prose = _prose(html)
    assert 'id="sliding"' not in html and "Nothing regulates u" not in prose and "Zero dynamics" not in prose
    assert "How twbr implements the LQR" in prose and "regulates u to its reference u_d" in prose
    assert "s2 = 0 the tilt decays" not in prose and not _dangling(html)
    assert html.count("data:image/png;base64,") == 7  # Figs. 7-10 shapes, torques, work, contact
    mixed = LQR_ONLY.replace("cases:\n", "cases:\n  - {id: SMC, kind: closed_loop, model: modified, controller: "
                             "{law: sliding_mode, gains: {k1: 2, k2: 4, k3: 0.4, k4: 0.2, k5: 0.4, k6: 0.2, "
                             "c1: 0.4, c2: 0.4, c3: 0.4}}}\n")
    html = _page(tmp_path / "b", mixed)
    prose = _prose(html)
    assert 'id="sliding"' in html and "In the sliding-mode cases nothing regulates u" in prose
    assert "Zero dynamics" in prose and "How twbr implements the LQR" in prose and not _dangling(html)


def _text(html: str) -> str:
    """The page's words: no tags, no scripts (the player's data), whitespace collapsed."""
    html = re.sub(r"<script.*?</script>", "", _prose(html), flags=re.S)
    return re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html))


HANGING = """\
name: hanging
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 0.5, sample_dt: 0.01}
cases:
  - {id: MM, model: modified}
  - {id: CM, model: conventional}
"""


@pytest.mark.slow  # (a whole page with its figures: 2-4 s; CI runs it)
def test_a_robot_hanging_at_rest_gets_a_true_page(tmp_path: Path) -> None:
    """E0 = 0 (the README's own example): the table showed inf, the captions 'drifts by inf of
    E0 ... the integration settings are too loose', Fig. 6 (b) was an empty panel, and the path
    'reverses 2 times' on sign flips of a u of 1e-18 m/s."""
    text = _text(_page(tmp_path, HANGING))
    assert "undefined (E0 = 0)" in text and "inf of E0" not in text and " inf " not in text.replace("max_step inf", "")
    assert "too loose" not in text and "MM: E0 = 0 (at rest, the chassis straight down), so it has no relative drift" in text
    assert "(b) its drift |E − E0| [J] (every case starts at E0 = 0" in text
    assert "MM: the path stays at its start" in text and "reverses" not in text
    assert "no checks" in text and "checks passed" not in text  # none declared: not green
    assert reversals(np.array([1e-18, -1e-18, 2e-18, 1.0, -1.0])) == 1


FAILING = """\
name: failing
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.1, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 1, sample_dt: 0.01}
cases:
  - {id: tight, model: modified, expect: conserved, tolerance: 1.0e-16}
  - {id: boom, model: modified, tau: {tau1: {step: {at: 0.5, before: 0, after: 1.0e+200}}, tau2: 0}}
"""


@pytest.mark.slow  # (a whole page with its figures: 2-4 s; CI runs it)
def test_a_failed_simulation_is_said_as_one_not_as_a_failed_check(tmp_path: Path) -> None:
    """A case whose integration failed was headed 'Checks FAILED', badged 'check failed' beside
    'none declared', its energy caption blamed the tolerances, and its numbers (a normal force
    of -8.7e249 N, a tilt of 3e62 rad) printed with every one of their digits."""
    html = _page(tmp_path, FAILING)
    text = _text(html)
    assert "Simulation FAILED: boom; Checks FAILED: tight" in text
    assert "simulation failed" in re.sub(r"\s+", " ", html)  # boom's badge
    assert re.search(r"boom: the simulation failed at t = [0-9.]+ s; its energy up to there is drawn, and not "
                     r"checked", text)
    assert "the run until its simulation failed at t =" in text or "falls below zero" in text
    assert not re.search(r"\d{16,}", text), re.search(r"\d{16,}", text)


OVERRIDES = """\
name: overrides
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
integration: {t_end: 0.4, sample_dt: 0.01}
cases:
  - {id: MM-loose, model: modified, integration: {rtol: 1.0e-4, atol: 1.0e-6, t_end: 0.8, method: RK45}}
  - {id: CM, model: conventional, integration: {sample_dt: 0.05}, initial_state: {u: 2}}
"""


@pytest.mark.slow  # (a whole page with its figures: 2-4 s; CI runs it)
def test_a_cases_own_integration_settings_are_on_its_page(tmp_path: Path) -> None:
    """A case's integration: {rtol, t_end, method} was in no table, and the path caption said
    'over 0.4 s' of a case that ran 0.8 s."""
    text = _text(_page(tmp_path, OVERRIDES))
    assert "method DOP853 MM-loose : RK45" in text
    assert "rtol / atol 1e-10 / 1e-10 MM-loose : 0.0001 / 1e-06" in text
    assert "t_end / sample_dt 0.4 s / 0.01 s MM-loose : 0.8 s / 0.01 s CM : 0.4 s / 0.05 s" in text
    assert "path (x, y) over 0.4 s (MM-loose: 0.8 s)" in text
    assert re.search(r"u 4 m/s CM : 2", text)


def test_the_controller_section_gives_the_cases_own_tilt_reference() -> None:
    """A case with gamma_d = 0.2 read 'gamma_d is constant (0 here ...)' in 'How twbr implements
    the controller'."""
    from types import SimpleNamespace

    from twbr_cli.report.closed_loop import OPEN_CHOICES, open_choices

    def case(cid: str, gamma_d: float) -> SimpleNamespace:
        return SimpleNamespace(case_id=cid, case=SimpleNamespace(controller=SimpleNamespace(gamma_d=gamma_d)))

    assert open_choices([case("a", 0.0), case("b", 0.0)]) == OPEN_CHOICES
    refs = dict(open_choices([case("lean", 0.2), case("fast", 0.0)]))["References"]
    assert refs.startswith("γ_d is constant (per case: 0.2 rad in lean, 0 rad in fast; γ̇_d = γ̈_d = 0)")
    assert dict(open_choices([case("lean", 0.2)]))["References"].startswith("γ_d is constant (0.2 rad here;")


def test_a_study_without_checks_is_not_listed_as_passing_them(tmp_path: Path) -> None:
    """A closed-loop case that fell over (final |gamma| 5 rad) with no checks declared got a green
    'checks passed', and so did its study on the folder index."""
    import json

    from twbr_cli.run.index import entry_from_summary

    for name, checks in (("none", []), ("some", [{"passed": True, "message": "energy conserved"}])):
        folder = tmp_path / name
        folder.mkdir()
        (folder / "index.html").write_text("<html></html>")
        (folder / "summary.json").write_text(json.dumps(
            {"scenario": name, "passed": True, "cases": {"A": {"passed": True, "checks": checks}}}))
        assert entry_from_summary(folder).checked == bool(checks)
