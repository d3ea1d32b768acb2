"""Errors that the command line turns into one clear line and an exit code.

Exit codes (the same for ``twbr run``, ``twbr reproduce-paper`` and ``twbr sweep --strict``):

- :data:`EXIT_OK` 0: everything ran and every declared check passed;
- :data:`EXIT_CHECK_FAILED` 1: every case ran and its report was written, but a declared
  check failed;
- :data:`EXIT_INPUT` 2: bad input (a scenario or sweep file that does not validate);
  nothing written;
- :data:`EXIT_SIMULATION_FAILED` 3: a case's integration failed or its state went
  non-finite; the other cases, the summary and the report were still written, and the
  failed case shows what failed and when (for ``twbr sweep``: only with ``--strict``, when
  a sample failed to integrate; without it such samples are data and the exit code is 0);
- :data:`EXIT_INTERRUPTED` 130: interrupted by Ctrl-C (SIGINT), SIGTERM or SIGHUP, all three
  alike (:class:`Interrupted`): the temporary files are removed, the previous report is kept
  (or, when the signal came after the new one was in place, the new one), and one line says
  which.

A simulation failure outranks a failed check: a run with both exits 3.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_INPUT = 2
EXIT_SIMULATION_FAILED = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report a Ctrl-C


class TwbrError(Exception):
    """A domain error with the exit code the CLI should return."""

    exit_code = EXIT_CHECK_FAILED


class InputError(TwbrError):
    """Bad user input (scenario or sweep file); nothing has been written.

    ``problems`` holds one line per problem, each naming the key path (and file line).
    """

    exit_code = EXIT_INPUT

    def __init__(self, problems: list[str] | str, source: str = "") -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        self.source = source
        prefix = f"{source}: " if source else ""
        super().__init__("\n".join(prefix + p for p in self.problems))


class CheckFailed(TwbrError):
    """The run finished and its report was written, but a declared check failed."""

    exit_code = EXIT_CHECK_FAILED


class Interrupted(TwbrError):
    """The user interrupted the command (SIGINT, SIGTERM or SIGHUP); the message says what was kept."""

    exit_code = EXIT_INTERRUPTED
