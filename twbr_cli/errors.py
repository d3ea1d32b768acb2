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
- :data:`EXIT_OS_ERROR` 4: the operating system refused to read or write a file (a full disk,
  a permission): one line naming the path and the system's reason;
- :data:`EXIT_INTERNAL` 70: a bug in twbr (one line saying so; ``twbr --debug ...`` shows the
  traceback to report);
- :data:`EXIT_INTERRUPTED` 130: interrupted by Ctrl-C (SIGINT), SIGTERM or SIGHUP, all three
  alike (:class:`Interrupted`): the temporary files are removed, the previous report is kept
  (or, when the signal came after the new one was in place, the new one), and one line says
  which (a sweep keeps its finished chunks to resume);
- :data:`EXIT_BROKEN_PIPE` 141: the reader of the standard output went away before the
  command finished writing to it (``twbr export mjcf ... | head``); nothing is said, as a
  Unix tool killed by SIGPIPE says nothing (141 is what a shell reports for that).

A simulation failure outranks a failed check: a run with both exits 3. Every failure the user
can cause ends in one line on stderr (``error: ...``) and one of these codes, never a
traceback; :data:`EXIT_CODES` is the documented set.
"""

from __future__ import annotations

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_INPUT = 2
EXIT_SIMULATION_FAILED = 3
EXIT_OS_ERROR = 4
EXIT_INTERNAL = 70
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report a Ctrl-C
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as shells report a writer whose reader went away

#: Every exit code twbr returns (click's own usage errors, such as an unknown option, exit 2).
EXIT_CODES: frozenset[int] = frozenset({EXIT_OK, EXIT_CHECK_FAILED, EXIT_INPUT, EXIT_SIMULATION_FAILED,
                                        EXIT_OS_ERROR, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE})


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
