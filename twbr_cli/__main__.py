"""``python -m twbr_cli`` and the ``twbr`` console script (``twbr_cli.__main__:main``).

The CLI is imported inside :func:`main`, not at the top: importing it (typer, click, rich:
about 0.1 s) is the first thing every command does, and a Ctrl-C in that moment would end in a
``KeyboardInterrupt`` traceback instead of the one line every later interruption gives.
"""

from __future__ import annotations

import logging
import sys
import warnings

#: The commands that run cases on the case engine (:mod:`twbr_cli.run.engine`): its worker is
#: forked before the CLI is imported, so that numba's set-up starts 0.15-0.2 s sooner.
ENGINE_COMMANDS = ("run", "reproduce-paper")


def _engine_ahead(argv: list[str]) -> bool:
    """Whether the command line is one that will enter the case engine (not its ``--help``)."""
    return len(argv) > 1 and argv[1] in ENGINE_COMMANDS and not {"-h", "--help"} & set(argv[2:])


def warning_line(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 line: str | None = None) -> str:
    """A Python warning as the command's other lines say things: one line, ``warning: ...``.
    Python's own format adds the file, the line number and a line of source of the library
    that warned (scipy's "rtol is too small" came with ``solver = method(fun, t0, y0, ...``)."""
    return "warning: " + " ".join(str(message).split()) + "\n"


class OnceLogHandler(logging.Handler):
    """A library's log record of level WARNING or above (matplotlib's "findfont: Font family
    ... not found", once per font and figure worker, when its font cache lists fonts that are
    gone), as :func:`warning_line` prints a warning: one line ``warning: ...``, and each
    distinct message once a process. Without a handler Python printed each record bare."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.seen: set[str] = set()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            message = " ".join(record.getMessage().split())
        except Exception:  # a record whose arguments do not format: logging's own report
            self.handleError(record)
            return
        if message not in self.seen:
            self.seen.add(message)
            sys.stderr.write(f"warning: {message}\n")


def main() -> None:
    """Import the CLI and run it (:func:`twbr_cli.cli.main`); interrupted while importing (Ctrl-C,
    SIGTERM or SIGHUP): one line, exit code 130 (:data:`twbr_cli.errors.EXIT_INTERRUPTED`). For ``run`` and
    ``reproduce-paper`` the case engine's worker is started first (:func:`twbr_cli.run.engine.prestart`).
    Warnings and libraries' logged warnings print as one line (:func:`warning_line`,
    :class:`OnceLogHandler`), here and in every worker forked from here."""
    warnings.formatwarning = warning_line
    logging.getLogger().addHandler(OnceLogHandler())
    try:
        from .process import stop_on_signals

        stop_on_signals()  # SIGTERM and SIGHUP as Ctrl-C from here, not once the CLI is imported
        if _engine_ahead(sys.argv):
            from .run import engine

            engine.prestart()
        from .cli import main as cli_main
    except KeyboardInterrupt:
        if "twbr_cli.run.engine" in sys.modules:
            sys.modules["twbr_cli.run.engine"].abandon()
        sys.stderr.write("interrupted: nothing was written\n")
        raise SystemExit(130) from None
    cli_main()


if __name__ == "__main__":
    main()
