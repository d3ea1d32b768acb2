"""The closed-loop case kind (``kind: closed_loop``): a controller law, the paper's sliding-mode
controller (:mod:`twbr_cli.control.sliding_mode`, the default) or an LQR
(:mod:`twbr_cli.control.lqr`), on a plant (``model``), run as one digital loop
(:func:`twbr_cli.sim.closed_loop.simulate_closed_loop`), with its metrics and checks.

Schema (beyond :data:`twbr_cli.kinds.base.COMMON_CASE_KEYS`): ``controller`` (overrides,
key by key, of the optional top-level ``controller:`` section; ``gains`` merge gain by gain;
a top-level key of the other law is ignored, a case's own is refused) and ``checks``::

    controller:                      # here or top level (Sect. 3.4 values shown)
      law: sliding_mode              # sliding_mode | lqr
      model: modified                # the controller's own model: modified | conventional
      params: {h: 0.22}              # the controller's parameters: overrides of the plant's
      gains: {k1: 2, k2: 4, k3: 0.4, k4: 0.2, k5: 0.4, k6: 0.2, c1: 0.4, c2: 0.4, c3: 0.4}
      rate_hz: 1000                  # control rate, zero-order hold
      boundary_layer: null           # null: sgn as printed; phi > 0: sat(s/phi)
      torque_limit: null             # per-wheel |tau_i| bound [N m]; null: none
      theta_dot_d: 1                 # reference yaw rate [rad/s]
      gamma_d: 0                     # reference tilt [rad]
      plant_integrator: rk4          # plant between samples: rk4 | solve_ivp (integration.*)
      substeps: 1                    # RK4 steps per control period
      # law: lqr reads q, r, design, about, u_d instead of gains and boundary_layer:
      q: [1, 100, 100, 1, 100, 1]    # weights of (xi, theta, gamma, u, theta_dot, gamma_dot) errors
      r: [0.04, 0.04]                # weights of (tau1, tau2); either may be a full matrix
      design: continuous             # continuous | discrete (ZOH model at rate_hz)
      about: turn                    # linearise about: upright | turn (the reference's steady turn)
      u_d: 0                         # reference forward speed [m/s]
    checks:                          # optional; each one declared is checked (exit 1 if not)
      balanced: true                 # |gamma(t_end)| < 0.01 rad expected (or false)
      tracks: true                   # max |thetadot - thetadot_d| after 5 s < tracking_tolerance
      tracking_tolerance: 0.1        # [rad/s]
      work_energy_tolerance: 1.0e-6  # bound on max |E - E0 - W| [J]

``integration.t_end`` and ``sample_dt`` must be whole numbers of control periods. The
trajectory CSV adds :data:`CSV_EXTRA`; the page is
:func:`twbr_cli.report.closed_loop.render_closed_loop`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..control import linearize as lin
from ..control.lqr import DEFAULT_Q, DEFAULT_R, DESIGNS, LqrConfig, weight_problems
from ..control.sliding_mode import GAIN_KEYS, ControllerConfig, Gains
from ..dynamics import models
from ..dynamics.models import Model
from ..dynamics.params import PARAM_KEYS
from ..dynamics.state import STATE_LABELS
from ..errors import InputError
from ..records import Case, CaseResult, ScenarioResult
from ..schema.located import (
    Node,
    Problems,
    describe,
    join,
    read_bool,
    read_list,
    read_mapping,
    read_number,
    read_string,
)
from ..schema.reference import Key, names
from ..sim import batch
from ..sim.closed_loop import control_grid, simulate_closed_loop
from ..sim.metrics import METRIC_KEYS, OUTCOMES, TRACKING_FROM, closed_loop_metrics
from .base import (
    CaseContext,
    CaseKind,
    case_result,
    parse_params,
    read_model,
    whole_multiple,
    whole_multiples,
)

#: Columns a closed-loop trajectory CSV adds after the common ones: the held torques [N m],
#: the sliding variables (s1 [m/s], s2, s3 [rad/s]), the motor work W and E - E0 - W [J].
CSV_EXTRA: tuple[str, ...] = ("tau1", "tau2", "s1", "s2", "s3", "work", "work_energy_residual")

PLANT_INTEGRATORS: tuple[str, ...] = ("rk4", "solve_ivp")

_CONFIG_DEFAULTS = {f.name: f.default for f in dataclasses.fields(ControllerConfig)}

#: The controller laws a closed-loop case can run (``controller.law``).
LAWS: tuple[str, ...] = ("sliding_mode", "lqr")

#: Keys only one law reads: in a case's own ``controller:`` the other law refuses them; in the
#: top-level defaults they are ignored by the law that does not use them.
LAW_KEYS: dict[str, tuple[str, ...]] = {
    "sliding_mode": ("gains", "boundary_layer"),
    "lqr": ("q", "r", "design", "about", "u_d"),
}

_LQR_DEFAULTS = {f.name: f.default for f in dataclasses.fields(LqrConfig)}

#: A ``controller:`` mapping (top-level defaults and per-case overrides, merged key by key).
CONTROLLER_TABLE: tuple[Key, ...] = (
    Key("law", "string", "sliding_mode", "the control law: the paper's sliding-mode controller or an LQR "
        "(control/lqr.py)", choices=LAWS),
    Key("model", "string", doc="the controller's own model: modified or conventional (here or at the "
        "top level)", required=True),
    Key("params", "mapping", doc="the controller's parameters: overrides of the plant's (keys of params)"),
    Key("gains", "mapping", "Sect. 3.4", "sliding_mode: gains k1..k6, c1..c3 (>= 0); merged gain by gain"),
    Key("rate_hz", "number > 0", f"{_CONFIG_DEFAULTS['rate_hz']:g}", "control rate, zero-order hold",
        unit="Hz"),
    Key("boundary_layer", "number > 0 or null", "null", "sliding_mode: null: sgn as printed; phi > 0: "
        "sat(s/phi)"),
    Key("torque_limit", "number > 0 or null", "null", "per-wheel bound on |tau_i|; null: none", unit="N m"),
    Key("theta_dot_d", "number", f"{_CONFIG_DEFAULTS['theta_dot_d']:g}", "reference yaw rate", unit="rad/s"),
    Key("gamma_d", "number", f"{_CONFIG_DEFAULTS['gamma_d']:g}", "reference tilt (lqr: must be 0)",
        unit="rad"),
    Key("q", "list", " ".join(f"{v:g}" for v in DEFAULT_Q), "lqr: state weight, 6 numbers (the diagonal) "
        "or a 6x6 symmetric positive semi-definite matrix over (xi, theta, gamma, u, theta_dot, gamma_dot) "
        "errors, SI units"),
    Key("r", "list", " ".join(f"{v:g}" for v in DEFAULT_R), "lqr: torque weight, 2 numbers (the diagonal) "
        "or a 2x2 symmetric positive definite matrix over (tau1, tau2)"),
    Key("design", "string", _LQR_DEFAULTS["design"], "lqr: gains from the continuous Riccati equation or "
        "the discrete one on the zero-order-hold model at rate_hz", choices=DESIGNS),
    Key("about", "string", _LQR_DEFAULTS["about"], "lqr: linearise about the upright at rest or the "
        "reference's steady turn (u_d, theta_dot_d)", choices=lin.ABOUT),
    Key("u_d", "number", f"{_LQR_DEFAULTS['u_d']:g}", "lqr: reference forward speed (xi_d = u_d t)",
        unit="m/s"),
    Key("plant_integrator", "string", "rk4", "the plant between samples (solve_ivp uses integration.*)",
        choices=PLANT_INTEGRATORS),
    Key("substeps", "whole number >= 1", "1", "RK4 steps per control period"),
)

#: Keys of a ``controller:`` mapping (top-level defaults and per-case overrides).
CONTROLLER_KEYS: tuple[str, ...] = names(CONTROLLER_TABLE)

#: ``controller.gains`` (paper Sect. 3.4 defaults).
GAINS_TABLE: tuple[Key, ...] = tuple(
    Key(k, "number >= 0", f"{getattr(Gains(), k):g}", "sliding-mode gain") for k in GAIN_KEYS)

#: ``checks:`` of a closed-loop case; each one declared is checked (exit 1 if not).
CHECKS_TABLE: tuple[Key, ...] = (
    Key("balanced", "boolean", doc="whether |gamma(t_end)| < 0.01 rad is expected"),
    Key("tracks", "boolean", doc="whether max |thetadot - thetadot_d| after 5 s < tracking_tolerance is "
        "expected (needs integration.t_end > 5)"),
    Key("tracking_tolerance", "number > 0", "0.1", "bound of the tracking error", unit="rad/s"),
    Key("work_energy_tolerance", "number > 0", doc="bound on max |E - E0 - W| (W: the motors' work)",
        unit="J"),
)

CLOSED_LOOP_CHECK_KEYS: tuple[str, ...] = names(CHECKS_TABLE)

#: The keys a closed-loop case adds to :data:`twbr_cli.kinds.base.CASE_TABLE`.
CLOSED_LOOP_TABLE: tuple[Key, ...] = (
    Key("controller", "mapping", doc="overrides of the top-level controller: (keys below)"),
    Key("checks", "mapping", doc="what the run must show (keys below)"),
)

#: Open-loop keys a closed-loop case accepts only to refuse them with a pointed message.
REFUSED_OPEN_LOOP_KEYS: tuple[str, ...] = ("expect", "tolerance")


@dataclass(frozen=True)
class ClosedLoopChecks:
    """Declared checks of a closed-loop case (``None``: not checked).

    ``balanced``: whether ``|gamma(t_end)| < 0.01 rad`` is expected; ``tracks``: whether
    ``max |thetadot - thetadot_d|`` after 5 s is expected below ``tracking_tolerance`` [rad/s];
    ``work_energy_tolerance``: bound on ``max |E - E0 - W|`` [J].
    """

    balanced: bool | None = None
    tracks: bool | None = None
    tracking_tolerance: float = 0.1
    work_energy_tolerance: float | None = None

    def check(self, metrics: dict[str, Any]) -> list[tuple[bool, str]]:
        """``[(passed, one-line explanation)]`` for each declared check."""
        out: list[tuple[bool, str]] = []
        if self.balanced is not None:
            ok = bool(metrics["balanced"]) == self.balanced
            out.append((ok, f"balanced expected {self.balanced}: "
                            f"final |gamma| = {metrics['final_abs_gamma']:.2e} rad"))
        if self.tracks is not None:
            err = metrics["max_abs_theta_dot_error"]
            tracked = bool(err < self.tracking_tolerance)
            rel = "<" if tracked else ">="
            out.append((tracked == self.tracks, f"tracks expected {self.tracks}: "
                        f"max |thetadot - thetadot_d| after 5 s "
                        f"= {err:.3g} rad/s {rel} {self.tracking_tolerance:g}"))
        if self.work_energy_tolerance is not None:
            res = metrics["work_energy_residual"]
            ok = bool(res <= self.work_energy_tolerance)
            rel = "<=" if ok else ">"
            out.append((ok, f"work-energy residual {res:.2e} J {rel} {self.work_energy_tolerance:.1e} J"))
        return out


@dataclass(frozen=True)
class ClosedLoopOptions:
    """How a closed-loop case integrates its plant (:attr:`Case.options`)."""

    plant_integrator: str = "rk4"  # the plant between samples: rk4 | solve_ivp
    substeps: int = 1              # RK4 steps per control period


def _parse_controller_mapping(node: Node, problems: Problems) -> dict[str, Any] | None:
    """A ``controller:`` mapping as raw validated values (merged later: case over top level)."""
    mapping = read_mapping(node, problems, CONTROLLER_KEYS)
    if mapping is None:
        return None
    out: dict[str, Any] = {}
    ok = True
    for key, child in mapping.items():
        if key == "model":
            model = read_model(child, problems)
            ok &= model is not None
            out[key] = model
        elif key in ("law", "design", "about"):
            choices = {"law": LAWS, "design": DESIGNS, "about": lin.ABOUT}[key]
            out[key] = read_string(child, problems, choices=choices)
            ok &= out[key] is not None
        elif key in ("q", "r"):
            out[key] = _read_weight(child, problems, lin.N_LIN if key == "q" else 2)
            ok &= out[key] is not None
        elif key == "params":
            out[key] = child  # parsed against the case's plant parameters
        elif key == "gains":
            gains = read_mapping(child, problems, GAIN_KEYS)
            if gains is None:
                ok = False
                continue
            values = {k: read_number(v, problems) for k, v in gains.items() if k in GAIN_KEYS}
            for k, v in values.items():
                if v is not None and v < 0:
                    problems.add(gains[k], gains[k].path, f"must be non-negative, got {v:g}")
                    values[k] = None
            ok &= all(v is not None for v in values.values())
            out[key] = values
        elif key in ("boundary_layer", "torque_limit"):
            out[key] = None if child.value is None else read_number(child, problems, positive=True)
            ok &= child.value is None or out[key] is not None
        elif key == "rate_hz":
            out[key] = read_number(child, problems, positive=True)
            ok &= out[key] is not None
        elif key in ("theta_dot_d", "gamma_d", "u_d"):
            out[key] = read_number(child, problems)
            ok &= out[key] is not None
        elif key == "plant_integrator":
            out[key] = read_string(child, problems, choices=PLANT_INTEGRATORS)
            ok &= out[key] is not None
        elif key == "substeps":
            value = child.value
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                problems.add(child, child.path, f"must be a positive whole number, got {describe(value)}")
                ok = False
            out[key] = value
    return out if ok else None


def _read_weight(node: Node, problems: Problems, n: int) -> Any:
    """An LQR weight: ``n`` numbers (the diagonal) or ``n`` rows of ``n`` numbers, validated
    (shape, symmetric, semi-definite for q, definite for r) with one line per problem."""
    what = f"{n} numbers (the diagonal) or a {n}x{n} matrix (a list of {n} rows)"
    items = read_list(node, problems, length=n, what=what)
    if items is None:
        return None
    if all(isinstance(i.value, list) for i in items):
        rows = [read_list(i, problems, length=n, what=f"a row of {n} numbers") for i in items]
        if any(r is None for r in rows):
            return None
        value = [[read_number(v, problems) for v in row] for row in rows]
        if any(v is None for row in value for v in row):
            return None
    else:
        value = [read_number(i, problems) for i in items]
        if any(v is None for v in value):
            return None
    found = weight_problems(value if n == lin.N_LIN else np.eye(lin.N_LIN), value if n == 2 else np.eye(2))
    for _key, message in found:
        problems.add(node, node.path, message)
    return None if found else value


def _parse_closed_loop_checks(node: Node, problems: Problems) -> ClosedLoopChecks | None:
    mapping = read_mapping(node, problems, CLOSED_LOOP_CHECK_KEYS)
    if mapping is None:
        return None
    kwargs: dict[str, Any] = {}
    ok = True
    for key, child in mapping.items():
        if key in ("balanced", "tracks"):
            kwargs[key] = read_bool(child, problems)
        elif key in ("tracking_tolerance", "work_energy_tolerance"):
            kwargs[key] = read_number(child, problems, positive=True)
        else:
            continue
        ok &= kwargs[key] is not None
    return ClosedLoopChecks(**kwargs) if ok else None


def _parse_closed_loop(
    mapping: dict[str, Node], node: Node, problems: Problems, common: dict[str, Any] | None, ctx: CaseContext
) -> Case | None:
    """A ``kind: closed_loop`` case: ``model`` is the plant's; ``controller`` merges over the
    top-level ``controller:`` section; ``checks`` declares what the run must show."""
    for key in ("expect", "tolerance"):
        if key in mapping:
            problems.add(mapping[key], mapping[key].path,
                         "open-loop energy check; a closed-loop case declares checks: {balanced, tracks, "
                         "tracking_tolerance, work_energy_tolerance}")
    top = ctx.sections.get("controller", {})
    case_ctl = _parse_controller_mapping(mapping["controller"], problems) if "controller" in mapping else {}
    checks = ClosedLoopChecks()
    if "checks" in mapping:
        checks = _parse_closed_loop_checks(mapping["checks"], problems)
    if top is None or case_ctl is None or checks is None or common is None:
        return None
    if checks.tracks is not None and common["settings"].t_end <= TRACKING_FROM:
        problems.add(mapping["checks"], join(mapping["checks"].path, "tracks"),
                     f"tracking is measured after {TRACKING_FROM:g} s: "
                     f"needs integration.t_end > {TRACKING_FROM:g}")
        return None
    law = case_ctl.get("law", top.get("law", "sliding_mode"))
    for other, keys in LAW_KEYS.items():
        for key in keys if other != law else ():
            if key in case_ctl:
                problems.add(mapping["controller"], join(mapping["controller"].path, key),
                             f"{'an' if other == 'lqr' else 'a'} {other} option; this case's controller "
                             f"law is {law}")
                return None
    top = {k: v for k, v in top.items() if not any(k in keys for o, keys in LAW_KEYS.items() if o != law)}
    merged = {**top, **case_ctl}
    if law == "sliding_mode":
        merged["gains"] = {**top.get("gains", {}), **case_ctl.get("gains", {})}
    if merged.get("model") is None:
        problems.add(node, join(node.path, "controller.model"),
                     "missing (the controller's model: modified or conventional; here or in the "
                     "top-level controller:)")
        return None
    ctl_params = common["params"]
    for source in (top, case_ctl):  # top-level controller params first, then the case's
        if "params" in source:
            ctl_params, _ = parse_params(source["params"], problems, ctl_params, allow_base=False,
                                         disc_wheels=ctx.disc_wheels)
            if ctl_params is None:
                return None
    try:
        if law == "lqr":
            kwargs = {k: merged[k] for k in ("rate_hz", "torque_limit", "theta_dot_d", "gamma_d", "q", "r",
                                              "design", "about", "u_d") if k in merged}
            config: ControllerConfig | LqrConfig = LqrConfig(model=merged["model"], params=ctl_params,
                                                             **kwargs)
            config.gain  # noqa: B018 - designed now, so a Riccati failure is an input error
        else:
            kwargs = {k: merged[k] for k in ("rate_hz", "boundary_layer", "torque_limit", "theta_dot_d",
                                              "gamma_d") if k in merged}
            config = ControllerConfig(model=merged["model"], params=ctl_params,
                                      gains=Gains(**merged["gains"]), **kwargs)
        control_grid(common["settings"], config)
    except ValueError as err:
        problems.add(node, node.path, str(err))
        return None
    options = ClosedLoopOptions(plant_integrator=merged.get("plant_integrator", "rk4"),
                                substeps=int(merged.get("substeps", 1)))
    return Case(kind="closed_loop", controller=config, checks=checks, options=options,
                line=node.line, **common)


class ClosedLoop(CaseKind):
    """Sliding-mode path tracking on a plant, sampled at ``rate_hz`` with zero-order hold."""

    name: ClassVar[str] = "closed_loop"
    keys: ClassVar[tuple[str, ...]] = names(CLOSED_LOOP_TABLE) + REFUSED_OPEN_LOOP_KEYS
    sections: ClassVar[dict[str, Any]] = {"controller": _parse_controller_mapping}
    csv_columns: ClassVar[tuple[str, ...]] = CSV_EXTRA

    def parse(self, mapping: dict[str, Node], node: Node, problems: Problems, common: dict[str, Any] | None,
              ctx: CaseContext) -> Case | None:
        return _parse_closed_loop(mapping, node, problems, common, ctx)

    def run(self, case: Case) -> CaseResult:
        options = case.options
        start = time.process_time()
        traj = simulate_closed_loop(case.model, case.params, case.x0, case.controller, case.settings,
                                    label=case.id, integrator=options.plant_integrator,
                                    substeps=options.substeps)
        seconds = time.process_time() - start
        result = case_result(case, traj, seconds, traj.extra["tau1"], traj.extra["tau2"])
        result.metrics = closed_loop_metrics(traj, case.controller)
        result.checks.extend(case.checks.check(result.metrics))
        return result

    def failed(self, case: Case, err: Any, seconds: float) -> CaseResult:
        result = super().failed(case, err, seconds)
        # a run cut short has no final tilt, tracking or outcome to measure: every metric n/a
        result.metrics = {k: float("nan") for k in METRIC_KEYS}
        return result

    def summary(self, result: CaseResult) -> dict[str, Any]:
        from ..report.closed_loop import controller_rows

        case = result.case
        return {"controller_model": case.controller.model.value,
                "controller": controller_rows(case.controller),
                "plant_integrator": {"method": case.options.plant_integrator,
                                     "substeps": case.options.substeps}}

    def describe(self, result: CaseResult) -> str:
        m = result.metrics
        ctl = result.case.controller
        law = "LQR on " if ctl.law == "lqr" else ""
        tracking, t_end = m["max_abs_theta_dot_error"], result.case.settings.t_end
        tracked = (f"= {tracking:.3g} rad/s" if math.isfinite(tracking) or t_end > TRACKING_FROM
                   else f"not measured (t_end {t_end:g} s)")
        return (f"{result.case_id:<12} plant {result.model.short}, controller {law}"
                f"{ctl.model.short}  "
                f"final |gamma| = {m['final_abs_gamma']:.2e} rad, "
                f"max |thetadot - thetadot_d| after {TRACKING_FROM:g} s {tracked}, "
                f"work-energy residual = {m['work_energy_residual']:.2e} J")

    def load_report(self) -> None:
        from ..report import closed_loop  # noqa: F401

    def render(self, result: ScenarioResult, paper_rows: list[dict[str, Any]]) -> str:
        from ..report.closed_loop import render_closed_loop

        return render_closed_loop(result, paper_rows)

    @property
    def figures(self) -> dict[str, Any]:
        from ..report.closed_loop import FIGURES

        return FIGURES

    # ---- sweeps

    def sweep_key_problem(self, key: str) -> str | None:
        head, _, rest = key.partition(".")
        if head != "controller":
            return super().sweep_key_problem(key)
        sub, _, leaf = rest.partition(".")
        if sub == "params":
            return None if leaf in PARAM_KEYS else f"unknown parameter {leaf!r}"
        if sub == "gains":
            if leaf in _GAIN_FIELDS:
                return None
            return f"unknown gain {leaf!r} (one of {', '.join(_GAIN_FIELDS)})"
        if rest in _CONTROLLER_FIELDS and rest not in ("params", "gains"):
            return None
        return f"unknown controller field {rest!r}"

    def sweep_base_value(self, key: str, case: Case) -> Any:
        sub, _, leaf = key.partition(".")[2].partition(".")
        if sub == "params":
            return getattr(case.controller.params, leaf)
        if sub == "gains":
            return getattr(case.controller.gains, leaf)
        value = getattr(case.controller, key.partition(".")[2])
        return value.value if isinstance(value, Model) else value

    def sweep_apply(self, case: Case, values: dict[str, Any]) -> Case:
        controller = case.controller
        cp = {k.split(".", 2)[2]: v for k, v in values.items() if k.startswith("controller.params.")}
        cg = {k.split(".", 2)[2]: v for k, v in values.items() if k.startswith("controller.gains.")}
        co = {k.partition(".")[2]: v for k, v in values.items()
              if k.startswith("controller.") and k.count(".") == 1}
        if "model" in co:
            co["model"] = models.as_model(co["model"]) if isinstance(co["model"], str) else co["model"]
        fields = {f.name for f in dataclasses.fields(controller)}
        foreign = sorted(k for k in list(co) + (["gains"] if cg else []) if k not in fields)
        if foreign:
            raise InputError(f"controller.{foreign[0]}: not an option of the base case's {controller.law} "
                             "controller")
        changes = dict(co)
        if cp:
            changes["params"] = controller.params.replace(**cp)
        if cg:
            changes["gains"] = dataclasses.replace(controller.gains, **cg)
        if not changes:
            return case
        return dataclasses.replace(case, controller=dataclasses.replace(controller, **changes))

    def sweep_metric_names(self, path: str) -> tuple[str, ...]:
        return tuple(METRIC_KEYS) if path == "single" else batch.CLOSED_LOOP_METRICS

    def sweep_period_problems(self, case: Case, path: str, t_end: float, dt: float,
                              samples: dict[str, np.ndarray]) -> list[tuple[str | None, str]]:
        if _RATE in samples:
            return _varied_rate_problems(case, path, t_end, np.asarray(samples[_RATE], float))
        rate = float(case.controller.rate_hz)
        if not whole_multiple(t_end, 1.0 / rate):
            return [(None, f"{{what}} = {t_end:g} s is not a whole number of control periods at {rate:g} Hz")]
        if path == "single" and not whole_multiple(case.settings.sample_dt, 1.0 / rate):
            return [("base", f"the output interval {case.settings.sample_dt:g} s is not a whole number of "
                             f"control periods at {rate:g} Hz")]
        return []

    def sweep_single(self, case: Case, t_end: float, label: str) -> dict[str, float]:
        settings = dataclasses.replace(case.settings, t_end=t_end)
        traj = simulate_closed_loop(case.model, case.params, case.x0, case.controller, settings, label=label)
        out = {k: float(v) for k, v in closed_loop_metrics(traj, case.controller).items()}
        out.update({f"final_{s}": float(traj.final_state[i]) for i, s in enumerate(STATE_LABELS)})
        return out

    def sweep_failed_row(self) -> dict[str, float]:
        return {"balanced": 0.0, "outcome": 0.0}  # as the batch path: a diverged case is lost

    def sweep_batch(self, case: Case, x0: np.ndarray, t_end: float, dt: float, substeps: int,
                    backend: str) -> Any:
        return batch.simulate_closed_loop_batch(case.model, case.params, x0, case.controller, t_end,
                                                substeps, backend)

    def sweep_warm_up(self, case: Case, dt: float, backend: str) -> None:
        batch.simulate_closed_loop_batch(case.model, case.params, case.x0[:, None], case.controller,
                                         2.0 / float(case.controller.rate_hz), 1, backend)

    def sweep_rk4_steps(self, case: Case, t_end: float, dt: float, substeps: int,
                        values: dict[str, np.ndarray]) -> int:
        n = len(next(iter(values.values())))
        rates = np.asarray(values.get(_RATE, np.full(n, float(case.controller.rate_hz))), float)
        return int(np.sum(np.round(t_end * rates))) * substeps

    def sweep_scheme(self, case: Case, dt: float, substeps: int, varied: tuple[str, ...]) -> str:
        steps = f"{substeps} step{'s' if substeps != 1 else ''}"
        if _RATE in varied:
            return f"fixed-step RK4, {steps} per control period (1/rate_hz, varied), torques held"
        period = 1.0 / float(case.controller.rate_hz)
        return (f"fixed-step RK4, {steps} of h = {period / substeps:g} s per control period of {period:g} s, "
                "torques held")

    def sweep_summary(self, table: dict[str, np.ndarray]) -> dict[str, Any]:
        if "outcome" not in table:
            return {}
        return {"outcomes": {name: int(np.sum(table["outcome"] == i)) for i, name in enumerate(OUTCOMES)}}


#: Controller fields a sweep can vary, of either law (a field of the other law than the base
#: case's is refused when applied); LQR's weight matrices are not swept.
_CONTROLLER_FIELDS = tuple(dict.fromkeys(
    [f.name for f in dataclasses.fields(ControllerConfig)]
    + [f.name for f in dataclasses.fields(LqrConfig) if f.name not in ("q", "r", "design", "about")]))
_GAIN_FIELDS = tuple(f.name for f in dataclasses.fields(Gains))

def _varied_rate_problems(case: Case, path: str, t_end: float, rates: np.ndarray) -> list[tuple[str, str]]:
    """:meth:`ClosedLoop.sweep_period_problems` of a sweep that varies the rate: each kind of
    problem once, at the rate's key, with how many samples have it and a rate or two of them
    (random rates all differ: a line a sample was hundreds of lines, at the t_end key)."""
    def at(bad: np.ndarray) -> str:
        shown = np.unique(rates[bad])
        count = f"{int(np.sum(bad))} of {rates.size} samples"
        if shown.size == 1:
            return f"{shown[0]:g} Hz ({count})"
        return f"the rates of {count} (e.g. {shown[0]:g} Hz, {shown[1]:g} Hz)"

    out: list[tuple[str, str]] = []
    positive = np.isfinite(rates) & (rates > 0)  # (the others: the controller's own line, at load)
    with np.errstate(divide="ignore", invalid="ignore"):
        periods = positive & ~whole_multiples(t_end, 1.0 / rates)
        samples = positive & ~periods & ~whole_multiples(case.settings.sample_dt, 1.0 / rates)
    if np.any(periods):
        out.append((_RATE, f"{{what}} = {t_end:g} s is not a whole number of control periods "
                           f"at {at(periods)}"))
    if path == "single" and np.any(samples):
        out.append((_RATE, f"the output interval {case.settings.sample_dt:g} s is not a whole number of "
                           f"control periods at {at(samples)}"))
    return out


CLOSED_LOOP = ClosedLoop()
#: The sweep key of the control rate (the closed loop's step count and period depend on it).
_RATE = "controller.rate_hz"
