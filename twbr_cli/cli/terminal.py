"""What ``twbr`` prints on a terminal: PASS/FAIL lines, a study's and a sweep's last line, the
sweep's progress bar, and where each kind of line goes (:class:`Console`). The commands
(:mod:`twbr_cli.cli`) decide what to say; this module, how it reads."""

from __future__ import annotations

import os
import sys
from typing import Any

import typer


def colour_enabled(stream: Any = None) -> bool:
    """Colour PASS/FAIL only on a terminal, and never when ``NO_COLOR`` is set and not empty."""
    stream = sys.stdout if stream is None else stream
    if os.environ.get("NO_COLOR", ""):
        return False
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def status_word(passed: bool, colour: bool) -> str:
    """``PASS`` (green) or ``FAIL`` (red); plain when ``colour`` is False."""
    word = "PASS" if passed else "FAIL"
    return typer.style(word, fg="green" if passed else "red", bold=True) if colour else word


class Console:
    """Where each kind of line goes, per the command's ``--quiet`` / ``--json``.

    Results (PASS/FAIL lines, where the report went) go to stdout unless ``--quiet`` or
    ``--json`` (which moves a case's PASS/FAIL line to stderr); progress (a case starting) goes
    to stderr unless ``--quiet``.
    """

    def __init__(self, quiet: bool = False, as_json: bool = False) -> None:
        self.quiet, self.as_json = quiet, as_json
        self.colour = colour_enabled() and not as_json

    def result(self, line: str) -> None:
        if not (self.quiet or self.as_json):
            typer.echo(line)

    def progress(self, line: str) -> None:
        if not self.quiet:
            typer.echo(line, err=True)

    def json_text(self, text: str) -> None:
        if self.as_json:
            typer.echo(text.rstrip("\n"))

    # ---- callbacks of the run layer

    def case_started(self, case: Any, index: int, total: int) -> None:
        plant = "MuJoCo plant" if case.kind == "mujoco" else case.model.value  # a MuJoCo case's model is MM
        self.progress(f"[{index + 1}/{total}] {case.id}: running ({case.kind.replace('_', ' ')}, "
                      f"{plant}, t_end {case.settings.t_end:g} s)")

    def case_finished(self, result: Any) -> None:
        for line in describe_case(result, self.colour):
            if self.as_json:  # stdout is the summary's: the case's end is progress on stderr
                self.progress(line)
            else:
                self.result(line)

    def study_finished(self, result: Any) -> None:
        self.result(describe_verdict(result))


def describe_case(result, colour: bool = False) -> list[str]:
    """A case's terminal lines: PASS/FAIL and the kind's one-line account, then each failed check."""
    from ..kinds import kind_of

    if result.failure is not None:
        return [f"{status_word(False, colour)}  {result.case_id:<12} simulation failed at "
                f"t = {result.failure['t']:.6g} s: {result.failure['message']}"]
    lines = [f"{status_word(result.passed, colour)}  {kind_of(result.case).describe(result)}"]
    lines.extend(f"      failed: {msg}" for ok, msg in result.checks if not ok)
    return lines


def describe_verdict(result) -> str:
    """The study's last terminal line: its verdict and where the report is."""
    where = result.out_dir / "index.html" if result.out_dir else "(not written)"
    verdict = ("passed" if result.passed else
               "a simulation FAILED" if result.simulation_failed else "FAILED")
    return f"{result.scenario.name}: {verdict}; report: {where}"


def describe_scenario(result, colour: bool = False) -> str:
    """A few lines for the terminal: each case, its checks, and where the report is."""
    lines = [line for c in result.cases for line in describe_case(c, colour)]
    lines.append(describe_verdict(result))
    return "\n".join(lines)


def describe_sweep(result) -> str:
    """One line for the terminal: samples, passes, failures, time and rate, where the report is."""
    rate = ""
    if result.rk4_steps and result.seconds:
        rate = f", {result.rk4_steps / result.seconds / 1e6:.3g} M RK4 steps/s"  # (a small sweep: 0.03)
    resumed = f" ({result.resumed_chunks} chunks resumed)" if result.resumed_chunks else ""
    failed = f", {result.n_failed} failed to integrate" if result.n_failed else ""
    return (f"{result.name}: {result.n_samples} samples, {result.n_passed} passed{failed}; "
            f"{result.seconds:.1f} s{rate}{resumed} -> {result.folder / 'index.html'}")


class SweepBar:
    """The sweep's progress bar (rich: cases done, rate, elapsed, ETA) and its warnings (a kept
    chunk computed again) on stderr, fed by the runner; ``quiet``: neither. A bar a sweep, each
    labelled with the name the runner starts it with (a ``compare:`` sweep run first has its own)."""

    def __init__(self, quiet: bool = False) -> None:
        self.quiet = quiet
        self.bar: Any = None

    def warn(self, message: str) -> None:
        if not self.quiet:
            typer.echo(f"warning: {message}", err=True)

    def start(self, total: int, completed: int, name: str) -> None:
        if self.quiet:
            return
        from rich.console import Console as RichConsole
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TaskProgressColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        class _Rate(TextColumn):
            def render(self, task):  # cases per second
                speed = task.finished_speed or task.speed
                return f"{speed:,.0f} cases/s" if speed else ""

        self.bar = Progress(TextColumn(name), BarColumn(), MofNCompleteColumn(),
                            TaskProgressColumn(), _Rate(""), TextColumn("elapsed"), TimeElapsedColumn(),
                            TextColumn("eta"), TimeRemainingColumn(), transient=False,
                            console=RichConsole(stderr=True))  # progress on stderr: stdout is results
        self.bar.start()
        self.task = self.bar.add_task(name, total=total, completed=completed)

    def advance(self, n: int) -> None:
        if self.bar is not None:
            self.bar.advance(self.task, n)

    def stop(self) -> None:
        if self.bar is not None:
            self.bar.stop()
