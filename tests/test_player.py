"""The animated robot (twbr_cli.report.player), ``twbr animate`` (twbr_cli.run.animate), the
index every writer refreshes (twbr_cli.run.index) and the sweep page's quantity names
(twbr_cli.report.quantities)."""

from __future__ import annotations

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.dynamics.state import Idx
from twbr_cli.records import IndexEntry
from twbr_cli.report import player, quantities
from twbr_cli.report.index import status_line
from twbr_cli.run.index import index_entries

ROOT = Path(__file__).resolve().parents[1]
P = RobotParams.table5()


def _result(case_id: str, t_end: float, n: int, u: float = 1.0, theta_dot: float = 0.0):
    t = np.linspace(0, t_end, n)
    S = np.zeros((7, n))
    S[Idx.u], S[Idx.theta_dot] = u, theta_dot
    S[Idx.theta] = theta_dot * t
    S[Idx.x] = u * t  # straight ahead when theta_dot = 0
    S[Idx.gamma] = 0.1 * np.sin(t)
    return SimpleNamespace(case_id=case_id, t=t, states=S, trajectory=SimpleNamespace(params=P),
                           case=SimpleNamespace(controller=None))


STYLE = {"color": "#1b6ca8", "label": "A"}


def test_animation_data_is_capped_and_on_one_clock():
    long = _result("long", 100.0, 10_001)
    short = _result("short", 20.0, 2_001)
    data = player.animation_data([long, short], [STYLE, STYLE])
    n = len(data["t"])
    assert n == player.MAX_FRAMES  # 100 s at 30 fps would be 3001 frames
    assert data["t"][0] == 0 and data["t"][-1] == pytest.approx(100.0)
    for c in data["cases"]:
        assert all(len(c[k]) == n for k in ("x", "y", "theta", "gamma", "phi1", "phi2"))
    # the short case holds its last pose once its run is over
    assert data["cases"][1]["x"][-1] == pytest.approx(20.0, abs=1e-3)
    # wheel angles from rolling: straight ahead at 1 m/s, phi = x / r_w
    np.testing.assert_allclose(data["cases"][0]["phi1"], np.array(data["cases"][0]["x"]) / P.r_w, atol=2e-3)
    assert len(json.dumps(data)) < 400_000  # the page stays small


def test_a_run_that_left_the_numbers_still_gives_valid_json():
    r = _result("bad", 5.0, 501)
    r.states[Idx.x, 200] = np.nan  # one non-finite sample inside the run
    r.states[:, 400:] = np.inf  # and the end of the run
    data = player.animation_data([r], [STYLE])
    text = json.dumps(data, allow_nan=False)  # raises on NaN or inf
    assert json.loads(text)["cases"][0]["bounds"][1] == pytest.approx(r.states[Idx.x, 399])


def test_short_run_keeps_at_most_fps_frames_per_second():
    data = player.animation_data([_result("a", 2.0, 201)], [STYLE])
    assert len(data["t"]) == int(2.0 * player.FPS) + 1


def test_player_html_is_self_contained():
    html = str(player.player_html([_result("a", 5.0, 501, theta_dot=0.5)], [{"color": "#000", "label": "a</script>"}]))
    assert "<svg" in html and 'class="play"' in html and 'class="scrub"' in html and 'class="speed"' in html
    assert not re.search(r"\b(src|href)=\"https?:", html)
    payload = html.split('class="player-data">', 1)[1].split("</script>", 1)[0]
    assert json.loads(payload)["cases"][0]["label"] == "a</script>"  # the label cannot close the tag


def test_frames_move():
    data = player.animation_data([_result("a", 3.0, 301, u=2.0, theta_dot=0.7)], [STYLE])
    imgs = player.frames(data, size=120)
    assert len(imgs) == len(data["t"])
    first, last = np.asarray(imgs[0]), np.asarray(imgs[-1])
    assert first.shape == last.shape and np.any(first != last)


@pytest.mark.slow
def test_animate_writes_a_gif_of_one_case(tmp_path):
    out = tmp_path / "mm.gif"
    r = CliRunner().invoke(app, ["animate", str(ROOT / "scenarios" / "paper-open-loop.yaml"), "--case", "MM",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.output
    with Image.open(out) as im:
        assert im.n_frames == player.MAX_FRAMES
        assert im.size[0] == 260  # one case


@pytest.mark.parametrize(("args", "message"), [
    (["--case", "nope"], "--case: no case 'nope'"),
    (["--out", "x.png"], "written as .gif or .mp4"),
    (["--out", "."], "--out: .: exists and is a folder"),  # named as given, not by its empty .name
])
def test_animate_bad_input_exits_2_and_writes_nothing(tmp_path, args, message):
    args = [a if a != "x.png" else str(tmp_path / "x.png") for a in args]
    r = CliRunner().invoke(app, ["animate", str(ROOT / "scenarios" / "paper-open-loop.yaml"), *args])
    assert r.exit_code == 2
    assert message in r.output
    assert list(tmp_path.iterdir()) == []


FAILING = """\
name: failing
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.1, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 0.4, sample_dt: 0.01}
cases:
  - id: BOOM
    model: modified
    tau: {tau1: {step: {at: 0.2, before: 0, after: 1.0e200}}, tau2: 0}
  - {id: OK, model: modified}
"""


def test_animate_names_a_failed_case_and_exits_3_as_run_does(tmp_path):
    """A case whose simulation fails stands still in the animation from its failure on: the
    command says which case and when, on a line as twbr run's, and exits 3; the file is written."""
    (tmp_path / "f.yaml").write_text(FAILING)
    out = tmp_path / "f.gif"
    r = CliRunner().invoke(app, ["animate", str(tmp_path / "f.yaml"), "--out", str(out)])
    assert r.exit_code == 3, r.output
    lines = r.stdout.splitlines()
    assert re.match(r"FAIL  BOOM +simulation failed at t = 0\.2 s: ", lines[0]), r.output
    assert lines[1:] == [f"animation: {out}"]
    with Image.open(out) as im:
        assert im.n_frames > 1 and im.size[0] == 2 * 260  # both cases drawn


def test_animate_mp4_without_ffmpeg_is_one_clear_line(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no ffmpeg here
    r = CliRunner().invoke(app, ["animate", str(ROOT / "scenarios" / "paper-open-loop.yaml"),
                                 "--out", str(tmp_path / "a.mp4")])
    assert r.exit_code == 2
    assert "needs ffmpeg" in r.output and len(r.output.strip().splitlines()) == 1


def test_index_lists_studies_and_sweeps_of_the_folder(tmp_path):
    for name, summary in (("study-a", {"scenario": "study-a", "title": "A", "passed": True,
                                       "cases": {"MM": {"passed": True}}}),
                          ("sweep-b", {"sweep": "sweep-b", "title": "B", "samples": 10, "passed": 7,
                                       "success": {"metric": "balanced"}}),
                          ("not-a-report", None)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "index.html").write_text("<html></html>")
        if summary is not None:
            (tmp_path / name / "summary.json").write_text(json.dumps(summary))
    known = [IndexEntry(name="broken", title="broken", href="", passed=False, error="boom")]
    entries = index_entries(tmp_path, known)
    assert [(e.name, e.kind) for e in entries] == [("broken", "study"), ("study-a", "study"), ("sweep-b", "sweep")]
    assert entries[2].detail.startswith("7 of 10 samples pass")


def test_status_line_tells_checks_from_the_paper():
    studies = [IndexEntry(name="a", title="a", href="a/index.html", passed=True)]
    ledger = {"counts": {"reproduces": 7, "reproduces with a difference": 0, "does not reproduce": 3}}
    line = status_line(studies, ledger)
    assert line.startswith("checks: all passed in 1 studies")
    assert "paper: 7 reproduce, 3 do not reproduce" in line
    assert "PASS" not in line


@pytest.mark.parametrize(("key", "label"), [
    ("initial_state.gamma_dot", "initial tilt rate gamma_dot0 [rad/s]"),
    ("params.h", "axle midpoint to the chassis centre of mass h [m]"),
    ("settle_time_gamma", "tilt settling time (|gamma| < 0.01 rad from then on) [s]"),
    ("controller.gains.k5", "controller gain k5 [rad/s^2]"),
    ("final_u", "final forward speed u [m/s]"),
    ("something_new", "something_new"),
])
def test_quantity_labels(key, label):
    assert quantities.label(key) == label


def test_diverged_values_are_flagged_but_counts_are_not():
    assert quantities.diverged(2.2e190, "final_abs_gamma")
    assert quantities.diverged(float("inf"), "final_abs_gamma")
    assert not quantities.diverged(3.1, "final_abs_gamma")
    assert not quantities.diverged(5e7, "nfev")


@pytest.mark.parametrize("span", [0.001, 0.5, 3.0, 200.0])
def test_the_top_view_holds_the_robot_at_every_point_of_its_path(span):
    """On a 1 s closed loop (a path shorter than the robot) the wheels were cut at the frame's
    edge at the start and at the end: the window now leaves room for the robot as drawn."""
    from twbr_cli.report.player import view_box

    case = {"bounds": (0.0, span, -span / 2, span / 2), "l": 0.2, "r_w": 0.3}
    cx, cy, half, scale, real = view_box(case)
    for x, y in ((0.0, -span / 2), (span, span / 2), (0.0, span / 2)):
        assert max(abs(x - cx), abs(y - cy)) + real * scale <= half * (1 + 1e-12)
    assert scale >= 1.0
