"""The paper ledger: each claim and number of the paper, held to this run's results.

``make reproduce-paper`` runs every ``scenarios/paper-*.yaml``; this module turns their results
into one row per :class:`Claim` (shown in ``reports/index.html`` and written to
``reports/ledger.json``). A claim is declarative: what the paper says (quoted, with its section
or figure), the study or studies it is checked on, and a function of those studies' records
returning a :class:`Verdict`, one of :data:`STATUSES` and a one-line evidence string with this
run's numbers. Nothing here holds a verdict: every status is computed from the run.

A study's *record* is its ``summary.json`` dict (:func:`twbr_cli.run.scenario.summary_dict`) plus,
for open-loop cases, the corner count of the drawn path under ``"path_shape"``
(:func:`twbr_cli.analysis.pathshape.path_shape`), see :func:`study_record`. The pseudo-study
:data:`DERIVE` holds ``twbr derive --check``'s residuals when they were cheap to get
(:func:`derive_record`). The paper's numbers are written here as the paper's (``PAPER_*``).
"""

from __future__ import annotations

import importlib.util
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .. import derive
from ..analysis import crosscheck, errata
from ..analysis.paper import PRINT_ROUNDING_J
from ..analysis.pathshape import CIRCLE_DEPTH, path_shape
from ..dynamics.state import Idx
from ..records import ScenarioResult

REPRODUCES = "reproduces"
DIFFERS = "reproduces with a difference"
FAILS = "does not reproduce"
NOT_CHECKED = "not checked"
#: Every status a claim can get, best first.
STATUSES: tuple[str, ...] = (REPRODUCES, DIFFERS, FAILS, NOT_CHECKED)

#: Study names (``scenarios/paper-*.yaml``) the claims are checked on.
OPEN = "paper-open-loop"
OPEN_H025 = "paper-open-loop-h025"
OPEN_TABLE5 = "paper-open-loop-table5"
CLOSED = "paper-closed-loop"
#: Pseudo-study: the residuals of ``twbr derive --check`` (:func:`derive_record`).
DERIVE = "derive-check"

#: The paper's numbers (Sect. 2.4): initial kinetic, potential and total energy [J].
PAPER_ENERGIES: dict[str, float] = {"initial_kinetic": 57.57, "initial_potential": 9.78,
                                    "initial_total": 67.35}
#: Corners per turn of a path of "rotated equilateral triangles" (Fig. 4), and the band
#: [corners per turn] within which a path counts as triangles.
PAPER_CORNERS = 3.0
CORNERS_BAND = 0.5
#: "Constant" energy (Fig. 6): max |E - E0| / E0 at most this (the integration's own error).
CONSTANT_REL = 1e-6
#: "Varying" energy: max |E - E0| / E0 at least this.
VARYING_REL = 1e-3
#: Fig. 5's "transparent difference": final headings [rad] or positions [m] at least this apart.
VISIBLE_RAD = 0.5
VISIBLE_M = 0.5
#: A controller tracks the yaw-rate reference when max |thetadot - thetadot_d| after
#: :data:`twbr_cli.control.TRACKING_FROM` stays below this [rad/s] (as the scenario checks).
TRACKS_RAD_S = 0.1

Records = Mapping[str, Mapping[str, Any]]


@dataclass(frozen=True)
class Verdict:
    """A claim's status (one of :data:`STATUSES`) and one line of this run's evidence."""

    status: str
    evidence: str

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"unknown ledger status {self.status!r}")


@dataclass(frozen=True)
class Claim:
    """One claim or number of the paper and how this run checks it.

    Parameters
    ----------
    id : str
        Stable slug.
    where : str
        Section, figure or equation of the paper.
    paper : str
        What the paper says (a quote or its number).
    studies : tuple of str
        The study records :attr:`check` needs (all of them; else :data:`NOT_CHECKED`).
    cases : str
        Which cases of those studies it looks at.
    check : callable
        ``check(records) -> Verdict``, ``records`` holding at least :attr:`studies`.
    anchor : str
        Section of the first study's report that shows it (``index.html#anchor``).
    hypothesis : str
        Non-empty when the study is a labelled hypothesis, not the paper's stated inputs.
    missing : str
        Evidence when a study is missing (default: names the missing studies).
    declared : bool
        The claim is checked only on studies that declare it (``paper: claims`` in their file,
        the record's ``claims``): a study of the same name that claims nothing (a user's own
        ``paper-open-loop.yaml``, two seconds long) is not taken as the paper's. Off for the
        claims beyond the paper and the derivation's, whose records are not paper studies.
    """

    id: str
    where: str
    paper: str
    studies: tuple[str, ...]
    cases: str
    check: Callable[[Records], Verdict]
    anchor: str = ""
    hypothesis: str = ""
    missing: str | Callable[[], str] = ""
    declared: bool = True

    def evaluate(self, records: Records) -> Verdict:
        """The verdict on ``records``; :data:`NOT_CHECKED` if a study is missing, does not declare
        the claim (:attr:`declared`) or lacks a value."""
        absent = [s for s in self.studies if s not in records]
        if absent:
            missing = self.missing() if callable(self.missing) else self.missing
            return Verdict(NOT_CHECKED, missing or
                           f"study {', '.join(absent)} missing or failed in this run")
        if self.declared:
            silent = [s for s in self.studies
                      if "claims" in records[s] and self.id not in records[s]["claims"]]
            if silent:
                return Verdict(NOT_CHECKED, f"study {', '.join(silent)} does not declare this claim (its "
                                            f"paper: claims does not list {self.id})")
        try:
            return self.check(records)
        except KeyError as err:
            return Verdict(NOT_CHECKED, f"this run's results lack {err.args[0] if err.args else err} "
                                        "for this claim")
        except TypeError:  # a value the check formats or compares is null (NaN in summary.json)
            return Verdict(NOT_CHECKED, "a value this claim needs is not a finite number in this run")


# --- the checks --------------------------------------------------------------------------

#: :func:`twbr_cli.report.paper_comparison`'s status -> the ledger's: a difference "explained"
#: by a computed cause (e.g. eq. (14)'s wheel convention) still is a difference.
_COMPARISON_STATUS = {"matches": REPRODUCES, "explained": DIFFERS, "unexplained": FAILS}


def _comparison_check(key: str, study: str) -> Callable[[Records], Verdict]:
    """A Sect. 2.4 energy, from the study's ``paper_comparison`` row (:func:`report.paper_comparison`)."""

    def check(records: Records) -> Verdict:
        rows = {r["key"]: r for r in records[study]["paper_comparison"]}
        row = rows[key]
        if abs(row["paper"] - PAPER_ENERGIES[key]) > 1e-9:
            return Verdict(NOT_CHECKED, f"{study}'s paper: block holds {row['paper']} J, not the paper's "
                                        f"{PAPER_ENERGIES[key]:.2f} J")
        status = _COMPARISON_STATUS[row["status"]]
        return Verdict(status, f"{study}: this run {row['ours']:.3f} J vs the paper's {row['paper']:.2f} J "
                               f"(difference {row['difference']:+.3f} J, print rounding "
                               f"{PRINT_ROUNDING_J} J; comparison: {row['status']}, see the study's table)")

    return check


def _energies_h025(records: Records) -> Verdict:
    rows = records[OPEN_H025]["paper_comparison"]
    statuses = [_COMPARISON_STATUS[r["status"]] for r in rows]
    worst = max(statuses, key=STATUSES.index) if statuses else NOT_CHECKED
    text = "; ".join(f"{r['key'].removeprefix('initial_')} {r['ours']:.3f} J vs {r['paper']:.2f} J "
                     f"({r['status']})" for r in rows)
    return Verdict(worst, f"{OPEN_H025}: {text}")


def _model_cases(record: Mapping[str, Any], model: str) -> list[tuple[str, Mapping[str, Any]]]:
    return [(cid, c) for cid, c in record["cases"].items()
            if c.get("model") == model and c.get("kind", "open_loop") == "open_loop"]


def _one(record: Mapping[str, Any], model: str) -> tuple[str, Mapping[str, Any]]:
    cases = _model_cases(record, model)
    if not cases:
        raise KeyError(f"an open-loop {model} case")
    return cases[0]


def _fig6(records: Records, study: str = OPEN) -> Verdict:
    mm_id, mm = _one(records[study], "modified")
    cm_id, cm = _one(records[study], "conventional")
    d_mm, d_cm = mm["energy"]["max_rel_drift"], cm["energy"]["max_rel_drift"]
    constant, varies = d_mm <= CONSTANT_REL, d_cm >= VARYING_REL
    others = [s for s in (OPEN_TABLE5, OPEN_H025) if s in records]
    also = []
    for s in others:
        try:
            a, b = (_one(records[s], m)[1]["energy"]["max_rel_drift"] for m in ("modified", "conventional"))
        except KeyError:
            continue
        constant, varies = constant and a <= CONSTANT_REL, varies and b >= VARYING_REL
        also.append(f"{s}: {a:.1e} / {b:.1e}")
    status = REPRODUCES if constant and varies else FAILS
    text = (f"{study}: max |E - E0|/E0 = {d_mm:.1e} for {mm_id} (constant: <= {CONSTANT_REL:.0e}), "
            f"{d_cm:.1e} for {cm_id} (varies: >= {VARYING_REL:.0e})")
    return Verdict(status, text + ("; MM / CM " + ", ".join(also) if also else ""))


def _fmt(value: float | None, spec: str) -> str:
    """A path-shape number, or "not measurable" (None: the path too short or too straight)."""
    return "not measurable" if value is None else format(value, spec)


def _shape(record: Mapping[str, Any], model: str) -> tuple[str, Mapping[str, Any]]:
    cid, _ = _one(record, model)
    return cid, record["path_shape"][cid]


def _fig4_cm(records: Records) -> Verdict:
    parts, ok = [], True
    for s in (OPEN, *[x for x in (OPEN_H025,) if x in records]):
        cid, sh = _shape(records[s], "conventional")
        depth = sh["depth"]
        circle = depth is not None and math.isfinite(depth) and depth < CIRCLE_DEPTH
        ok = ok and circle
        parts.append(f"{s} {cid}: radius of curvature varies by {_fmt(depth, '.2f')} of its mean "
                     f"(circle: < {CIRCLE_DEPTH:g}) over {_fmt(sh['turns'], '.1f')} turns")
    return Verdict(REPRODUCES if ok else FAILS, "; ".join(parts))


def _fig4_mm(study: str) -> Callable[[Records], Verdict]:
    def check(records: Records) -> Verdict:
        cid, sh = _shape(records[study], "modified")
        f = sh["f_peak"]
        tri = f is not None and math.isfinite(f) and abs(f - PAPER_CORNERS) <= CORNERS_BAND
        return Verdict(REPRODUCES if tri else FAILS,
                       f"{study} {cid}: {_fmt(f, '.2f')} corners per turn of heading (triangles: "
                       f"{PAPER_CORNERS:g} +- {CORNERS_BAND:g}), share of power near 3: "
                       f"{_fmt(sh['P3'], '.3f')}, over {_fmt(sh['turns'], '.1f')} turns")

    return check


def _fig5(records: Records) -> Verdict:
    mm_id, mm = _one(records[OPEN], "modified")
    cm_id, cm = _one(records[OPEN], "conventional")
    a, b = mm["final_state"], cm["final_state"]
    d_theta = abs(a["theta"] - b["theta"])
    d_pos = math.hypot(a["x"] - b["x"], a["y"] - b["y"])
    visible = d_theta >= VISIBLE_RAD or d_pos >= VISIBLE_M
    return Verdict(REPRODUCES if visible else FAILS,
                   f"{OPEN} at t_end: heading theta {a['theta']:.1f} rad ({mm_id}) vs {b['theta']:.1f} rad "
                   f"({cm_id}), |difference| {d_theta:.2f} rad; positions {d_pos:.2f} m apart; gamma "
                   f"{a['gamma']:.2f} vs {b['gamma']:.2f} rad")


def _derive(records: Records) -> Verdict:
    rec = records[DERIVE]
    residuals, tol = rec["residuals"], rec["tolerance"]
    worst = max(residuals.values())
    return Verdict(REPRODUCES if worst < tol else FAILS,
                   f"twbr derive --check ({rec['samples']} random states): Kane's and Lagrange's equations "
                   f"both equal twbr's MM and CM, largest relative residual {worst:.1e} (tolerance "
                   f"{tol:.0e}); symbolic identity: tests/test_derive.py (not rerun here)")


def _closed_case(record: Mapping[str, Any], controller: str) -> tuple[str, Mapping[str, Any]]:
    for cid, c in record["cases"].items():
        ctrl = c.get("controller") or {}
        if (c.get("kind") == "closed_loop" and c.get("controller_model") == controller
                and ctrl.get("boundary_layer") is None):
            return cid, c
    raise KeyError(f"a closed-loop case with a {controller} controller and sgn as printed")


def _fmt_s(v: Any) -> str:
    return "never" if v is None else f"{v:.2f} s"


def _balance(records: Records) -> Verdict:
    parts, ok = [], True
    for ctrl in ("modified", "conventional"):
        cid, c = _closed_case(records[CLOSED], ctrl)
        m = c["metrics"]
        ok = ok and bool(m["balanced"]) and m["settle_time_gamma"] is not None
        parts.append(f"{cid}: |gamma| settles at {_fmt_s(m['settle_time_gamma'])}, final "
                     f"{m['final_abs_gamma']:.1e} rad")
    return Verdict(REPRODUCES if ok else FAILS, f"{CLOSED}: " + "; ".join(parts))


def _tracking(records: Records) -> Verdict:
    mm_id, mm = _closed_case(records[CLOSED], "modified")
    cm_id, cm = _closed_case(records[CLOSED], "conventional")
    a, b = mm["metrics"], cm["metrics"]
    mm_tracks = a["max_abs_theta_dot_error"] < TRACKS_RAD_S
    cm_tracks = b["max_abs_theta_dot_error"] < TRACKS_RAD_S
    cm_recovers = b["final_abs_theta_dot_error"] < TRACKS_RAD_S
    if not mm_tracks or cm_tracks:
        status = FAILS
    else:
        status = DIFFERS if cm_recovers else REPRODUCES
    text = (f"{CLOSED}: max |thetadot - thetadot_d| after 5 s = {a['max_abs_theta_dot_error']:.3f} rad/s "
            f"({mm_id}) vs {b['max_abs_theta_dot_error']:.3f} rad/s ({cm_id}) (tracks: < {TRACKS_RAD_S:g}); "
            f"max heading error {a['max_abs_heading_error']:.2f} vs {b['max_abs_heading_error']:.2f} rad")
    if cm_recovers:
        text += (f"; but {cm_id}'s yaw rate recovers once upright (final error "
                 f"{b['final_abs_theta_dot_error']:.1e} rad/s): it fails in the transient, not for good")
    return Verdict(status, text)


_INITIAL = "the scenario's initial state (Table 6)"

CLAIMS: tuple[Claim, ...] = (
    Claim("energy-T0", "Sect. 2.4", f"initial kinetic energy {PAPER_ENERGIES['initial_kinetic']:.2f} J",
          (OPEN,), _INITIAL, _comparison_check("initial_kinetic", OPEN), anchor="paper"),
    Claim("energy-U0", "Sect. 2.4", f"initial potential energy {PAPER_ENERGIES['initial_potential']:.2f} J",
          (OPEN,), _INITIAL, _comparison_check("initial_potential", OPEN), anchor="paper"),
    Claim("energy-E0", "Sect. 2.4", f"total energy {PAPER_ENERGIES['initial_total']:.2f} J",
          (OPEN,), _INITIAL, _comparison_check("initial_total", OPEN), anchor="paper"),
    Claim("energy-h025", "Sect. 2.4", "T0, U0, E0 = " + ", ".join(f"{v:.2f}" for v in PAPER_ENERGIES.values())
          + " J", (OPEN_H025,), _INITIAL, _energies_h025, anchor="paper", hypothesis="h = 0.25 m"),
    Claim("fig6-energy", "Sect. 2.4, Fig. 6",
          "\"total energy level of 'modified model' is constant ... the total energy of the "
          "'conventional model' is varying with time\"", (OPEN,), "MM and CM (also Table 5 I_1w, h = 0.25 m)",
          _fig6, anchor="fig6"),
    Claim("fig4-cm-circle", "Sect. 2.4, Fig. 4", "\"the system with 'conventional model' moves on a circle\"",
          (OPEN,), "CM (and CM at h = 0.25 m)", _fig4_cm, anchor="fig4"),
    Claim("fig4-mm-triangles", "Sect. 2.4, Fig. 4",
          "\"Its path is similar to congruent rotated equilateral triangles path\" (MM)", (OPEN,), "MM",
          _fig4_mm(OPEN), anchor="fig4"),
    Claim("fig4-mm-triangles-h025", "Sect. 2.4, Fig. 4",
          "\"Its path is similar to congruent rotated equilateral triangles path\" (MM)", (OPEN_H025,), "MM",
          _fig4_mm(OPEN_H025), anchor="fig4", hypothesis="h = 0.25 m"),
    Claim("fig5-differ", "Sect. 2.4, Fig. 5",
          "\"there is transparent difference between the responses of the 'conventional' and "
          "'modified models'\"", (OPEN,), "MM vs CM", _fig5, anchor="fig5"),
    Claim("kane-lagrange", "Sect. 2.2-2.3, eq. (14)/(29)",
          "\"These equations are identical to (14)\": Kane's and Lagrange's methods give the same equations",
          (DERIVE,), "the derivation, not a study", _derive, declared=False,
          missing="checked by tests/test_derive.py::test_kane_equals_lagrange_equals_models_doc "
                  "(not rerun here: it needs sympy, pip install 'twbr[derive]', and the derivation "
                  "that twbr derive computes once and keeps)"),
    Claim("fig10-balance", "Sect. 3.4, Fig. 10",
          "\"the inclination angle of the robot is stable\" with either controller", (CLOSED,),
          "MM plant with the MM- and the CM-based controller (sgn as printed)", _balance, anchor="fig10"),
    Claim("fig7-8-tracking", "Sect. 3.4, Figs. 7-8",
          "with the MM-based controller \"the robot ultimately tracks an approximate circle\"; with the "
          "CM-based one \"the system could not follow the desired path\"", (CLOSED,),
          "MM plant with the MM- and the CM-based controller (sgn as printed)", _tracking, anchor="fig8"),
)


# --- beyond the paper: twbr's own claims, checked against MuJoCo -----------------------------

#: The cross-check study (``scenarios/crosscheck-mujoco.yaml``; needs the extra twbr[mujoco]).
CROSSCHECK = "crosscheck-mujoco"
#: Studies whose claims are twbr's, not the paper's (``ledger.json``'s ``beyond`` rows); their
#: cases stay out of the paper's lift notes.
BEYOND_STUDIES: tuple[str, ...] = (CROSSCHECK,)
#: MM "is" MuJoCo's robot before the lift: its position error against the stiffest contact at
#: most this [m], and below CM's.
MM_POS_TOL = 0.01
#: MuJoCo's lift-off within this of twbr's Newton-Euler prediction [s] (same wheel).
LIFT_TOL_S = 0.01
#: After the lift the models no longer apply: MM's error grows at least this many times.
DEPARTS_FACTOR = 10.0


def mujoco_missing() -> str:
    """Why the cross-check study is not in this run's records."""
    if importlib.util.find_spec("mujoco") is None:
        return "not run (mujoco not installed: pip install 'twbr[mujoco]')"
    return f"study {CROSSCHECK} missing or failed in this run"


def _starts(records: Records) -> list[Mapping[str, Any]]:
    found = records[CROSSCHECK]["crosscheck"]
    if not found:
        raise KeyError("a start with MuJoCo cases")
    return found


def _model_error(start: Mapping[str, Any], model: str, mj: Mapping[str, Any], window: str = "1") -> float:
    cid = next(t["case"] for t in start["twbr"] if t["model"] == model)
    return mj["errors"][cid][window]["pos"]


def _mm_is_mujoco(records: Records) -> Verdict:
    parts, ok = [], True
    for st in _starts(records):
        mj = st["mujoco"][-1]
        mm, cm = _model_error(st, "MM", mj), _model_error(st, "CM", mj)
        ok = ok and mm <= MM_POS_TOL and mm < cm
        parts.append(f"{mj['case']} (timeconst {mj['timeconst']:g} s) over [0, {mj['t_pre']:.3f} s): MM "
                     f"{mm:.1e} m, CM {cm:.1e} m")
    return Verdict(REPRODUCES if ok else FAILS,
                   "largest distance of the axle midpoints before the first lift: " + "; ".join(parts)
                   + f" (MM within {MM_POS_TOL:g} m and below CM)")


def _stiffening(records: Records) -> Verdict:
    parts, ok = [], True
    for st in _starts(records):
        values = [_model_error(st, "MM", m) for m in st["mujoco"]]
        ok = ok and crosscheck.shrinks(values)
        name = st["mujoco"][0]["case"].rsplit("-mj", 1)[0]
        parts.append(f"{name}: " + " -> ".join(f"{v:.1e}" for v in values) + " m over timeconst "
                     + " -> ".join(f"{m['timeconst']:g}" for m in st["mujoco"]) + " s")
    return Verdict(REPRODUCES if ok else FAILS, "MM's position error before the lift: " + "; ".join(parts))


def _lift_time(records: Records) -> Verdict:
    parts, statuses = [], []
    for st in _starts(records):
        mm = next(t for t in st["twbr"] if t["model"] == "MM")
        mj = st["mujoco"][-1]
        if mm["lift_time"] is None and mj["lift_time"] is None:
            statuses.append(REPRODUCES)
            parts.append(f"{mj['case']}: no lift, as {mm['case']} predicts")
            continue
        if mm["lift_time"] is None or mj["lift_time"] is None or mm["lift_wheel"] != mj["lift_wheel"]:
            statuses.append(FAILS)
        else:
            statuses.append(REPRODUCES if abs(mj["lift_time"] - mm["lift_time"]) <= LIFT_TOL_S else DIFFERS)
        fmt = ("never" if mm["lift_time"] is None else f"wheel {mm['lift_wheel']} at {mm['lift_time']:.3f} s",
               "never" if mj["lift_time"] is None else f"wheel {mj['lift_wheel']} at {mj['lift_time']:.3f} s")
        others = ", ".join(f"{m['lift_time']:.3f}" if m["lift_time"] is not None else "never"
                           for m in st["mujoco"][:-1])
        parts.append(f"{mm['case']} predicts {fmt[0]}; {mj['case']} (timeconst {mj['timeconst']:g} s): "
                     f"{fmt[1]}" + (f" (softer contacts: {others} s)" if others else ""))
    worst = max(statuses, key=STATUSES.index)
    return Verdict(worst, "; ".join(parts) + f" (agreement: within {LIFT_TOL_S:g} s, same wheel)")


def _after_lift(records: Records) -> Verdict:
    parts, ok, any_lift = [], True, False
    for st in _starts(records):
        mj = st["mujoco"][-1]
        a = mj["after"]
        if mj["lift_time"] is None:
            continue
        any_lift = True
        mm_id = next(t["case"] for t in st["twbr"] if t["model"] == "MM")
        before, after = mj["errors"][mm_id]["1"]["pos"], mj["errors"][mm_id]["after"]["pos"]
        ok = ok and after >= DEPARTS_FACTOR * before
        turning = " (keeps turning)" if a["keeps_turning"] else ""
        parts.append(f"{mj['case']} after {mj['lift_time']:.3f} s: {a['outcome']} ({a['lift_offs']} "
                     f"lift-offs, {a['landings']} landings, largest roll {a['max_abs_roll_after_lift']:.2f} "
                     f"rad), final yaw rate {a['final_theta_dot']:.2f} rad/s{turning}; {mm_id} ends up "
                     f"{after:.2f} m from it (before the lift: {before:.1e} m)")
    if not any_lift:
        return Verdict(NOT_CHECKED, "no MuJoCo run of the study lifts a wheel")
    return Verdict(REPRODUCES if ok else FAILS, "; ".join(parts))


_XC_CASES = "MM, CM and MuJoCo (three contact stiffnesses) from a gentle and the paper's start"

BEYOND_CLAIMS: tuple[Claim, ...] = (
    Claim("mujoco-mm-before-lift", "twbr: MM (eq. 14/29) vs MuJoCo",
          "While both wheels are down, MM is the motion of the physical robot (MuJoCo, wheels rolling by "
          "contact) and CM is not", (CROSSCHECK,), _XC_CASES, _mm_is_mujoco, anchor="start0",
          missing=mujoco_missing, declared=False),
    Claim("mujoco-stiffening", "twbr: MM vs MuJoCo",
          "MM's remaining difference from MuJoCo is the soft contact's: it shrinks as the contact stiffens",
          (CROSSCHECK,), _XC_CASES, _stiffening, anchor="start0", missing=mujoco_missing, declared=False),
    Claim("mujoco-lift-time", "twbr: dynamics/contact.py (Newton-Euler)",
          "In the paper's open-loop start the inner wheel (1) lifts at t = 0.576 s; from the gentle start "
          "no wheel lifts", (CROSSCHECK,), _XC_CASES, _lift_time, anchor="start1", missing=mujoco_missing,
          declared=False),
    Claim("mujoco-after-lift", "twbr: the models' limit",
          "After a wheel lifts the run is the equations', not a real robot's: MuJoCo's robot departs from MM",
          (CROSSCHECK,), _XC_CASES, _after_lift, anchor="start1", missing=mujoco_missing, declared=False),
)


# --- the run's records --------------------------------------------------------------------

def study_record(summary: Mapping[str, Any], result: ScenarioResult | None = None) -> dict[str, Any]:
    """A study's record: its ``summary.json`` dict, and each open-loop case's path shape.

    ``path_shape`` is ``{case id: {turns, depth, f_peak, P3, tri}}`` of the drawn x-y path
    (non-finite values as None), computed from ``result``'s trajectories when given.
    """
    record = dict(summary)
    shapes: dict[str, dict[str, Any]] = {}
    if result is not None:
        for c in result.cases:
            if c.case.kind != "open_loop":
                continue
            sh = path_shape(c.states[Idx.x], c.states[Idx.y])
            values = {"turns": sh.turns, "depth": sh.depth, "f_peak": sh.f_peak, "P3": sh.P3, "tri": sh.tri}
            shapes[c.case_id] = {k: (float(v) if math.isfinite(v) else None) for k, v in values.items()}
    record["path_shape"] = shapes
    if result is not None and getattr(result, "scenario", None) is not None:
        record["claims"] = list(result.scenario.claims)  # what Claim.evaluate checks on it
    if result is not None and any(c.case.kind == crosscheck.MUJOCO_KIND for c in result.cases):
        record["crosscheck"] = crosscheck.starts(result)
    return record


def derive_record(samples: int = 200) -> dict[str, Any] | None:
    """``twbr derive --check``'s residuals when cheap (sympy importable, derivation cached), else None."""
    try:
        import sympy  # noqa: F401  (the optional extra: without it, the claim is not checked)
    except ImportError:
        return None
    if os.environ.get("TWBR_NO_CACHE") or not derive._cache_path().is_file():
        return None
    try:
        residuals = derive.check_residuals(samples=samples)
    except Exception:  # a broken derivation is reported as not checked, never as agreement
        return None
    return {"residuals": residuals, "tolerance": derive.CHECK_TOLERANCE, "samples": samples}


def claim_rows(records: Records, claims: tuple[Claim, ...] = CLAIMS,
               hrefs: Mapping[str, str] | None = None) -> list[dict[str, Any]]:
    """One row per claim: ``id, where, paper, studies, cases, hypothesis, status, evidence, href``.

    ``hrefs`` maps a study name to its report (default ``<name>/index.html``); the row links the
    claim's :attr:`Claim.anchor` in its first study's report, if that study ran.
    """
    rows = []
    for c in claims:
        v = c.evaluate(records)
        study = c.studies[0] if c.studies else ""
        href = ""
        if study in records and study != DERIVE:
            base = (hrefs or {}).get(study, f"{study}/index.html")
            href = base + (f"#{c.anchor}" if c.anchor else "")
        rows.append({"id": c.id, "where": c.where, "paper": c.paper, "studies": list(c.studies),
                     "cases": c.cases, "hypothesis": c.hypothesis, "status": v.status,
                     "evidence": v.evidence, "href": href})
    return rows


def lift_notes(records: Records) -> list[str]:
    """The model's physical limit: when a wheel's normal force first falls below zero, per case."""
    notes = []
    for study in sorted(s for s in records if s != DERIVE and s not in BEYOND_STUDIES):
        for cid, c in records[study].get("cases", {}).items():
            k = c.get("contact") or {}
            n1, n2 = k.get("min_N1", math.nan), k.get("min_N2", math.nan)
            t, wheel = k.get("first_lift_time"), k.get("first_lift_wheel")
            if t is None:
                notes.append(f"{study} {cid}: both wheels stay loaded (min N1 = {n1:.2f} N, "
                             f"min N2 = {n2:.2f} N)")
            else:
                notes.append(f"{study} {cid}: wheel {wheel} would lift at t = {t:.3f} s "
                             f"(min N1 = {n1:.1f} N, min N2 = {n2:.1f} N); after that the run is "
                             "the equations', not a real robot's")
    return notes


def errata_rows() -> list[dict[str, str]]:
    """The errata ledger (:data:`twbr_cli.analysis.errata.ERRATA`) briefly: ``id, where, status``."""
    return [{"id": e.id, "where": e.where, "status": e.status} for e in errata.ERRATA]


def ledger(records: Records, hrefs: Mapping[str, str] | None = None) -> dict[str, Any]:
    """``reports/ledger.json``: the claim rows, the wheel-lift notes and the errata list."""
    rows = claim_rows(records, hrefs=hrefs)
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    beyond = claim_rows(records, BEYOND_CLAIMS, hrefs=hrefs)
    return {"schema": 1, "claims": rows, "counts": counts, "notes": lift_notes(records),
            "errata": errata_rows(), "errata_notes": "docs/paper-notes.md",
            "beyond": beyond, "beyond_counts": {s: sum(r["status"] == s for r in beyond) for s in STATUSES}}
