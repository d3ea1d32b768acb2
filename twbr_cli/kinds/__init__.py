"""Kinds of case, one module each, and their one registry :data:`KINDS`.

A kind (:class:`twbr_cli.kinds.base.CaseKind`) owns its schema, runner, CSV columns,
summary entries, terminal line, report page and sweep hooks. Adding a kind is adding one
module here and one entry below; nothing else tests a case's kind.
"""

from __future__ import annotations

import time

from ..records import Case, CaseResult
from ..sim.settings import SimulationError
from .base import CaseKind
from .closed_loop import CLOSED_LOOP
from .mujoco import MUJOCO
from .open_loop import OPEN_LOOP

#: Every kind by its ``kind:`` value; the first is the default of a case without ``kind``.
KINDS: dict[str, CaseKind] = {kind.name: kind for kind in (OPEN_LOOP, CLOSED_LOOP, MUJOCO)}

DEFAULT_KIND: str = next(iter(KINDS))


def kind_of(case) -> CaseKind:
    """The kind of a case (:class:`twbr_cli.records.Case`)."""
    return KINDS[case.kind]


def run_case(case: Case) -> CaseResult:
    """One case by its kind; a failed simulation is a failed result, not an exception."""
    start = time.process_time()
    try:
        return kind_of(case).run(case)
    except SimulationError as err:
        return kind_of(case).failed(case, err, time.process_time() - start)
