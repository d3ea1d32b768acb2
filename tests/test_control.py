"""Tests of the sliding-mode controller and the digital closed loop (twbr_cli.control).

Oracles: the controller's own model (the reaching laws hold exactly when its torques drive
it), the analytic solution of the reaching law, ``solve_ivp`` re-integrating the held torques,
and the work-energy identity of the modified model.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twbr_cli.control import sliding_mode as control_sliding_mode
from twbr_cli.control.sliding_mode import CIdx, ControllerConfig, Gains
from twbr_cli.dynamics import models as dynamics_models
from twbr_cli.dynamics.models import Model
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.dynamics.state import Idx
from twbr_cli.sim import closed_loop as sim_closed_loop
from twbr_cli.sim import metrics as sim_metrics
from twbr_cli.sim.open_loop import integrate
from twbr_cli.sim.settings import IntegrationSettings, Trajectory

P = RobotParams()
P_OTHER = RobotParams(m_ch=4.5, h=0.17, I_yy=0.05, l=0.22, r_w=0.28, I_1w=0.02)
PAPER_X0 = np.array([0.0, 0.0, 0.0, math.pi / 4, 0.0, 0.0, 0.0])


def random_states(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A batch of plant states (7, n) and controller states (4, n), away from singular tilts."""
    rng = np.random.default_rng(seed)
    x = np.empty((7, n))
    x[Idx.x], x[Idx.y] = rng.normal(0, 3, n), rng.normal(0, 3, n)
    x[Idx.theta] = rng.uniform(-4, 4, n)
    x[Idx.gamma] = rng.uniform(-1.2, 1.2, n)
    x[Idx.u] = rng.normal(0, 2, n)
    x[Idx.theta_dot] = rng.normal(0, 1.5, n)
    x[Idx.gamma_dot] = rng.normal(0, 1.5, n)
    z = rng.normal(0, 1, (control_sliding_mode.N_CTRL, n))
    return x, z


def sdots_on_own_model(x: np.ndarray, z: np.ndarray, cfg: ControllerConfig):
    """Apply control_step's torques to the controller's own model; return s and sdot."""
    tau1, tau2, (s1, s2, s3), z_next = control_sliding_mode.control_step(0.0, x, z, cfg)
    udot, thdd, gdd = dynamics_models.speed_derivatives(x, cfg.params, tau1, tau2, cfg.model)
    g = cfg.gains
    udot_d = (z_next[CIdx.u_d] - z[CIdx.u_d]) / cfg.dt
    e4 = x[Idx.u] - z[CIdx.u_d]
    s1dot = udot - udot_d + g.c1 * e4
    s2dot = gdd + g.c2 * x[Idx.gamma_dot]
    s3dot = thdd + g.c3 * (x[Idx.theta_dot] - cfg.theta_dot_d)
    return (s1, s2, s3), (s1dot, s2dot, s3dot), udot - udot_d


# ----------------------------------------------------------------------- model terms


@pytest.mark.parametrize("model", [Model.MODIFIED, Model.CONVENTIONAL])
@pytest.mark.parametrize("params", [P, P_OTHER], ids=["table5", "other"])
def test_zero_dynamics_is_exact_elimination(model: Model, params: RobotParams) -> None:
    """gdd = a_th thd^2 + a_gd gd^2 + a_g g + b udot along the model, for any torques."""
    x, _ = random_states(64, seed=1)
    rng = np.random.default_rng(2)
    tau1, tau2 = rng.normal(0, 3, 64), rng.normal(0, 3, 64)
    udot, _, gdd = dynamics_models.speed_derivatives(x, params, tau1, tau2, model)
    c = control_sliding_mode.zero_dynamics_terms(x[Idx.gamma], params, model)
    thd, gd = x[Idx.theta_dot], x[Idx.gamma_dot]
    pred = c["a_th"] * thd**2 + c["a_gd"] * gd**2 + c["a_g"] * params.g + c["b"] * udot
    np.testing.assert_allclose(pred, gdd, rtol=1e-10, atol=1e-10)
    # eq. (40) as printed keeps no gammadot^2 term; the model has one wherever sin(gamma) != 0
    assert np.max(np.abs(c["a_gd"])) > 0.1


def test_controller_lambda_theta_follows_its_model() -> None:
    """The CM controller lacks the modified term; the MM one has -m_ch h sin(g)/J."""
    gamma = np.linspace(-1.0, 1.0, 9)
    mm = dynamics_models.control_affine_terms(gamma, P, Model.MODIFIED)
    cm = dynamics_models.control_affine_terms(gamma, P, Model.CONVENTIONAL)
    _, _, J, _ = dynamics_models.mass_matrix_entries(gamma, P)
    np.testing.assert_allclose(mm["Lambda_theta"], -P.m_ch * P.h * np.sin(gamma) / J, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(cm["Lambda_theta"], 0.0)
    for key in ("X_u", "X_gamma", "X_theta", "Psi_theta", "Lambda_u"):
        np.testing.assert_array_equal(mm[key], cm[key])
    assert np.all(mm["X_theta"] < 0)  # tau_w = tau1 - tau2 turns the robot clockwise


# ----------------------------------------------------------------------- reaching laws


@pytest.mark.parametrize("model", [Model.MODIFIED, Model.CONVENTIONAL])
@pytest.mark.parametrize("params", [P, P_OTHER], ids=["table5", "other"])
@pytest.mark.parametrize("boundary_layer", [None, 0.05])
def test_reaching_laws_hold_on_own_model(
    model: Model, params: RobotParams, boundary_layer: float | None
) -> None:
    """With its torques applied to its own model, s1 and s3 obey their reaching laws exactly,
    and s2 obeys its law up to the coupling b * edot4 of the zero dynamics."""
    cfg = ControllerConfig(model=model, params=params, boundary_layer=boundary_layer, theta_dot_d=0.7)
    x, z = random_states(200, seed=3)
    (s1, s2, s3), (s1d, s2d, s3d), e4dot = sdots_on_own_model(x, z, cfg)
    g = cfg.gains
    sw = lambda s: control_sliding_mode.switch(s, boundary_layer)  # noqa: E731
    np.testing.assert_allclose(s1d, -g.k1 * sw(s1) - g.k2 * s1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(s3d, -g.k5 * sw(s3) - g.k6 * s3, rtol=1e-9, atol=1e-9)
    b = control_sliding_mode.zero_dynamics_terms(x[Idx.gamma], params, model)["b"]
    np.testing.assert_allclose(s2d, -g.k3 * sw(s2) - g.k4 * s2 + b * e4dot, rtol=1e-9, atol=1e-8)


def test_eq38_c1_term_kept() -> None:
    """Errata eq38-c1-term: eq. (38) as printed (no -c1 edot3 / X_u) breaks s1's reaching law
    by exactly c1 e4; twbr's tau_v keeps the term and the law holds."""
    cfg = ControllerConfig(model=Model.MODIFIED, params=P)
    x, z = random_states(50, seed=4)
    out = control_sliding_mode.control_law(x, z, cfg)
    c = dynamics_models.control_affine_terms(x[Idx.gamma], P, cfg.model)
    e4 = x[Idx.u] - z[CIdx.u_d]
    tau_v_printed = out.tau_v + cfg.gains.c1 * e4 / c["X_u"]
    udot_ours, _, _ = dynamics_models.speed_derivatives(x, P, out.tau1, out.tau2, cfg.model)
    udot_printed, _, _ = dynamics_models.speed_derivatives(x, P, 0.5 * (tau_v_printed + out.tau_w),
                                                  0.5 * (tau_v_printed - out.tau_w), cfg.model)
    law = -cfg.gains.k1 * np.sign(out.s1) - cfg.gains.k2 * out.s1
    s1dot = lambda udot: udot - out.udot_d + cfg.gains.c1 * e4  # noqa: E731
    np.testing.assert_allclose(s1dot(udot_ours), law, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(s1dot(udot_printed) - law, cfg.gains.c1 * e4, rtol=1e-7, atol=1e-9)
    assert np.max(np.abs(cfg.gains.c1 * e4)) > 0.1


def test_eq46_uses_s3_not_s2() -> None:
    """Errata eq46-sgn-s2: the rotational law is -k5 sgn(s3) - k6 s3, not in s2."""
    cfg = ControllerConfig(model=Model.MODIFIED, params=P)
    x, z = random_states(400, seed=5)
    (s1, s2, s3), (_, _, s3d), _ = sdots_on_own_model(x, z, cfg)
    k5, k6 = cfg.gains.k5, cfg.gains.k6
    np.testing.assert_allclose(s3d, -k5 * np.sign(s3) - k6 * s3, rtol=1e-9, atol=1e-9)
    differ = np.sign(s2) != np.sign(s3)
    assert differ.sum() > 50
    assert np.all(np.abs(s3d - (-k5 * np.sign(s2) - k6 * s2))[differ] > 1e-3)


def test_cm_controller_on_mm_plant_misses_exactly_the_modified_term() -> None:
    """On the MM plant, a CM controller's s3 law is off by the plant's Lambda_theta thd u."""
    cfg = ControllerConfig(model=Model.CONVENTIONAL, params=P)
    x, z = random_states(100, seed=6)
    tau1, tau2, (_, _, s3), _ = control_sliding_mode.control_step(0.0, x, z, cfg)
    _, thdd, _ = dynamics_models.speed_derivatives(x, P, tau1, tau2, Model.MODIFIED)
    s3d = thdd + cfg.gains.c3 * (x[Idx.theta_dot] - cfg.theta_dot_d)
    lam = dynamics_models.control_affine_terms(x[Idx.gamma], P, Model.MODIFIED)["Lambda_theta"]
    expected = -cfg.gains.k5 * np.sign(s3) - cfg.gains.k6 * s3 + lam * x[Idx.theta_dot] * x[Idx.u]
    np.testing.assert_allclose(s3d, expected, rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------------- batching and options


def test_control_step_broadcasts_over_batch_with_array_gains_and_params() -> None:
    x, z = random_states(5, seed=7)
    k1 = np.array([1.0, 2.0, 3.0, 0.5, 2.5])
    m_ch = np.array([3.0, 3.99, 4.5, 5.0, 3.5])
    cfg = ControllerConfig(model=Model.MODIFIED, params=P.replace(m_ch=m_ch), gains=Gains(k1=k1),
                           boundary_layer=0.1, torque_limit=2.0)
    tau1, tau2, s, z_next = control_sliding_mode.control_step(0.0, x, z, cfg)
    assert tau1.shape == (5,) and z_next.shape == (control_sliding_mode.N_CTRL, 5)
    for i in range(5):
        cfg_i = ControllerConfig(model=Model.MODIFIED, params=P.replace(m_ch=float(m_ch[i])),
                                 gains=Gains(k1=float(k1[i])), boundary_layer=0.1, torque_limit=2.0)
        t1, t2, si, zi = control_sliding_mode.control_step(0.0, x[:, i], z[:, i], cfg_i)
        np.testing.assert_allclose([tau1[i], tau2[i]], [t1, t2], rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose([v[i] for v in s], si, rtol=1e-13, atol=1e-14)
        np.testing.assert_allclose(z_next[:, i], zi, rtol=1e-13, atol=1e-14)
    assert np.all(np.abs(tau1) <= 2.0) and np.all(np.abs(tau2) <= 2.0)


def test_torque_split_and_initial_state() -> None:
    cfg = ControllerConfig(model=Model.MODIFIED, params=P)
    x, z = random_states(20, seed=8)
    out = control_sliding_mode.control_law(x, z, cfg)
    np.testing.assert_allclose(out.tau1 + out.tau2, out.tau_v, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(out.tau1 - out.tau2, out.tau_w, rtol=1e-13, atol=1e-13)
    z0 = control_sliding_mode.initial_controller_state(x, cfg)
    assert z0.shape == (4, 20)
    np.testing.assert_array_equal(z0[CIdx.u_d], x[Idx.u])
    np.testing.assert_array_equal(z0[CIdx.theta_d], x[Idx.theta])
    np.testing.assert_array_equal(z0[[CIdx.xi, CIdx.xi_d]], 0.0)


def test_config_validation() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        ControllerConfig(model="modified", rate_hz=0.0)
    with pytest.raises(ValueError, match="boundary_layer"):
        ControllerConfig(model="modified", boundary_layer=-0.1)
    with pytest.raises(ValueError, match="torque_limit"):
        ControllerConfig(model="modified", torque_limit=0.0)
    with pytest.raises(ValueError, match="k3"):
        Gains(k3=-1.0)
    assert ControllerConfig(model="CM").model is Model.CONVENTIONAL
    with pytest.raises(ValueError, match="whole multiples"):
        sim_closed_loop.control_grid(IntegrationSettings(t_end=1.0, sample_dt=0.0015), ControllerConfig(model="MM"))


# ----------------------------------------------------------------------- digital closed loop


def reaching_solution(s0: float, k: float, kl: float, t: np.ndarray) -> np.ndarray:
    """Solution of sdot = -k sgn(s) - kl s from s0 (reaches 0 in finite time, then stays)."""
    a = k / kl
    sg = np.sign(s0)
    s = sg * ((abs(s0) + a) * np.exp(-kl * t) - a)
    return np.where(sg * s > 0, s, 0.0)


@pytest.mark.parametrize("model", [Model.MODIFIED, Model.CONVENTIONAL])
def test_digital_loop_follows_reaching_law_on_own_model(model: Model) -> None:
    """No mismatch: s3 follows the analytic reaching-law solution to sampling accuracy, and s1
    stays in its sliding band of width ~ k1 dt from its start at 0."""
    cfg = ControllerConfig(model=model, params=P)
    tr = sim_closed_loop.simulate_closed_loop(model, P, PAPER_X0, cfg, IntegrationSettings(t_end=3.0, sample_dt=0.01))
    s3 = tr.extra["s3"]
    g = cfg.gains
    np.testing.assert_allclose(s3, reaching_solution(s3[0], g.k5, g.k6, tr.t), atol=5 * g.k5 * cfg.dt)
    assert s3[0] == pytest.approx(-cfg.theta_dot_d)
    assert np.max(np.abs(tr.extra["s1"])) < 3 * g.k1 * cfg.dt


def test_rk4_plant_matches_solve_ivp_on_the_held_torques() -> None:
    """Replaying the held torques of a 1 s closed-loop run through solve_ivp (DOP853, 1e-13)
    reproduces the RK4 states to 1e-8, and halving the RK4 step cuts the error ~16x (order 4)."""
    cfg = ControllerConfig(model=Model.MODIFIED, params=P)
    settings = IntegrationSettings(t_end=1.0, sample_dt=cfg.dt)  # record every held torque
    tr = sim_closed_loop.simulate_closed_loop(Model.MODIFIED, P, PAPER_X0, cfg, settings)
    ref = IntegrationSettings(t_end=1.0, sample_dt=cfg.dt, rtol=1e-13, atol=1e-13)
    x_ref, x1, x2 = PAPER_X0.copy(), PAPER_X0.copy(), PAPER_X0.copy()
    err1 = err2 = 0.0
    for k in range(tr.t.size - 1):
        tau = (tr.extra["tau1"][k], tr.extra["tau2"][k])
        sol = integrate(lambda t, y, tau=tau: dynamics_models.rhs(t, y, P, tau, 1.0), x_ref, ref, "replay",
                        t_span=(tr.t[k], tr.t[k + 1]))
        x_ref = sol.y[:, -1]
        x1, _ = sim_closed_loop.plant_step(x1, tau[0], tau[1], cfg.dt, Model.MODIFIED, P, substeps=1)
        x2, _ = sim_closed_loop.plant_step(x2, tau[0], tau[1], cfg.dt, Model.MODIFIED, P, substeps=2)
        err1 = max(err1, float(np.max(np.abs(x1 - x_ref))))
        err2 = max(err2, float(np.max(np.abs(x2 - x_ref))))
    np.testing.assert_array_equal(x1, tr.states[:, -1])  # the closed loop uses exactly this scheme
    assert err1 < 1e-8
    assert 8.0 < err1 / err2 < 32.0


def test_solve_ivp_integrator_option_agrees() -> None:
    cfg = ControllerConfig(model=Model.MODIFIED, params=P, boundary_layer=0.05)
    s = IntegrationSettings(t_end=0.2, sample_dt=0.01, rtol=1e-11, atol=1e-11)
    a = sim_closed_loop.simulate_closed_loop(Model.MODIFIED, P, PAPER_X0, cfg, s)
    b = sim_closed_loop.simulate_closed_loop(Model.MODIFIED, P, PAPER_X0, cfg, s, integrator="solve_ivp")
    np.testing.assert_allclose(a.states, b.states, rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("plant", [Model.MODIFIED, Model.CONVENTIONAL])
def test_work_energy_residual(plant: Model) -> None:
    """MM plant: E - E0 - W stays at integration error. CM plant: it equals the work of CM's
    spurious power m_ch h sin(g) thd^2 u, which is far from zero (the check can fail)."""
    cfg = ControllerConfig(model=plant, params=P)
    tr = sim_closed_loop.simulate_closed_loop(plant, P, PAPER_X0, cfg, IntegrationSettings(t_end=8.0, sample_dt=0.005))
    res = tr.extra["work_energy_residual"]
    assert tr.extra["work"][-1] > 50.0  # the motors do real work
    if plant is Model.MODIFIED:
        assert np.max(np.abs(res)) < 1e-6
    else:
        S = tr.states
        spurious = P.m_ch * P.h * np.sin(S[Idx.gamma]) * S[Idx.theta_dot] ** 2 * S[Idx.u]
        w_sp = np.concatenate([[0.0], np.cumsum(0.5 * (spurious[1:] + spurious[:-1]) * np.diff(tr.t))])
        assert np.max(np.abs(res)) > 1.0
        np.testing.assert_allclose(res, w_sp, atol=2e-3 * np.max(np.abs(w_sp)))


def test_metrics_on_a_synthetic_trajectory() -> None:
    t = np.linspace(0.0, 10.0, 1001)
    states = np.zeros((7, t.size))
    states[Idx.gamma] = 0.5 * np.exp(-t)  # below 0.01 from t = ln 50 = 3.912 s
    states[Idx.theta_dot] = 1.0 + 0.1 * np.sin(t)
    tau1 = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)
    extra = {"tau1": tau1, "tau2": 0.5 * tau1, "work_energy_residual": 1e-3 * np.sin(t)}
    m = sim_metrics.closed_loop_metrics(Trajectory(t, states, Model.MODIFIED, P, extra), ControllerConfig(model="MM"))
    assert m["settle_time_gamma"] == pytest.approx(np.log(50.0), abs=0.011)
    late = t >= 5.0
    assert m["max_abs_theta_dot_error"] == pytest.approx(np.max(np.abs(0.1 * np.sin(t[late]))))
    assert m["rms_theta_dot_error"] == pytest.approx(np.sqrt(np.mean((0.1 * np.sin(t[late])) ** 2)))
    assert m["torque_total_variation_per_s"] == pytest.approx(1000 * 3.0 / 10.0)
    assert m["peak_abs_tau1"] == 1.0 and m["peak_abs_tau2"] == 0.5
    assert m["work_energy_residual"] == pytest.approx(1e-3, rel=1e-3)
    assert m["balanced"] and m["final_abs_gamma"] < 1e-4
    states[Idx.gamma, -1] = 0.02
    m = sim_metrics.closed_loop_metrics(Trajectory(t, states, Model.MODIFIED, P, extra), ControllerConfig(model="MM"))
    assert not m["balanced"] and math.isnan(m["settle_time_gamma"])


def test_boundary_layer_and_torque_limit_act() -> None:
    s = IntegrationSettings(t_end=4.0, sample_dt=0.01)
    base = ControllerConfig(model=Model.MODIFIED, params=P)
    m_sgn = sim_metrics.closed_loop_metrics(sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, base, s), base)
    smooth = base.replace(boundary_layer=0.05)
    m_bl = sim_metrics.closed_loop_metrics(sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, smooth, s), smooth)
    assert m_bl["torque_total_variation_per_s"] < 0.05 * m_sgn["torque_total_variation_per_s"]
    limited = base.replace(torque_limit=1.5)
    m_lim = sim_metrics.closed_loop_metrics(sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, limited, s), limited)
    assert m_sgn["peak_abs_tau2"] > 1.5
    assert m_lim["peak_abs_tau1"] <= 1.5 and m_lim["peak_abs_tau2"] <= 1.5


# ----------------------------------------------------------------------- the paper's study


@pytest.fixture(scope="module")
def paper_runs() -> dict[str, tuple[Trajectory, dict]]:
    s = IntegrationSettings(t_end=30.0, sample_dt=0.01)
    runs = {}
    for ctrl in (Model.MODIFIED, Model.CONVENTIONAL):
        cfg = ControllerConfig(model=ctrl, params=P)
        tr = sim_closed_loop.simulate_closed_loop(Model.MODIFIED, P, PAPER_X0, cfg, s, label=ctrl.short)
        runs[ctrl.short] = (tr, sim_metrics.closed_loop_metrics(tr, cfg))
    return runs


@pytest.mark.slow
def test_paper_both_controllers_balance(paper_runs) -> None:
    """Sect. 3.4: from gamma0 = pi/4 at rest both controllers bring the MM plant upright."""
    for _traj, m in paper_runs.values():
        assert m["balanced"]
        assert m["settle_time_gamma"] < 15.0
        assert m["work_energy_residual"] < 1e-6


@pytest.mark.slow
def test_paper_only_mm_controller_follows_the_path(paper_runs) -> None:
    """The MM controller tracks thetadot_d = 1 rad/s from 5 s on; the CM one does not: the
    missing -Lambda_theta thd u / X_theta exceeds its switching gain k5 while gamma is large,
    the yaw rate falls behind, and the robot drifts far off the circle the MM one traces."""
    tr_mm, m_mm = paper_runs["MM"]
    tr_cm, m_cm = paper_runs["CM"]
    assert m_mm["max_abs_theta_dot_error"] < 0.1
    assert m_cm["max_abs_theta_dot_error"] > 0.5
    assert m_cm["rms_theta_dot_error"] > 10 * m_mm["rms_theta_dot_error"]
    e1_mm = tr_mm.states[Idx.theta] - tr_mm.extra["theta_d"]
    e1_cm = tr_cm.states[Idx.theta] - tr_cm.extra["theta_d"]
    assert np.max(np.abs(e1_cm)) > 3 * np.max(np.abs(e1_mm))
    centre = sim_metrics.turn_centre(tr_mm.states[:, -1])
    centre_cm = sim_metrics.turn_centre(tr_cm.states[:, -1])
    assert np.hypot(*(centre_cm - centre)) > 5.0


def test_envelopes_hold_the_full_rate_range() -> None:
    """Output samples every 10 control samples alias sgn's period-2 chattering; the recorded
    envelopes hold the range over every control sample (checked against a full-rate run)."""
    cfg = ControllerConfig(model=Model.MODIFIED, params=P)
    full = sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, cfg, IntegrationSettings(t_end=1.0, sample_dt=cfg.dt))
    coarse = sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, cfg, IntegrationSettings(t_end=1.0, sample_dt=0.01))
    np.testing.assert_array_equal(coarse.states, full.states[:, ::10])
    for key in sim_closed_loop.ENVELOPE_LABELS:
        v = full.extra[key]
        lo = [v[0]] + [v[10 * (j - 1): 10 * j + 1].min() for j in range(1, coarse.t.size)]
        hi = [v[0]] + [v[10 * (j - 1): 10 * j + 1].max() for j in range(1, coarse.t.size)]
        np.testing.assert_array_equal(coarse.extra[key + "_lo"], lo)
        np.testing.assert_array_equal(coarse.extra[key + "_hi"], hi)
    # the chattering the envelope reveals: tau1 flips by ~2 k1 / X_u between samples late in the run
    assert np.min(coarse.extra["tau1_hi"][50:] - coarse.extra["tau1_lo"][50:]) > 0.5


def test_diverging_loop_is_a_clear_simulation_error() -> None:
    """The MM-based controller on a CM plant: its -Lambda_theta thd u / X_theta, which the CM
    plant does not cancel, feeds the yaw rate back on itself (thdd ~ +m_ch h sin(g) u thd / J),
    and the yaw rate runs away within 2 s. That is reported as one error naming the case and
    the time, with no numpy warnings on the way (warnings are errors in this suite)."""
    from twbr_cli.sim.settings import SimulationError

    cfg = ControllerConfig(model=Model.MODIFIED, params=P)
    with pytest.raises(SimulationError, match=r"case 'mm-on-cm': state became non-finite at t = 1\.\d+ s"):
        sim_closed_loop.simulate_closed_loop(Model.CONVENTIONAL, P, PAPER_X0, cfg,
                               IntegrationSettings(t_end=3.0, sample_dt=0.01), label="mm-on-cm")
