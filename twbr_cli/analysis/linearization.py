"""``twbr linearize``: the linearisation of a scenario's case (:mod:`twbr_cli.control.linearize`),
as plain values and as text.

Which model is linearised: a closed-loop case's *controller* model and parameters (what its
controller is designed on; an LQR case also gets its gain, Riccati solution and closed-loop
poles), an open-loop case's plant. ``about="turn"`` takes the steady turn of the case's
reference: a closed-loop case's ``theta_dot_d`` with an LQR's ``u_d`` (a sliding-mode
controller's speed reference starts at ``u(0)``, so the initial speed), an open-loop case's
initial ``u`` and ``theta_dot``.

About what, when ``about`` is not given (:func:`case_about`): an LQR case's own ``about:`` (its
default ``turn`` included), so that the gain printed is the one its run uses; any other case
about the upright at rest. The result says which (``about_from``), and an LQR linearised about
another point than its own says that its gain is not the run's.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..control import linearize as lin
from ..dynamics.state import Idx
from ..errors import InputError
from ..records import Case, Scenario


def pick_case(scenario: Scenario, case_id: str | None) -> Case:
    """The case named ``case_id``, or the first one; an unknown id is an input error."""
    if case_id is None:
        return scenario.cases[0]
    for case in scenario.cases:
        if case.id == case_id:
            return case
    known = ", ".join(c.id for c in scenario.cases)
    raise InputError(f"--case: no case {case_id!r} (cases: {known})", scenario.source)


#: What chose the point of a linearisation: ``--about``, the case's controller, or the default.
ABOUT_FROM: tuple[str, ...] = ("option", "controller", "default")


def case_about(case: Case) -> str | None:
    """The point a case's controller linearises about: an LQR's ``about`` (``upright`` or
    ``turn``, what its run's gain is designed about); None for a controller that has none (the
    sliding-mode controller) and for an open-loop case."""
    about = getattr(case.controller, "about", None)
    return about if about in lin.ABOUT else None


def case_linearization(case: Case, about: str | None = None) -> dict[str, Any]:
    """The linearisation of one case (module docstring), as :func:`twbr_cli.control.linearize.linearization`
    returns it plus ``case``, ``source`` (``controller`` or ``plant``), ``about_from`` (one of
    :data:`ABOUT_FROM`) and, for an LQR, ``lqr`` (its ``about`` and ``run_about``, the point of
    the gain its run uses).

    ``about=None``: the case's own (:func:`case_about`), else the upright at rest.
    """
    own = case_about(case)
    if about is None:
        about, about_from = (own, "controller") if own is not None else ("upright", "default")
    elif about not in lin.ABOUT:
        raise InputError(f"--about: must be one of {', '.join(lin.ABOUT)}, got {about!r}")
    else:
        about_from = "option"
    if case.kind == "mujoco":  # its Model is MM only as the equations it is checked against
        raise InputError(f"--case: {case.id!r} is a MuJoCo case; twbr linearises its own models (modified, "
                         "conventional): pick an open- or closed-loop case")
    config = case.controller
    if config is not None:
        theta_dot = float(np.ravel(config.theta_dot_d)[0])
        u = float(np.ravel(getattr(config, "u_d", case.x0[Idx.u]))[0])
        model, params, source = config.model, config.params, "controller"
    else:
        theta_dot, u = float(case.x0[Idx.theta_dot]), float(case.x0[Idx.u])
        model, params, source = case.model, case.params, "plant"
    params = params.replace(**{k: float(np.ravel(v)[0]) for k, v in params.as_dict().items()})
    out = lin.linearization(params, model, about, theta_dot, u)
    out.update(case=case.id, source=source, about_from=about_from)
    if getattr(config, "law", "") == "lqr":
        design = config.replace(about=about).design_report()
        out["lqr"] = {k: design[k] for k in ("design", "Q", "R", "K", "P", "closed_loop_poles")}
        out["lqr"].update(about=about, run_about=own)
    return out


def _matrix(m: list[list[float]], rows: tuple[str, ...], cols: tuple[str, ...]) -> list[str]:
    width = 11
    lines = [" " * 10 + "".join(f"{c:>{width}}" for c in cols)]
    for name, row in zip(rows, m):
        lines.append(f"{name:<10}" + "".join(f"{v:>{width}.4g}" for v in row))
    return lines


def _complex(pairs: list[list[float]]) -> str:
    return ", ".join(f"{re:.4g}" if im == 0 else f"{re:.4g}{im:+.4g}i" for re, im in pairs)


def format_linearization(d: dict[str, Any]) -> str:
    """The linearisation as the text ``twbr linearize`` prints."""
    eq = d["equilibrium"]
    where = _where(d["about"], eq)
    why = {"option": f"--about {d['about']}", "controller": f"its controller's about: {d['about']}",
           "default": "the default; --about turn for the steady turn"}[d.get("about_from", "option")]
    lines = [f"case {d['case']}: {d['source']} model {d['model']}, linearised about {where} ({why})",
             f"equilibrium: gamma = {eq['gamma']:g} rad, tau1 = {eq['tau1']:g}, tau2 = {eq['tau2']:g} N m",
             "state e = (xi - xi_d, theta - theta_d, gamma, u - u_d, theta_dot - theta_dot_d, gamma_dot) "
             "[m, rad, rad, m/s, rad/s, rad/s]; input (tau1, tau2) [N m]", "", "A ="]
    states, inputs = tuple(d["states"]), tuple(d["inputs"])
    lines += _matrix(d["A"], states, states)
    lines += ["", "B ="] + _matrix(d["B"], states, inputs)
    c = d["controllability"]
    lines += ["", f"eigenvalues of A [1/s]: {_complex(d['eigenvalues'])}",
              f"controllability: rank {c['rank']} of {c['n']}; smallest PBH margin "
              f"min sigma_min([lambda I - A, B]) = {c['pbh_margin_min']:.3g}; "
              f"smallest eigenvalue of the {c['gramian_horizon']:g} s Gramian {c['gramian_min_eig']:.3g}"]
    if d["other_steady_turns"]:
        others = "; ".join(f"gamma = {e['gamma']:.4g} rad (tau1 = {e['tau1']:.4g}, "
                           f"tau2 = {e['tau2']:.4g} N m)" for e in d["other_steady_turns"])
        lines.append(f"other steady turns at this speed and yaw rate (not linearised): {others}")
    if "lqr" in d:
        q = d["lqr"]
        lines += ["", f"LQR ({q['design']} Riccati): K [N m per unit error] ="]
        lines += _matrix(q["K"], inputs, states)
        lines.append(f"closed-loop poles [1/s]: {_complex(q['closed_loop_poles'])}")
        if q.get("run_about") not in (None, q["about"]):
            lines.append(f"note: not the gain the case's run uses (its controller's about: {q['run_about']}; "
                         "leave out --about to print that one)")
    return "\n".join(lines) + "\n"


def _where(about: str, eq: dict[str, float]) -> str:
    return ("the upright at rest" if about == "upright" else
            f"the steady turn u = {eq['u']:g} m/s, theta_dot = {eq['theta_dot']:g} rad/s")
