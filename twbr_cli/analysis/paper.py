"""The "paper vs this run" rules: each number the paper prints (``paper:`` of a scenario)
held to this run's value computed from the scenario's own parameters (never typed in): ours,
the paper's eq. (14) wheel convention, Table 5's literal ``I_1w``, and the hypothesis
``h = 0.25 m``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..dynamics import models
from ..dynamics.params import RobotParams
from ..records import Scenario

#: The paper prints energies to 0.01 J: a difference within half of that is a match.
PRINT_ROUNDING_J = 0.005

#: A computed variant within this of the paper's number is taken to explain it.
EXPLAINS_J = 0.02

#: The chassis height that reproduces the paper's printed energies (a hypothesis).
H_HYPOTHESIS = 0.25

PAPER_LABELS = {
    "initial_kinetic": "initial kinetic energy T0",
    "initial_potential": "initial potential energy U0",
    "initial_total": "initial total energy E0",
}


def _energies(p: RobotParams, x0: np.ndarray) -> dict[str, float]:
    t, u = float(models.kinetic_energy(x0, p)), float(models.potential_energy(x0, p))
    return {"initial_kinetic": t, "initial_potential": u, "initial_total": t + u}


def _is_disc(p: RobotParams) -> bool:
    return math.isclose(p.I_1w, 0.5 * p.m_w * p.r_w**2, rel_tol=1e-9)


def paper_comparison(scenario: Scenario) -> list[dict[str, Any]]:
    """Rows of the "paper vs this run" table, one per number the scenario's ``paper:`` lists.

    Each row: ``key, label, paper, ours, difference, status`` (``matches`` within the
    paper's print rounding, ``explained`` when a computed cause accounts for it,
    ``unexplained`` otherwise), ``explanation``, and the hypothesis value
    (``h = 0.25 m``, with the scenario's wheel convention).
    """
    if not scenario.paper:
        return []
    p, x0 = scenario.params, scenario.x0
    ours = _energies(p, x0)
    disc = _is_disc(p)
    as_eq14 = _energies(p.with_disc_wheels(), x0)
    as_table5 = _energies(p.replace(I_1w=RobotParams.table5().I_1w), x0)
    hyp = _energies(p.replace(h=H_HYPOTHESIS), x0)
    hyp_eq14 = _energies(p.with_disc_wheels().replace(h=H_HYPOTHESIS), x0)
    is_hypothesis = math.isclose(p.h, H_HYPOTHESIS)
    rows = []
    status_of: dict[str, str] = {}
    for key in ("initial_kinetic", "initial_potential", "initial_total"):
        if key not in scenario.paper:
            continue
        paper = scenario.paper[key]
        diff = ours[key] - paper
        hyp_value = math.floor(hyp_eq14[key] * 100) / 100
        hyp_note = (f" Hypothesis (not confirmed by the paper): h = {H_HYPOTHESIS} m instead of "
                    f"{p.h:g} m gives {hyp_eq14[key]:.3f} J with eq. (14)'s wheels")
        truncated = math.floor(ours[key] * 100) / 100
        if key == "initial_total":
            t_trunc = math.floor(hyp_eq14["initial_kinetic"] * 100) / 100
            u_trunc = math.floor(hyp_eq14["initial_potential"] * 100) / 100
            same = abs(t_trunc + u_trunc - paper) < 1e-9
            hyp_note += ("; the sum of its two rows truncated to two decimals, "
                         f"{t_trunc:.2f} + {u_trunc:.2f} = {t_trunc + u_trunc:.2f} J, is "
                         + ("" if same else "not ") + "the paper's number.")
        else:
            hyp_note += (", the paper's number truncated to two decimals." if abs(hyp_value - paper) < 1e-9
                         else ", which does not give the paper's number either.")
        if is_hypothesis:
            hyp_note = ""  # this scenario is the hypothesis: its own numbers are the test
        if key != "initial_total" and abs(truncated - paper) < 1e-9:
            status = "matches"
            text = (f"Agrees with the paper's number truncated to two decimals (this run: "
                    f"{ours[key]:.3f} J): the paper appears to truncate, not round.") + hyp_note
        elif abs(diff) <= PRINT_ROUNDING_J:
            status, text = "matches", "Agrees within the paper's print rounding (0.005 J)."
        elif key == "initial_total" and all(status_of.get(k) == "matches"
                                            for k in ("initial_kinetic", "initial_potential")):
            t_trunc = math.floor(ours["initial_kinetic"] * 100) / 100
            u_trunc = math.floor(ours["initial_potential"] * 100) / 100
            same = abs(t_trunc + u_trunc - paper) < 1e-9
            status = "matches" if same else "unexplained"
            text = (f"The sum of the two rows above as the paper prints them, "
                    f"{t_trunc:.2f} + {u_trunc:.2f} = {t_trunc + u_trunc:.2f} J, is "
                    + ("" if same else "not ") + f"the paper's number (this run's sum: {ours[key]:.3f} J).")
        elif key == "initial_kinetic":
            if disc and abs(diff) <= EXPLAINS_J:
                status = "explained"
                text = (f"This scenario uses eq. (14)'s convention I_1w = m_w r_w²/2 = {p.I_1w:.4f} kg m², "
                        f"and T0 agrees to {abs(diff):.3f} J; with Table 5's I_1w = 0.009 kg m² it would be "
                        f"{as_table5[key]:.2f} J. The {abs(diff):.3f} J left is more than the print rounding."
                        + hyp_note)
            elif not disc and abs(as_eq14[key] - paper) <= EXPLAINS_J:
                status = "explained"
                text = (f"This scenario takes Table 5's I_1w = {p.I_1w:g} kg m² literally. The paper's T0 "
                        f"matches eq. (14)'s convention I_1w = m_w r_w²/2 instead, which gives "
                        f"{as_eq14[key]:.3f} J ({abs(as_eq14[key] - paper):.3f} J from the paper's; scenario "
                        "paper-open-loop): a different robot, so a different energy." + hyp_note)
            else:
                status, text = "unexplained", "No computed variant accounts for the difference." + hyp_note
        elif key == "initial_potential":
            status = "unexplained"
            text = (f"Eq. (12) with this scenario's m_ch = {p.m_ch:g} kg, g = {p.g:g} m/s², "
                    f"h = {p.h:g} m and gamma0 = {x0[3]:.4f} rad gives m_ch g h (1 + cos gamma0) = "
                    f"{ours[key]:.3f} J; the wheel "
                    "inertia does not enter U, and no cause is confirmed." + hyp_note)
        else:
            parts = [status_of.get(k, "unexplained") for k in ("initial_kinetic", "initial_potential")]
            status = "explained" if all(s in ("matches", "explained") for s in parts) else "unexplained"
            text = ("The sum of the two rows above: " + (
                "both are accounted for." if status == "explained"
                else "it inherits the unexplained potential energy (and any kinetic difference).") + hyp_note)
        status_of[key] = status
        rows.append({
            "key": key, "label": PAPER_LABELS[key], "paper": paper, "ours": ours[key], "difference": diff,
            "status": status, "explanation": text,
            "hypothesis_h": hyp[key], "hypothesis_h_eq14": hyp_eq14[key],
        })
    return rows
