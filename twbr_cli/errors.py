"""Errors that the command line turns into one clear line and an exit code.

Exit codes: 1 for a run that completed but failed a check (or a simulation failure),
2 for bad input (a scenario or sweep file that does not validate).
"""

from __future__ import annotations


class TwbrError(Exception):
    """A domain error with the exit code the CLI should return."""

    exit_code = 1


class InputError(TwbrError):
    """Bad user input (scenario or sweep file); nothing has been written.

    ``problems`` holds one line per problem, each naming the key path (and file line).
    """

    exit_code = 2

    def __init__(self, problems: list[str] | str, source: str = "") -> None:
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        self.source = source
        prefix = f"{source}: " if source else ""
        super().__init__("\n".join(prefix + p for p in self.problems))


class CheckFailed(TwbrError):
    """The run finished and its report was written, but a declared check failed."""

    exit_code = 1
