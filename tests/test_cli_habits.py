"""What a command-line user expects of ``twbr``: ``-h``, ``-V``, completion, ``--quiet``,
``--json``, colour only on a terminal (``NO_COLOR`` honoured), a line per case as a study runs,
and the choices of every option in ``--help``."""

from __future__ import annotations

import json
import os
import pty
import subprocess
import sys
from enum import Enum
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from twbr_cli import __version__
from twbr_cli.cli import app
from twbr_cli.cli.terminal import colour_enabled, status_word

SCENARIO = """\
name: habits
params: {base: table5}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
integration: {t_end: 0.5, sample_dt: 0.1}
cases:
  - {id: MM, model: modified, expect: conserved, tolerance: 1.0e-8}
  - {id: CM, model: conventional, expect: CM_EXPECT, tolerance: 1.0e-6}
"""

WIDE = {"COLUMNS": "250", "TERMINAL_WIDTH": "250"}


def _scenario(tmp_path: Path, cm_expect: str = "not-conserved") -> Path:
    path = tmp_path / "habits.yaml"
    path.write_text(SCENARIO.replace("CM_EXPECT", cm_expect))
    return path


def _commands(group: object, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every command path of the app (groups have ``commands``; typer may vendor its own click)."""
    out = [prefix]
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            out += _commands(cmd, (*prefix, name))
        else:
            out.append((*prefix, name))
    return out


COMMANDS = _commands(typer.main.get_command(app))


@pytest.mark.parametrize("path", COMMANDS, ids=lambda p: " ".join(p) or "twbr")
def test_dash_h_is_help(path: tuple[str, ...]) -> None:
    short = CliRunner().invoke(app, [*path, "-h"], env=WIDE)
    long = CliRunner().invoke(app, [*path, "--help"], env=WIDE)
    assert short.exit_code == long.exit_code == 0, short.output
    assert short.output == long.output and "Usage:" in short.output


def _choices(param: object) -> list[str]:
    """The fixed values of a parameter: a click ``Choice`` type, or the Enum it is annotated
    with (typer builds the choice from it; typer versions differ in where they keep it)."""
    kind = getattr(param, "type", None)
    if kind is not None and hasattr(kind, "choices"):
        return [str(c) for c in kind.choices]
    annotation = getattr(getattr(param, "type_descriptor", None), "annotation", None)
    if isinstance(annotation, type) and issubclass(annotation, Enum):
        return [str(m.value) for m in annotation]
    return []


def test_every_choice_is_listed_in_help() -> None:
    """Every option or argument with a fixed set of values shows them all in its ``--help``."""
    checked = []
    for path in COMMANDS:
        cmd = typer.main.get_command(app)
        for name in path:
            cmd = cmd.commands[name]
        text = CliRunner().invoke(app, [*path, "--help"], env=WIDE).output.lower()
        for param in cmd.params:
            if choices := _choices(param):
                listed = "|".join(choices).lower()
                assert listed in text, (path, param.name, listed)
                checked.append((path, param.name))
    assert (("derive",), "fmt") in checked and (("derive",), "model") in checked


def test_help_texts_show_whole() -> None:
    """rich reads ``[...]`` in a help text as markup and drops it: ``--scheduler`` said "needs pip
    install 'twbr'" for 'twbr[dask]'. Every option's help with a bracket shows as written
    (``\\[`` is rich's escape of it)."""
    root = typer.main.get_command(app)
    seen = 0
    for path in COMMANDS:
        command = root
        for name in path:
            command = command.commands[name]
        shown = " ".join(CliRunner().invoke(app, [*path, "--help"], env=WIDE).output.replace("│", " ").split())
        for param in command.params:
            text = " ".join((getattr(param, "help", None) or "").replace("\\[", "[").split())
            if "[" in text:
                seen += 1
                assert text in shown, (path, param.name)
    assert seen  # (the sweep's --scheduler at least)
    sweep = CliRunner().invoke(app, ["sweep", "--help"], env=WIDE).output
    assert "needs pip install 'twbr[dask]'" in sweep


def test_derive_choices_in_help() -> None:
    text = CliRunner().invoke(app, ["derive", "--help"], env=WIDE).output
    assert "text|markdown|latex" in text and "modified|conventional|mm|cm" in text.lower()


@pytest.mark.parametrize("flag", ["-V", "--version"])
def test_version(flag: str) -> None:
    res = CliRunner().invoke(app, [flag])
    assert res.exit_code == 0 and res.output == f"twbr {__version__}\n"


def test_shell_completion_is_offered() -> None:
    help_text = CliRunner().invoke(app, ["--help"], env=WIDE).output
    assert "--install-completion" in help_text and "--show-completion" in help_text
    proc = subprocess.run([sys.executable, "-m", "twbr_cli", "--show-completion", "bash"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "complete" in proc.stdout and "_COMPLETE" in proc.stdout


def test_progress_line_as_each_case_starts_and_ends(tmp_path: Path) -> None:
    res = CliRunner().invoke(app, ["run", str(_scenario(tmp_path)), "--out", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert res.stderr.splitlines() == ["[1/2] MM: running (open loop, modified, t_end 0.5 s)",
                                       "[2/2] CM: running (open loop, conventional, t_end 0.5 s)"]
    lines = res.output.splitlines()  # stdout and stderr as they were printed
    order = [next(i for i, line in enumerate(lines) if line.startswith(p))
             for p in ("[1/2] MM", "PASS  MM", "[2/2] CM", "PASS  CM", "habits: passed")]
    assert order == sorted(order)


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
def test_quiet_prints_nothing_but_keeps_the_exit_code(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(_scenario(tmp_path)), "--out", str(out), "--quiet"])
    assert res.exit_code == 0 and res.output == ""
    res = CliRunner().invoke(app, ["run", str(_scenario(tmp_path, "conserved")), "--out", str(out), "-q"])
    assert res.exit_code == 1 and res.output == ""
    assert (out / "habits" / "summary.json").exists()
    bad = tmp_path / "bad.yaml"
    bad.write_text(SCENARIO.replace("base: table5", "base: table6"))
    res = CliRunner().invoke(app, ["run", str(bad), "--out", str(out), "-q"])
    assert res.exit_code == 2 and res.stdout == "" and "params.base" in res.stderr


def test_json_is_the_summary_and_nothing_else_on_stdout(tmp_path: Path) -> None:
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["run", str(_scenario(tmp_path, "conserved")), "--out", str(out), "--json"])
    assert res.exit_code == 1
    summary = json.loads(res.stdout)
    assert summary == json.loads((out / "habits" / "summary.json").read_text())
    assert summary["passed"] is False and summary["cases"]["CM"]["passed"] is False
    err = res.stderr.splitlines()  # each case's start and end, as progress
    assert err[0] == "[1/2] MM: running (open loop, modified, t_end 0.5 s)" and err[1].startswith("PASS  MM")
    assert "FAIL  CM" in res.stderr and "report:" not in res.stderr


def test_colour_only_on_a_terminal_without_no_color(monkeypatch: pytest.MonkeyPatch) -> None:
    class Tty:
        def isatty(self) -> bool:
            return True

    monkeypatch.delenv("NO_COLOR", raising=False)
    with open(os.devnull, "w") as devnull:
        assert colour_enabled(Tty()) and not colour_enabled(devnull)
    monkeypatch.setenv("NO_COLOR", "1")
    assert not colour_enabled(Tty())
    monkeypatch.setenv("NO_COLOR", "")  # the convention: only a non-empty value disables colour
    assert colour_enabled(Tty())
    assert status_word(True, False) == "PASS" and status_word(False, False) == "FAIL"
    green, red = status_word(True, True), status_word(False, True)
    assert "\x1b[32m" in green and "PASS" in green and "\x1b[31m" in red and "FAIL" in red


def _run_on_a_terminal(args: list[str], env: dict[str, str]) -> str:
    """Run ``python -m twbr_cli ARGS`` with stdout on a pseudo-terminal; what it printed there."""
    leader, follower = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "twbr_cli", *args], stdout=follower,
                            stderr=subprocess.DEVNULL, env=env)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(leader)
    return b"".join(chunks).decode()


@pytest.mark.slow
def test_pass_fail_coloured_on_a_real_terminal(tmp_path: Path) -> None:
    args = ["run", str(_scenario(tmp_path, "conserved")), "--out", str(tmp_path / "out")]
    env = {k: v for k, v in os.environ.items() if k != "NO_COLOR"}
    coloured = _run_on_a_terminal(args, env)
    assert "\x1b[32m" in coloured and "\x1b[31m" in coloured and "FAIL" in coloured
    plain = _run_on_a_terminal(args, {**env, "NO_COLOR": "1"})
    assert "\x1b[" not in plain and "PASS  MM" in plain and "FAIL  CM" in plain
    piped = subprocess.run([sys.executable, "-m", "twbr_cli", *args], capture_output=True, text=True,
                           env=env, timeout=120)
    assert "\x1b[" not in piped.stdout and "FAIL  CM" in piped.stdout


def test_the_command_list_is_complete() -> None:
    assert ("scenarios", "copy") in COMMANDS and ("derive",) in COMMANDS


@pytest.mark.slow
def test_sweep_json_and_quiet(tmp_path: Path) -> None:
    """The sweep's progress bar goes to stderr, so ``--json`` leaves stdout to the summary."""
    (tmp_path / "base.yaml").write_text(
        "name: base\nparams: {base: eq14}\n"
        "initial_state: {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}\n"
        "integration: {t_end: 0.2, sample_dt: 0.01}\ncases:\n  - {id: MM, model: modified}\n")
    spec = tmp_path / "grid.yaml"
    spec.write_text("name: grid\nbase: base.yaml\ncase: MM\nsimulation: {path: batch, dt: 0.001}\n"
                    "grid:\n  initial_state.gamma: [0.5, 1.0]\n"
                    "success: {metric: energy_max_rel_drift, below: 1.0e-6}\n")
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "1", "--json"])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout) == json.loads((out / "grid" / "summary.json").read_text())
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "1", "-q"])
    assert res.exit_code == 0 and res.output == ""


@pytest.mark.parametrize("command", [["export", "mjcf"],
                                     pytest.param(["run", "--json", "--out", "OUT"], marks=pytest.mark.slow)])
def test_a_reader_that_went_away_ends_the_command_quietly(tmp_path: Path, command: list[str]) -> None:
    """``twbr ... | head`` with the reader gone before twbr writes: no "error: Broken pipe"
    (it was one, exit 4) and no "Exception ignored ... BrokenPipeError" at exit: nothing on
    stderr but a run's progress, exit 141 (128 + SIGPIPE, what a shell reports for a writer
    killed by SIGPIPE)."""
    from twbr_cli.errors import EXIT_BROKEN_PIPE

    read, write = os.pipe()
    os.close(read)  # the reader is gone before the command starts: its first write breaks the pipe
    args = [a.replace("OUT", str(tmp_path / "out")) for a in command]
    try:
        done = subprocess.run([sys.executable, "-m", "twbr_cli", *args, str(_scenario(tmp_path))],
                              stdout=write, stderr=subprocess.PIPE, timeout=120)
    finally:
        os.close(write)
    said = done.stderr.decode()
    assert done.returncode == EXIT_BROKEN_PIPE, said
    assert not any(word in said for word in ("error", "Broken", "Exception", "Traceback")), said
    if command[0] == "export":
        assert said == ""  # (run --json says its progress on stderr, as ever)


@pytest.mark.slow  # (a subprocess run: 2-3 s)
def test_a_librarys_warning_is_one_line(tmp_path: Path) -> None:
    """An rtol below 100 machine epsilons runs, at scipy's floor, and scipy's warning says so in
    one line 'warning: ...', not with its file, line number and a line of its source."""
    path = tmp_path / "tight.yaml"
    path.write_text(SCENARIO.replace("sample_dt: 0.1}", "sample_dt: 0.1, rtol: 1.0e-20}").replace("CM_EXPECT",
                                                                                             "not-conserved"))
    done = subprocess.run([sys.executable, "-m", "twbr_cli", "run", str(path), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    warned = [line for line in done.stderr.splitlines() if "rtol" in line]
    assert warned and all(line.startswith("warning: At least one element of `rtol` is too small") for line in warned)
    assert "solver = method(" not in done.stderr and ".py:" not in done.stderr


def test_a_librarys_logged_warning_is_one_line_and_said_once(capsys) -> None:
    """A library's logged warning (matplotlib's "findfont: ..." once per font and worker) prints
    as the command's other warnings do, one line 'warning: ...', and each message once."""
    import logging

    from twbr_cli.__main__ import OnceLogHandler

    log = logging.getLogger("twbr-test.a-library")
    log.propagate = False
    handler = OnceLogHandler()
    log.addHandler(handler)
    try:
        for _ in range(3):
            log.warning("findfont: Font family %r not found.\n  Falling back to DejaVu Sans.", ["cmr10"])
        log.info("not a warning")
        log.error("another")
    finally:
        log.removeHandler(handler)
    assert capsys.readouterr().err == ("warning: findfont: Font family ['cmr10'] not found. Falling back to "
                                       "DejaVu Sans.\nwarning: another\n")


@pytest.mark.parametrize(("args", "line"), [
    (["foo"], "error: No such command 'foo'. (see 'twbr -h')"),
    (["--bogus"], "error: No such option: --bogus (see 'twbr -h')"),
    (["run"], "error: Missing argument 'scenario'. (see 'twbr run -h')"),
    (["derive", "--format", "pdf"], "error: Invalid value for '--format': "),
    (["export", "mjcf"], "error: Missing argument 'scenario'. (see 'twbr export mjcf -h')"),
])
def test_a_usage_error_is_one_line(args: list[str], line: str) -> None:
    """A usage error was the usage line, a hint and a five-line box; it is one line, as every
    other bad input, exit 2."""
    from typer.testing import CliRunner

    from twbr_cli.cli import app

    res = CliRunner().invoke(app, args, prog_name="twbr")
    assert res.exit_code == 2, res.output
    assert len(res.stderr.strip().splitlines()) == 1 and res.stderr.startswith(line), res.stderr


def test_sigterm_while_the_cli_is_imported_is_one_line_and_130() -> None:
    """SIGTERM before the CLI had installed its handlers (on a loaded machine the import took a
    second) killed twbr by the signal: exit 143, not a word. The console entry takes SIGTERM and
    SIGHUP as Ctrl-C from its first line."""
    code = (
        "import builtins, os, signal, sys\n"
        "import twbr_cli.__main__ as entry\n"
        "real = builtins.__import__\n"
        "def importing(name, *a, **k):\n"
        "    if name == 'cli' and not getattr(importing, 'sent', False):\n"
        "        importing.sent = True\n"
        "        os.kill(os.getpid(), signal.SIGTERM)\n"
        "    return real(name, *a, **k)\n"
        "builtins.__import__ = importing\n"
        "sys.argv = ['twbr', '--version']\n"
        "entry.main()\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (130, "interrupted: nothing was written\n"), done
