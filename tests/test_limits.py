"""Hostile input: every request the loader refuses before work is one located line, exit 2,
nothing written, no traceback; soft bounds yield to ``--force``, hard ones do not; non-regular
files are refused without being read; ``summary.json`` is strict JSON with reasons for nulls."""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from pathlib import Path

import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.errors import EXIT_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, InputError
from twbr_cli.run.files import json_safe, strict_json
from twbr_cli.schema import limits
from twbr_cli.schema.located import compose, expanded_size, read_file

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
OPEN = (SCENARIOS / "paper-open-loop.yaml").read_text(encoding="utf-8").replace("t_end: 100", "t_end: 0.2")
SWEEP = (SCENARIOS / "sweep-roa.yaml").read_text(encoding="utf-8")

LOCATED = re.compile(r"^error: \S+?:\d+: ")


def bomb(levels: int = 9) -> str:
    text = 'a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for i in range(1, levels + 1):
        text += f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 9) + "]\n"
    return text


def refused(tmp_path: Path, text: str | None = None, path: Path | None = None, command: str = "run",
            extra: tuple[str, ...] = ()) -> str:
    """Run the CLI on a scenario; assert exit 2, one located line, no traceback, nothing written."""
    if path is None:
        path = tmp_path / "s.yaml"
        path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, [command, str(path), "--out", str(out), "-q", *extra])
    assert res.exit_code == EXIT_INPUT, res.output
    assert "Traceback" not in res.output and res.exception is None or isinstance(res.exception, SystemExit)
    assert not out.exists(), "a refused command left --out behind"
    lines = [line for line in res.output.splitlines() if line.strip()]
    assert lines and all(line.startswith("error: ") for line in lines), res.output
    return lines[-1]


@pytest.mark.parametrize("edit, where", [
    (lambda t: t.replace("title:", 'title: "a\x00b"\nzz:', 1), r":6: column 10: character U\+0000 \(NUL\)"),
    (lambda t: t.replace("m_ch: 3.99", "m_ch: 3.99\x07"), r":14: column 13: character U\+0007"),
    (lambda t: t.replace("m_ch: 3.99", "m_ch: " + "9" * 400), r":14: params.m_ch: a number of 400 characters"),
    (lambda t: t.replace("m_ch: 3.99", "m_ch: " + "9" * 5000), r":14: params.m_ch: a number of 5000 "),
    (lambda t: t.replace("description: >", "zz: " + "[" * 10000 + "]" * 10000 + "\ndescription: >"),
     r":7: nested deeper than 64 levels"),
    (lambda t: t.replace("description: >", "zz: " + "{a: " * 10000 + "1" + "}" * 10000 + "\ndescription: >"),
     r":7: nested deeper than 64 levels"),
    (lambda t: bomb() + t, r":1: holds 4,412,961,613 YAML values with every alias expanded.*hard limit"),
    (lambda t: t.replace("sample_dt: 0.01", "sample_dt: 1.0e-9"),
     r":\d+: integration.sample_dt: asks for 200,000,001 output samples per case"),
    (lambda t: t.replace("atol: 1.0e-10", "atol: 1.0e-10\n  max_step: 1.0e-12"),
     r":\d+: integration.max_step: asks for 200,000,000,000 integrator steps.*--force"),
    (lambda t: t.replace("gamma_dot: pi/10", "gamma_dot: 1.0e+10"), r":31: initial_state.gamma_dot: asks for "
     r"318,309,886 turns"),
    (lambda t: t.replace("theta_dot: pi/5", "theta_dot: 1.0e+8"), r":30: initial_state.theta_dot: asks for"),
    (lambda t: t.replace("u: 4", "u: 1.0e+170"), r":29: initial_state.u: the initial energy overflows"),
    (lambda t: t.replace("u: 4", "u: 1.0e+60"), r":29: initial_state.u: asks for .* turns .*sqrt"),
    # a case's own t_end is named, not the top level's state it shares with the other case
    (lambda t: t.replace("  - id: CM\n", "  - id: CM\n    integration: {t_end: 3.0e+6, sample_dt: 10}\n"),
     r":\d+: cases\[1\]\.integration\.t_end: asks for .* turns"),
    (lambda t: t.replace("    model: modified\n", "    model: modified\n    tau: [1.0e+300, 1.0e+300]\n"
                         "    expect: work-energy\n", 1).replace("    expect: conserved\n", "", 1),
     r"cases\[0\]: the accelerations at t = 0 overflow|asks for .* turns"),
    (lambda t: "\n".join(line.replace(line.split(":")[1], " 1.0e-300") if re.match(r"  (m_|I_)", line) else line
                         for line in t.splitlines()), r"cases\[\d\]: the accelerations at t = 0 overflow"),
])
def test_refused_before_work(tmp_path: Path, edit, where: str) -> None:
    line = refused(tmp_path, edit(OPEN))
    assert LOCATED.match(line), line
    assert re.search(where, line), line


def test_soft_limit_yields_to_force_hard_does_not(tmp_path: Path) -> None:
    text = OPEN.replace("t_end: 0.2", "t_end: 0.05").replace("atol: 1.0e-10", "atol: 1.0e-10\n  max_step: 1.0e-9")
    assert "--force" in refused(tmp_path, text)
    with limits.forced():
        assert limits.exceeds("steps", 5e7) is None
        assert "hard limit" in limits.exceeds("samples", 1e9)
    assert limits.exceeds("steps", 5e7) is not None  # the context ends with the block
    assert "hard limit" in refused(tmp_path, OPEN.replace("sample_dt: 0.01", "sample_dt: 1.0e-9"), extra=("--force",))


def test_soft_limit_force_runs(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(OPEN.replace("t_end: 0.2", "t_end: 2.0e-4").replace("sample_dt: 0.01", "sample_dt: 1.0e-4")
                    .replace("atol: 1.0e-10", "atol: 1.0e-10\n  max_step: 1.0e-11"), encoding="utf-8")
    from twbr_cli.config.scenario import load_scenario

    with pytest.raises(InputError, match="--force"):
        load_scenario(path)
    assert load_scenario(path, force=True).settings.max_step == 1e-11


@pytest.mark.parametrize("make", ["fifo", "dir", "dev"])
def test_non_regular_files_refused_unread(tmp_path: Path, make: str) -> None:
    if make == "fifo":
        path = tmp_path / "fifo.yaml"
        os.mkfifo(path)  # opened for reading, it would block: nobody writes to it
    elif make == "dir":
        path = tmp_path / "folder.yaml"
        path.mkdir()
    else:
        path = Path("/dev/zero")
    line = refused(tmp_path, path=path)
    assert str(path) in line and ("FIFO" in line or "folder" in line or "device" in line), line


def test_file_size_soft_limit(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_text(OPEN + "#" + "x" * (5 << 20) + "\n", encoding="utf-8")
    assert "the file is 5,244," in refused(tmp_path, path=path)
    with limits.forced():
        assert read_file(path).startswith("#")


def test_not_utf8_is_one_located_line(tmp_path: Path) -> None:
    path = tmp_path / "latin.yaml"
    path.write_bytes(OPEN.encode().replace(b"m_ch: 3.99", b"m_ch: 3.99 # \xe9"))
    assert re.search(r"latin.yaml:14: not UTF-8", refused(tmp_path, path=path))


def test_alias_bomb_measured_without_expanding() -> None:
    import yaml

    root = yaml.SafeLoader(bomb(20)).get_single_node()
    assert expanded_size(root) > 9 ** 20  # a count, never an expansion (this returns at once)
    with pytest.raises(InputError, match="recursive"):
        compose("a: &a [1, *a]\n", "r.yaml")


def test_ordinary_aliases_still_work() -> None:
    root = compose("a: &v [1, 2]\nb: *v\n", "ok.yaml")
    assert [n.value for n in root.value["b"].value] == [1, 2]


def test_sweep_base_elsewhere_never_quoted(tmp_path: Path) -> None:
    secret = tmp_path / "elsewhere" / "secret.txt"
    secret.parent.mkdir()
    secret.write_text("root:x:0:0:TOPSECRET:/root:/bin/bash\n", encoding="utf-8")
    sweep = tmp_path / "sw" / "s.yaml"
    sweep.parent.mkdir()
    sweep.write_text(SWEEP.replace("base: paper-closed-loop.yaml", "base: ../elsewhere/secret.txt"), encoding="utf-8")
    res = CliRunner().invoke(app, ["sweep", str(sweep), "--out", str(tmp_path / "out"), "-q"])
    assert res.exit_code == EXIT_INPUT and "TOPSECRET" not in res.output and "root:x" not in res.output
    assert "s.yaml:" in res.output and "secret.txt:1:" in res.output


@pytest.mark.parametrize("edit, where", [
    (lambda t: t.replace("num: 100}", "num: 1000000}"), r"s.yaml:\d+: grid: asks for 1,000,000,000,000 samples"),
    (lambda t: t.replace("num: 100}", "num: 100000000}", 1), r"grid.initial_state.gamma.num: asks for 100,000,000 values"),
    (lambda t: t.replace("substeps: 1", "substeps: 1000000000"), r"simulation.substeps: asks for .* steps"),
    (lambda t: bomb() + t, r"s.yaml:1: holds"),
    (lambda t: t.replace("title:", "zz: " + "[" * 5000 + "]" * 5000 + "\ntitle:"), r"nested deeper"),
])
def test_sweep_refused_before_work(tmp_path: Path, edit, where: str) -> None:
    (tmp_path / "paper-closed-loop.yaml").write_text((SCENARIOS / "paper-closed-loop.yaml").read_text())
    line = refused(tmp_path, edit(SWEEP), command="sweep")
    assert re.search(where, line), line


def test_strict_json_nulls_with_reasons() -> None:
    value = {"a": math.inf, "b": [1.0, math.nan], "c": {"d": -math.inf, "d_reason": "given"}, "e": 2.5}
    safe = json_safe(value)
    assert safe["a"] is None and safe["a_reason"].startswith("not a finite number")
    assert safe["b"] == [1.0, None] and safe["c"] == {"d": None, "d_reason": "given"} and safe["e"] == 2.5
    json.loads(strict_json(value))  # allow_nan=False: raises if anything non-finite were left


@pytest.mark.slow  # (a whole page with its figures: 2-4 s; CI runs it)
def test_zero_reference_energy_says_so(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A robot hanging at rest: E0 = 0; the relative drift is undefined, said in the summary and
    the check, with the absolute drift beside it; summary.json is strict JSON; the report's
    relative-drift figure leaves the undefined drift out without a numpy warning."""
    text = (OPEN.replace("gamma: pi/2", "gamma: pi").replace("u: 4", "u: 0")
            .replace("theta_dot: pi/5", "theta_dot: 0").replace("gamma_dot: pi/10", "gamma_dot: 0"))
    path = tmp_path / "hang.yaml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    monkeypatch.setenv("TWBR_SERIAL_FIGURES", "1")  # the figures built here, where a warning is seen
    monkeypatch.setenv("TWBR_SERIAL_CASES", "1")
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = CliRunner().invoke(app, ["run", str(path), "--out", str(out), "-q"])
    assert res.exit_code == 1, res.output
    raw = (out / "paper-open-loop" / "summary.json").read_text(encoding="utf-8")
    summary = json.loads(raw, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))
    energy = summary["cases"]["MM"]["energy"]
    assert energy["initial_total"] == 0.0 and energy["max_rel_drift"] is None
    assert "E0 = 0" in energy["max_rel_drift_reason"] and energy["max_abs_drift"] >= 0
    assert "cannot be checked, E0 = 0" in summary["cases"]["MM"]["checks"][0]["message"]


def test_one_error_path_bug_and_debug(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An unexpected exception is one line and exit 70; --debug lets the traceback through."""
    import twbr_cli.run.scenario as run_scenario

    def boom(*args, **kwargs):
        raise ZeroDivisionError("planted")

    monkeypatch.setattr(run_scenario, "run_scenario_file", boom)
    monkeypatch.delenv("TWBR_DEBUG", raising=False)
    path = tmp_path / "s.yaml"
    path.write_text(OPEN, encoding="utf-8")
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == EXIT_INTERNAL and "Traceback" not in res.output
    assert res.output.strip().splitlines() == [res.output.strip()] and "--debug" in res.output
    res = CliRunner().invoke(app, ["--debug", "run", str(path), "--out", str(tmp_path / "out")])
    assert isinstance(res.exception, ZeroDivisionError)


def test_ctrl_c_says_what_was_kept(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import twbr_cli.run.scenario as run_scenario

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_scenario, "run_scenario_file", interrupted)
    path = tmp_path / "s.yaml"
    path.write_text(OPEN, encoding="utf-8")
    res = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "out")])
    assert res.exit_code == EXIT_INTERRUPTED
    assert res.output.strip() == f"interrupted: no new report was put in place; what {tmp_path / 'out'} " \
                                 "held before is as it was"
