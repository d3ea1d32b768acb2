"""Ground contact forces: the numeric ``dynamics_contact.wheel_contact_forces`` against the sympy
Newton-Euler derivation (``derive.contact_forces``), and physical checks that need neither.

The symbolic derivation takes ~10 s; ``derive.contact_forces`` keeps it on disk with the other
derivations (``derive.cache``), and the slow test below holds that copy to a fresh derivation.
"""

from __future__ import annotations

import conftest
import numpy as np
import pytest

from twbr_cli.dynamics import contact as dynamics_contact
from twbr_cli.dynamics import models as dynamics_models
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.dynamics.state import Idx

PARAMS = (RobotParams.table5(), RobotParams.eq14())


def _random_states(rng: np.random.Generator, n: int) -> np.ndarray:
    return conftest.random_states(rng, n, x=(0, 0), y=(0, 0), theta=(-np.pi, np.pi), gamma=(-np.pi, np.pi),
                                  u=(-5, 5), theta_dot=(-3, 3), gamma_dot=(-12, 12))


def _random_params(rng: np.random.Generator, n: int) -> RobotParams:
    return conftest.random_params(rng, n, spread=(0.5, 2.0))


@pytest.mark.parametrize("model", ["modified", "conventional"])
def test_numeric_equals_symbolic(model: str) -> None:
    """At random states, torques and parameters the numpy formulas equal the sympy ones,
    with the accelerations of the derived equations of the same model."""
    derive = pytest.importorskip("twbr_cli.derive")
    pytest.importorskip("sympy")
    rng = np.random.default_rng(7)
    n = 500
    x = _random_states(rng, n)
    p = _random_params(rng, n)
    tau1, tau2 = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    got = dynamics_contact.wheel_contact_forces(x, p, tau1, tau2, model)
    c = dynamics_models.as_model(model).coupling
    want = derive.contact_forces_numeric()(x[Idx.gamma], x[Idx.u], x[Idx.theta_dot], x[Idx.gamma_dot],
                                           tau1, tau2, c * np.ones(n), p)
    for name, value in zip(dynamics_contact.ContactForces._fields, got):
        scale = 1.0 + np.abs(want[name])
        assert np.max(np.abs(value - want[name]) / scale) < 1e-10, name


def test_newton_euler_residuals_are_the_equations_of_motion() -> None:
    """The three Newton-Euler equations not used for the forces are MM's equations of motion
    (so MM's forces are those of a physical motion), and CM misses the modified term in yaw."""
    derive = pytest.importorskip("twbr_cli.derive")
    sm = pytest.importorskip("sympy")
    s = derive.symbols()
    _, residuals = derive.contact_forces()
    M, f = derive.equations("modified")
    acc = sm.Matrix([s["u_dot"], s["theta_ddot"], s["gamma_ddot"]])
    eom = M * acc - f  # rows u, theta, gamma
    assert sm.simplify(sm.expand_trig(residuals["forward"] - eom[0])) == 0
    assert sm.simplify(sm.expand_trig(residuals["yaw"] - eom[1])) == 0
    assert sm.simplify(sm.expand_trig(residuals["pitch"] - eom[2])) == 0
    Mc, fc = derive.equations("conventional")
    yaw_cm = (Mc * acc - fc)[1]
    modified = s["m_ch"] * s["h"] * sm.sin(s["gamma"]) * s["theta_dot"] * s["u"]
    assert sm.simplify(residuals["yaw"] - yaw_cm - modified) == 0


@pytest.mark.slow
def test_cached_contact_forces_equal_a_fresh_derivation() -> None:
    """What the other tests read from the disk cache is what the derivation gives now."""
    sm = pytest.importorskip("sympy")
    from twbr_cli.derive import contact as derive_contact

    forces, residuals = derive_contact.contact_forces()
    fresh = derive_contact._compute_contact_forces()
    for got, want in ((forces, fresh["forces"]), (residuals, fresh["residuals"])):
        assert set(got) == set(want)
        for k in want:
            assert sm.simplify(got[k] - want[k]) == 0, k


@pytest.mark.parametrize("p", PARAMS, ids=["table5", "eq14"])
def test_rest_upright_splits_the_weight(p: RobotParams) -> None:
    x = np.zeros(7)
    cf = dynamics_contact.wheel_contact_forces(x, p)
    half = (p.m_ch + 2 * p.m_w) * p.g / 2
    assert cf.N1 == pytest.approx(half, rel=1e-14)
    assert cf.N2 == pytest.approx(half, rel=1e-14)
    assert cf.F_x1 == 0 and cf.F_x2 == 0 and cf.F_y == 0


@pytest.mark.parametrize("model", ["modified", "conventional"])
def test_vertical_newton(model: str) -> None:
    """``N1 + N2 = (m_ch + 2 m_w) g + m_ch d^2/dt^2 (h cos gamma)``, the second derivative
    taken numerically along the model's own flow (an independent check of the vertical sum)."""
    rng = np.random.default_rng(3)
    p = RobotParams.eq14()
    x = _random_states(rng, 200)
    tau1, tau2 = rng.uniform(-2, 2, 200), rng.uniform(-2, 2, 200)
    cf = dynamics_contact.wheel_contact_forces(x, p, tau1, tau2, model)

    def height_rate(state: np.ndarray) -> np.ndarray:  # d/dt (h cos gamma)
        return -p.h * np.sin(state[Idx.gamma]) * state[Idx.gamma_dot]

    dt = 1e-6
    xdot = dynamics_models.rhs(0.0, x, p, (tau1, tau2), model)
    zdd = (height_rate(x + dt * xdot) - height_rate(x - dt * xdot)) / (2 * dt)
    want = (p.m_ch + 2 * p.m_w) * p.g + p.m_ch * zdd
    np.testing.assert_allclose(cf.N1 + cf.N2, want, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("p", PARAMS, ids=["table5", "eq14"])
def test_steady_turn_loads_the_outer_wheel(p: RobotParams) -> None:
    """Upright, driving forward and turning left (thetadot > 0) with no torque: udot, thetaddot
    and gammaddot are zero at that instant, and the outer (right) wheel 2 carries more; the
    transfer is the hand-worked roll balance about the axle midpoint (centripetal force at
    each body's height plus the wheels' gyroscopic moment)."""
    u, thd = 3.0, 0.8
    x = np.array([0.0, 0.0, 0.0, 0.0, u, thd, 0.0])
    for model in ("modified", "conventional"):
        udot, thdd, gdd = dynamics_models.speed_derivatives(x, p, 0.0, 0.0, model)
        assert udot == 0 and thdd == 0 and gdd == 0
        cf = dynamics_contact.wheel_contact_forces(x, p, model=model)
        assert cf.N2 > cf.N1
        transfer = ((p.m_ch * (p.r_w + p.h) + 2 * p.m_w * p.r_w) * u * thd + 2 * p.I_1w * u * thd / p.r_w) / p.l
        assert cf.N2 - cf.N1 == pytest.approx(transfer, rel=1e-12)
        assert cf.N1 + cf.N2 == pytest.approx((p.m_ch + 2 * p.m_w) * p.g, rel=1e-14)
        assert cf.F_y == pytest.approx((p.m_ch + 2 * p.m_w) * u * thd, rel=1e-14)  # centripetal
    mirrored = dynamics_contact.wheel_contact_forces(np.array([0, 0, 0, 0, u, -thd, 0.0]), p)
    assert mirrored.N1 > mirrored.N2  # turning right loads wheel 1


def test_broadcasts() -> None:
    rng = np.random.default_rng(1)
    x = _random_states(rng, 5)
    p = RobotParams.eq14()
    batch = dynamics_contact.wheel_contact_forces(x, p, 0.5, -0.2)
    for k in range(5):
        single = dynamics_contact.wheel_contact_forces(x[:, k], p, 0.5, -0.2)
        for a, b in zip(batch, single):
            assert np.shape(a) == (5,)
            assert a[k] == pytest.approx(float(b), rel=1e-15, abs=1e-12)
