"""The LQR controller (control/lqr.py): Riccati gains, closed-loop stability, balance from a small
tilt, the shared digital loop, the compiled twin and the batch path, and scenario validation."""

from __future__ import annotations

import numpy as np
import pytest

from twbr_cli.config.scenario import parse_scenario
from twbr_cli.control import linearize as lin
from twbr_cli.control.lqr import LqrConfig, lqr_gain
from twbr_cli.control.sliding_mode import CTRL_STATE_LABELS, ControllerConfig
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.errors import InputError
from twbr_cli.sim import batch
from twbr_cli.sim import closed_loop as sim_closed_loop
from twbr_cli.sim import metrics as sim_metrics
from twbr_cli.sim.settings import IntegrationSettings

P = RobotParams.eq14()
Q = np.diag([1.0, 100.0, 100.0, 1.0, 100.0, 1.0])
R = np.diag([0.04, 0.04])


def _linear(about: str = "turn", model: str = "MM", theta_dot: float = 1.0, u: float = 0.5):
    return lin.state_space(P, model, lin.reference_equilibrium(P, model, about, theta_dot, u))


@pytest.mark.parametrize("about", ["upright", "turn"])
def test_continuous_gain_solves_the_riccati_equation(about: str) -> None:
    A, B = _linear(about)
    K, Pm = lqr_gain(A, B, Q, R, "continuous", 1e-3)
    residual = A.T @ Pm + Pm @ A - Pm @ B @ np.linalg.solve(R, B.T @ Pm) + Q
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(Pm))
    assert np.allclose(K, np.linalg.solve(R, B.T @ Pm), rtol=1e-12, atol=0)
    assert np.all(np.linalg.eigvalsh(0.5 * (Pm + Pm.T)) > 0)
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)


def test_discrete_gain_solves_the_discrete_riccati_equation() -> None:
    A, B = _linear()
    dt = 1e-2
    K, Pm = lqr_gain(A, B, Q, R, "discrete", dt)
    Ad, Bd = lin.zoh(A, B, dt)
    G = R + Bd.T @ Pm @ Bd
    residual = Ad.T @ Pm @ Ad - Pm - Ad.T @ Pm @ Bd @ np.linalg.solve(G, Bd.T @ Pm @ Ad) + Q
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(Pm))
    assert np.all(np.abs(np.linalg.eigvals(Ad - Bd @ K)) < 1)
    # at a fast rate the discrete gain tends to the continuous one
    Kc, _ = lqr_gain(A, B, Q, R, "continuous", dt)
    Kf, _ = lqr_gain(A, B, Q, R, "discrete", 1e-5)
    assert np.max(np.abs(Kf - Kc)) < 1e-3 * np.max(np.abs(Kc)) < np.max(np.abs(K - Kc))


def test_unweighted_unstable_mode_is_refused() -> None:
    A, B = _linear("upright")
    with pytest.raises(ValueError, match="stabilis"):
        lqr_gain(A, B, np.zeros((6, 6)), R, "continuous", 1e-3)
    with pytest.raises(ValueError, match="stabilis"):  # xi and u unseen: left marginal
        lqr_gain(A, B, np.diag([0, 1, 0, 0, 1, 0.0]), R, "discrete", 1e-3)


@pytest.mark.parametrize("design", ["continuous", "discrete"])
@pytest.mark.parametrize("model", ["MM", "CM"])
def test_small_tilt_start_is_balanced_and_tracks(design: str, model: str) -> None:
    cfg = LqrConfig(model=model, params=P, design=design, theta_dot_d=0.5)
    x0 = np.array([0, 0, 0, 0.1, 0, 0, 0.0])
    tr = sim_closed_loop.simulate_closed_loop("MM", P, x0, cfg, IntegrationSettings(t_end=8.0, sample_dt=0.01))
    m = sim_metrics.closed_loop_metrics(tr, cfg)
    assert m["balanced"] and m["max_abs_theta_dot_error"] < 1e-3 and m["work_energy_residual"] < 1e-8
    assert np.isnan(tr.extra["s1"]).all()  # no sliding variables


def test_tracking_a_moving_turn_about_the_steady_turn() -> None:
    cfg = LqrConfig(model="MM", params=P, theta_dot_d=1.0, u_d=0.5, about="turn")
    x0 = np.array([0, 0, 0, 0.05, 0.5, 0, 0.0])  # at the reference speed, tilted, not yet turning
    tr = sim_closed_loop.simulate_closed_loop("MM", P, x0, cfg, IntegrationSettings(t_end=15.0, sample_dt=0.01))
    final = tr.final_state
    assert abs(final[4] - 0.5) < 1e-3 and abs(final[5] - 1.0) < 1e-3 and abs(final[3]) < 1e-3
    m = sim_metrics.closed_loop_metrics(tr, cfg)
    assert m["turn_radius"] == pytest.approx(0.5, rel=1e-2)


def test_digital_loop_is_the_sliding_mode_loop() -> None:
    """simulate_closed_loop runs any controller through compute/advance, with zero-order hold:
    every recorded torque is the law at the recorded state, held over the sample by plant_step."""
    rate = 200.0
    settings = IntegrationSettings(t_end=0.5, sample_dt=1.0 / rate)
    x0 = np.array([0, 0, 0, 0.3, 0.1, 0, 0.2])
    for cfg in (LqrConfig(model="MM", params=P, rate_hz=rate, torque_limit=3.0),
                ControllerConfig(model="MM", params=P, rate_hz=rate, boundary_layer=0.05)):
        tr = sim_closed_loop.simulate_closed_loop("MM", P, x0, cfg, settings)
        z = np.array([tr.extra[k] for k in CTRL_STATE_LABELS])
        for j in range(tr.t.size - 1):
            out = cfg.compute(tr.states[:, j], z[:, j])
            assert (float(out.tau1), float(out.tau2)) == (tr.extra["tau1"][j], tr.extra["tau2"][j])
            x_next, _ = sim_closed_loop.plant_step(tr.states[:, j], out.tau1, out.tau2, 1.0 / rate, "MM", P)
            assert np.array_equal(x_next, tr.states[:, j + 1])
            assert np.array_equal(cfg.advance(tr.states[:, j], z[:, j], out), z[:, j + 1])


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
@pytest.mark.parametrize("limit", [None, 1.5])
def test_compiled_lqr_equals_control_law(limit) -> None:
    n = 300
    rng = np.random.default_rng(3)
    x = rng.normal(size=(7, n)) * 0.5
    z = rng.normal(size=(4, n))
    cfg = LqrConfig(model="MM", params=P.replace(h=np.linspace(0.15, 0.25, n)), torque_limit=limit,
                    theta_dot_d=np.linspace(-1, 1, n), u_d=0.2)
    ref = cfg.compute(x, z)
    got = batch.lqr_control_batch(x, z, cfg)
    want = np.array([ref.tau1, ref.tau2])
    assert np.max(np.abs(got[:2] - want) / (1.0 + np.abs(want))) < 1e-12
    assert np.all(got[2] == 0) and np.isnan(got[3:]).all()


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_lqr_batch_matches_single_case(backend: str) -> None:
    x0s = np.array([[0, 0, 0, g, 0, 0, gd] for g, gd in ((np.pi / 4, 0.0), (-0.3, 0.5), (0.6, -1.0))]).T
    cfg = LqrConfig(model="MM", params=P, design="discrete", torque_limit=20.0)
    settings = IntegrationSettings(t_end=6.0, sample_dt=0.001)
    res = batch.simulate_closed_loop_batch("MM", P, x0s, cfg, 6.0, backend=backend)
    for i in range(3):
        tr = sim_closed_loop.simulate_closed_loop("MM", P, x0s[:, i], cfg, settings)
        m = sim_metrics.closed_loop_metrics(tr, cfg)
        assert np.max(np.abs(res.final_states[:, i] - tr.final_state)) < 1e-12  # measured 5e-16
        for k in ("final_abs_gamma", "peak_abs_tau1", "peak_abs_tau2", "max_abs_theta_dot_error",
                  "max_abs_heading_error", "max_abs_gamma", "balanced", "outcome"):
            assert res.metrics[k][i] == pytest.approx(float(m[k]), rel=1e-9, abs=1e-12), k


def test_lqr_backends_agree_with_per_case_parameters() -> None:
    n = 8
    x0 = np.zeros((7, n))
    x0[3] = np.linspace(-0.5, 0.5, n)
    cfg = LqrConfig(model="CM", params=P.replace(h=np.linspace(0.18, 0.22, n)), about="upright")
    a = batch.simulate_closed_loop_batch("MM", P, x0, cfg, 1.0, backend="numpy")
    b = batch.simulate_closed_loop_batch("MM", P, x0, cfg, 1.0, backend="numba")
    assert np.max(np.abs(a.final_states - b.final_states)) < 1e-12
    assert cfg.gain.shape == (2, 6, n) and not np.allclose(cfg.gain[..., 0], cfg.gain[..., -1])


SCENARIO = """\
name: lqr-test
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.1, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 1, sample_dt: 0.01}
controller:
  model: modified
  gains: {k1: 2}
cases:
  - id: L
    kind: closed_loop
    model: modified
    controller: {CTRL}
"""


def _problems(ctrl: str) -> list[str]:
    with pytest.raises(InputError) as info:
        parse_scenario(SCENARIO.replace("{CTRL}", ctrl), "s.yaml")
    return info.value.problems


def test_scenario_builds_an_lqr_and_ignores_top_level_sliding_mode_keys() -> None:
    s = parse_scenario(SCENARIO.replace("{CTRL}", "{law: lqr, design: discrete, q: [1, 2, 3, 4, 5, 6]}"), "s")
    cfg = s.cases[0].controller
    assert isinstance(cfg, LqrConfig) and cfg.design == "discrete" and np.array_equal(np.diag(cfg.Q), range(1, 7))


@pytest.mark.parametrize("ctrl,message", [
    ("{law: lqr, q: [1, 2, 3]}", "must be 6 numbers (the diagonal) or a 6x6 matrix"),
    ("{law: lqr, q: [1, 2, 3, 4, 5, -6]}", "must be positive semi-definite"),
    ("{law: lqr, r: [[1, 0.5], [0, 1]]}", "must be symmetric"),
    ("{law: lqr, r: [1, 0]}", "must be positive definite"),
    ("{law: lqr, q: [0, 1, 0, 0, 1, 0]}", "no stabilising solution"),  # the tilt unseen
    ("{law: lqr, boundary_layer: 0.1}", "a sliding_mode option; this case's controller law is lqr"),
    ("{law: sliding_mode, design: discrete}", "an lqr option"),
    ("{law: lqr, gamma_d: 0.1}", "gamma_d must be 0"),
    ("{law: pid}", "must be one of sliding_mode, lqr"),
    ("{law: lqr, design: fast}", "must be one of continuous, discrete"),
])
def test_bad_lqr_input_is_one_located_line(ctrl: str, message: str) -> None:
    problems = _problems(ctrl)
    assert len(problems) == 1 and message in problems[0], problems
    assert problems[0].split(":")[0].isdigit() or problems[0].startswith("line") or ":" in problems[0]
