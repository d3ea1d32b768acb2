"""Physics oracles for the models (issue 2, item 9): energy identities, the mass matrix,
and the straight line on which MM and CM coincide.

The energy identities are checked two ways: through ``dynamics_models.energy_rate`` and, independently
of it, by differentiating ``dynamics_models.total_energy`` numerically along ``dynamics_models.rhs``.
"""

from __future__ import annotations

import conftest
import numpy as np
import pytest
from scipy.integrate import simpson

from twbr_cli.dynamics import models as dynamics_models
from twbr_cli.dynamics.models import Model
from twbr_cli.dynamics.params import PARAM_KEYS, RobotParams
from twbr_cli.dynamics.state import Idx
from twbr_cli.sim.open_loop import simulate_open_loop
from twbr_cli.sim.settings import IntegrationSettings

RNG_SEED = 20240613


def random_states(n: int, rng: np.random.Generator) -> np.ndarray:
    """A batch ``(7, n)`` of states covering every tilt, both yaw senses, fast and slow."""
    return conftest.random_states(rng, n)


def random_params(n: int, rng: np.random.Generator) -> RobotParams:
    """Parameters each scaled by a random factor in [0.3, 3] around Table 5 (arrays (n,))."""
    return conftest.random_params(rng, n, spread=(0.3, 3.0))


def numerical_energy_rate(state, p, tau1=0.0, tau2=0.0, model=Model.MODIFIED, eps=1e-6):
    """dE/dt by a central difference of ``total_energy`` along ``rhs`` (independent of energy_rate)."""
    f = dynamics_models.rhs(0.0, state, p, (tau1, tau2), model)
    return (dynamics_models.total_energy(state + eps * f, p) - dynamics_models.total_energy(state - eps * f, p)) / (2 * eps)


@pytest.mark.parametrize("p_kind", ["table5", "eq14", "random"])
def test_mm_conserves_energy_from_random_states(p_kind: str) -> None:
    rng = np.random.default_rng(RNG_SEED)
    n = 400
    x = random_states(n, rng)
    p = {"table5": RobotParams.table5(), "eq14": RobotParams.eq14(), "random": random_params(n, rng)}[p_kind]
    rate = dynamics_models.energy_rate(x, p, model=Model.MODIFIED)
    scale = np.abs(dynamics_models.total_energy(x, p)) + 1.0
    np.testing.assert_allclose(rate / scale, 0.0, atol=1e-12)
    num = numerical_energy_rate(x, p, model=Model.MODIFIED)
    np.testing.assert_allclose(num / scale, 0.0, atol=1e-7)


def test_mm_conserves_energy_along_trajectories() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    settings = IntegrationSettings(t_end=5.0, sample_dt=0.05, rtol=1e-11, atol=1e-11)
    for x0 in random_states(4, rng).T:
        traj = simulate_open_loop(Model.MODIFIED, RobotParams.eq14(), x0, settings)
        e = traj.energy
        assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-8


def test_cm_energy_rate_is_the_missing_term_pointwise() -> None:
    rng = np.random.default_rng(RNG_SEED + 2)
    n = 400
    x = random_states(n, rng)
    p = random_params(n, rng)
    expected = p.m_ch * p.h * np.sin(x[Idx.gamma]) * x[Idx.theta_dot] ** 2 * x[Idx.u]
    scale = np.abs(expected) + np.abs(dynamics_models.total_energy(x, p)) + 1.0
    np.testing.assert_allclose((dynamics_models.energy_rate(x, p, model=Model.CONVENTIONAL) - expected) / scale, 0, atol=1e-12)
    np.testing.assert_allclose((numerical_energy_rate(x, p, model=Model.CONVENTIONAL) - expected) / scale, 0, atol=1e-7)


def test_cm_energy_change_along_trajectory_integrates_the_missing_term() -> None:
    """E(t) - E0 = int_0^t m_ch h sin(gamma) thetadot^2 u dt' along a CM trajectory (paper state)."""
    p = RobotParams.eq14()
    x0 = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])
    settings = IntegrationSettings(t_end=4.0, sample_dt=0.0005, rtol=1e-12, atol=1e-12)
    traj = simulate_open_loop(Model.CONVENTIONAL, p, x0, settings)
    s = traj.states
    power = p.m_ch * p.h * np.sin(s[Idx.gamma]) * s[Idx.theta_dot] ** 2 * s[Idx.u]
    e = traj.energy
    # cumulative Simpson at every 200th sample (0.1 s), against E - E0
    for k in range(200, traj.t.size, 200):
        work = simpson(power[: k + 1], x=traj.t[: k + 1])
        assert abs((e[k] - e[0]) - work) < 1e-7 * abs(e[0])
    assert np.max(np.abs(e - e[0])) > 1e-2  # the identity is not trivially 0 = 0 here


def test_mm_energy_rate_with_torques_is_motor_power() -> None:
    rng = np.random.default_rng(RNG_SEED + 3)
    n = 400
    x = random_states(n, rng)
    p = random_params(n, rng)
    tau1, tau2 = rng.uniform(-3, 3, n), rng.uniform(-3, 3, n)
    power = dynamics_models.motor_power(x, p, tau1, tau2)
    scale = np.abs(power) + np.abs(dynamics_models.total_energy(x, p)) + 1.0
    np.testing.assert_allclose((dynamics_models.energy_rate(x, p, tau1, tau2, Model.MODIFIED) - power) / scale, 0, atol=1e-12)
    num = numerical_energy_rate(x, p, tau1, tau2, Model.MODIFIED)
    np.testing.assert_allclose((num - power) / scale, 0, atol=1e-7)
    assert np.median(np.abs(power)) > 0.1  # torques do real work in this sample


def test_mm_constant_torque_trajectory_energy_equals_work() -> None:
    p = RobotParams.table5()
    x0 = np.array([0, 0, 0.3, 2.5, 1.0, 0.4, -0.5])
    tau = (0.7, -0.2)
    settings = IntegrationSettings(t_end=3.0, sample_dt=0.0005, rtol=1e-12, atol=1e-12)
    traj = simulate_open_loop(Model.MODIFIED, p, x0, settings, tau=tau)
    power = dynamics_models.motor_power(traj.states, p, *tau)
    work = simpson(power, x=traj.t)
    e = traj.energy
    assert abs(work) > 0.1
    assert abs((e[-1] - e[0]) - work) < 1e-7 * (abs(e[0]) + abs(work))


def test_mass_matrix_is_symmetric_positive_definite() -> None:
    rng = np.random.default_rng(RNG_SEED + 4)
    n = 500
    x = random_states(n, rng)
    p = random_params(n, rng)
    M = np.moveaxis(dynamics_models.mass_matrix(x, p), -1, 0)  # (n, 3, 3)
    np.testing.assert_array_equal(M, np.swapaxes(M, 1, 2))
    eig = np.linalg.eigvalsh(M)
    assert np.all(eig > 0)
    # and T = 1/2 v^T M v is the kinetic energy the module reports
    v = x[[Idx.u, Idx.theta_dot, Idx.gamma_dot]].T
    T = 0.5 * np.einsum("ni,nij,nj->n", v, M, v)
    np.testing.assert_allclose(T, dynamics_models.kinetic_energy(x, p), rtol=1e-13)


@pytest.mark.parametrize("theta0", [0.0, 0.7, -2.0])
def test_straight_line_is_identical_in_mm_and_cm(theta0: float) -> None:
    """With thetadot = 0 the modified term vanishes: both models give the same trajectory."""
    p = RobotParams.table5()
    x0 = np.array([0.5, -0.2, theta0, np.pi / 2, 4.0, 0.0, np.pi / 10])
    settings = IntegrationSettings(t_end=10.0, sample_dt=0.01)
    mm = simulate_open_loop(Model.MODIFIED, p, x0, settings)
    cm = simulate_open_loop(Model.CONVENTIONAL, p, x0, settings)
    np.testing.assert_array_equal(mm.states, cm.states)
    assert np.all(mm.states[Idx.theta_dot] == 0.0)
    # and it is a straight line along the initial heading
    d = mm.states[[Idx.x, Idx.y]] - x0[[Idx.x, Idx.y], None]
    cross = d[0] * np.sin(theta0) - d[1] * np.cos(theta0)
    np.testing.assert_allclose(cross, 0.0, atol=1e-12)
    assert np.ptp(mm.states[Idx.gamma]) > 1.0  # the pendulum does swing


def test_turning_separates_mm_from_cm() -> None:
    """The converse: with thetadot0 != 0 the two models part (Sect. 2.4's point)."""
    p = RobotParams.eq14()
    x0 = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])
    settings = IntegrationSettings(t_end=5.0, sample_dt=0.05)
    mm = simulate_open_loop(Model.MODIFIED, p, x0, settings)
    cm = simulate_open_loop(Model.CONVENTIONAL, p, x0, settings)
    assert np.max(np.abs(mm.states[Idx.theta] - cm.states[Idx.theta])) > 0.5


@pytest.mark.parametrize("model", [Model.MODIFIED, Model.CONVENTIONAL])
@pytest.mark.parametrize("tau", [(0.0, 0.0), (0.8, -1.3)])
def test_scalar_rhs_equals_models_rhs(model: Model, tau: tuple[float, float]) -> None:
    """simulate's fast single-case right-hand side is dynamics_models.rhs, to rounding."""
    from twbr_cli.sim.open_loop import scalar_rhs

    rng = np.random.default_rng(RNG_SEED + 5)
    for _ in range(50):
        base = RobotParams.table5()
        p = base.replace(**{key: float(getattr(base, key) * rng.uniform(0.3, 3.0)) for key in PARAM_KEYS})
        x = random_states(1, rng)[:, 0]
        want = dynamics_models.rhs(0.0, x, p, tau, model)
        got = scalar_rhs(p, tau, model)(0.0, x)
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.max(np.abs(want)))


def test_scalar_rhs_non_finite_state_gives_nan() -> None:
    from twbr_cli.sim.open_loop import scalar_rhs

    x = np.array([0, 0, np.inf, 1.0, 1.0, 0.1, 0.1])
    assert np.all(np.isnan(scalar_rhs(RobotParams.table5())(0.0, x)))
