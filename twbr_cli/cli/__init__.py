"""The ``twbr`` command line. Commands forward to library functions; no physics here.

One error path (:class:`_OneErrorPath`, the group every command runs under): domain errors
(:class:`twbr_cli.errors.TwbrError`) become one line per problem on stderr and the error's exit
code (:mod:`twbr_cli.errors`: 1 a failed check, 2 bad input, 3 a failed simulation); a file
the system refuses to read or write is one line naming it (4); Ctrl-C one line saying what was
kept (130); anything else is a bug in twbr, one line (70). No traceback reaches the user;
``twbr --debug COMMAND ...`` (or ``TWBR_DEBUG=1``) lets one through. ``--force`` lifts the soft
bounds of :mod:`twbr_cli.schema.limits` for the commands that load a scenario or sweep.

Console habits: ``-h``/``--help``, ``-V``/``--version``, shell completion
(``--install-completion``, ``--show-completion``). While a study runs, a line on stderr
when each case starts and its PASS/FAIL line on stdout when it ends. ``--quiet`` prints
nothing but errors (the exit code tells the outcome); ``--json`` prints the summary (the
``summary.json`` the command wrote; ``ledger.json`` for ``reproduce-paper``) on stdout and
nothing else there (progress goes to stderr). PASS/FAIL are coloured only when stdout is a
terminal and ``NO_COLOR`` is unset or empty (https://no-color.org).
"""

from __future__ import annotations

import os
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer
from typer.core import TyperGroup

from .. import __version__
from ..errors import (
    EXIT_BROKEN_PIPE,
    EXIT_CHECK_FAILED,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OS_ERROR,
    EXIT_SIMULATION_FAILED,
    TwbrError,
)
from ..process import deferred_interrupts, exit_promptly, silence_stdout, stop_on_signals
from ..schema.limits import forced
from .terminal import Console, SweepBar, colour_enabled, describe_case, describe_sweep

#: What an interrupted command kept, said on Ctrl-C (each command sets it before it starts work).
_KEPT: list[str] = []


def _kept(text: str) -> None:
    _KEPT[:] = [text]


#: What typer raises to end a command itself (usage errors, --help, typer.Exit), to let through
#: as it raised it: typer.Exit, typer.Abort and the ClickException of the click typer is built on
#: (since typer 0.26 its own copy, before it the click package), found through typer's public
#: BadParameter. twbr imports no click of its own: typer 0.26 and later do not install the click
#: package (here it came with dask, and a plain ``pip install`` had no ``twbr`` at all).
_CLICK_OWN = (typer.Exit, typer.Abort,
              next(k for k in typer.BadParameter.__mro__ if k.__name__ == "ClickException"))
#: Its usage errors (no such command or option, a missing argument, a bad value): said as one
#: line ``error: MESSAGE (see 'twbr run -h')``, exit 2, as every other bad input is, instead of
#: the usage line, a hint and a five-line box.
_USAGE_ERROR = next(k for k in typer.BadParameter.__mro__ if k.__name__ == "UsageError")


#: The hold :func:`main` puts on Ctrl-C, SIGTERM and SIGHUP until a command starts (empty once
#: released): typer builds the command line and converts its arguments partly in C (pydantic-core),
#: and a signal that lands while C runs a Python callback is printed as "Exception ignored" and
#: lost, the command then running to its end (about 1 in 50 Ctrl-Cs at 0.19-0.24 s of a run).
_HOLD: list[Any] = []


def _hold_interrupts() -> None:
    hold = deferred_interrupts()
    hold.__enter__()
    _HOLD.append(hold)


def _release_interrupts() -> None:
    """End :func:`main`'s hold: a signal that came during it is delivered now (a Ctrl-C raises
    ``KeyboardInterrupt`` here, which the command's one error path turns into its line)."""
    while _HOLD:
        _HOLD.pop().__exit__(None, None, None)


class _OneErrorPath(TyperGroup):
    """Every command runs inside :meth:`invoke`: whatever it raises ends in one line and a code."""

    def get_command(self, ctx: typer.Context, cmd_name: str) -> Any:
        """The command, which releases :func:`main`'s hold on the interrupts as it starts (its
        arguments converted; a group's, as it starts resolving its own command)."""
        cmd = super().get_command(ctx, cmd_name)
        if cmd is not None and not getattr(cmd, "_twbr_releases", False):
            invoke = cmd.invoke

            def released(sub_ctx: typer.Context) -> Any:
                _release_interrupts()
                return invoke(sub_ctx)

            cmd.invoke, cmd._twbr_releases = released, True
        return cmd

    def parse_args(self, ctx: typer.Context, args: list[str]) -> list[str]:
        """The group's own options (``twbr --bogus``): a usage error is one line, as a command's."""
        try:
            return super().parse_args(ctx, args)
        except _USAGE_ERROR as err:
            _usage_error(err, ctx)
            raise  # (not reached)

    def invoke(self, ctx: typer.Context) -> Any:
        _KEPT.clear()
        try:
            return super().invoke(ctx)
        except _USAGE_ERROR as err:
            _usage_error(err, ctx)
        except _CLICK_OWN:  # --help, typer.Exit, typer.Abort: click's own paths, as they were
            raise
        except TwbrError as err:
            if isinstance(err.exit_code, int) and err.exit_code == EXIT_INTERRUPTED:
                _say(str(err), prefix="")
            else:
                raise _fail(err) from None
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except KeyboardInterrupt:
            _say("interrupted: " + (_KEPT[0] if _KEPT else "nothing was written"), prefix="")
            raise typer.Exit(EXIT_INTERRUPTED) from None
        except BrokenPipeError:  # stdout's reader went away (twbr ... | head): quiet, as Unix tools are
            silence_stdout()
            raise typer.Exit(EXIT_BROKEN_PIPE) from None
        except Exception as err:
            if _debug(ctx):
                raise
            if isinstance(err, OSError):
                where = f"{err.filename}: " if err.filename else ""
                _say(f"{where}{err.strerror or err}")
                raise typer.Exit(EXIT_OS_ERROR) from None
            _say(f"internal error ({type(err).__name__}: {_first_line(err)}); this is a bug in twbr: "
                 "run again with twbr --debug ... for the traceback, and report it")
            raise typer.Exit(EXIT_INTERNAL) from None


def _usage_error(err: Exception, ctx: typer.Context) -> None:
    """Say a usage error in one line naming the help to read, and end with its code (2); a
    group called without its command (its help, click's NoArgsIsHelpError) goes on as click's."""
    if type(err).__name__ == "NoArgsIsHelpError":
        raise err
    where = getattr(err, "ctx", None) or ctx
    _say(f"{' '.join(err.format_message().split())} (see '{where.command_path} -h')")
    raise typer.Exit(getattr(err, "exit_code", 2)) from None


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    line = text[0] if text else ""
    return line if len(line) <= 200 else line[:197] + "..."


#: Set once a command has said why it ends (an error or an interruption line on stderr).
_SPOKE: list[bool] = [False]


def _say(line: str, prefix: str = "error: ") -> None:
    _SPOKE[0] = True
    typer.echo(f"{prefix}{line}", err=True)


def _debug(ctx: typer.Context) -> bool:
    return bool(ctx.params.get("debug")) or os.environ.get("TWBR_DEBUG", "") not in ("", "0")


app = typer.Typer(
    cls=_OneErrorPath,
    add_completion=True,
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    help="Experiments on the dynamics and control of two-wheeled self-balancing robots.",
)


def _fail(err: TwbrError) -> typer.Exit:
    """Print ``err`` (``error: `` before each line; an interruption is not an error and reads
    ``interrupted: ...`` as a Ctrl-C caught anywhere else does) and return its exit."""
    prefix = "" if err.exit_code == EXIT_INTERRUPTED else "error: "
    for line in str(err).splitlines():
        _say(line, prefix=prefix)
    return typer.Exit(err.exit_code)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"twbr {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool | None,
        typer.Option("-V", "--version", callback=_version, is_eager=True, help="Print the version and exit."),
    ] = None,
    debug: Annotated[bool, typer.Option("--debug", help="Show the traceback of an unexpected error "
                                        "(also TWBR_DEBUG=1).")] = False,
) -> None:
    """twbr: modified vs conventional dynamics of two-wheeled self-balancing robots."""


def _path(value: Path | str) -> Path:
    """A path argument: an empty one (``--out ''``, an unset ``"$DIR"``) is a usage error saying so, not
    ``Path("")``, which is ``.``: the current folder, and a name the user never gave."""
    if isinstance(value, str) and not value:
        raise typer.BadParameter("'' is an empty path")
    return Path(value)


Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors; the exit code tells.")]
Force = Annotated[bool, typer.Option("--force", help="Go past the soft limits on what a file may ask for "
                                     "(samples, steps, file size; the hard ones stay).")]
AsJson = Annotated[bool, typer.Option("--json", help="Print the summary as JSON on stdout, nothing else.")]


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file (one study).", parser=_path)],
    out: Annotated[Path, typer.Option("--out", help="Folder that receives <scenario name>/.",
                                      parser=_path)] = Path("reports"),
    quiet: Quiet = False,
    as_json: AsJson = False,
    force: Force = False,
) -> None:
    """Integrate a scenario's cases, check energy, and write an HTML report.

    Exit codes: 0 every check passed; 1 a declared check failed; 2 bad input (nothing
    written); 3 a case's simulation failed (the other cases and the report are written);
    130 interrupted (Ctrl-C, SIGTERM, SIGHUP: the previous report is kept).
    """
    from ..run.engine import case_engine

    console = Console(quiet, as_json)
    _kept(f"no new report was put in place; what {out} held before is as it was")
    try:
        with case_engine():  # forked first: it loads numba while this process imports the rest
            from ..report.pool import figure_pool
            from ..run.scenario import run_scenario_file

            with forced(force), figure_pool():  # the report's figures drawn on worker processes
                result = run_scenario_file(scenario, out, on_case=console.case_finished,
                                           on_case_start=console.case_started)
                _kept(f"the new report {result.out_dir} is in place")  # a signal from here on comes after it
    except TwbrError as err:
        raise _fail(err) from None
    console.study_finished(result)
    if result.out_dir is not None:
        console.json_text((result.out_dir / "summary.json").read_text(encoding="utf-8"))
    if result.simulation_failed:
        raise typer.Exit(EXIT_SIMULATION_FAILED)
    if not result.passed:
        raise typer.Exit(EXIT_CHECK_FAILED)


export_app = typer.Typer(no_args_is_help=True, help="Export a scenario's robot to other tools.",
                         context_settings={"help_option_names": ["-h", "--help"]})
app.add_typer(export_app, name="export")


@export_app.command("mjcf")
def export_mjcf(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.", parser=_path)],
    case: Annotated[str | None, typer.Option("--case", help="Case id (default: the first MuJoCo case, "
                                             "else the first case).")] = None,
    output: Annotated[Path | None, typer.Option(
        "-o", "--output", "--out", help="MJCF file to write (default: standard output; --out as the other "
                                        "commands).", parser=_path)] = None,
    quiet: Quiet = False,
    force: Force = False,
) -> None:
    """Write the case's robot as a MuJoCo model (MJCF): same parameters, contact settings, start.

    Exit codes: 0 written; 2 bad input (nothing written).
    """
    from ..run.export import export_mjcf as _export

    _kept("nothing was written")
    try:
        with forced(force):
            text = _export(scenario, case, output)
    except TwbrError as err:
        raise _fail(err) from None
    if output is None:
        typer.echo(text, nl=False)
    elif not quiet:
        typer.echo(f"MJCF: {output}", err=True)


@app.command("reproduce-paper")
def reproduce_paper(
    scenarios: Annotated[Path | None, typer.Option("--scenarios", parser=_path, help="Folder holding "
                         "paper-*.yaml; default: the scenarios twbr ships.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Folder for the reports and index.html.",
                                      parser=_path)] = Path("reports"),
    quiet: Quiet = False,
    as_json: AsJson = False,
    force: Force = False,
) -> None:
    """Run every paper-*.yaml scenario and write an index (the paper ledger) linking each report.

    Exit codes as for run: 0 all passed, 1 a check failed, 2 bad input, 3 a simulation failed.
    """
    from ..config.shipped import shipped_dir
    from ..run.engine import case_engine

    console = Console(quiet, as_json)
    folder = scenarios if scenarios is not None else shipped_dir()
    studies = []

    def on_study(r) -> None:
        studies.append(r)
        console.study_finished(r)

    _kept(f"the studies finished before it are in place in {out}; the one running was discarded "
          "(its previous report is as it was)")
    try:
        with case_engine():  # forked first: it loads numba while this process imports the rest
            from ..report.pool import figure_pool
            from ..run.paper import reproduce_paper as _reproduce

            with forced(force), figure_pool():  # one pool of figure workers for every page
                ok = _reproduce(folder, out, on_study=on_study, say=console.result,
                                on_case=console.case_finished, on_case_start=console.case_started)
                _kept(f"every study's report and the ledger are in place in {out}")
    except TwbrError as err:
        raise _fail(err) from None
    ledger_file = out / "ledger.json"
    if ledger_file.exists():
        console.json_text(ledger_file.read_text(encoding="utf-8"))
    if any(r.simulation_failed for r in studies):
        raise typer.Exit(EXIT_SIMULATION_FAILED)
    if not ok:
        raise typer.Exit(EXIT_CHECK_FAILED)


class DeriveFormat(str, Enum):
    text = "text"
    markdown = "markdown"
    latex = "latex"


class DeriveModel(str, Enum):
    """``--model`` of ``twbr derive``: the model names and the paper's abbreviations."""

    modified = "modified"
    conventional = "conventional"
    MM = "MM"
    CM = "CM"


@app.command()
def derive(
    fmt: Annotated[
        DeriveFormat, typer.Option("--format", help="How to print the equations.")
    ] = DeriveFormat.text,
    check: Annotated[
        bool, typer.Option("--check", help="Evaluate the derivation against twbr's models.")
    ] = False,
    samples: Annotated[int, typer.Option("--samples", min=1, help="--check: random states.")] = 2000,
    seed: Annotated[int, typer.Option("--seed", min=0, help="--check: seed of the random states.")] = 0,
    model: Annotated[
        DeriveModel,
        typer.Option("--model", case_sensitive=False, help="modified (MM) or conventional (CM)."),
    ] = DeriveModel.modified,
) -> None:
    """Derive the equations of motion symbolically (Kane and Lagrange) and print or check them."""
    from .. import derive as _derive

    try:
        if check:
            residuals = _derive.check_residuals(samples=samples, seed=seed)
            typer.echo(
                f"Kane and Lagrange vs twbr_cli.dynamics.models, MM and CM, {samples} random states, "
                f"torques and parameter sets (seed {seed}):"
            )
            for name, value in residuals.items():
                typer.echo(f"  {name}: {value:.3e}")
            worst = max(residuals.values())
            typer.echo(f"largest relative residual: {worst:.3e}")
            if not worst < _derive.CHECK_TOLERANCE:
                raise typer.Exit(1)
        else:
            typer.echo(_derive.render_equations(fmt.value, model=model.value), nl=False)
    except TwbrError as err:
        raise _fail(err) from None


@app.command()
def animate(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file (one study).", parser=_path)],
    case: Annotated[
        str | None, typer.Option("--case", help="Only this case (its id); default: every case.")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", parser=_path, help="FILE.gif or FILE.mp4 (MP4 needs "
                                             "ffmpeg); default <name>.gif.")] = None,
    force: Force = False,
) -> None:
    """Run a scenario and write its robot animation (top and side views, one clock) to a file.

    Exit codes: 0 written; 2 bad input (nothing written); 3 a case's simulation failed (named, the
    animation written all the same)."""
    from ..run.animate import animate_scenario

    _kept("no animation file was put in place")
    failed: list[Any] = []
    try:
        with forced(force):
            path = animate_scenario(scenario, case, out,
                                    on_case=lambda r: failed.append(r) if r.failure is not None else None)
    except TwbrError as err:
        raise _fail(err) from None
    for result in failed:  # as twbr run says it: FAIL, the case, simulation failed at t = ...
        typer.echo("\n".join(describe_case(result, colour_enabled())))
    typer.echo(f"animation: {path}")
    if failed:
        raise typer.Exit(EXIT_SIMULATION_FAILED)


@app.command()
def linearize(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file.", parser=_path)],
    case: Annotated[str | None, typer.Option("--case", help="Case id; default: the first case.")] = None,
    about: Annotated[str | None, typer.Option("--about", help="upright (at rest) or turn (the reference); "
                                              "default: an LQR case's own about:, else upright.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON instead of text.")] = False,
    force: Force = False,
) -> None:
    """Linearise a case's model: A, B, eigenvalues, controllability (and an LQR's gain).

    Exit codes: 0 printed; 2 bad input (a scenario that does not validate, an unknown --case or
    --about).
    """
    import json

    from ..analysis.linearization import case_linearization, format_linearization, pick_case
    from ..config.scenario import load_scenario

    try:
        d = case_linearization(pick_case(load_scenario(scenario, force=force), case), about)
    except TwbrError as err:
        raise _fail(err) from None
    typer.echo(json.dumps(d, indent=2) if as_json else format_linearization(d), nl=as_json)


@app.command()
def sweep(
    spec: Annotated[Path, typer.Argument(help="Sweep YAML file.", parser=_path)],
    out: Annotated[Path, typer.Option("--out", help="Folder that receives <sweep name>/.",
                                      parser=_path)] = Path("reports"),
    scheduler: Annotated[
        # "\\[": rich reads "[dask]" as markup and drops it (the help said "pip install 'twbr'")
        str | None, typer.Option("--scheduler", help="Dask scheduler address (needs pip install "
                                                     "'twbr\\[dask]'); default: local processes.")
    ] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="Local worker processes (default: one per CPU this process may use).")] = None,
    quiet: Quiet = False,
    as_json: AsJson = False,
    strict: Annotated[
        bool, typer.Option("--strict", help="Exit 3 when a sample failed to integrate.")
    ] = False,
    force: Force = False,
) -> None:
    """Run many cases of one scenario over a grid or random samples, and map the results.

    Samples that fail to integrate are data (marked failed, their metrics NaN, a closed
    loop's outcome lost). Exit codes: 0 the sweep ran (whatever its samples did); 2 bad
    input (nothing written); 3 with --strict, when a sample failed to integrate (the
    report is written all the same); 130 interrupted (Ctrl-C, SIGTERM, SIGHUP): the
    finished chunks are kept and the same command resumes from them.
    """
    from ..report.pool import figure_pool
    from ..run.sweep import run_sweep_file

    console = Console(quiet, as_json)
    _kept(f"finished chunks are kept under {out} (a .<name>.partial folder); run the same command "
          "to resume")
    try:
        with forced(force), figure_pool():  # the report's figures drawn on worker processes, stopped after
            result = run_sweep_file(spec, out, scheduler=scheduler, workers=workers,
                                    progress=SweepBar(quiet))
            _kept(f"the sweep's report {result.folder} is in place")
    except TwbrError as err:
        raise _fail(err) from None
    console.result(describe_sweep(result))
    console.json_text((result.folder / "summary.json").read_text(encoding="utf-8"))
    if strict and result.n_failed:
        raise typer.Exit(EXIT_SIMULATION_FAILED)


scenarios_app = typer.Typer(
    help="The scenarios twbr ships: list them, or copy one out to edit.",
    context_settings={"help_option_names": ["-h", "--help"]},
    invoke_without_command=True,
)
app.add_typer(scenarios_app, name="scenarios")


@scenarios_app.callback()
def scenarios_list(ctx: typer.Context, as_json: AsJson = False) -> None:
    """List the shipped scenarios: name, kind of study, title (``twbr scenarios copy NAME`` to edit one)."""
    if ctx.invoked_subcommand is not None:
        return
    import json

    from ..config.shipped import shipped_scenarios

    try:
        rows = shipped_scenarios()
    except TwbrError as err:
        raise _fail(err) from None
    if as_json:
        typer.echo(json.dumps([{"name": r.name, "kind": r.kind, "title": r.title, "file": r.file.name}
                               for r in rows], indent=2))
        return
    width = max((len(r.name) for r in rows), default=4)
    kind_width = max((len(r.kind) for r in rows), default=4)
    for r in rows:
        typer.echo(f"{r.name:<{width}}  {r.kind:<{kind_width}}  {r.title}")


@scenarios_app.command("copy")
def scenarios_copy(
    name: Annotated[str, typer.Argument(help="A name `twbr scenarios` lists (or its file name).")],
    folder: Annotated[Path, typer.Argument(help="Where to write it (created if missing).",
                                           parser=_path)] = Path("."),
    force: Annotated[bool, typer.Option("--force", help="Overwrite files that exist.")] = False,
    quiet: Quiet = False,
) -> None:
    """Write a shipped scenario (and the files it refers to) into FOLDER, to edit and run."""
    from ..config.shipped import copy_scenario

    try:
        written = copy_scenario(name, folder, force=force)
    except TwbrError as err:
        raise _fail(err) from None
    if not quiet:
        for path in written:
            typer.echo(f"wrote {path}")


def handle_signals() -> None:
    """SIGTERM and SIGHUP stop a command as Ctrl-C does (:func:`twbr_cli.process.stop_on_signals`)."""
    stop_on_signals()


def main() -> None:
    """Console-script entry point (and ``python -m twbr_cli``): the app, then the process ends
    at once with its status (:func:`twbr_cli.process.exit_promptly`)."""
    handle_signals()
    _hold_interrupts()  # released as the command starts (_OneErrorPath.get_command)
    try:
        try:
            app()
        finally:
            _release_interrupts()  # no command started (--help, a usage error): delivered here
            engine = sys.modules.get("twbr_cli.run.engine")  # its worker, if started for no command
            if engine is not None:
                engine.abandon()
    except SystemExit as stop:  # typer's standalone app always ends by SystemExit
        if stop.code == EXIT_INTERRUPTED and not _SPOKE[0]:
            # Ctrl-C before a command started (typer makes it exit 130 without a word)
            _say("interrupted: nothing was written", prefix="")
        exit_promptly(stop.code)
    except KeyboardInterrupt:  # Ctrl-C while typer builds the command line, before click runs it
        _say("interrupted: nothing was written", prefix="")
        exit_promptly(EXIT_INTERRUPTED)
