"""Kinds of case, one module each, and their one registry :data:`KINDS`.

A kind (:class:`twbr_cli.kinds.base.CaseKind`) owns its schema, runner, CSV columns,
summary entries, terminal line, report page and sweep hooks. Adding a kind is adding one
module here and one entry below; nothing else tests a case's kind.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from ..dynamics.state import Idx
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


def apply_values(base: Case, values: dict[str, Any]) -> Case:
    """The base case with a sweep's varied keys set (scalars: one case; arrays ``(n,)``: a batch,
    models as coupling factors). The case's own constructors check the values (``ValueError``)."""
    params = {k: v for k, v in values.items() if k.startswith("params.")}
    n = max((np.size(v) for v in values.values()), default=1)
    x0 = base.x0.copy()
    if any(k.startswith("initial_state.") for k in values):
        if any(np.ndim(v) for v in values.values()):
            x0 = np.repeat(base.x0[:, None], n, axis=1)
        for k, v in values.items():
            if k.startswith("initial_state."):
                x0[Idx[k.partition(".")[2]]] = v
    settings = base.settings
    sk = {k.partition(".")[2]: (v if isinstance(v, str) else float(v)) for k, v in values.items()
          if k.startswith("integration.")}
    if sk:
        settings = dataclasses.replace(settings, **sk)
    model = base.model
    if "model" in values:
        model = values["model"]  # a str, or an array of coupling factors for batches
    tau = (values.get("tau1", base.tau[0]), values.get("tau2", base.tau[1]))
    plant = base.params.replace(**{k.partition(".")[2]: v for k, v in params.items()})
    case = dataclasses.replace(base, model=model, params=plant, x0=x0, settings=settings, tau=tau)
    return kind_of(base).sweep_apply(case, values)
