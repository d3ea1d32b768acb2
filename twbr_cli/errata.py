"""The errata ledger: where the paper's printed equations or numbers disagree with
twbr's derivation or runs. Rendered in ``docs/paper-notes.md`` and in the open-loop report.

Each entry lists only what twbr's own derivation (:mod:`twbr_cli.derive`) or run confirms,
and names the test that shows it. ``status`` is one of:

- ``"confirmed"``: the derivation or a run shows the slip and the test checks it;
- ``"unexplained"``: the paper's number is not reproduced and no cause is confirmed.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Erratum:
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
        where="Eq. (14)/(29) vs Table 5",
        paper="Coefficients 3 m_w (eq. 14a) and an extra m_w l^2 (eq. 14b); Table 5 lists I_1w = 0.009 kg m^2.",
        derived="M_u = m_ch + 2 m_w + 2 I_1w/r_w^2 and J holds 2 I_1w l^2/r_w^2: eq. (14) is the case "
        "I_1w = m_w r_w^2/2 = 0.0479 kg m^2, not Table 5's 0.009 kg m^2.",
        consequence="Two different robots: with Table 5's I_1w, M_u = 6.318 kg instead of 7.182 kg and the "
        "initial kinetic energy is 50.63 J instead of 57.55 J. twbr keeps I_1w a parameter and ships both scenarios.",
        test="tests/test_derive.py::test_eq14_is_disc_wheel_case",
    ),
    Erratum(
        id="appendix2-lambda-u",
        where="Appendix 2, Lambda_u",
        paper="Lambda_u = (-B_u C_gamma - A_gamma C_u) / (A_u A_gamma - B_u B_gamma)",
        derived="Lambda_u = (+B_u C_gamma - A_gamma C_u) / (A_u A_gamma - B_u B_gamma)",
        consequence="The printed sign flips the gyroscopic part of the thetadot^2 feed-forward in tau_v.",
        test="tests/test_derive.py::test_appendix2_coefficients",
    ),
    Erratum(
        id="appendix2-x-theta",
        where="Appendix 2, X_theta = D_theta/A_theta with D_theta = 1/r_w",
        paper="X_theta = 1/(r_w A_theta), with tau_w = tau1 - tau2 (Sect. 3)",
        derived="Eq. (14b)'s right-hand side l (tau2 - tau1)/r_w gives X_theta = -l/(r_w A_theta)",
        consequence="The printed X_theta has the wrong sign and lacks the factor l: a rotational controller "
        "built on it pushes the heading the wrong way, 5x too weakly for l = 0.2 m.",
        test="tests/test_derive.py::test_appendix2_coefficients",
    ),
    Erratum(
        id="eq38-c1-term",
        where="Eq. (38) vs eq. (37)",
        paper="tau_v omits the term in c1 edot3 that eq. (37) carries.",
        derived="Setting eq. (37) equal to -k1 sgn(s1) - k2 s1 gives an extra -c1 edot3 / X_u in tau_v.",
        consequence="Without it s1 does not obey the exponential reaching law; twbr's controller keeps the term.",
        test="tests/test_control.py",
    ),
    Erratum(
        id="eq40-zero-dynamics",
        where="Eq. (40), the zero dynamics",
        paper="gamma_ddot = (Lambda_gamma - X_gamma Lambda_u/X_u) thetadot^2 - (C_u/A_gamma) g + (X_gamma/X_u) udot_d",
        derived="Eliminating tau_v between (30a) and (30b) also leaves (Psi_gamma - X_gamma Psi_u/X_u) gammadot^2, "
        "and the gravity term is m_ch h sin(gamma) g / (A_gamma + r_w m_ch h cos(gamma)), not / A_gamma.",
        consequence="The printed zero dynamics drops a gammadot^2 term and has the wrong denominator; twbr's "
        "zero-dynamics controller uses the eliminated form from its own model.",
        test="tests/test_derive.py::test_zero_dynamics",
    ),
    Erratum(
        id="eq46-sgn-s2",
        where="Sect. 3.3, the reaching law above eq. (46)",
        paper="s3dot = -k5 sgn(s2) - k6 s2",
        derived="The rotational surface is s3: s3dot = -k5 sgn(s3) - k6 s3, as eq. (46) itself uses.",
        consequence="A typo; twbr uses s3 (as eq. 46 does).",
        test="tests/test_control.py",
    ),
    Erratum(
        id="initial-potential-energy",
        where="Sect. 2.4, initial potential energy",
        paper="9.78 J",
        derived="Eq. (12) with Table 5 and gamma0 = pi/2: m_ch g h (1 + cos gamma0) = 7.83 J.",
        consequence="Not reproduced, cause not confirmed. h = 0.25 m instead of Table 5's 0.2 m would give "
        "9.785 J and a kinetic energy of 57.575 J, both the paper's numbers if truncated to two decimals; "
        "this is a hypothesis the paper gives no way to confirm.",
        test="tests/test_runner.py::test_paper_regression",
        status="unexplained",
    ),
    Erratum(
        id="table5-g-unit",
        where="Table 5, unit of g",
        paper="m^2 s^-1",
        derived="m s^-2",
        consequence="A typo in the unit only; the value 9.81 is used.",
        test="(dimensional; no test)",
    ),
)
