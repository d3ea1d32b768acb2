"""Plain records: what a study asks for (:class:`Scenario`, :class:`Case`) and what it gave
(:class:`CaseResult`, :class:`ScenarioResult`, :class:`SweepResult`, :class:`IndexEntry`).

The runners in :mod:`twbr_cli.run` compute every field; renderers and the ledger only read
them. Nothing here computes physics or does I/O.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .dynamics.contact import ContactForces
from .dynamics.models import Model
from .dynamics.params import RobotParams
from .sim.settings import IntegrationSettings, Trajectory


@dataclass(frozen=True)
class Case:
    """One run of a scenario, validated.

    ``kind`` names its kind in :data:`twbr_cli.kinds.KINDS` (which parses and runs it);
    ``tau`` are constant motor torques [N m] (open loop); ``controller`` a kind's controller
    configuration (``None`` in open loop); ``checks`` the declared checks (the kind's type,
    with ``check(...)``; ``None``: none); ``options`` a kind's run options (a driven open
    loop: its :class:`twbr_cli.dynamics.torques.Drive`, and ``tau`` is unused); ``line`` the
    case's line in its file.
    """

    id: str
    kind: str
    model: Model
    params: RobotParams
    x0: np.ndarray
    settings: IntegrationSettings
    tau: tuple[float, float] = (0.0, 0.0)
    controller: Any = None
    checks: Any = None
    options: Any = None
    line: int = 0


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario file."""

    name: str
    title: str
    description: str
    params: RobotParams
    param_base: str
    x0: np.ndarray
    settings: IntegrationSettings
    cases: tuple[Case, ...]
    paper: dict[str, float] = field(default_factory=dict)
    sections: dict[str, Any] = field(default_factory=dict)
    #: The study declares ``paper:``: its report shows the paper's sections (comparison,
    #: claims, errata) and wording; ``reproduces`` and ``claims`` are what it says it checks.
    paper_declared: bool = False
    reproduces: str = ""
    claims: tuple[str, ...] = ()
    source: str = ""
    text: str = ""


@dataclass
class CaseResult:
    """One case's trajectory and what the runner computed from it.

    ``kinetic``, ``potential`` and ``energy_series`` [J] are sampled with the trajectory
    (``energy_series = kinetic + potential``); ``energy`` is the drift summary
    (:func:`twbr_cli.sim.metrics.energy_summary`); ``contact_forces`` and ``contact`` the
    ground's forces along the run and their summary (:func:`twbr_cli.sim.metrics.contact_summary`);
    ``metrics`` what the case's kind measures (closed loop: tracking, tilt, outcome);
    ``checks`` the declared checks as ``(passed, one-line explanation)``; ``failure`` is
    ``None``, or, when the simulation failed, ``{"message": ..., "t": time of the failure
    [s]}`` and the trajectory is the run up to that time.
    """

    case: Case
    trajectory: Trajectory
    kinetic: np.ndarray
    potential: np.ndarray
    energy_series: np.ndarray
    energy: dict[str, float]
    contact_forces: ContactForces
    contact: dict[str, Any]
    checks: list[tuple[bool, str]] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    failure: dict[str, Any] | None = None

    @property
    def case_id(self) -> str:
        return self.case.id

    @property
    def model(self) -> Model:
        return self.trajectory.model

    @property
    def t(self) -> np.ndarray:
        return self.trajectory.t

    @property
    def states(self) -> np.ndarray:
        return self.trajectory.states

    @property
    def passed(self) -> bool:
        return self.failure is None and all(ok for ok, _ in self.checks)

    @property
    def status(self) -> str:
        """``passed``, ``check failed`` or ``simulation failed``."""
        if self.failure is not None:
            return "simulation failed"
        return "passed" if self.passed else "check failed"


@dataclass
class ScenarioResult:
    """All case results of a scenario and where the report went."""

    scenario: Scenario
    cases: list[CaseResult]
    out_dir: Path | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.cases)

    @property
    def simulation_failed(self) -> bool:
        """Whether a case's simulation failed (the others ran; exit code 3)."""
        return any(c.failure is not None for c in self.cases)


@dataclass
class IndexEntry:
    """One line of ``reports/index.html``: a study (``kind="study"``, ``passed``: its checks) or a
    sweep (``kind="sweep"``, ``detail``: how many samples pass)."""

    name: str
    title: str
    href: str
    passed: bool
    error: str = ""
    cases: dict[str, bool] = field(default_factory=dict)
    kind: str = "study"
    detail: str = ""
    #: A study with a declared check in some case (else the index says "no checks declared").
    checked: bool = True


@dataclass(frozen=True)
class Simulation:
    path: str = "batch"
    t_end: float | None = None
    dt: float = 1e-3
    substeps: int = 1
    backend: str = "auto"
    chunk_size: int = 500


@dataclass
class SweepSpec:
    """A validated sweep file, with its samples drawn."""

    name: str
    title: str
    description: str
    base_path: Path
    case_id: str
    base: Case
    simulation: Simulation
    samples: dict[str, np.ndarray]  # column -> (n,) values (floats, or str for models)
    varied: tuple[str, ...]  # the keys applied to the case (subset of the columns)
    grid_shape: tuple[int, ...] | None
    success: tuple[str, float | None]  # metric, threshold (None: the metric is boolean)
    report: dict[str, list[dict[str, Any]]]
    text: str
    base_text: str
    source: str
    compare: SweepSpec | None = None  # another sweep over the same samples, drawn beside this one

    @property
    def n_samples(self) -> int:
        return len(next(iter(self.samples.values())))

    def digest(self) -> str:
        """Hash of everything the results depend on (sweep file, base scenario, twbr version)."""
        h = hashlib.sha256()
        for part in (self.text, self.base_text, __version__):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()[:16]


@dataclass
class SweepResult:
    """What ``twbr sweep`` did."""

    name: str
    folder: Path
    n_samples: int
    n_passed: int
    n_failed: int
    resumed_chunks: int
    seconds: float
    rk4_steps: int = 0
    columns: list[str] = field(default_factory=list)
    #: The base case's value of each varied column (numbers only; ``rel.*`` and ``error_size``: 0).
    base_values: dict[str, float] = field(default_factory=dict)
