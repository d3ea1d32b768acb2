"""The symbolic derivation (Kane = Lagrange = twbr's models), the paper's printed formulas
held against it, the energy identities, ``twbr derive`` and the errata ledger.

Most tests use the cached derivation (``derive._derived``, computed once per process, ~9 s
without a cache file); the tests that redo both derivations from scratch are marked slow.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sm = pytest.importorskip("sympy")
from sympy.core.function import AppliedUndef  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from twbr_cli import derive  # noqa: E402
from twbr_cli.analysis import errata  # noqa: E402
from twbr_cli.cli import app  # noqa: E402
from twbr_cli.dynamics import models as dynamics_models  # noqa: E402
from twbr_cli.dynamics.params import PARAM_KEYS, RobotParams  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
S = derive.symbols() if derive.sm is not None else {}


def _nonzero_somewhere(expr) -> bool:
    """``expr`` is not zero at one of three random rational points (evaluated to 40 digits; an
    identically zero expression gives rounding noise near 1e-40 there): proof that it is not
    identically zero, without sympy's simplify, whose time on a non-zero trigonometric
    expression depends on the hash seed (once over 10 minutes on CI)."""
    rng = np.random.default_rng(7)
    free = sorted(sm.sympify(expr).free_symbols, key=str)
    for _ in range(3):
        point = {v: sm.Rational(int(rng.integers(100, 3000)), 1000) for v in free}
        value = sm.sympify(expr).subs(point).evalf(40)
        if value.is_number and value.is_finite and abs(value) > 1e-20:
            return True
    return False


def _circle_normal_form(expr):
    """The numerator of ``expr`` (a rational function of symbols and of sines and cosines of
    symbols or their multiples) with each ``sin(a)``, ``cos(a)`` a variable ``s_a``, ``c_a``,
    reduced modulo ``s_a**2 + c_a**2 - 1``: zero exactly when ``expr`` is identically zero.
    (Those relations, one per angle, are a Groebner basis: their leading terms ``s_a**2`` are
    coprime; the ideal they generate is prime, so a polynomial vanishing wherever they do lies
    in it.) None when ``expr`` holds anything else (another function, a power of a symbol with a
    symbolic exponent), which this test cannot decide. Functions of time and their derivatives
    count as symbols."""
    e = sm.sympify(expr)
    # time derivatives and functions of time (dynamicsymbols): independent variables here
    for kind in (sm.Derivative, AppliedUndef):
        e = e.xreplace({f: sm.Dummy(str(f)) for f in e.atoms(kind)})
    e = sm.expand_trig(e)
    angles = sorted({f.args[0] for f in e.atoms(sm.sin, sm.cos)}, key=str)
    variables, relations = {}, []
    for i, a in enumerate(angles):
        s_, c_ = sm.Dummy(f"s{i}"), sm.Dummy(f"c{i}")
        variables.update({sm.sin(a): s_, sm.cos(a): c_})
        relations.append(s_**2 + c_**2 - 1)
    num = sm.numer(sm.together(e.xreplace(variables)))
    if any(not isinstance(f, sm.Symbol) for f in num.atoms(sm.Function, sm.Symbol)):
        return None
    gens = [v for a in angles for v in (variables[sm.sin(a)], variables[sm.cos(a)])]
    gens += sorted(num.free_symbols - set(gens), key=str)
    if not gens:
        return sm.expand(num)
    try:
        poly = sm.Poly(num, *gens)
    except sm.PolynomialError:
        return None
    if not relations:
        return poly.as_expr()
    _, remainder = sm.reduced(poly.as_expr(), relations, *gens, order="lex")
    return remainder


def _zero(expr) -> bool:
    """Identically zero: a point where it is not says no at once; else the exact reduction of
    :func:`_circle_normal_form` (deterministic, a fraction of a second), and only for what it
    cannot decide sympy's simplify, whose time depends on the hash seed (once over 25 minutes of
    CI on an identity of test_zero_dynamics)."""
    if _nonzero_somewhere(expr):
        return False
    form = _circle_normal_form(expr)
    if form is not None:
        return form == 0
    return sm.simplify(sm.expand_trig(sm.simplify(expr))) == 0


def test_the_circle_normal_form_decides_trigonometric_identities() -> None:
    g, t, a, b = sm.symbols("gamma theta a b")
    assert _circle_normal_form(sm.sin(g) ** 2 + sm.cos(g) ** 2 - 1) == 0
    assert _circle_normal_form(sm.sin(2 * g) - 2 * sm.sin(g) * sm.cos(g)) == 0
    assert _circle_normal_form(a / (1 + sm.cos(g)) - a * (1 - sm.cos(g)) / sm.sin(g) ** 2) == 0
    assert _circle_normal_form(sm.cos(g - t) - sm.cos(g) * sm.cos(t) - sm.sin(g) * sm.sin(t)) == 0
    assert _circle_normal_form(sm.sin(g) ** 2 - sm.cos(g) ** 2) != 0
    assert _circle_normal_form(a * sm.sin(g) - b * sm.sin(g)) != 0  # zero only where a = b
    assert _circle_normal_form(sm.exp(g) - 1) is None and _circle_normal_form(a**b - 1) is None


def _all_zero(mat) -> bool:
    return all(_zero(e) for e in sm.Matrix(mat))


def _params_syms():
    return [S[k] for k in PARAM_KEYS]


# ---------------------------------------------------------------------------------------------
# Kinematics and constraints
# ---------------------------------------------------------------------------------------------


def test_contact_constraints_are_eq8_and_table1() -> None:
    """The contact-point velocities give eq. (8); Table 1's f_ij span the same constraints."""
    robot = derive.build_robot()
    cons = derive.contact_constraints(robot)
    u, v, wth, wg, w1, w2 = robot.speeds
    l, r_w = S["l"], S["r_w"]
    assert _zero(cons["k1_x"] - (u - l * wth - r_w * w1))
    assert _zero(cons["k2_x"] - (u + l * wth - r_w * w2))
    assert _zero(cons["k1_y"] - v) and _zero(cons["k2_y"] - v)  # one side-slip constraint for both
    assert cons["k1_z"] == 0 and cons["k2_z"] == 0
    # Table 1 in qdots, through the kinematic equations, is (v, -(k1_x), -(k2_x)).
    table1 = [sm.simplify(c.subs(robot.qd_to_speeds)) for c in derive.table1_qdot_constraints(robot)]
    assert _zero(table1[0] - v)
    assert _zero(table1[1] + cons["k1_x"])
    assert _zero(table1[2] + cons["k2_x"])
    # The admissible motions satisfy them: A S = 0.
    A = sm.Matrix(derive.table1_qdot_constraints(robot)).jacobian(robot.qd)
    assert _all_zero(A * derive.admissible_motions(robot))


def test_eq6_eq7_constraints() -> None:
    """Errata eq7-phi2-sign: the contact velocity of wheel 1 is eq. (6) (up to sign) and eq. (8);
    eq. (7) as printed has +r_w phi2dot where the derivation and eq. (8) have -r_w phi2dot."""
    robot = derive.build_robot()
    x, y, th, ga, p1, p2 = robot.q
    xd, yd, thd, _, p1d, p2d = robot.qd
    l, r_w = S["l"], S["r_w"]
    k1 = robot.k1.vel(robot.N).express(robot.F1).dot(robot.F1.x)
    k2 = robot.k2.vel(robot.N).express(robot.F1).dot(robot.F1.x)
    fwd = xd * sm.cos(th) + yd * sm.sin(th)
    eq6 = -fwd + l * thd + r_w * p1d
    eq7 = fwd + l * thd + r_w * p2d
    eq8 = (fwd - l * thd - r_w * p1d, fwd + l * thd - r_w * p2d)
    assert _zero(k1 + eq6) and _zero(k1 - eq8[0]) and _zero(k2 - eq8[1])
    assert not _zero(k2 - eq7) and not _zero(k2 + eq7)
    assert _zero(k2 - eq7 + 2 * r_w * p2d)  # only the sign of r_w phi2dot differs


def test_wheel_kinematics_eq8_eq19() -> None:
    """Errata eq19-wheel-labels: with eq. (8), wheel 1 (at +l) moves at u - l thetadot; the paper's
    eq. (19) gives its 'first wheel' B_2 the velocity u + l thetadot (the second wheel's)."""
    robot = derive.build_robot()
    u, v, wth, *_ = robot.speeds
    l, r_w = S["l"], S["r_w"]
    v1 = robot.c1.vel(robot.N).subs(robot.qd_to_speeds).express(robot.F1).subs(v, 0)
    v2 = robot.c2.vel(robot.N).subs(robot.qd_to_speeds).express(robot.F1).subs(v, 0)
    assert _zero(v1.dot(robot.F1.x) - (u - l * wth)) and _zero(v1.dot(robot.F1.y))
    assert _zero(v2.dot(robot.F1.x) - (u + l * wth))
    eq19_P2 = u + l * wth  # the paper's v^P2, "the first wheel"
    assert not _zero(v1.dot(robot.F1.x) - eq19_P2)
    assert _zero(v2.dot(robot.F1.x) - eq19_P2)
    # and omega^B2 = (u + l thd)/r_w j_1 + thd k_1 is wheel 2's once phi2dot = (u + l thd)/r_w (eq. 8)
    w_2 = robot.W2.ang_vel_in(robot.N).subs(robot.qd_to_speeds).express(robot.F1)
    w_2 = w_2.subs(robot.speeds[5], (u + l * wth) / r_w)
    assert _zero(w_2.dot(robot.F1.y) - (u + l * wth) / r_w) and _zero(w_2.dot(robot.F1.z) - wth)


def test_chassis_kinematics_eq19_eq20() -> None:
    """Eq. (19)-(21a) for the chassis agree with the derivation (in the chassis frame)."""
    robot = derive.build_robot()
    u, v, wth, wg, *_ = robot.speeds
    h = S["h"]
    ga = robot.q[3]
    C = robot.C
    vel = robot.G.vel(robot.N).subs(robot.qd_to_speeds).subs(v, 0).express(C)
    assert _zero(vel.dot(C.x) - (wg * h + sm.cos(ga) * u))
    assert _zero(vel.dot(C.y) - wth * h * sm.sin(ga))
    assert _zero(vel.dot(C.z) - u * sm.sin(ga))
    t = derive.me.dynamicsymbols._t
    acc = robot.G.acc(robot.N).subs(robot.qd_to_speeds).express(C).doit()
    acc = acc.subs(robot.qd_to_speeds).subs({v.diff(t): 0}).subs(v, 0)
    ud, thdd, gdd = u.diff(t), wth.diff(t), wg.diff(t)
    eq20a = (sm.cos(ga) * ud + h * gdd - h * sm.sin(ga) * sm.cos(ga) * wth**2,
             h * sm.sin(ga) * thdd + 2 * h * sm.cos(ga) * wth * wg + u * wth,
             sm.sin(ga) * ud - h * wg**2 - h * sm.sin(ga) ** 2 * wth**2)
    for axis, printed in zip((C.x, C.y, C.z), eq20a):
        assert _zero(acc.dot(axis) - printed)
    om = robot.C.ang_vel_in(robot.N).subs(robot.qd_to_speeds).express(C).subs({ga.diff(t): wg})
    assert _zero(om.dot(C.x) + wth * sm.sin(ga)) and _zero(om.dot(C.y) - wg)
    assert _zero(om.dot(C.z) - wth * sm.cos(ga))


# ---------------------------------------------------------------------------------------------
# Kane = Lagrange = dynamics_models.py
# ---------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_kane_equals_lagrange_equals_models_doc() -> None:
    """Both derivations, from scratch, give the same M and f, equal to dynamics_models.py's documented
    equations (MM, general I_1w); the cached derivation equals the fresh one."""
    M_k, f_k = derive.derive_kane()
    M_l, f_l = derive.derive_lagrange()
    assert _all_zero(M_k - M_l)
    assert _all_zero(f_k - f_l)
    M_doc, f_doc = derive.models_doc_equations()
    assert _all_zero(M_k - M_doc)
    assert _all_zero(f_k - f_doc.subs(S["c"], 1))
    assert not _all_zero(f_k - f_doc.subs(S["c"], 0))  # CM is not the derived system
    cached = derive._derived()
    assert _all_zero(cached["kane_M"] - M_k) and _all_zero(cached["kane_f"] - f_k)
    assert _all_zero(cached["lagrange_M"] - M_l) and _all_zero(cached["lagrange_f"] - f_l)


def test_cached_equations_are_models_doc_for_both_models() -> None:
    M_doc, f_doc = derive.models_doc_equations()
    for model, c in (("modified", 1), ("conventional", 0)):
        M, f = derive.equations(model)
        assert _all_zero(M - M_doc)
        assert _all_zero(f - f_doc.subs(S["c"], c))
    assert _zero(derive.modified_term_of(derive.equations()[1])
                 - S["m_ch"] * S["h"] * sm.sin(S["gamma"]) * S["theta_dot"] * S["u"])


def test_derivation_matches_speed_derivatives_numerically() -> None:
    """The lambdified derivation solved numerically equals dynamics_models.speed_derivatives (MM, CM)."""
    rng = np.random.default_rng(7)
    state, p, tau1, tau2 = derive._random_cases(300, rng)
    pargs = [np.asarray(getattr(p, k), dtype=float) for k in PARAM_KEYS]
    for model in dynamics_models.Model:
        c = np.full(300, model.coupling)
        for method in ("kane", "lagrange"):
            fM, ff, _ = derive._numeric_equations(method)
            args = [state[3], state[4], state[5], state[6], tau1, tau2, c] + pargs
            M, f = fM(*args), ff(*args)[:, 0]
            vdot = np.linalg.solve(np.moveaxis(M, -1, 0), np.moveaxis(f, -1, 0)[..., None])[..., 0].T
            ref = np.array(dynamics_models.speed_derivatives(state, p, tau1, tau2, model))
            np.testing.assert_allclose(vdot, ref, rtol=1e-11, atol=1e-11 * np.max(np.abs(ref)))
            np.testing.assert_allclose(M, dynamics_models.mass_matrix(state, p), rtol=1e-13, atol=1e-15)


def test_check_models_passes_and_catches_a_missing_term(monkeypatch: pytest.MonkeyPatch) -> None:
    residuals = derive.check_residuals(samples=500, seed=1)
    assert set(residuals) == {"mass_matrix", "forcing", "speed_derivatives", "control_affine_terms", "energy"}
    assert max(residuals.values()) < derive.CHECK_TOLERANCE
    assert derive.check_models(samples=500, seed=1) == max(residuals.values())
    real = dynamics_models.forcing

    def forcing_without_gyro(state, p, tau1=0.0, tau2=0.0, model=dynamics_models.Model.MODIFIED):
        f_u, f_th, f_g = real(state, p, tau1, tau2, model)
        g = state[3]
        return f_u, f_th + p.K_gamma * np.sin(2 * g) * state[6] * state[5], f_g

    monkeypatch.setattr(dynamics_models, "forcing", forcing_without_gyro)
    assert derive.check_models(samples=200, seed=1) > 1e-3
    monkeypatch.undo()
    real_U = dynamics_models.potential_energy
    monkeypatch.setattr(dynamics_models, "potential_energy", lambda state, p: real_U(state, p) * (1 + 1e-6))
    assert derive.check_residuals(samples=50)["energy"] > 1e-7


def test_eq14_is_disc_wheel_case() -> None:
    """Errata wheel-spin-inertia: eq. (14) as printed is the derived system with I_1w = m_w r_w^2/2,
    and differs from it for any other I_1w (Table 5's 0.009 kg m^2 among them)."""
    acc = sm.Matrix([S["u_dot"], S["theta_ddot"], S["gamma_ddot"]])
    M, f = derive.equations("modified", disc_wheels=True)
    derived_rows = M * acc - f
    for printed, derived_row in zip(derive.eq14_printed(), derived_rows):
        assert _zero(printed - derived_row)
    M_gen, f_gen = derive.equations("modified")
    general = M_gen * acc - f_gen
    diff_u = sm.simplify(derive.eq14_printed()[0] - general[0])
    # the difference is (m_w - 2 I_1w/r_w^2) udot: zero only for the disc wheel
    assert _zero(diff_u - (S["m_w"] - 2 * S["I_1w"] / S["r_w"] ** 2) * S["u_dot"])
    p = RobotParams.table5()
    assert abs(p.I_1w - 0.5 * p.m_w * p.r_w**2) > 0.03
    assert RobotParams.eq14().M_u == pytest.approx(p.m_ch + 3 * p.m_w, rel=1e-15)


def test_eq13_lagrange_rows() -> None:
    """Errata eq13-lagrange-rows: the six Lagrange rows with multipliers vs eq. (13) as printed
    (with Table 1's right-hand sides where (13a) and (13f) print none)."""
    robot = derive.build_robot()
    eom, lam, _ = derive.derive_lagrange_full(robot)
    t = derive.me.dynamicsymbols._t
    x, y, th, ga, p1, p2 = robot.q
    xd, yd, thd, gd = (q.diff(t) for q in (x, y, th, ga))
    xdd, ydd, thdd, gdd, p1dd, p2dd = (q.diff(t, 2) for q in robot.q)
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = _params_syms()
    l1, l2, l3 = lam
    tau1, tau2 = S["tau1"], S["tau2"]
    sg, cg, st, ct = sm.sin(ga), sm.cos(ga), sm.sin(th), sm.cos(th)
    K = I_xx + m_ch * h**2 - I_zz
    printed = {
        "13a": (2 * m_w + m_ch) * xdd + m_ch * h * (gdd * cg * ct - gd**2 * sg * ct - thdd * sg * st
                                                   - 2 * gd * thd * cg * st - thd**2 * sg * ct)
        - (-st * l1 - ct * l2 - ct * l3),
        "13b": (2 * m_w + m_ch) * ydd + h * m_ch * ((-thd**2 - gd**2) * sg * st + 2 * thd * gd * cg * ct
                                                   + gdd * cg * st + thdd * sg * ct)
        - (ct * l1 - st * l2 - st * l3),
        "13c": 2 * (m_w * l**2 + I_2w) * thdd + (I_xx + m_ch * h**2) * sg**2 * thdd + I_zz * cg**2 * thdd
        + (m_ch * h**2 + I_xx - I_zz) * sm.sin(2 * ga) * thd * gd
        + m_ch * h * (-st * sg * xdd + sg * ct * ydd)
        - l * (l2 - l3),
        "13d": I_1w * p1dd - (tau1 + r_w * l2),
        "13e": I_1w * p1dd - (tau2 + r_w * l3),  # as printed: phi1 where phi2 belongs
        "13f": (m_ch * h**2 + I_yy) * gdd + m_ch * h * (xdd * ct + ydd * st + yd * thd * ct) * cg
        - sm.Rational(1, 2) * (-I_xx - m_ch * h**2 + I_zz) * thd**2 * sm.sin(2 * ga)
        - m_ch * h * (yd * thd * cg * ct) - m_ch * g * h * sg - (-tau1 - tau2),
    }
    # Robot.q order: x y theta gamma phi1 phi2
    rows = dict(zip(("13a", "13b", "13c", "13f", "13d", "13e"), eom))
    agree = {k for k in printed if _zero(printed[k] - rows[k])}
    assert agree == {"13a", "13b", "13c", "13d"}
    assert _zero(rows["13e"] - (I_1w * p2dd - tau2 - r_w * l3))  # the phi2 row
    # (13f) differs exactly by the sign of the gyroscopic term: the derived row has -K/2 sin(2g) thd^2
    assert _zero(printed["13f"] - rows["13f"] - K * sm.sin(2 * ga) * thd**2)


def test_eq11_kinetic_energy_and_eq12_potential() -> None:
    """The bodies' kinetic energy is eq. (11); under the constraints it is 1/2 v^T M v with the
    equations' own M; the potential energy is eq. (12) up to a constant."""
    robot = derive.build_robot()
    _, T, U = derive.lagrangian(robot)
    x, y, th, ga, p1, p2 = robot.q
    xd, yd, thd, gd, p1d, p2d = robot.qd
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = _params_syms()
    eq11 = ((2 * m_w + m_ch) / 2 * (xd**2 + yd**2) + I_1w / 2 * (p1d**2 + p2d**2)
            + (I_2w + m_w * l**2) * thd**2
            + (I_xx + m_ch * h**2) / 2 * thd**2 * sm.sin(ga) ** 2 + (I_yy + h**2 * m_ch) / 2 * gd**2
            + I_zz / 2 * thd**2 * sm.cos(ga) ** 2
            + m_ch * h * gd * sm.cos(ga) * (xd * sm.cos(th) + yd * sm.sin(th))
            + m_ch * h * thd * sm.sin(ga) * (-xd * sm.sin(th) + yd * sm.cos(th)))
    assert _zero(T - eq11)
    M, _ = derive.equations()
    v = sm.Matrix([S["u"], S["theta_dot"], S["gamma_dot"]])
    T_red, U_red, _ = derive._derived_energy()
    assert _zero(T_red - (v.T * M * v)[0] / 2)
    eq12 = m_ch * g * h * sm.cos(S["gamma"]) + m_ch * g * h
    assert sm.simplify(U_red - eq12).free_symbols.isdisjoint({S["gamma"]})


def test_energy_identities() -> None:
    """dE/dt = 0 (MM, no torque), m_ch h sin(g) thd^2 u (CM, no torque); with torques the motors' power
    tau1 (phi1dot - gdot) + tau2 (phi2dot - gdot) (MM), plus the same extra term (CM)."""
    extra = S["m_ch"] * S["h"] * sm.sin(S["gamma"]) * S["theta_dot"] ** 2 * S["u"]
    no_tau = {S["tau1"]: 0, S["tau2"]: 0}
    dE, power = derive.energy_rate_identity("modified")
    assert _zero(dE.subs(no_tau))
    assert _zero(dE - power)
    dE_cm, power_cm = derive.energy_rate_identity("conventional")
    assert _zero(dE_cm.subs(no_tau) - extra)
    assert _zero(dE_cm - power_cm - extra)
    assert not _zero(extra)


def test_initial_energies() -> None:
    """Errata initial-potential-energy and wheel-spin-inertia: the derived energies at Table 6's state."""
    T, U, _ = derive._derived_energy()
    names = ("gamma", "u", "theta_dot", "gamma_dot") + PARAM_KEYS
    fT = sm.lambdify([S[n] for n in names], T)
    eq12 = S["m_ch"] * S["g"] * S["h"] * (1 + sm.cos(S["gamma"]))
    fU = sm.lambdify([S[n] for n in names], eq12)
    x0 = (np.pi / 2, 4.0, np.pi / 5, np.pi / 10)

    def energies(p: RobotParams) -> tuple[float, float]:
        args = list(x0) + [getattr(p, k) for k in PARAM_KEYS]
        return float(fT(*args)), float(fU(*args))

    T5, U5 = energies(RobotParams.table5())
    T14, U14 = energies(RobotParams.eq14())
    assert round(T5, 2) == 50.63 and round(T14, 2) == 57.55 and round(U5, 2) == 7.83
    assert abs(U14 - 9.78) > 1.9  # the paper's 9.78 J is not reproduced with Table 5
    T14h, U14h = energies(RobotParams.eq14().replace(h=0.25))  # the hypothesis, not a finding
    assert int(T14h * 100) / 100 == 57.57 and int(U14h * 100) / 100 == 9.78
    # and dynamics_models.py computes the same energies from its own M
    state = np.array([0, 0, 0, *x0])
    assert dynamics_models.kinetic_energy(state, RobotParams.eq14()) == pytest.approx(T14, rel=1e-14)


def test_table5_g_unit() -> None:
    """Errata table5-g-unit: m_ch g h (eq. 12) is an energy only with g in m s^-2."""
    from sympy.physics import units as su

    base = [su.kilogram, su.meter, su.second]
    joule = su.convert_to(su.joule, base)
    for unit, ok in ((su.meter / su.second**2, True), (su.meter**2 / su.second, False)):
        ratio = sm.simplify(su.convert_to(su.kilogram * unit * su.meter, base) / joule)
        assert ratio.is_number is ok


# ---------------------------------------------------------------------------------------------
# Appendix 2, eq. (30), zero dynamics (eq. 40), reaching laws (eq. 38, 46)
# ---------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_affine_form_is_exact() -> None:
    """The derived accelerations are exactly eq. (30) with the derived coefficients."""
    for model in ("modified", "conventional"):
        M, f = derive.equations(model)
        ud, thdd, gdd = derive._solve_accelerations(M, f)
        c = derive.appendix2_coefficients(model)
        thd, gd, u, g = S["theta_dot"], S["gamma_dot"], S["u"], S["g"]
        tv, tw = S["tau1"] + S["tau2"], S["tau1"] - S["tau2"]
        assert _zero(ud - (c["Lambda_u"] * thd**2 + c["Psi_u"] * gd**2 + c["X_u"] * tv + c["Phi_u"] * g))
        assert _zero(gdd - (c["Lambda_gamma"] * thd**2 + c["Psi_gamma"] * gd**2 + c["X_gamma"] * tv
                            + c["Phi_gamma"] * g))
        assert _zero(thdd - (c["Lambda_theta"] * thd * u + c["Psi_theta"] * gd * thd + c["X_theta"] * tw))
    assert derive.appendix2_coefficients("conventional")["Lambda_theta"] == 0


@pytest.mark.slow
def test_appendix2_coefficients() -> None:
    """Errata appendix2-lambda-u and appendix2-x-theta: Appendix 2 as printed vs derived (disc wheels,
    its convention): all agree but Lambda_u (a sign) and X_theta (sign and factor l); and
    dynamics_models.control_affine_terms, which the controller uses, equals the derived coefficients."""
    derived = derive.appendix2_coefficients("modified", disc_wheels=True)
    printed = derive.appendix2_printed()
    agree = {k for k in derive.AFFINE_NAMES if _zero(derived[k] - printed[k])}
    assert agree == set(derive.AFFINE_NAMES) - {"Lambda_u", "X_theta"}
    ga = S["gamma"]
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, g, r_w, l, h = _params_syms()
    A_u, B_u, C_u = 3 * m_w + m_ch, h * m_ch * sm.cos(ga), -h * m_ch * sm.sin(ga)
    A_g, B_g = I_yy + m_ch * h**2, h * m_ch * sm.cos(ga)
    C_g = -sm.Rational(1, 2) * (I_xx + m_ch * h**2 - I_zz) * sm.sin(2 * ga)
    den = A_u * A_g - B_u * B_g
    assert _zero(derived["Lambda_u"] - (B_u * C_g - A_g * C_u) / den)
    A_th = printed["X_theta"] * r_w  # 1/A_theta
    assert _zero(derived["X_theta"] + l * printed["X_theta"])
    assert _zero(derived["X_theta"] + l / r_w * A_th)
    # dynamics_models.control_affine_terms (probed from the numerical model) = the derivation, lambdified
    rng = np.random.default_rng(3)
    n = 400
    base = RobotParams.table5()
    p = RobotParams(**{k: getattr(base, k) * rng.uniform(0.5, 2.0, n) for k in PARAM_KEYS})
    gam = rng.uniform(-np.pi, np.pi, n)
    for model in dynamics_models.Model:
        ref = dynamics_models.control_affine_terms(gam, p, model)
        der = derive.appendix2_numeric(gam, p, model.value)
        for k in dynamics_models.AFFINE_TERMS:
            scale = np.max(np.abs(der[k])) + 1e-300
            np.testing.assert_allclose(ref[k], der[k], rtol=1e-9, atol=1e-11 * scale, err_msg=f"{model} {k}")
    assert tuple(dynamics_models.AFFINE_TERMS) == derive.AFFINE_NAMES


@pytest.mark.slow
def test_zero_dynamics() -> None:
    """Errata eq40-zero-dynamics: eliminating tau_v between (30a) and (30b) (sympy.solve on the derived
    equations) vs eq. (40) as printed."""
    tv, udd = sm.Symbol("tau_v"), S["u_dot_d"]
    M, f = derive.equations("modified")
    acc = sm.Matrix([S["u_dot"], S["theta_ddot"], S["gamma_ddot"]])
    rows = (M * acc - f).subs({S["tau1"]: tv / 2, S["tau2"]: tv / 2, S["u_dot"]: udd})
    sol = sm.solve([rows[0], rows[2]], [tv, S["gamma_ddot"]], dict=True)[0]
    gdd = sol[S["gamma_ddot"]]
    thd, gd, g = S["theta_dot"], S["gamma_dot"], S["g"]
    derived = derive.appendix2_coefficients("modified")
    terms = {"ZD_theta2": thd**2, "ZD_gamma2": gd**2, "ZD_g": g, "ZD_udot": udd}
    assert _zero(gdd - sum(derived[k] * v for k, v in terms.items()))
    ga = S["gamma"]
    m_ch, m_w, I_xx, I_yy, I_zz, I_1w, I_2w, _, r_w, l, h = _params_syms()
    den = I_yy + m_ch * h**2 + r_w * m_ch * h * sm.cos(ga)
    assert _zero(derived["ZD_gamma2"] - r_w * m_ch * h * sm.sin(ga) / den)
    assert _zero(derived["ZD_g"] - m_ch * h * sm.sin(ga) / den)
    # printed eq. (40), disc-wheel convention: the gammadot^2 term is missing, the gravity term's
    # denominator is A_gamma; the udot_d term agrees; the thetadot^2 term agrees only with the
    # derived Lambda_u (the printed one has the sign slip of appendix2-lambda-u)
    disc = derive.appendix2_coefficients("modified", disc_wheels=True)
    printed = derive.eq40_printed()
    assert printed["ZD_gamma2"] == 0 and not _zero(disc["ZD_gamma2"])
    assert not _zero(disc["ZD_g"] - printed["ZD_g"])
    assert _zero(disc["ZD_g"] - printed["ZD_g"] * (I_yy + m_ch * h**2) / den)
    assert _zero(disc["ZD_udot"] - printed["ZD_udot"])
    pa = derive.appendix2_printed()
    assert not _zero(disc["ZD_theta2"] - printed["ZD_theta2"])
    assert _zero(disc["ZD_theta2"] - (pa["Lambda_gamma"] - pa["X_gamma"] * disc["Lambda_u"] / pa["X_u"]))
    # the controller's own coefficients (dynamics_models.control_affine_terms) give the same elimination
    rng = np.random.default_rng(5)
    gam = rng.uniform(-2.4, 2.4, 200)
    p = RobotParams.table5()
    ref = dynamics_models.control_affine_terms(gam, p)
    num = derive.appendix2_numeric(gam, p)
    ratio = ref["X_gamma"] / ref["X_u"]
    np.testing.assert_allclose(ref["Psi_gamma"] - ratio * ref["Psi_u"], num["ZD_gamma2"],
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ref["Phi_gamma"] - ratio * ref["Phi_u"], num["ZD_g"], rtol=1e-9, atol=1e-12)
    # the elimination is singular where X_u = 0: cos(gamma) = -A_gamma / (r_w m_ch h)
    gam_sing = np.arccos(-p.A_gamma / (p.r_w * p.m_ch * p.h))
    assert abs(dynamics_models.control_affine_terms(gam_sing, p)["X_u"]) < 1e-14
    assert gam_sing == pytest.approx(2.58, abs=0.005)


def test_eq38_reaching_law_algebra() -> None:
    """Errata eq38-c1-term: solving eq. (37) = -k1 sgn(s1) - k2 s1 for tau_v gives eq. (38) plus
    -c1 edot3 / X_u."""
    Lu, Pu, Xu, Fu, thd, gd, g, udd, c1, e3d, k1, k2, sg1, s1, tv = sm.symbols(
        "Lambda_u Psi_u X_u Phi_u thd gd g udot_d c1 e3dot k1 k2 sgn_s1 s1 tau_v")
    s1dot = Lu * thd**2 + Pu * gd**2 + Xu * tv + Fu * g - udd + c1 * e3d  # eq. (37)
    tau_v = sm.solve(sm.Eq(s1dot, -k1 * sg1 - k2 * s1), tv)[0]
    eq38 = -Lu / Xu * thd**2 - Pu / Xu * gd**2 - Fu / Xu * g + udd / Xu - k1 / Xu * sg1 - k2 / Xu * s1
    assert sm.simplify(tau_v - eq38 + c1 * e3d / Xu) == 0
    assert sm.simplify(tau_v - eq38) != 0


def test_eq46_reaching_law_algebra() -> None:
    """Errata eq46-sgn-s2: eq. (46) makes s3dot = -k5 sgn(s3) - k6 s3, not the printed law in s2."""
    Lt, Pt, Xt, thd, u, gd, thdd_d, c3, e1d, k5, k6, sg3, s3, sg2, s2 = sm.symbols(
        "Lambda_theta Psi_theta X_theta thd u gd thdd_d c3 e1dot k5 k6 sgn_s3 s3 sgn_s2 s2")
    tau_w = (-Lt / Xt * thd * u - Pt / Xt * gd * thd + thdd_d / Xt - c3 / Xt * e1d
             - k5 / Xt * sg3 - k6 / Xt * s3)  # eq. (46)
    s3dot = Lt * thd * u + Pt * gd * thd + Xt * tau_w - thdd_d + c3 * e1d  # eq. (45)
    assert sm.simplify(s3dot - (-k5 * sg3 - k6 * s3)) == 0
    assert sm.simplify(s3dot - (-k5 * sg2 - k6 * s2)) != 0


# ---------------------------------------------------------------------------------------------
# twbr derive
# ---------------------------------------------------------------------------------------------

runner = CliRunner()


def test_cli_derive_check_exit_code_and_last_line() -> None:
    result = runner.invoke(app, ["derive", "--check", "--samples", "300", "--seed", "2"])
    assert result.exit_code == 0, result.output
    last = result.output.strip().splitlines()[-1]
    m = re.fullmatch(r"largest relative residual: (\S+)", last)
    assert m and float(m.group(1)) < derive.CHECK_TOLERANCE


def test_cli_derive_check_fails_on_a_wrong_model(monkeypatch: pytest.MonkeyPatch) -> None:
    real = dynamics_models.mass_matrix_entries

    def wrong(gamma, p):  # Table 5's I_1w forgotten in M_u: the paper's slip, the other way round
        M_u, B, J, A = real(gamma, p)
        return M_u - 2 * p.I_1w / p.r_w**2, B, J, A

    monkeypatch.setattr(dynamics_models, "mass_matrix_entries", wrong)
    result = runner.invoke(app, ["derive", "--check", "--samples", "50"])
    assert result.exit_code == 1
    assert float(result.output.strip().splitlines()[-1].split(":")[1]) > 1e-3


@pytest.mark.parametrize(("fmt", "marker"), [("text", "[[ h*m_ch*theta_dot*u*sin(gamma) ]]"),
                                             ("markdown", r"\boxed{"), ("latex", r"\underbrace{")])
def test_cli_derive_formats_mark_the_modified_term(fmt: str, marker: str) -> None:
    result = runner.invoke(app, ["derive", "--format", fmt])
    assert result.exit_code == 0, result.output
    assert result.output.count(marker) == 1
    assert "I_1w" in result.output or "I_{1w}" in result.output
    cm = runner.invoke(app, ["derive", "--format", fmt, "--model", "CM"])
    assert cm.exit_code == 0 and marker not in cm.output
    # and nothing says a term is marked: CM has none (its note says so instead)
    assert not re.search(r"is boxed|marks the modified term", cm.output), cm.output
    assert "The conventional model has no modified term" in cm.output


def test_rendered_terms_are_the_derived_equations() -> None:
    """What ``twbr derive`` prints (lhs terms = rhs) is the derived M vdot = f, term for term."""
    acc = sm.Matrix([S["u_dot"], S["theta_ddot"], S["gamma_ddot"]])
    for model in ("modified", "conventional"):
        M, f = derive.equations(model)
        eqs = derive.equation_terms(model)
        for row, eq in zip(M * acc - f, eqs):
            assert _zero(sum(t for t, _ in eq["lhs"]) - eq["rhs"] - row)
        marked = [t for eq in eqs for t, m in eq["lhs"] if m]
        assert len(marked) == (1 if model == "modified" else 0)


def test_cli_derive_bad_options() -> None:
    result = runner.invoke(app, ["derive", "--format", "html"])
    assert result.exit_code == 2 and "--format" in result.output
    result = runner.invoke(app, ["derive", "--model", "kim"])
    assert result.exit_code == 2 and "--model" in result.output
    for bad in ("-3", "1.5"):  # numpy's default_rng takes whole numbers >= 0: a usage error, not a bug
        result = runner.invoke(app, ["derive", "--check", "--samples", "5", "--seed", bad])
        assert result.exit_code == 2 and "--seed" in result.output, result.output
        assert "internal error" not in result.output


def test_import_does_not_import_sympy() -> None:
    """``import twbr_cli.derive`` leaves sympy unimported (~0.35 s) until a derivation runs."""
    code = "import sys, twbr_cli.derive as d; assert 'sympy' not in sys.modules; d.symbols(); assert 'sympy' in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_cache_round_trip_and_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    d = derive._derived()
    back = derive._deserialise(derive._serialise(d))
    assert set(back) == set(d)
    for k, v in d.items():
        if isinstance(v, dict):
            assert all(sm.simplify(back[k][kk] - vv) == 0 for kk, vv in v.items())
        else:
            assert _all_zero(sm.Matrix([back[k]]) - sm.Matrix([v]))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    path = derive._cache_path()
    assert path.parent == tmp_path / "twbr"
    assert path.name.startswith("derive-") and len(path.stem) == len("derive-") + 16


# ---------------------------------------------------------------------------------------------
# The errata ledger
# ---------------------------------------------------------------------------------------------


def test_paper_notes_in_sync() -> None:
    committed = (ROOT / "docs" / "paper-notes.md").read_text()
    assert committed == errata.render_markdown(), "run: python -m twbr_cli.analysis.errata > docs/paper-notes.md"


def test_agreements_name_existing_tests() -> None:
    text = (ROOT / "tests" / "test_derive.py").read_text()
    for _, node in errata.AGREEMENTS:
        path, _, name = node.partition("::")
        assert path == "tests/test_derive.py" and re.search(rf"^def {name}\(", text, re.M), node


def test_errata_name_existing_tests() -> None:
    ids = set()
    for e in errata.ERRATA:
        assert e.status in ("confirmed", "unexplained")
        assert e.id not in ids
        ids.add(e.id)
        nodes = errata.node_ids(e)
        assert nodes, e.id
        for node in nodes:
            path, _, name = node.partition("::")
            file = ROOT / path
            if path != "tests/test_derive.py" and not file.exists():
                continue  # another engineer's test file, not yet written
            assert re.search(rf"^def {re.escape(name)}\(", file.read_text(), re.M), node
        # every erratum is checked here, in the derivation's own tests
        assert any(n.startswith("tests/test_derive.py::") for n in nodes), e.id
        for field in (e.id, e.where, e.test, e.status):  # rendered verbatim in HTML (autoescape)
            assert not set(field) & set("<>&'\""), (e.id, field)


# ---------------------------------------------------------------------------------------------
# Ground contact: the paper's open-loop case (Sect. 2.4) lifts a wheel
# ---------------------------------------------------------------------------------------------

TABLE6 = np.array([0.0, 0.0, 0.0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])


@pytest.mark.parametrize(("params", "lift"), [(RobotParams.eq14(), 0.5757), (RobotParams.table5(), 0.5918)],
                         ids=["eq14", "table5"])
def test_paper_open_loop_lifts_a_wheel(params: RobotParams, lift: float) -> None:
    """Errata open-loop-wheel-lift: along the paper's MM free response (Table 6 start) the symbolic
    Newton-Euler normal force on wheel 1 (left, inside the turn) falls below zero at t ~ 0.58 s,
    while wheel 2 stays loaded; CM's (non-physical) accelerations keep both wheels loaded over
    the same span."""
    from twbr_cli.sim.metrics import first_crossing
    from twbr_cli.sim.open_loop import simulate_open_loop
    from twbr_cli.sim.settings import IntegrationSettings

    settings = IntegrationSettings(t_end=1.0, sample_dt=1e-3)
    forces = derive.contact_forces_numeric()
    for model, c in (("modified", 1.0), ("conventional", 0.0)):
        traj = simulate_open_loop(model, params, TABLE6, settings)
        x = traj.states
        n = forces(x[3], x[4], x[5], x[6], 0.0 * x[3], 0.0 * x[3], c + 0.0 * x[3], params)
        assert n["N2"].min() > 0
        if model == "modified":
            t_lift = first_crossing(traj.t, n["N1"])
            assert t_lift == pytest.approx(lift, abs=1e-3)
            assert n["N1"][traj.t < t_lift - 0.01].min() > 0
        else:
            assert n["N1"].min() > 0
