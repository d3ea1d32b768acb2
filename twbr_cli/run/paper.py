"""``twbr reproduce-paper``: every ``paper-*.yaml`` study, then the paper ledger
(``ledger.json``) and the index page that opens with it (``index.html``).

Beyond the paper, the studies of :data:`BEYOND` (the MuJoCo cross-check) run too when their file
is in the folder and what they need is installed; their claims are the ledger's ``beyond`` rows,
which say "not run (mujoco not installed)" otherwise. The paper's rows never depend on them."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import re
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from ..analysis import ledger
from ..config.scenario import load_scenario
from ..errors import InputError, Interrupted, TwbrError
from ..process import fork_available, forked_pool, stopped_at_end
from ..records import Case, CaseResult, IndexEntry, Scenario, ScenarioResult
from .files import check_replaceable, output_folder, strict_json, write_text
from .index import check_index, entry_from_summary, write_index
from .scenario import run_scenario_file, start_long_cases

#: Studies beyond the paper that reproduce-paper runs, each with the module it needs.
BEYOND: dict[str, str] = {"crosscheck-mujoco.yaml": "mujoco"}


def reproduce_paper(scenarios_dir: Path | str, out: Path | str = "reports",
                    on_study: Callable[[ScenarioResult], None] | None = None,
                    say: Callable[[str], None] | None = None,
                    on_case: Callable[[CaseResult], None] | None = None,
                    on_case_start: Callable[[Case, int, int], None] | None = None) -> bool:
    """Run every ``scenarios_dir/paper-*.yaml`` and write ``out/index.html``; True if all passed.

    Every file is validated before anything runs (a bad file: :class:`InputError`, nothing
    written), and so is every path it will write (``out/<name>`` of each study,
    ``out/index.html``, ``out/ledger.json``: absent or twbr's; ``out`` a folder that can be
    written). An interruption (Ctrl-C, SIGTERM, SIGHUP) is :class:`Interrupted`, saying which
    studies were written and what is under the interrupted one's name. A scenario whose
    simulation fails is listed as failed with its error, and the others still run. The index
    reads each report's ``summary.json``, whatever kind of study it is. ``on_study`` receives
    each study's result as it is written, ``on_case_start`` and ``on_case`` each case as it
    starts and ends (:func:`run_scenario_file`), and ``say`` each other line of progress (the
    CLI prints them).
    """
    if isinstance(scenarios_dir, str) and not scenarios_dir:
        raise InputError("--scenarios: '': an empty path, not a folder")
    scenarios_dir, out = Path(scenarios_dir), Path(out)
    if not scenarios_dir.is_dir():  # glob finds nothing in either: say which it is
        raise InputError(f"--scenarios: {scenarios_dir}: "
                         f"{'not a folder' if scenarios_dir.exists() else 'no such folder'}")
    files = sorted(scenarios_dir.glob("paper-*.yaml"), key=lambda f: f.stem)
    if not files:
        raise InputError(f"--scenarios: {scenarios_dir}: no paper-*.yaml scenario files")
    say = say if say is not None else (lambda line: None)
    for name, needs in BEYOND.items():
        if (scenarios_dir / name).is_file():
            if importlib.util.find_spec(needs) is None:
                say(f"{name}: not run ({needs} not installed: pip install 'twbr[{needs}]')")
            else:
                files.append(scenarios_dir / name)
    problems: list[str] = []
    parsed = []
    for f in files:
        try:
            parsed.append(load_scenario(f))
        except InputError as err:
            problems.extend(err.problems)
    problems.extend(_shared_names(files, parsed))
    if problems:
        raise InputError(problems)
    done: list[str] = []
    try:
        with output_folder(out):
            for scenario in parsed:
                check_replaceable(out / scenario.name)
            check_index(out, ledger=True)
            return _run_all(files, parsed, out, done, say, on_study, on_case, on_case_start)
    except (KeyboardInterrupt, Interrupted) as err:
        what = str(err) if isinstance(err, Interrupted) else "interrupted"
        written = f"studies written before: {', '.join(done)}" if done else "no study written"
        raise Interrupted(f"{what}; {written}; {out / 'index.html'} and ledger.json not updated") from None


def _shared_names(files: list[Path], parsed: list[Scenario]) -> list[str]:
    """A problem for each file whose study's ``name:`` an earlier file has: each study is
    written to ``out/<name>``, and the later one would replace the earlier one's report."""
    first: dict[str, Path] = {}
    problems = []
    for f, scenario in zip(files, parsed):
        if scenario.name in first:
            line = next((i for i, text in enumerate(scenario.text.splitlines(), 1)
                         if re.match(r"name\s*:", text)), 1)
            problems.append(f"{f}:{line}: name: {scenario.name!r} is also the name of "
                            f"{first[scenario.name]}; each study is written to its own folder, out/<name>")
        else:
            first[scenario.name] = f
    return problems


def _run_all(files: list[Path], parsed: list[Scenario], out: Path, done: list[str],
             say: Callable[[str], None], on_study: Callable[[ScenarioResult], None] | None,
             on_case: Callable[[CaseResult], None] | None,
             on_case_start: Callable[[Case, int, int], None] | None) -> bool:
    entries: list[IndexEntry] = []
    records: dict[str, dict[str, Any]] = {}
    with _derivation_checked() as derivation_record, _long_cases_ahead(parsed) as started:
        _run_studies(files, parsed, started, out, done, say, on_study, on_case, on_case_start,
                     entries, records)
        derived = derivation_record()
    if derived is not None:
        records[ledger.DERIVE] = derived
    book = ledger.ledger(records, hrefs={e.name: e.href for e in entries if e.href})
    book["scenarios"] = str(files[0].parent) if files else ""  # the folder its studies came from
    write_text(out / "ledger.json", strict_json(book, indent=2) + "\n")
    write_index(out, entries, book)
    say(f"ledger: {out / 'ledger.json'} ({', '.join(f'{n} {s}' for s, n in book['counts'].items() if n)})")
    say(f"index: {out / 'index.html'}")
    return all(e.passed for e in entries)


@contextlib.contextmanager
def _derivation_checked() -> Iterator[Callable[[], dict[str, Any] | None]]:
    """The ledger's derivation row (:func:`~twbr_cli.analysis.ledger.derive_record`: importing
    sympy and evaluating the cached derivation, about 0.9 s of one core) started on a forked
    worker, so that it runs while the block's studies do rather than after them. Yields the
    function that waits for the record; the worker is killed if the block ends by an exception.
    Computed in process where ``fork`` is not available, or when the worker died."""
    if not fork_available():
        yield ledger.derive_record
        return
    with stopped_at_end(forked_pool(1)) as pool:
        future = pool.submit(ledger.derive_record)

        def record() -> dict[str, Any] | None:
            try:
                return future.result()
            except BrokenProcessPool:  # the worker died (killed, out of memory): here, then
                return ledger.derive_record()

        yield record


@contextlib.contextmanager
def _long_cases_ahead(parsed: list[Scenario]) -> Iterator[list[dict[int, Future]]]:
    """Every study's long cases (the MuJoCo cross-check's) started at once in the background
    (:func:`~twbr_cli.run.scenario.start_long_cases`): they compute on the CPU the paper's
    studies leave idle (waiting for a kernel, between figures) instead of after them. Yields
    each study's started cases; the workers are killed if the block ends by an exception."""
    pool, started = start_long_cases(parsed)
    if pool is None:
        yield started
        return
    with stopped_at_end(pool):
        yield started


def _run_studies(files: list[Path], parsed: list[Scenario], started: list[dict[int, Future]], out: Path,
                 done: list[str], say: Callable[[str], None],
                 on_study: Callable[[ScenarioResult], None] | None,
                 on_case: Callable[[CaseResult], None] | None,
                 on_case_start: Callable[[Case, int, int], None] | None,
                 entries: list[IndexEntry], records: dict[str, dict[str, Any]]) -> None:
    """Each study in turn, written to ``out``: its index entry and ledger record appended."""
    for f, scenario, ahead in zip(files, parsed, started):
        try:
            res = run_scenario_file(f, out, on_case=on_case, on_case_start=on_case_start,
                                    scenario=scenario, started=ahead)
            if on_study is not None:
                on_study(res)
        except Interrupted:
            raise  # said once, for the whole command, by the caller
        except TwbrError as err:
            say(f"error: {err}")
            name = scenario.name
            entries.append(IndexEntry(name=name, title=name, href="", passed=False, error=str(err)))
            continue
        name = res.scenario.name
        done.append(name)
        entry = entry_from_summary(out / name)
        if entry is not None:
            entries.append(entry)
        summary = json.loads((out / name / "summary.json").read_text(encoding="utf-8"))
        records[name] = ledger.study_record(summary, res)
