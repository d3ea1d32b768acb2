"""What every kind of case shares: the case kind interface, and the readers of the sections
all kinds use (parameters, initial state, integration settings, the model name).

A kind of case (:class:`CaseKind`) owns, in its one module, its schema (the keys it adds to
:data:`COMMON_CASE_KEYS` and its parser), its runner, its trajectory CSV columns, its
summary entries, its terminal line, its report page and its sweep hooks. The registry is
:data:`twbr_cli.kinds.KINDS`.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..dynamics.contact import wheel_contact_forces
from ..dynamics.models import Model, as_model
from ..dynamics.params import PARAM_DOC, PARAM_KEYS, RobotParams
from ..dynamics.state import STATE_LABELS, STATE_UNITS
from ..records import Case, CaseResult, ScenarioResult
from ..schema.located import Node, Problems, read_mapping, read_number, read_string
from ..schema.reference import Key, names
from ..sim.metrics import contact_summary, energy_summary
from ..sim.settings import SOLVER_METHODS, IntegrationSettings, SimulationError, Trajectory
from ..sim.wheels import wheel_angles

#: What a name (a scenario's, a sweep's, a case id) may hold, matched against the whole string
#: (``fullmatch``: ``$`` would let a final newline through).
NAME_RE = re.compile(r"[A-Za-z0-9_.-]+")
#: The longest name: names make file names (``trajectory-<id>.csv``, ``.<name>.tmp-<pid>-<hex>``,
#: ``<name>-<id>.gif`` of ``twbr animate``, at most 2 * 100 + 5 characters), which file systems
#: cap at 255 bytes.
NAME_MAX = 100
#: How :data:`NAME_RE` and :data:`NAME_MAX` read in the format reference.
NAME_DOC = "`[A-Za-z0-9_.-]+`, at most 100 characters, not starting with `.`"
#: What a study's or a sweep's name must not be: the files an output folder holds beside its
#: studies' folders (the folder index, reproduce-paper's ledger).
FOLDER_FILES: frozenset[str] = frozenset({"index.html", "ledger.json"})


def name_problem(value: str) -> str | None:
    """Why ``value`` is not a name (:data:`NAME_RE`, :data:`NAME_MAX`), or None."""
    if not NAME_RE.fullmatch(value):
        return f"must match {NAME_RE.pattern} (the whole of it), got {value!r}"
    if value in (".", ".."):
        return f"must not be {value!r} (it names a folder)"
    if value.startswith("."):
        return f"must not start with '.' (twbr's temporary files do), got {value!r}"
    if len(value) > NAME_MAX:
        return f"must be at most {NAME_MAX} characters (it names files), got {len(value)}"
    return None


def read_name(node: Node, problems: Problems, names_folder: bool = False) -> str | None:
    """A name (of a scenario, a sweep or a case): a string, :func:`name_problem` says what else;
    ``names_folder``: it names a folder of ``--out``, so it is none of :data:`FOLDER_FILES`."""
    value = read_string(node, problems)
    if value is None:
        return None
    problem = name_problem(value)
    if problem is None and names_folder and value.lower() in FOLDER_FILES:
        problem = f"must not be {value!r}: the output folder's own {value} is written beside its studies"
    if problem is not None:
        problems.add(node, node.path, problem)
        return None
    return value

#: Columns every trajectory CSV starts with: time, the state, then energies (SI units).
CSV_COLUMNS: tuple[str, ...] = ("t", *STATE_LABELS, "kinetic", "potential", "energy")

#: Paper parameter sets a scenario may start from (``params.base``).
PARAM_BASES: dict[str, Callable[[], RobotParams]] = {
    "table5": RobotParams.table5,
    "eq14": RobotParams.eq14,
}

#: Strictly positive physical parameters: every key in Table 5 (masses, inertias, lengths, g).
POSITIVE_PARAMS: frozenset[str] = frozenset(PARAM_KEYS)

#: ``params:`` (top level; a case's ``params:`` takes the same keys but ``base``).
PARAMS_TABLE: tuple[Key, ...] = (
    Key("base", "string", "table5", "the paper's parameter set to start from (top level only); eq14 sets "
        "I_1w = m_w r_w^2/2 of the given m_w, r_w", choices=tuple(PARAM_BASES)),
    *(Key(k, "number > 0", f"{getattr(RobotParams.table5(), k):g}", PARAM_DOC[k][1], unit=PARAM_DOC[k][0])
      for k in PARAM_KEYS),
)

#: ``initial_state:`` (top level: every component required; a case's: overrides).
STATE_TABLE: tuple[Key, ...] = tuple(
    Key(k, "number", doc="state component" + (" (tilt from the upward vertical)" if k == "gamma" else ""),
        required=True, unit=STATE_UNITS[k]) for k in STATE_LABELS)



def parse_params(node: Node, problems: Problems, base: RobotParams | None,
                  allow_base: bool, disc_wheels: bool = False) -> tuple[RobotParams | None, str]:
    """``params:`` on ``base`` (top level: on ``base:``'s set). ``disc_wheels``: the scenario is
    on eq14 with I_1w left to it, so overrides of m_w or r_w (a case's, a controller's) keep
    eq. (14)'s I_1w = m_w r_w^2/2 unless they set I_1w themselves."""
    allowed = set(PARAM_KEYS) | ({"base"} if allow_base else set())
    mapping = read_mapping(node, problems, allowed)
    if mapping is None:
        return None, ""
    base_name = "table5"
    if "base" in mapping and allow_base:
        base_name = read_string(mapping["base"], problems, choices=tuple(PARAM_BASES)) or "table5"
    start = base if base is not None else PARAM_BASES[base_name]()
    changes: dict[str, float] = {}
    for key in PARAM_KEYS:
        if key in mapping:
            value = read_number(mapping[key], problems, positive=key in POSITIVE_PARAMS)
            if value is not None:
                changes[key] = value
    try:
        params = start.replace(**changes)
        if allow_base and base_name == "eq14" and "I_1w" not in changes:
            params = params.with_disc_wheels()  # eq. (14)'s I_1w = m_w r_w^2/2 of *these* m_w, r_w
        elif disc_wheels and "I_1w" not in changes and {"m_w", "r_w"} & set(changes):
            params = params.with_disc_wheels()
        return params, base_name
    except ValueError as err:  # pragma: no cover - every check above is stricter
        problems.add(node, node.path, str(err))
        return None, base_name


def parse_state(node: Node, problems: Problems, base: np.ndarray | None) -> np.ndarray | None:
    required = () if base is not None else STATE_LABELS
    mapping = read_mapping(node, problems, STATE_LABELS, required)
    if mapping is None:
        return None
    x0 = np.array(base, dtype=float) if base is not None else np.full(len(STATE_LABELS), np.nan)
    ok = True
    for i, key in enumerate(STATE_LABELS):
        if key in mapping:
            value = read_number(mapping[key], problems)
            if value is None:
                ok = False
            else:
                x0[i] = value
        elif base is None:
            ok = False
    return x0 if ok else None


_SETTINGS = IntegrationSettings()

#: ``integration:`` (top level and per case; keys not given keep the defaults).
SETTINGS_TABLE: tuple[Key, ...] = (
    Key("t_end", "number > 0", f"{_SETTINGS.t_end:g}", "final time (the run starts at 0)", unit="s"),
    Key("sample_dt", "number > 0", f"{_SETTINGS.sample_dt:g}", "interval of the output samples", unit="s"),
    Key("method", "string", _SETTINGS.method, "solve_ivp method", choices=SOLVER_METHODS),
    Key("rtol", "number in (0, 1)", f"{_SETTINGS.rtol:g}", "relative tolerance of the integrator"),
    Key("atol", "number > 0", f"{_SETTINGS.atol:g}", "absolute tolerance of the integrator"),
    Key("max_step", "number > 0 or .inf", f"{_SETTINGS.max_step:g}", "largest integrator step", unit="s"),
)

SETTING_KEYS = names(SETTINGS_TABLE)


def parse_settings(node: Node | None, problems: Problems,
                    base: IntegrationSettings | None = None) -> IntegrationSettings | None:
    """Integration settings; keys not given keep ``base``'s values (the defaults if None)."""
    base = base if base is not None else IntegrationSettings()
    if node is None:
        return base
    mapping = read_mapping(node, problems, SETTING_KEYS)
    if mapping is None:
        return None
    kwargs: dict[str, Any] = {}
    ok = True
    for key in SETTING_KEYS:
        if key not in mapping:
            continue
        if key == "method":
            value = read_string(mapping[key], problems, choices=SOLVER_METHODS)
        else:
            value = read_number(mapping[key], problems, positive=True, allow_inf=key == "max_step")
        ok &= value is not None
        kwargs[key] = value
    if not ok:
        return None
    try:
        return dataclasses.replace(base, **kwargs)
    except ValueError as err:
        problems.add(node, node.path, str(err))
        return None


@dataclass(frozen=True)
class CaseContext:
    """What a case parser gets: the scenario-level values it may override."""

    params: RobotParams | None
    x0: np.ndarray | None
    settings: IntegrationSettings | None
    sections: dict[str, Any]
    #: The scenario is on ``base: eq14`` and leaves I_1w to it (:func:`parse_params`).
    disc_wheels: bool = False


#: Keys every case kind accepts (``cases[i]``).
CASE_TABLE: tuple[Key, ...] = (
    Key("id", "name", doc=f"{NAME_DOC}, unique; names trajectory-<id>.csv", required=True),
    Key("kind", "string", "open_loop", "the kind of case: open_loop, closed_loop or mujoco (its keys below; "
        "model: mujoco selects mujoco)"),
    Key("model", "string", doc="the plant: modified or conventional (or MM, CM; any case), or mujoco",
        required=True),
    Key("params", "mapping", doc="overrides of the top-level params (no base)"),
    Key("initial_state", "mapping", doc="overrides of the top-level initial_state"),
    Key("integration", "mapping", doc="overrides of the top-level integration"),
)

COMMON_CASE_KEYS: tuple[str, ...] = names(CASE_TABLE)


def parse_common(mapping: dict[str, Node], node: Node, problems: Problems,
                  ctx: CaseContext, read_plant: Callable[[Node, Problems], Model | None] | None = None
                  ) -> dict[str, Any] | None:
    """The keys shared by all kinds; None when something is wrong (already reported).
    ``read_plant`` reads ``model`` (default :func:`read_model`; a kind may name its own plant)."""
    ok = True
    case_id = read_name(mapping["id"], problems) if "id" in mapping else None
    ok &= case_id is not None
    read_plant = read_plant if read_plant is not None else read_model
    model = read_plant(mapping["model"], problems) if "model" in mapping else None
    ok &= model is not None
    params = ctx.params
    if "params" in mapping and ctx.params is not None:
        params, _ = parse_params(mapping["params"], problems, ctx.params, allow_base=False,
                                 disc_wheels=ctx.disc_wheels)
    ok &= params is not None
    x0 = ctx.x0
    if "initial_state" in mapping and ctx.x0 is not None:
        x0 = parse_state(mapping["initial_state"], problems, ctx.x0)
    ok &= x0 is not None
    settings = ctx.settings
    if "integration" in mapping and ctx.settings is not None:
        settings = parse_settings(mapping["integration"], problems, ctx.settings)
    ok &= settings is not None
    if not ok or ctx.settings is None:
        return None
    return {"id": case_id, "model": model, "params": params, "x0": x0, "settings": settings}


def read_model(node: Node, problems: Problems) -> Model | None:
    """A model name: ``modified`` or ``conventional`` (or the paper's MM, CM; any case)."""
    name = read_string(node, problems)
    if name is None:
        return None
    try:
        return as_model(name)
    except ValueError:
        problems.add(node, node.path, f"must be modified or conventional (MM, CM), got {name!r}")
        return None


class CaseKind:
    """A kind of case. Subclasses set the class attributes and override the methods.

    Schema: :attr:`name` (the ``kind:`` value), :attr:`keys` (what a case adds to
    :data:`COMMON_CASE_KEYS`), :attr:`sections` (top-level sections it reads, with their
    parsers: their values reach :meth:`parse` in ``ctx.sections``), :meth:`parse`.
    Running: :meth:`run` (computes the whole :class:`CaseResult`). Output:
    :attr:`csv_columns` (after :data:`CSV_COLUMNS`) and :meth:`csv_values`, :meth:`summary`
    (extra ``summary.json`` entries), :meth:`describe` (one terminal line), :meth:`render`
    (the study page of a scenario whose cases are of this kind) and :attr:`figures` (its
    figure functions, for the Python API). Sweeps: the ``sweep_*``
    methods.

    A kind imports its report module (and so matplotlib, about 0.35 s) inside :meth:`render`,
    :attr:`figures` and :meth:`page_figures`, never at its top: a process that only parses
    and runs cases (the case engine of :mod:`twbr_cli.run.engine`) never loads it.
    """

    name: ClassVar[str]
    #: A ``model:`` value that selects this kind when a case has no ``kind:`` (e.g. ``mujoco``).
    model_name: ClassVar[str | None] = None
    #: The page of a scenario of mixed kinds is drawn by the kind of highest rank (ties: the default).
    page_rank: ClassVar[int] = 0
    #: Whether a case of this kind can be a sweep's base case (the ``sweep_*`` methods work).
    sweepable: ClassVar[bool] = True
    #: Whether a case of this kind is worth a worker process of its own in ``twbr run`` (its
    #: simulation a loop in Python, seconds a case: MuJoCo); a compiled case finishes sooner
    #: than a process forks and loads its kernels.
    runs_long: ClassVar[bool] = False
    keys: ClassVar[tuple[str, ...]] = ()
    sections: ClassVar[dict[str, Callable[[Node, Problems], Any]]] = {}
    csv_columns: ClassVar[tuple[str, ...]] = ()

    # ---- schema and running

    def parse(self, mapping: dict[str, Node], node: Node, problems: Problems, common: dict[str, Any],
              ctx: CaseContext) -> Case | None:
        raise NotImplementedError

    def run(self, case: Case) -> CaseResult:
        raise NotImplementedError

    def failed(self, case: Case, err: SimulationError, seconds: float) -> CaseResult:
        """The result of a case whose simulation failed: the run up to the failure (the
        initial state alone if the simulator kept nothing), no metrics, ``failure`` set."""
        traj = err.trajectory
        if traj is None or traj.t.size == 0:
            traj = Trajectory(t=np.zeros(1), states=np.asarray(case.x0, float)[:, None], model=case.model,
                              params=case.params)
        tau1 = traj.extra.get("tau1", case.tau[0])
        tau2 = traj.extra.get("tau2", case.tau[1])
        with np.errstate(all="ignore"):
            result = case_result(case, traj, seconds, tau1, tau2)
        t_fail = err.t_fail if err.t_fail is not None else float(traj.t[-1])
        result.failure = {"message": str(err), "t": float(t_fail)}
        return result

    def read_plant(self, node: Node, problems: Problems) -> Model | None:
        """The case's ``model`` (the plant): modified or conventional unless the kind says otherwise."""
        return read_model(node, problems)

    # ---- output

    def csv_values(self, result: CaseResult) -> list[np.ndarray]:
        """The columns :attr:`csv_columns` of ``result``, one array per column."""
        return [result.trajectory.extra[k] for k in self.csv_columns]

    def wheel_angles(self, result: CaseResult) -> tuple[np.ndarray, np.ndarray]:
        """The CSV's last columns ``phi1, phi2`` [rad]: each wheel's absolute rotation about the
        axle, zero at the start; by default from rolling (:func:`twbr_cli.sim.wheels.wheel_angles`),
        which is what the models assume."""
        return wheel_angles(result.t, result.states, result.trajectory.params)

    def summary(self, result: CaseResult) -> dict[str, Any]:
        """Entries this kind adds to the case's entry in ``summary.json``."""
        return {}

    def describe(self, result: CaseResult) -> str:
        raise NotImplementedError

    def render(self, result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> str:
        raise NotImplementedError

    def load_report(self) -> None:
        """Import this kind's report page (and matplotlib with it) ahead of :meth:`render`: the
        report writer does it while the cases run elsewhere (:func:`twbr_cli.run.scenario.run_scenario`'s
        ``meanwhile``). Nothing by default."""

    @property
    def figures(self) -> dict[str, Callable[[Any], Any]]:
        """The report page's figures by key: ``make(case results) -> matplotlib Figure``."""
        return {}

    def page_figures(self, result: ScenarioResult) -> dict[str, Callable[[], Any]]:
        """Figures of the study page this kind draws over *all* of ``result``'s cases, by key,
        each ``make() -> matplotlib Figure`` (the cross-check's comparisons of twbr's models
        with MuJoCo); for the Python API beside :attr:`figures`. None by default."""
        return {}

    # ---- sweeps (the case is a sweep's base case, with the varied keys applied)

    def sweep_key_problem(self, key: str) -> str | None:
        """``None`` if this kind has the kind-specific sweep key ``key`` (e.g. ``controller.*``)."""
        return f"the base case is {self.name.replace('_', ' ')}: it has no {key.partition('.')[0]}"

    def sweep_base_value(self, key: str, case: Case) -> Any:
        raise KeyError(key)

    def sweep_apply(self, case: Case, values: dict[str, Any]) -> Case:
        """``case`` with this kind's own varied keys set (values: scalars or ``(n,)`` arrays)."""
        return case

    def sweep_metric_names(self, path: str) -> tuple[str, ...]:
        raise NotImplementedError

    def sweep_period_problems(self, case: Case, path: str, t_end: float, dt: float,
                              samples: dict[str, np.ndarray]) -> list[tuple[str | None, str]]:
        """Why ``t_end`` does not suit this case's fixed steps, as ``(key path, message)``;
        a path of None is the key that set ``t_end``, named in the message as ``{what}``."""
        return []

    def sweep_single(self, case: Case, t_end: float, label: str) -> dict[str, float]:
        raise NotImplementedError

    def sweep_failed_row(self) -> dict[str, float]:
        """Metrics a failed single-path sample gets besides NaN (e.g. ``balanced = 0``)."""
        return {}

    def sweep_batch(self, case: Case, x0: np.ndarray, t_end: float, dt: float, substeps: int,
                    backend: str) -> Any:
        raise NotImplementedError

    def sweep_warm_up(self, case: Case, dt: float, backend: str) -> None:
        """Compile the batch kernels once, in this process, before workers fork."""

    def sweep_rk4_steps(self, case: Case, t_end: float, dt: float, substeps: int,
                        values: dict[str, np.ndarray]) -> int:
        """RK4 steps of the batch cases of ``values`` (a chunk's varied columns, a row a case),
        for the rate the terminal and the page show."""
        return int(round(t_end / dt)) * len(next(iter(values.values())))

    def sweep_scheme(self, case: Case, dt: float, substeps: int, varied: tuple[str, ...]) -> str:
        """The batch path's integration scheme, in words (the sweep page's outcome section);
        ``varied``: the sweep's varied keys."""
        return f"fixed-step RK4, h = {dt:g} s"

    def sweep_summary(self, table: dict[str, np.ndarray]) -> dict[str, Any]:
        """Entries this kind adds to a sweep's ``summary.json``."""
        return {}


def case_result(case: Case, traj: Trajectory, seconds: float, tau1: Any, tau2: Any) -> CaseResult:
    """The record every kind starts from: energies, drift and the ground's contact forces.

    ``tau1, tau2`` [N m] are the torques at the output samples (constants in open loop, the
    held torques in closed loop); the contact forces use the case model's own accelerations
    (:func:`twbr_cli.dynamics.contact.wheel_contact_forces`).
    """
    kinetic, potential = traj.kinetic, traj.potential
    forces = wheel_contact_forces(traj.states, traj.params, tau1, tau2, traj.model)
    return CaseResult(
        case=case, trajectory=traj, kinetic=kinetic, potential=potential, energy_series=kinetic + potential,
        energy=energy_summary(kinetic, potential), contact_forces=forces,
        contact=contact_summary(traj.t, forces), seconds=seconds,
    )


def whole_multiple(a: float, b: float) -> bool:
    """Whether ``a`` is a whole, positive number of ``b`` (to a relative 1e-6)."""
    return bool(whole_multiples(a, np.array([b]))[0])


def whole_multiples(a: float, b: np.ndarray) -> np.ndarray:
    """Whether ``a`` is a whole, positive number of each of ``b`` (to a relative 1e-6; a
    boolean array of ``b``'s shape): a sweep's rates, one a sample, checked at once."""
    n = a / np.asarray(b, dtype=float)
    whole = np.round(n)
    return (whole >= 1) & (np.abs(n - whole) <= 1e-6 * np.maximum(1.0, n))
