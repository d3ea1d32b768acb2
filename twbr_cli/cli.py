"""The ``twbr`` command line. Commands forward to library functions; no physics here.

Domain errors (:class:`twbr_cli.errors.TwbrError`) become one line per problem on stderr
and the error's exit code (2: bad input, 1: a failed check or simulation).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from . import __version__
from .errors import TwbrError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Experiments on the dynamics and control of two-wheeled self-balancing robots.",
)


def _fail(err: TwbrError) -> typer.Exit:
    for line in str(err).splitlines():
        typer.echo(f"error: {line}", err=True)
    return typer.Exit(err.exit_code)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"twbr {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool | None, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = None,
) -> None:
    """twbr: modified vs conventional dynamics of two-wheeled self-balancing robots."""


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML file (one study).")],
    out: Annotated[Path, typer.Option("--out", help="Folder that receives <scenario name>/.")] = Path(
        "reports"
    ),
) -> None:
    """Integrate a scenario's cases, check energy, and write an HTML report."""
    from .runner import run_scenario_file

    try:
        result = run_scenario_file(scenario, out)
    except TwbrError as err:
        raise _fail(err) from None
    typer.echo(result.describe())
    if not result.passed:
        raise typer.Exit(1)


@app.command("reproduce-paper")
def reproduce_paper(
    scenarios: Annotated[Path, typer.Option("--scenarios", help="Folder holding paper-*.yaml.")] = Path(
        "scenarios"
    ),
    out: Annotated[Path, typer.Option("--out", help="Folder for the reports and index.html.")] = Path(
        "reports"
    ),
) -> None:
    """Run every scenarios/paper-*.yaml and write an index linking each report."""
    from .runner import reproduce_paper as _reproduce

    try:
        ok = _reproduce(scenarios, out)
    except TwbrError as err:
        raise _fail(err) from None
    if not ok:
        raise typer.Exit(1)


@app.command()
def derive(
    fmt: Annotated[str, typer.Option("--format", help="text, markdown or latex.")] = "text",
    check: Annotated[
        bool, typer.Option("--check", help="Evaluate the derivation against twbr's models.")
    ] = False,
    samples: Annotated[int, typer.Option("--samples", min=1, help="--check: random states.")] = 2000,
    seed: Annotated[int, typer.Option("--seed", help="--check: seed of the random states.")] = 0,
    model: Annotated[str, typer.Option("--model", help="modified (MM) or conventional (CM).")] = "modified",
) -> None:
    """Derive the equations of motion symbolically (Kane and Lagrange) and print or check them."""
    from . import derive as _derive

    try:
        if check:
            residuals = _derive.check_residuals(samples=samples, seed=seed)
            typer.echo(
                f"Kane and Lagrange vs twbr_cli.models, MM and CM, {samples} random states, "
                f"torques and parameter sets (seed {seed}):"
            )
            for name, value in residuals.items():
                typer.echo(f"  {name}: {value:.3e}")
            worst = max(residuals.values())
            typer.echo(f"largest relative residual: {worst:.3e}")
            if not worst < _derive.CHECK_TOLERANCE:
                raise typer.Exit(1)
        else:
            typer.echo(_derive.render_equations(fmt, model=model), nl=False)
    except TwbrError as err:
        raise _fail(err) from None


@app.command()
def sweep(
    spec: Annotated[Path, typer.Argument(help="Sweep YAML file.")],
    out: Annotated[Path, typer.Option("--out", help="Folder that receives <sweep name>/.")] = Path("reports"),
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", help="Dask scheduler address; default: local processes.")
    ] = None,
    workers: Annotated[int | None, typer.Option("--workers", help="Local worker processes.")] = None,
) -> None:
    """Run many cases of one scenario over a grid or random samples, and map the results."""
    from .sweep import run_sweep_file

    try:
        result = run_sweep_file(spec, out, scheduler=scheduler, workers=workers)
    except TwbrError as err:
        raise _fail(err) from None
    typer.echo(result.describe())


def main() -> None:
    """Console-script entry point."""
    app()
