"""The errata ledger: where the paper's printed equations or numbers disagree with
twbr's derivation or runs. Rendered in ``docs/paper-notes.md`` and in the open-loop report.

Each entry lists only what twbr's own derivation (:mod:`twbr_cli.derive`) or run confirms,
and names the test that shows it. ``status`` is one of:

- ``"confirmed"``: the derivation or a run shows the slip and the test checks it;
- ``"unexplained"``: the paper's number is not reproduced and no cause is confirmed.

``docs/paper-notes.md`` is generated from :data:`ERRATA` by :func:`render_markdown`
(``python -m twbr_cli.analysis.errata > docs/paper-notes.md`` rewrites it;
``tests/test_derive.py`` checks it is in sync).
The ``test`` field names pytest node ids, separated by ``"; "``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Erratum:
    """One place where the paper disagrees with twbr's derivation or a run.

    Fields: ``id`` (stable slug), ``where`` (equation, table or section of the paper),
    ``paper`` (what it prints), ``derived`` (what twbr's derivation or run gives),
    ``consequence``, ``test`` (the pytest node ids that check it) and ``status``.
    """

    id: str
    where: str
    paper: str
    derived: str
    consequence: str
    test: str
    status: str = "confirmed"


ERRATA: tuple[Erratum, ...] = (
    Erratum(
        id="wheel-spin-inertia",
        where="Eq. (14)/(29) and Appendix 2 vs Table 5",
        paper="Coefficients 3 m_w (eq. 14a, A_u of Appendix 2) and an extra m_w l^2 (eq. 14b, A_theta); "
        "Table 5 lists I_1w = 0.009 kg m^2.",
        derived="Kane and Lagrange with a general wheel spin inertia give M_u = m_ch + 2 m_w + 2 I_1w/r_w^2 "
        "and a yaw inertia holding 2 I_1w l^2/r_w^2: eq. (14) is the case I_1w = m_w r_w^2/2 = 0.0479 kg "
        "m^2, not Table 5 value 0.009 kg m^2.",
        consequence="Two different robots: with Table 5 I_1w, M_u = 6.318 kg instead of 7.182 kg and the "
        "initial kinetic energy (Table 6) is 50.63 J instead of 57.55 J. twbr keeps I_1w a parameter and "
        "ships both scenarios.",
        test="tests/test_derive.py::test_eq14_is_disc_wheel_case; "
            "tests/test_derive.py::test_initial_energies",
    ),
    Erratum(
        id="eq13-lagrange-rows",
        where="Eq. (13a)-(13f), the Lagrange equations with multipliers",
        paper="(13e) reads I_1w phi1_ddot = tau2 + r_w lambda3; (13f) carries "
        "-1/2 [-I_xx - m_ch h^2 + I_zz] thetadot^2 sin(2 gamma); (13a) and (13f) print no right-hand side.",
        derived="The phi2 row is I_1w phi2_ddot = tau2 + r_w lambda3; the gamma row holds "
        "-1/2 (I_xx + m_ch h^2 - I_zz) sin(2 gamma) thetadot^2 (as eq. 14c does) and equals -(tau1 + tau2); "
        "the x row equals -sin(theta) lambda1 - cos(theta) (lambda2 + lambda3) (Table 1). Rows "
        "(13a)-(13d) agree.",
        consequence="Slips in the intermediate equations only (possibly in this transcription of the paper): "
        "eq. (14), which the paper simulates, has the right signs.",
        test="tests/test_derive.py::test_eq13_lagrange_rows",
    ),
    Erratum(
        id="eq7-phi2-sign",
        where="Eq. (7) vs eq. (8), the second wheel no-slip constraint",
        paper="(7): xdot cos(theta) + ydot sin(theta) + l thetadot + r_w phi2dot = 0, i.e. "
        "r_w phi2dot = -(u + l thetadot); (8): xdot cos(theta) + ydot sin(theta) + l thetadot = r_w phi2dot.",
        derived="The velocity of wheel 2 at its contact gives u + l thetadot - r_w phi2dot = 0, as eq. (8) "
        "and Table 1 do (and eq. 6 for wheel 1); eq. (7) has the opposite sign of r_w phi2dot.",
        consequence="None on eq. (14): the paper goes on from eq. (8) and Table 1. Where the slip enters "
        "(eq. 5 and the wheel-angle conventions phi = -phi1, phi = phi2 of Sect. 2.1.2) is not confirmed.",
        test="tests/test_derive.py::test_eq6_eq7_constraints",
    ),
    Erratum(
        id="eq19-wheel-labels",
        where="Eq. (19)-(21) and Tables 2-3, Kane kinematics of the wheels",
        paper="B_2, P_2 is called the first wheel, with v^P2 = (u1 + l u2) i_1 and "
        "omega^B2 = (u1 + l u2)/r_w j_1 + u2 k_1.",
        derived="With eq. (8), r_w phi1dot = u - l thetadot, the first (left, +l) wheel centre moves at "
        "(u - l thetadot) i_1: the body the paper calls B_2 is the second (right) wheel.",
        consequence="A labelling slip: the sums over both wheels in Kane equations are symmetric, so eq. "
        "(29) is unaffected; twbr assigns tau1 to the wheel of eq. (8) and eq. (14b).",
        test="tests/test_derive.py::test_wheel_kinematics_eq8_eq19",
    ),
    Erratum(
        id="appendix2-lambda-u",
        where="Appendix 2, Lambda_u",
        paper="Lambda_u = (-B_u C_gamma - A_gamma C_u) / (A_u A_gamma - B_u B_gamma)",
        derived="Lambda_u = (+B_u C_gamma - A_gamma C_u) / (A_u A_gamma - B_u B_gamma). The other seven "
        "coefficients of (30a), (30b) and Lambda_theta, Psi_theta agree with the derivation.",
        consequence="The printed sign flips the gyroscopic part of the thetadot^2 feed-forward in tau_v.",
        test="tests/test_derive.py::test_appendix2_coefficients",
    ),
    Erratum(
        id="appendix2-x-theta",
        where="Appendix 2, X_theta = D_theta/A_theta with D_theta = 1/r_w",
        paper="X_theta = 1/(r_w A_theta), with tau_w = tau1 - tau2 (Sect. 3)",
        derived="Eq. (14b) right-hand side l (tau2 - tau1)/r_w gives X_theta = -l/(r_w A_theta)",
        consequence="The printed X_theta has the wrong sign and lacks the factor l: a rotational controller "
        "built on it pushes the heading the wrong way, 5x too weakly for l = 0.2 m.",
        test="tests/test_derive.py::test_appendix2_coefficients",
    ),
    Erratum(
        id="eq38-c1-term",
        where="Eq. (38) vs eq. (37)",
        paper="tau_v omits the term in c1 edot3 that eq. (37) carries.",
        derived="Setting eq. (37) equal to -k1 sgn(s1) - k2 s1 and solving for tau_v gives an extra "
        "-c1 edot3 / X_u.",
        consequence="Without it s1 does not obey the exponential reaching law; twbr controller keeps the "
            "term.",
        test="tests/test_derive.py::test_eq38_reaching_law_algebra; "
            "tests/test_control.py::test_eq38_c1_term_kept",
    ),
    Erratum(
        id="eq40-zero-dynamics",
        where="Eq. (40), the zero dynamics (and eq. 42, 43 built on it)",
        paper="gamma_ddot = (Lambda_gamma - X_gamma Lambda_u/X_u) thetadot^2 - (C_u/A_gamma) g + "
            "(X_gamma/X_u) udot_d",
        derived="Eliminating tau_v between (30a) and (30b) also leaves (Psi_gamma - X_gamma Psi_u/X_u) "
            "gammadot^2 "
        "= r_w m_ch h sin(gamma) gammadot^2 / (A_gamma + r_w m_ch h cos(gamma)), and the gravity term is "
        "m_ch h sin(gamma) g / (A_gamma + r_w m_ch h cos(gamma)), not / A_gamma. The thetadot^2 and udot_d "
        "terms agree (given the derived Lambda_u).",
        consequence="The printed zero dynamics drops a gammadot^2 term and has the wrong denominator; twbr "
        "zero-dynamics controller uses the eliminated form from its own model. The elimination is singular "
        "where X_u = 0, cos(gamma) = -A_gamma/(r_w m_ch h) (|gamma| = 2.58 rad for Table 5).",
        test="tests/test_derive.py::test_zero_dynamics; "
            "tests/test_control.py::test_zero_dynamics_is_exact_elimination",
    ),
    Erratum(
        id="eq46-sgn-s2",
        where="Sect. 3.3, the reaching law above eq. (46)",
        paper="s3dot = -k5 sgn(s2) - k6 s2",
        derived="The rotational surface is s3: eq. (46) solves s3dot = -k5 sgn(s3) - k6 s3 (and not the "
        "printed law in s2).",
        consequence="A typo; twbr uses s3 (as eq. 46 does).",
        test="tests/test_derive.py::test_eq46_reaching_law_algebra; "
            "tests/test_control.py::test_eq46_uses_s3_not_s2",
    ),
    Erratum(
        id="initial-potential-energy",
        where="Sect. 2.4, initial potential energy",
        paper="9.78 J (and 57.57 J kinetic, 67.35 J total)",
        derived="Eq. (12), which the derived potential energy equals up to a constant, with Table 5 and "
        "gamma0 = pi/2 gives m_ch g h (1 + cos gamma0) = 7.83 J. The kinetic energy is 57.55 J with "
        "eq. (14) convention (50.63 J with Table 5 I_1w).",
        consequence="Not reproduced, cause not confirmed. h = 0.25 m instead of Table 5 value 0.2 m "
            "would give "
        "9.785 J and a kinetic energy of 57.575 J, both the paper numbers if truncated to two decimals; "
        "this is a hypothesis the paper gives no way to confirm.",
        test="tests/test_derive.py::test_initial_energies; tests/test_runner.py::test_paper_regression",
        status="unexplained",
    ),
    Erratum(
        id="fig4-triangle-path",
        where="Sect. 2.4, Fig. 4: the MM path from Table 6",
        paper="CM moves on a circle; MM's path is similar to congruent rotated equilateral triangles.",
        derived="With Table 5 (h = 0.2 m) the MM path's radius of curvature peaks 4.14 times per turn of "
        "heading (rounded squares rotating from loop to loop; 3.82 with Table 5 I_1w); CM is a circle. "
        "No slip in the equations gives 3 (modified term's sign flipped or scaled, gravity's sign, the "
        "printed Appendix 2 coefficients, eq. 13f's gyroscopic sign), nor do coarse sampling, 20 s or "
        "loose tolerances. h = 0.25 m gives 3.10 corners per turn (rotated rounded triangles) with CM "
        "still a circle and MM conserving energy.",
        consequence="Not reproduced with Table 5, cause not confirmed. h = 0.25 m, the value that also "
        "reproduces the printed energies (initial-potential-energy), reproduces the description; the "
        "corner count moves continuously with h (about 3 for h = 0.24-0.26 m) and other single changes "
        "reach 3 too (m_ch, I_yy, g, l, I_2w), though none of them also fits both printed energies: this "
        "is corroboration, not proof. docs/fig4-variants.md has the variants and numbers.",
        test="tests/test_fig4_variants.py::test_table5_h_gives_four_corners_h025_gives_triangles; "
            "tests/test_derive.py::test_initial_energies",
        status="unexplained",
    ),
    Erratum(
        id="table5-g-unit",
        where="Table 5, unit of g",
        paper="m^2 s^-1",
        derived="m s^-2: eq. (12) m_ch g h is an energy only then.",
        consequence="A typo in the unit only; the value 9.81 is used.",
        test="tests/test_derive.py::test_table5_g_unit",
    ),
    Erratum(
        id="open-loop-wheel-lift",
        where="Sect. 2.4, Figs. 4-6: the 100 s free response from Table 6",
        paper="The free response of MM (and CM) over 100 s from u0 = 4 m/s, thetadot0 = pi/5 rad/s, "
        "gamma0 = pi/2, presented as the robot's motion; the model keeps both wheels on the ground "
        "(eq. 8) and the paper does not check that the ground can hold them there.",
        derived="Newton-Euler on the chassis and both wheels along the MM motion (derive.contact_forces, "
        "whose other three equations are MM's equations of motion) gives a negative normal force on "
        "wheel 1 (left, inside the turn) from t = 0.576 s (eq. 14 wheels; 0.592 s with Table 5 I_1w), "
        "down to -12.6 N (-10.0 N), as the chassis swings through the bottom; wheel 2 stays loaded.",
        consequence="A real robot would lift its inner wheel within the first 0.6 s: the rest of the MM "
        "trajectory (the paths of Fig. 4, the responses of Fig. 5) is what the equations give, not what "
        "the robot would do. Holding it without slip would also need a friction coefficient above 1.18. "
        "CM's accelerations keep both wheels loaded (min N1 = 1.04 N), but CM is not a physical system. "
        "Each twbr report shows the normal forces and the first lift.",
        test="tests/test_derive.py::test_paper_open_loop_lifts_a_wheel; "
            "tests/test_runner.py::test_paper_regression",
    ),
)


#: Printed formulas the derivation confirms (``(where, test)``), listed in the notes so that the
#: ledger says what agrees as plainly as what does not.
AGREEMENTS: tuple[tuple[str, str], ...] = (
    ("Eq. (8) and Table 1: the no-slip constraints (from the contact-point velocities)",
     "tests/test_derive.py::test_contact_constraints_are_eq8_and_table1"),
    ("Eq. (11): the kinetic energy of the three bodies; eq. (12) up to a constant",
     "tests/test_derive.py::test_eq11_kinetic_energy_and_eq12_potential"),
    ("Eq. (13a)-(13d): the Lagrange rows for x, y, theta, phi1",
     "tests/test_derive.py::test_eq13_lagrange_rows"),
    ("Eq. (14)/(29): all three equations, for I_1w = m_w r_w^2/2; the modified term and its sign",
     "tests/test_derive.py::test_eq14_is_disc_wheel_case"),
    ("Eq. (19)-(21a): the chassis velocity, acceleration and angular velocity",
     "tests/test_derive.py::test_chassis_kinematics_eq19_eq20"),
    ("Kane and Lagrange give the same equations (Sect. 2.3: These equations are identical to (14))",
     "tests/test_derive.py::test_kane_equals_lagrange_equals_models_doc"),
    ("Energy (Sect. 2.4): MM conserves T + U, CM does not (dE/dt = m_ch h sin(gamma) thetadot^2 u)",
     "tests/test_derive.py::test_energy_identities"),
    ("Appendix 2: Psi_u, X_u, Phi_u, Lambda_gamma, Psi_gamma, X_gamma, Phi_gamma, Lambda_theta, Psi_theta",
     "tests/test_derive.py::test_appendix2_coefficients"),
)


def node_ids(erratum: Erratum) -> list[str]:
    """The pytest node ids an erratum names (``"path::name"``)."""
    return [t.strip() for t in erratum.test.split(";") if t.strip()]


def render_markdown(errata: tuple[Erratum, ...] = ERRATA) -> str:
    """``docs/paper-notes.md``: the errata ledger as Markdown."""
    lines = [
        "# Paper notes: the errata ledger",
        "",
        "<!-- Generated from twbr_cli/analysis/errata.py by "
        "`python -m twbr_cli.analysis.errata > docs/paper-notes.md`; do not edit by hand. -->",
        "",
        "Each entry is a place where Ghaffari, Shariati & Shamekhi's printed equations, appendix formulas or",
        "reported numbers disagree with twbr's own derivation (`twbr_cli/derive/`: Kane's and Lagrange's",
        "methods in sympy.physics.mechanics, shown identical) or with a run, and names the test that "
        "shows it.",
        "Only what the derivation or a run confirms is listed; *unexplained* marks a number twbr could not",
        "reproduce and whose cause it could not confirm. The paper was read in a Markdown transcription",
        "(`shared/paper/`), so a purely typographic slip may be the transcription's.",
        "",
        "`twbr derive` prints the derived equations; `twbr derive --check` holds twbr's numerical models",
        "(and `models.control_affine_terms`, the controller's Appendix 2 coefficients) to them.",
        "",
        "| id | where | status |",
        "|---|---|---|",
    ]
    for e in errata:
        lines.append(f"| [{e.id}](#{e.id}) | {e.where} | {e.status} |")
    lines.append("")
    lines += ["What the derivation confirms as printed:", ""]
    lines += [f"- {where} (`{test}`)" for where, test in AGREEMENTS]
    lines.append("")
    for e in errata:
        lines += [
            f"## {e.id}",
            "",
            f"- **Where:** {e.where}",
            f"- **Paper prints:** {e.paper}",
            f"- **Derivation / run gives:** {e.derived}",
            f"- **Consequence:** {e.consequence}",
            "- **Test:** " + ", ".join(f"`{t}`" for t in node_ids(e)),
            f"- **Status:** {e.status}",
            "",
        ]
    return "\n".join(lines)


if __name__ == "__main__":  # python -m twbr_cli.analysis.errata > docs/paper-notes.md
    print(render_markdown(), end="")
