"""The MuJoCo plant case kind (``model: mujoco``, or ``kind: mujoco``): the same robot, start
and torques simulated by MuJoCo (optional extra ``twbr[mujoco]``), whose wheels roll by
contact and may leave the ground; the run goes on after a lift-off.

Schema (beyond :data:`twbr_cli.kinds.base.COMMON_CASE_KEYS`; ``model`` must be ``mujoco``)::

    tau: [0, 0]              # optional motor torques (tau1 left, tau2 right) [N m]: two
                             # constants or {tau1: PROFILE, tau2: PROFILE}, as an open-loop
                             # case's (twbr_cli.kinds.torques); default: the top-level tau
    mujoco:                  # optional overrides of the top-level mujoco: section (MUJOCO_TABLE)
      timeconst: 0.0005

A profile is evaluated at the start of each MuJoCo time step and held over it.
``integration.t_end`` and ``sample_dt`` must be whole numbers of ``mujoco.timestep``
(``method``, ``rtol``, ``atol``, ``max_step`` are the solve_ivp cases' and unused here).
The trajectory CSV adds :data:`CSV_EXTRA`. mujoco is imported only when a case runs
(:mod:`twbr_cli.sim.mujoco_plant`); without it the run stops with one line, exit 2. A run
whose state goes non-finite is kept as a failed case (its samples up to the failure).
A scenario with a MuJoCo case gets the cross-check page
(:func:`twbr_cli.report.crosscheck.render_crosscheck`), which compares it with the scenario's
MM and CM cases of the same start.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np

from ..dynamics.contact import ContactForces
from ..dynamics.models import Model
from ..dynamics.state import N_STATE, Idx
from ..dynamics.torques import Drive
from ..errors import InputError
from ..records import Case, CaseResult, ScenarioResult
from ..schema.located import Node, Problems, join, read_int, read_mapping, read_number, read_string
from ..schema.reference import Key, names
from ..sim.metrics import energy_summary
from ..sim.mjcf import CONES, INTEGRATORS, MujocoSettings, inertia_problems
from ..sim.settings import SimulationError, Trajectory
from .base import CaseContext, CaseKind, whole_multiple
from .torques import read_tau

#: Columns a MuJoCo trajectory CSV adds after the common ones: the motor torques tau1, tau2
#: [N m] (those applied from the sample's time on), the ground's normal force on each wheel
#: N1, N2 [N, positive up] (``mj_contactForce``; the same names as the open-loop CSV's, there
#: from twbr's equations), the axle's roll [rad] (0 with both wheels down) and the axle
#: midpoint's height z [m] (r_w on the floor). No ``work`` column: MuJoCo's soft contact
#: dissipates, so the open-loop work-energy balance does not hold here.
CSV_EXTRA: tuple[str, ...] = ("tau1", "tau2", "N1", "N2", "roll", "z")

#: The model name that selects this kind.
MODEL_NAME = "mujoco"

_D = MujocoSettings()

#: ``mujoco:`` (top level: defaults of every MuJoCo case; ``cases[i].mujoco``: overrides).
MUJOCO_TABLE: tuple[Key, ...] = (
    Key("timestep", "number > 0", f"{_D.timestep:g}", "MuJoCo's fixed time step", unit="s"),
    Key("integrator", "string", _D.integrator, "MuJoCo's integrator", choices=INTEGRATORS),
    Key("friction", "number > 0", f"{_D.friction:g}", "sliding friction coefficient, wheel on floor"),
    Key("timeconst", "number > 0", f"{_D.timeconst:g}", "contact solref time constant (smaller: stiffer; "
        ">= 2 timestep)", unit="s"),
    Key("dampratio", "number > 0", f"{_D.dampratio:g}", "contact solref damping ratio (1: critical)"),
    Key("noslip_iterations", "whole number >= 0", f"{_D.noslip_iterations}", "iterations of MuJoCo's "
        "noslip solver (0: off)"),
    Key("cone", "string", _D.cone, "friction cone", choices=CONES),
    Key("lift_clearance", "number > 0", f"{_D.lift_clearance:g}", "a spell without normal force counts "
        "as a lift-off once it takes the wheel this far above the floor", unit="m"),
)

MUJOCO_KEYS: tuple[str, ...] = names(MUJOCO_TABLE)

#: The keys a MuJoCo case adds to :data:`twbr_cli.kinds.base.CASE_TABLE`.
MUJOCO_CASE_TABLE: tuple[Key, ...] = (
    Key("tau", "[tau1, tau2] or mapping", "[0, 0] or the top-level tau",
        "motor torques (tau1 left, tau2 right), as an open-loop case's: two constants, or {tau1: PROFILE, "
        "tau2: PROFILE} (evaluated at the start of each MuJoCo time step, held over it)", unit="N m"),
    Key("mujoco", "mapping", doc="overrides of the top-level mujoco: section, key by key"),
)


def parse_mujoco_mapping(node: Node, problems: Problems) -> dict[str, Any] | None:
    """A ``mujoco:`` mapping as ``{key: value}`` (only the keys given); None if wrong."""
    mapping = read_mapping(node, problems, MUJOCO_KEYS)
    if mapping is None:
        return None
    out: dict[str, Any] = {}
    ok = True
    for key, child in mapping.items():
        if key not in MUJOCO_KEYS:
            continue
        if key == "integrator":
            value: Any = read_string(child, problems, choices=INTEGRATORS)
        elif key == "cone":
            value = read_string(child, problems, choices=CONES)
        elif key == "noslip_iterations":
            value = read_int(child, problems, minimum=0)
        else:
            value = read_number(child, problems, positive=True)
        ok &= value is not None
        out[key] = value
    return out if ok else None


def read_plant(node: Node, problems: Problems) -> Model | None:
    """``model: mujoco``. The case's :class:`Model` is MM, the equations MuJoCo is held to (the
    summary writes ``"model": "mujoco"``)."""
    name = read_string(node, problems)
    if name is None:
        return None
    if name.strip().lower() != MODEL_NAME:
        problems.add(node, node.path, f"a MuJoCo case has model: mujoco, got {name!r}")
        return None
    return Model.MODIFIED


@dataclass(frozen=True)
class MujocoOptions:
    """A MuJoCo case's run options (``Case.options``): how MuJoCo simulates it, and its
    torque profiles (``None``: the constants ``Case.tau``)."""

    settings: MujocoSettings
    drive: Drive | None = None

    @property
    def timeconst(self) -> float:
        return self.settings.timeconst

    @property
    def timestep(self) -> float:
        return self.settings.timestep


def after_lift(run: Any, t_end: float) -> dict[str, Any]:
    """What the robot does after its first lift-off, classified from the run.

    ``outcome``: ``never lifts``; ``tips over`` (the axle's roll reaches :data:`TIP_ROLL`);
    ``recovers`` (both wheels carry load over the last :data:`SETTLE` s); ``rocks from wheel
    to wheel`` (wheels land and lift again, more than one lift-off in all); ``rides on one
    wheel`` (one lift-off, the wheel still up). ``keeps_turning``: the final |thetadot| exceeds
    :data:`TURNING`; ``lift_offs``, ``landings``: counts over both wheels.
    """
    lifts = [(times[0], w + 1) for w, times in enumerate(run.lift_times) if times]
    final_rate = float(run.states[Idx.theta_dot, -1])
    n_lifts = sum(len(times) for times in run.lift_times)
    out: dict[str, Any] = {"final_theta_dot": final_rate, "keeps_turning": abs(final_rate) > TURNING,
                           "max_abs_roll": float(np.max(np.abs(run.roll))), "lift_offs": n_lifts,
                           "landings": sum(len(times) for times in run.land_times)}
    if not lifts:
        return {"outcome": "never lifts", **out}
    t_lift, _ = min(lifts)
    after = run.t >= t_lift
    max_roll = float(np.max(np.abs(run.roll[after])))
    tail = run.t >= t_end - SETTLE
    down = bool(np.all(run.forces[0, 2, tail] > 0) and np.all(run.forces[1, 2, tail] > 0))
    if max_roll >= TIP_ROLL:
        outcome = "tips over"
    elif down:
        outcome = "recovers"
    elif n_lifts > 1:
        outcome = "rocks from wheel to wheel"
    else:
        outcome = "rides on one wheel"
    return {"outcome": outcome, **out, "max_abs_roll_after_lift": max_roll}


#: Roll of the axle [rad] at which the robot counts as tipped over (it lies on one wheel).
TIP_ROLL = 1.2
#: Both wheels loaded over this last stretch of the run [s]: the robot recovered.
SETTLE = 0.5
#: A final yaw rate above this [rad/s]: the robot keeps turning.
TURNING = 0.1


class Mujoco(CaseKind):
    """The robot in MuJoCo: rolling by contact, free to lift a wheel."""

    name: ClassVar[str] = "mujoco"
    keys: ClassVar[tuple[str, ...]] = names(MUJOCO_CASE_TABLE)
    sections: ClassVar[dict[str, Any]] = {"mujoco": parse_mujoco_mapping}
    csv_columns: ClassVar[tuple[str, ...]] = CSV_EXTRA
    page_rank: ClassVar[int] = 1
    sweepable: ClassVar[bool] = False
    runs_long: ClassVar[bool] = True  # a Python loop over MuJoCo steps: ~1.3 s per simulated 3 s
    model_name: ClassVar[str] = MODEL_NAME

    def read_plant(self, node: Node, problems: Problems) -> Model | None:
        return read_plant(node, problems)

    def parse(self, mapping: dict[str, Node], node: Node, problems: Problems, common: dict[str, Any] | None,
              ctx: CaseContext) -> Case | None:
        tau: Any = (0.0, 0.0)
        if "tau" in mapping:
            tau = read_tau(mapping["tau"], problems)
        elif "tau" in ctx.sections:  # the top-level default torques (the open-loop kind reads them)
            tau = ctx.sections["tau"]
        top = ctx.sections.get("mujoco", {})
        own = parse_mujoco_mapping(mapping["mujoco"], problems) if "mujoco" in mapping else {}
        if top is None or own is None or common is None or tau is None:
            return None
        try:
            ms = MujocoSettings(**{**top, **own})
        except ValueError as err:
            problems.add(node, join(node.path, "mujoco"), str(err))
            return None
        where = mapping.get("mujoco", node)
        for message in inertia_problems(common["params"]):
            problems.add(node, join(node.path, "params"), message)
            return None
        if ms.timeconst < 2 * ms.timestep:
            problems.add(where, join(node.path, "mujoco.timeconst"),
                         f"{ms.timeconst:g} s is below 2 timestep = {2 * ms.timestep:g} s (MuJoCo's contact "
                         "goes unstable)")
            return None
        settings = common["settings"]
        for key in ("t_end", "sample_dt"):
            if not whole_multiple(getattr(settings, key), ms.timestep):
                problems.add(node, join(node.path, f"integration.{key}"),
                             f"{getattr(settings, key):g} s is not a whole number of mujoco.timestep = "
                             f"{ms.timestep:g} s")
                return None
        drive = tau if isinstance(tau, Drive) else None
        constant = (0.0, 0.0) if drive is not None else (float(tau[0]), float(tau[1]))
        return Case(kind=self.name, tau=constant, options=MujocoOptions(ms, drive), line=node.line, **common)

    def run(self, case: Case) -> CaseResult:
        try:
            from ..sim import mujoco_plant
        except ImportError as err:
            raise InputError(f"case {case.id!r}: model: mujoco needs the mujoco package, which is not "
                             f"installed ({err}); install the extra: pip install 'twbr[mujoco]'") from None
        start = time.process_time()
        drive = case.options.drive
        run = mujoco_plant.simulate_mujoco(case.params, case.x0, case.settings, case.options.settings,
                                           case.tau, case.id, drive=drive.at if drive is not None else None)
        return self._result(case, run, time.process_time() - start)

    def failed(self, case: Case, err: SimulationError, seconds: float) -> CaseResult:
        """The samples MuJoCo kept before its state went non-finite (the start alone if none):
        normal forces and roll unknown (NaN) where nothing was kept."""
        run = getattr(err, "run", None)
        if run is None or run.t.size == 0:
            nan = np.full(1, np.nan)
            run = SimpleNamespace(t=np.zeros(1), states=np.asarray(case.x0, float).reshape(N_STATE, 1),
                                  roll=nan, z=nan, kinetic=nan, potential=nan,
                                  forces=np.full((2, 3, 1), np.nan), lift_times=([], []),
                                  land_times=([], []), steps=0)
        with np.errstate(all="ignore"):
            result = self._result(case, run, seconds)
        result.metrics["outcome"] = "simulation failed"
        t_fail = err.t_fail if err.t_fail is not None else float(run.t[-1])
        result.failure = {"message": str(err), "t": float(t_fail)}
        return result

    def wheel_angles(self, result: CaseResult) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's own wheel angles, not rolling's (a wheel may slip, or spin in the air):
        absolute rotation about the axle = hinge angle + the chassis' tilt gamma (both about
        +Y_3ch, ``R = R_z(theta) R_x(roll) R_y(gamma)``), zero at the start. While the wheels roll
        this equals the base class's rolling quadrature (held by tests/test_mujoco.py)."""
        hinges = result.trajectory.extra.get("hinges")
        if hinges is None:
            return super().wheel_angles(result)
        gamma = result.states[3] - result.states[3, 0]
        return hinges[0] - hinges[0, 0] + gamma, hinges[1] - hinges[1, 0] + gamma

    def _result(self, case: Case, run: Any, seconds: float) -> CaseResult:
        extra = {"roll": run.roll, "z": run.z}
        if getattr(run, "hinges", None) is not None:
            extra["hinges"] = run.hinges
        traj = Trajectory(t=run.t, states=run.states, model=case.model, params=case.params,
                          extra=extra, nfev=run.steps)
        drive = case.options.drive
        tau1, tau2 = drive(run.t) if drive is not None else (np.full(run.t.size, case.tau[0]),
                                                              np.full(run.t.size, case.tau[1]))
        f = run.forces
        theta = run.states[Idx.theta]
        head = np.array([np.cos(theta), np.sin(theta)])
        left = np.array([-np.sin(theta), np.cos(theta)])
        forces = ContactForces(N1=f[0, 2], N2=f[1, 2], F_x1=np.sum(f[0, :2] * head, axis=0),
                               F_x2=np.sum(f[1, :2] * head, axis=0),
                               F_y=np.sum((f[0, :2] + f[1, :2]) * left, axis=0))
        traj.extra.update({"tau1": np.asarray(tau1, float), "tau2": np.asarray(tau2, float),
                           "N1": forces.N1, "N2": forces.N2})
        lifts = [(times[0], w + 1) for w, times in enumerate(run.lift_times) if times]
        first = min(lifts) if lifts else (None, None)
        total = forces.N1 + forces.N2
        pushing = (forces.N1 > 0) & (forces.N2 > 0)
        friction = np.hypot(forces.F_x1 + forces.F_x2, forces.F_y)
        contact = {
            "min_N1": float(np.min(forces.N1)), "min_N2": float(np.min(forces.N2)),
            "first_lift_time": first[0], "first_lift_wheel": first[1],
            "max_friction_ratio": float(np.max(friction[pushing] / total[pushing])) if np.any(pushing)
            else float("nan"),
            "lift_times": {"1": list(run.lift_times[0]), "2": list(run.lift_times[1])},
            "land_times": {"1": list(run.land_times[0]), "2": list(run.land_times[1])},
        }
        result = CaseResult(case=case, trajectory=traj, kinetic=run.kinetic, potential=run.potential,
                            energy_series=run.kinetic + run.potential,
                            energy=energy_summary(run.kinetic, run.potential), contact_forces=forces,
                            contact=contact, seconds=seconds)
        result.metrics = after_lift(run, case.settings.t_end)
        return result

    def summary(self, result: CaseResult) -> dict[str, Any]:
        drive = result.case.options.drive
        return {"model": MODEL_NAME, "mujoco": result.case.options.settings.as_dict(),
                "steps": result.trajectory.nfev, **({"tau": drive.as_dict()} if drive is not None else {})}

    def describe(self, result: CaseResult) -> str:
        k = result.contact
        lift = ("no wheel leaves the ground" if k["first_lift_time"] is None else
                f"wheel {k['first_lift_wheel']} leaves the ground at {k['first_lift_time']:.4f} s")
        return (f"{result.case_id:<12} MuJoCo  timeconst {result.case.options.timeconst:g} s: {lift}; "
                f"after: {result.metrics['outcome']}")

    def load_report(self) -> None:
        from ..report import crosscheck  # noqa: F401

    def render(self, result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> str:
        from ..report.crosscheck import render_crosscheck

        return render_crosscheck(result)

    def page_figures(self, result: ScenarioResult) -> dict[str, Callable[[], Any]]:
        from ..report.crosscheck import start_figures

        return start_figures(result)

    def torque_words(self, case: Case) -> list[str]:
        """The case's torques in words."""
        if case.options.drive is not None:
            return case.options.drive.describe()
        return [f"tau1 = {case.tau[0]:.6g} N m", f"tau2 = {case.tau[1]:.6g} N m"]



MUJOCO = Mujoco()

