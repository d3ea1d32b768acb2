"""Batch simulation: the compiled twins equal dynamics_models.py / control_sliding_mode.py, and batch runs agree
with the single-case paths within the integrators' accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from twbr_cli.control import sliding_mode as control_sliding_mode
from twbr_cli.dynamics import models as dynamics_models
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.sim import batch
from twbr_cli.sim import batch_kernels as _batch_numba
from twbr_cli.sim import closed_loop as sim_closed_loop
from twbr_cli.sim import metrics as sim_metrics
from twbr_cli.sim.open_loop import simulate_open_loop
from twbr_cli.sim.settings import IntegrationSettings

P = RobotParams.eq14()


def random_states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(7, n))
    x[3] = rng.uniform(-np.pi, np.pi, n)
    x[4] *= 3.0
    return x


def random_params(n: int, seed: int = 1) -> RobotParams:
    rng = np.random.default_rng(seed)
    return RobotParams(**{k: v * rng.uniform(0.5, 1.5, n) for k, v in P.as_dict().items()})


@pytest.mark.parametrize("model", ["modified", "conventional"])
def test_compiled_rhs_equals_models(model: str) -> None:
    n = 500
    x = random_states(n)
    p = random_params(n)
    rng = np.random.default_rng(2)
    t1, t2 = rng.normal(size=n), rng.normal(size=n)
    ref = dynamics_models.rhs(0.0, x, p, (t1, t2), model)
    got = batch.rhs_batch(x, p, t1, t2, model)
    assert np.max(np.abs(got - ref) / (1.0 + np.abs(ref))) < 1e-12


def test_compiled_energy_equals_models() -> None:
    x = random_states(300)
    p = random_params(300)
    ref = dynamics_models.total_energy(x, p)
    got = _batch_numba.energy_batch(x, batch.pack_params(p, 300))
    assert np.max(np.abs(got - ref) / np.abs(ref)) < 1e-12


@pytest.mark.parametrize("model", ["modified", "conventional"])
@pytest.mark.parametrize("options", [{}, {"boundary_layer": 0.05, "torque_limit": 2.0}])
def test_compiled_controller_equals_control_law(model: str, options: dict) -> None:
    n = 400
    x = random_states(n, 3) * 0.5
    z = np.random.default_rng(4).normal(size=(4, n))
    gains = control_sliding_mode.Gains(k1=np.linspace(1, 3, n), c2=np.linspace(0.1, 1, n))
    cfg = control_sliding_mode.ControllerConfig(model=model, params=random_params(n, 5), gains=gains,
                                   theta_dot_d=np.linspace(-1, 1, n), **options)
    ref = control_sliding_mode.control_law(x, z, cfg)
    got = batch.control_batch(x, z, cfg)
    want = np.array([ref.tau1, ref.tau2, ref.udot_d, ref.s1, ref.s2, ref.s3])
    assert np.max(np.abs(got - want) / (1.0 + np.abs(want))) < 1e-12


def test_open_loop_backends_agree() -> None:
    x0 = random_states(20, 6) * 0.5
    c = np.array([1.0, 0.0] * 10)
    a = batch.simulate_open_loop_batch(c, P, x0, 1.0, 1e-3, tau=(0.1, -0.2), backend="numpy")
    b = batch.simulate_open_loop_batch(c, P, x0, 1.0, 1e-3, tau=(0.1, -0.2), backend="numba")
    assert a.backend == "numpy" and b.backend == "numba"
    assert np.max(np.abs(a.final_states - b.final_states)) < 1e-10
    np.testing.assert_allclose(a.metrics["energy_max_abs_drift"], b.metrics["energy_max_abs_drift"],
                               rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("model", ["modified", "conventional"])
def test_open_loop_batch_matches_solve_ivp(model: str) -> None:
    """RK4 at h = 1 ms over 10 s of the paper's free response vs DOP853 at rtol 1e-12.

    Measured: |x_batch - x_ivp| <= 4e-7 (MM and CM) and MM's energy drift 3e-8 J; the bound
    2e-6 is RK4's global error at this step (it scales with h^4).
    """
    x0 = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])
    tight = IntegrationSettings(t_end=10.0, sample_dt=1e-3, rtol=1e-12, atol=1e-12)
    ref = simulate_open_loop(model, P, x0, tight)
    got = batch.simulate_open_loop_batch(model, P, np.tile(x0[:, None], (1, 3)), 10.0, 1e-3)
    assert np.max(np.abs(got.final_states - ref.final_state[:, None])) < 2e-6
    drift_ref = np.max(np.abs(ref.energy - ref.energy[0]))
    if model == "modified":
        assert np.all(got.metrics["energy_max_abs_drift"] < 1e-6)
    else:  # CM drifts by O(0.3 J), sampled at the same 1 ms steps: the batch sees the same drift
        assert np.allclose(got.metrics["energy_max_abs_drift"], drift_ref, rtol=1e-3)


def test_rk4_error_is_fourth_order() -> None:
    x0 = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])
    tight = IntegrationSettings(t_end=2.0, sample_dt=0.5, rtol=1e-13, atol=1e-13)
    ref = simulate_open_loop("MM", P, x0, tight)
    errs = [np.max(np.abs(batch.simulate_open_loop_batch("MM", P, x0, 2.0, h).final_states[:, 0]
                          - ref.final_state)) for h in (4e-3, 2e-3)]
    assert 10.0 < errs[0] / errs[1] < 22.0  # 2^4 = 16


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_closed_loop_batch_matches_single_case(backend: str) -> None:
    """Same ZOH + RK4 scheme as sim_closed_loop.simulate_closed_loop, so equal to rounding (measured 5e-13)."""
    x0s = np.array([[0, 0, 0, g, 0, 0, gd] for g, gd in ((np.pi / 4, 0.0), (-0.3, 0.5), (0.6, -1.0))]).T
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=P)
    settings = IntegrationSettings(t_end=6.0, sample_dt=0.01)
    res = batch.simulate_closed_loop_batch("MM", P, x0s, cfg, 6.0, backend=backend)
    for i in range(3):
        tr = sim_closed_loop.simulate_closed_loop("MM", P, x0s[:, i], cfg, settings)
        m = sim_metrics.closed_loop_metrics(tr, cfg)
        assert np.max(np.abs(res.final_states[:, i] - tr.final_state)) < 1e-9
        assert res.metrics["final_abs_gamma"][i] == pytest.approx(m["final_abs_gamma"], rel=1e-8, abs=1e-12)
        assert res.metrics["peak_abs_tau1"][i] == pytest.approx(m["peak_abs_tau1"], rel=1e-9)
        tv = m["torque_total_variation_per_s"]
        assert res.metrics["torque_total_variation_per_s"][i] == pytest.approx(tv, rel=1e-8)
        # the batch measures at every control sample (1 kHz), the single case at its output samples
        # (100 Hz): a max over a superset, within 2 % here (the yaw rate chatters at the sample rate)
        err_b, err_s = res.metrics["max_abs_theta_dot_error"][i], m["max_abs_theta_dot_error"]
        assert err_s - 1e-12 <= err_b <= 1.02 * err_s
        assert bool(res.metrics["balanced"][i]) == m["balanced"]
        for k in ("final_abs_heading_error", "final_abs_theta_dot_error", "turn_centre_x", "turn_radius"):
            assert res.metrics[k][i] == pytest.approx(m[k], rel=1e-7, abs=1e-9), k
        assert m["max_abs_heading_error"] - 1e-12 <= res.metrics["max_abs_heading_error"][i] \
            <= 1.02 * m["max_abs_heading_error"]
        assert res.metrics["work_energy_residual"][i] < 1e-6


def test_closed_loop_batch_matches_solve_ivp_plant() -> None:
    """Against the single-case path with the plant integrated by solve_ivp between samples.

    Over 3 s with sgn switching (chattering), states agree to 1e-6; the figure measured
    is ~2e-9 (RK4 at h = 1 ms on a smooth held-torque interval).
    """
    x0 = np.array([0, 0, 0, 0.4, 0, 0, 0.0])
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=P)
    settings = IntegrationSettings(t_end=3.0, sample_dt=0.01, rtol=1e-11, atol=1e-12)
    tr = sim_closed_loop.simulate_closed_loop("MM", P, x0, cfg, settings, integrator="solve_ivp")
    res = batch.simulate_closed_loop_batch("MM", P, x0[:, None], cfg, 3.0)
    assert np.max(np.abs(res.final_states[:, 0] - tr.final_state)) < 1e-6


def test_closed_loop_backends_agree_with_mismatch_and_options() -> None:
    n = 12
    x0 = np.zeros((7, n))
    x0[3] = np.linspace(-0.8, 0.8, n)
    cfg = control_sliding_mode.ControllerConfig(model="CM", params=random_params(n, 8), boundary_layer=0.1,
                                   torque_limit=5.0, gains=control_sliding_mode.Gains(k2=np.linspace(2, 6, n)))
    plant = random_params(n, 9)
    mixed = np.array([1.0, 0.0] * 6)  # MM and CM plants in one batch
    a = batch.simulate_closed_loop_batch(mixed, plant, x0, cfg, 2.0, substeps=2, backend="numpy")
    b = batch.simulate_closed_loop_batch(mixed, plant, x0, cfg, 2.0, substeps=2, backend="numba")
    ok = np.isfinite(a.final_states).all(axis=0)
    assert np.max(np.abs(a.final_states[:, ok] - b.final_states[:, ok])) < 1e-8
    for k in batch.CLOSED_LOOP_METRICS:
        np.testing.assert_allclose(a.metrics[k], b.metrics[k], rtol=1e-7, atol=1e-10, err_msg=k)


def test_batch_cases_are_independent() -> None:
    """A case's result does not depend on which other cases share its batch."""
    x0 = random_states(8, 10) * 0.3
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=P)
    full = batch.simulate_closed_loop_batch("MM", P, x0, cfg, 1.0)
    part = batch.simulate_closed_loop_batch("MM", P, x0[:, 3:5], cfg, 1.0)
    assert np.array_equal(full.final_states[:, 3:5], part.final_states)


def test_bad_span_is_an_error() -> None:
    with pytest.raises(ValueError, match="multiple"):
        batch.simulate_open_loop_batch("MM", P, np.zeros(7), 1.0005, 1e-3)


def test_batch_reports_every_closed_loop_metric() -> None:
    """The batch path's closed-loop metrics are exactly sim_metrics.closed_loop_metrics' names."""
    assert set(batch.CLOSED_LOOP_METRICS) == set(sim_metrics.METRIC_KEYS)


def test_outcome_rules() -> None:
    """classify_outcome: fell past horizontal or non-finite -> lost; then balanced; recovering; offset."""
    tol = sim_metrics.GAMMA_TOL
    g1 = np.array([0.5 * tol, 0.05, 0.05, 0.05, 0.05, np.nan, 0.5 * tol])
    g0 = np.array([0.1, 0.1, 0.051, 0.08, 0.01, 0.1, 0.1])
    gmax = np.array([0.8, 0.8, 0.8, 0.8, 0.8, 0.8, 2.0])
    names = [sim_metrics.OUTCOMES[int(c)] for c in sim_metrics.classify_outcome(g1, g0, gmax)]
    assert names == ["balanced", "recovering", "offset", "recovering", "lost", "lost", "lost"]
    assert sim_metrics.classify_outcome(0.05, 0.05, 0.1) == 1.0  # a scalar in, a float out


@pytest.mark.slow  # 4-6 s of CPU: make test-all (CI) runs it, make test leaves it out
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_outcome_agrees_between_single_case_and_batch(backend: str) -> None:
    """The same starts classified alike by sim_metrics.closed_loop_metrics and the batch kernels.

    Over 6 s: a small tilt is balanced; the paper's start (pi/4 at rest) is still converging
    (it enters 0.01 rad at 11.2 s); (1.5 rad, 2 rad/s) swings past horizontal (max |gamma| 2.57 rad).
    """
    starts = ((0.05, 0.0), (np.pi / 4, 0.0), (1.5, 2.0))
    x0s = np.array([[0, 0, 0, g, 0, 0, gd] for g, gd in starts]).T
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=P)
    res = batch.simulate_closed_loop_batch("MM", P, x0s, cfg, 6.0, backend=backend)
    want = ["balanced", "recovering", "lost"]
    assert [sim_metrics.OUTCOMES[int(c)] for c in res.metrics["outcome"]] == want
    for i in range(len(starts)):
        settings = IntegrationSettings(t_end=6.0, sample_dt=0.01)
        tr = sim_closed_loop.simulate_closed_loop("MM", P, x0s[:, i], cfg, settings)
        m = sim_metrics.closed_loop_metrics(tr, cfg)
        assert sim_metrics.OUTCOMES[int(m["outcome"])] == want[i]
        assert res.metrics["prior_abs_gamma"][i] == pytest.approx(m["prior_abs_gamma"], rel=1e-8, abs=1e-12)
        # max over every control sample (batch) vs over the 10 ms output samples (single case)
        assert m["max_abs_gamma"] - 1e-12 <= res.metrics["max_abs_gamma"][i] <= 1.01 * m["max_abs_gamma"]


def test_small_h_mismatch_settles_at_the_chattering_offset() -> None:
    """Plant h 1 % above the controller's: |gamma| settles near 0.016 rad with sgn (outcome offset),
    not a divergence; with a boundary layer the same mismatch balances (offset ~1e-5 rad)."""
    plant = P.replace(h=P.h * 1.01)
    x0 = np.array([0, 0, 0, np.pi / 4, 0, 0, 0.0])
    sgn = control_sliding_mode.ControllerConfig(model="MM", params=P)
    res = batch.simulate_closed_loop_batch("MM", plant, x0, sgn, 25.0)
    assert sim_metrics.OUTCOMES[int(res.metrics["outcome"][0])] == "offset"
    assert 0.012 < res.metrics["final_abs_gamma"][0] < 0.02
    smooth = batch.simulate_closed_loop_batch("MM", plant, x0, sgn.replace(boundary_layer=0.05), 25.0)
    assert smooth.metrics["final_abs_gamma"][0] < 1e-3
    assert sim_metrics.OUTCOMES[int(smooth.metrics["outcome"][0])] == "balanced"


def test_diverged_cases_raise_no_warning() -> None:
    """Non-finite cases count as failed; their metrics warn nothing (warnings are errors here)."""
    x0 = np.zeros((7, 2))
    x0[3] = [0.1, 1.5]
    x0[6] = [0.0, -4.0]
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=P)
    final = np.full((7, 2), np.nan)
    final[:, 0] = 0.0
    m = batch._final_state_metrics(x0, final, cfg, 1.0, 2)
    assert np.isnan(m["turn_centre_x"][1])
    assert sim_metrics.classify_outcome(np.nan, np.nan, np.nan) == 0.0


def test_recovering_at_10_s_means_balanced_later() -> None:
    """The outcome 'recovering' predicts: every start so classified at 10 s is balanced at 30 s.

    A 15 x 15 grid over the region-of-attraction sweep's range (gamma0 in [-1.5, 1.5] rad,
    gammadot0 in [-4, 4] rad/s), the paper's loop; measured on the full 100 x 100 grid: 8688
    starts with |gamma| falling over the last second at 10 s, all balanced at 30 s.
    """
    g0, gd0 = np.meshgrid(np.linspace(-1.5, 1.5, 15), np.linspace(-4, 4, 15))
    x0 = np.zeros((7, g0.size))
    x0[3], x0[6] = g0.ravel(), gd0.ravel()
    cfg = control_sliding_mode.ControllerConfig(model="MM", params=P)
    short = batch.simulate_closed_loop_batch("MM", P, x0, cfg, 10.0)
    long = batch.simulate_closed_loop_batch("MM", P, x0, cfg, 30.0)
    recovering = short.metrics["outcome"] == sim_metrics.OUTCOMES.index("recovering")
    assert recovering.sum() >= 20
    assert np.all(long.metrics["balanced"][recovering] == 1.0)
