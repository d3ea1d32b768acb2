"""What a case or a sweep asks for, measured from the file before anything runs.

Each request is held to the bounds of :mod:`twbr_cli.schema.limits` and a request past one is
one ``FILE:LINE: key.path: message`` line naming the key that makes it large (the case's own
key if it sets it, else the top level's; a default is named by its path under the case):

- output samples ``t_end / sample_dt + 1`` (the CSV rows of a case);
- a closed loop's control samples ``t_end * rate_hz`` and RK4 steps ``* substeps``;
- an adaptive integrator's steps implied by ``max_step``: ``t_end / max_step``;
- a MuJoCo case's steps ``t_end / timestep``;
- turns of the fastest initial rotation, ``t_end * max(|theta_dot|, |gamma_dot|) / 2 pi``
  (an adaptive integrator needs steps per turn: ``gamma_dot0 = 1e10`` would run for hours);
- the state and parameters themselves: the initial energy ``E0`` and accelerations
  (:func:`twbr_cli.dynamics.models.speed_derivatives`, with the torques at ``t = 0``) must be
  finite numbers (speeds of 1e155 or masses of 1e-300 overflow them); past ``t = 0`` an
  overflow is the integrator's, reported as a failed case with its time.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..dynamics import models
from ..dynamics.state import Idx
from ..records import Case
from ..schema import limits
from ..schema.located import Node, Problems


def _given(holders: tuple[Node | None, ...], section: str, key: str) -> Node | None:
    """The node of ``section.key`` in the first holder (a case, then the top level) that sets it."""
    for holder in holders:
        mapping = holder.value if holder is not None and isinstance(holder.value, dict) else {}
        sec = mapping.get(section)
        if sec is not None and isinstance(sec.value, dict) and key in sec.value:
            return sec.value[key]
    return None


def _blame(problems: Problems, case_node: Node, top: Node, section: str, keys: tuple[str, ...],
           message: str, also: tuple[tuple[str, str], ...] = ()) -> None:
    """Report ``message`` at the first of ``keys`` (then of ``also``, more ``(section, key)``
    that enter the bound) the case itself sets, else the first the top level sets, else at the
    case: a case's own t_end of 3e6 s is named, not the top level's u it shares with others."""
    candidates = tuple((section, key) for key in keys) + also
    for holder in (case_node, top):
        for sec, key in candidates:
            node = _given((holder,), sec, key)
            if node is not None:
                problems.add(node, node.path, message)
                return
    problems.add(case_node, f"{case_node.path}.{section}.{keys[0]}", message)


def _check(problems: Problems, case_node: Node, top: Node, section: str, keys: tuple[str, ...],
           name: str, value: float, detail: str, also: tuple[tuple[str, str], ...] = ()) -> bool:
    why = limits.exceeds(name, value, detail)
    if why:
        _blame(problems, case_node, top, section, keys, why, also)
    return why is None


def check_case(case: Case, case_node: Node, top: Node, problems: Problems) -> None:
    """Every bound of one validated case (see the module docstring); one line per bound passed."""
    s = case.settings
    _check(problems, case_node, top, "integration", ("sample_dt", "t_end"), "samples",
           s.t_end / s.sample_dt + 1, f"t_end {s.t_end:g} s / sample_dt {s.sample_dt:g} s")
    if math.isfinite(s.max_step) and case.kind == "open_loop":
        _check(problems, case_node, top, "integration", ("max_step", "t_end"), "steps",
               s.t_end / s.max_step, f"t_end {s.t_end:g} s / max_step {s.max_step:g} s")
    rate = getattr(case.controller, "rate_hz", None)
    if rate is not None:
        n = s.t_end * float(rate)
        if _check(problems, case_node, top, "controller", ("rate_hz",), "control_samples", n,
                  f"t_end {s.t_end:g} s * rate_hz {float(rate):g}"):
            substeps = int(getattr(case.options, "substeps", 1) or 1)
            _check(problems, case_node, top, "controller", ("substeps", "rate_hz"), "steps", n * substeps,
                   f"t_end {s.t_end:g} s * rate_hz {float(rate):g} * substeps {substeps}")
    timestep = getattr(case.options, "timestep", None)
    if timestep is not None:
        _check(problems, case_node, top, "mujoco", ("timestep",), "steps", s.t_end / float(timestep),
               f"t_end {s.t_end:g} s / timestep {float(timestep):g} s")
    _check_state(case, case_node, top, problems)


def _torques_at_zero(case: Case) -> tuple[float, float]:
    drive = case.options if hasattr(case.options, "at") else getattr(case.options, "drive", None)
    if drive is not None and hasattr(drive, "at"):
        return tuple(float(v) for v in drive.at(0.0))  # type: ignore[return-value]
    return float(case.tau[0]), float(case.tau[1])


def _check_state(case: Case, case_node: Node, top: Node, problems: Problems) -> None:
    x0, p = np.asarray(case.x0, float), case.params
    tau1, tau2 = _torques_at_zero(case)
    with np.errstate(all="ignore"):
        energy = float(models.total_energy(x0, p))
        model = case.model if case.kind != "mujoco" else models.Model.MODIFIED
        acc = [float(a) for a in models.speed_derivatives(x0, p, tau1, tau2, model)]
    if not math.isfinite(energy):
        _blame(problems, case_node, top, "initial_state", ("u", "theta_dot", "gamma_dot"),
               f"the initial energy overflows (E0 = {energy:g} J): the speeds or the parameters "
               "are beyond what a float holds")
        return
    if not all(math.isfinite(a) for a in acc):
        names = ("udot", "theta_ddot", "gamma_ddot")
        bad = ", ".join(f"{n} = {a:g}" for n, a in zip(names, acc) if not math.isfinite(a))
        problems.add(case_node, case_node.path, f"the accelerations at t = 0 overflow ({bad}): the "
                     "torques, speeds or parameters are beyond what a float holds")
        return
    # How fast the state turns: the initial rates, and the rate an angular acceleration a reaches
    # within a radian, sqrt(|a|) (a huge coupling term turns the chassis that fast).
    rates = {"theta_dot": abs(x0[Idx.theta_dot]), "gamma_dot": abs(x0[Idx.gamma_dot]),
             "theta_ddot": math.sqrt(abs(acc[1])), "gamma_ddot": math.sqrt(abs(acc[2])),
             "udot": math.sqrt(abs(acc[0]) / p.r_w)}
    fastest = max(rates, key=lambda k: rates[k])
    turns = case.settings.t_end * rates[fastest] / (2 * math.pi)
    if fastest.endswith("_dot"):
        how, keys = f"|{fastest}| {rates[fastest]:g} rad/s", (fastest,)
    else:
        how = f"sqrt(|{fastest}| at t = 0) {rates[fastest]:g} rad/s"
        keys = ("u", "theta_dot", "gamma_dot")
    _check(problems, case_node, top, "initial_state", keys, "turns", turns,
           f"t_end {case.settings.t_end:g} s * {how} / 2 pi", also=(("integration", "t_end"),))


def check_sweep(problems: Problems, n_samples: int, where: Node, path: str) -> bool:
    """The number of samples of a sweep (before they are drawn or the grid is expanded)."""
    why = limits.exceeds("sweep_samples", n_samples)
    if why:
        problems.add(where, path, why)
    return why is None


def check_sweep_steps(problems: Problems, n_samples: int, steps_per_sample: float, where: Node,
                      path: str, detail: str) -> None:
    """The RK4 steps of a whole sweep (samples times each sample's steps) and of one sample."""
    why = limits.exceeds("steps", steps_per_sample, detail) or limits.exceeds(
        "sweep_steps", n_samples * steps_per_sample, f"{n_samples:,} samples * {steps_per_sample:,.0f} steps")
    if why:
        problems.add(where, path, why)


def sweep_steps_of(base: Case, t_end: float, dt: float, substeps: int, samples: dict[str, Any]) -> float:
    """RK4 steps of one batch sample (the largest over the samples when the rate is varied)."""
    rates = samples.get("controller.rate_hz")
    rate = getattr(base.controller, "rate_hz", None)
    if rate is not None:
        top_rate = float(np.max(rates)) if rates is not None and len(rates) else float(rate)
        return t_end * top_rate * substeps
    return t_end / dt
