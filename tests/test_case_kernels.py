"""The compiled single closed-loop case (twbr_cli.sim.case_kernels) against its reference,
the numpy loop of twbr_cli.sim.closed_loop (``engine="numpy"``).

The kernel performs the reference's floating-point operations in the reference's order, so
the oracle is equality: every state, torque, sliding variable, controller state, work sample,
envelope and summary bit for bit. A difference anywhere fails, and with ``sgn`` a single
last-bit difference would grow (a flipped switching sign), so these runs cover the chattering
phases of the paper's start.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twbr_cli.control.lqr import LqrConfig
from twbr_cli.control.sliding_mode import ControllerConfig, Gains
from twbr_cli.dynamics.models import Model
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.sim import closed_loop as sim_closed_loop
from twbr_cli.sim.settings import IntegrationSettings, SimulationError

pytest.importorskip("numba")

P = RobotParams.eq14()  # the paper's closed-loop robot (scenarios/paper-closed-loop.yaml)
P_OTHER = RobotParams(m_ch=4.5, h=0.17, I_yy=0.05, l=0.22, r_w=0.28, I_1w=0.02)
PAPER_X0 = np.array([0.0, 0.0, 0.0, math.pi / 4, 0.0, 0.0, 0.0])


def assert_same_run(a, b) -> None:
    """Two trajectories equal bit for bit (NaN where NaN), with the same record names in order."""
    assert list(a.extra) == list(b.extra)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.states, b.states)
    for name in b.extra:
        np.testing.assert_array_equal(a.extra[name], b.extra[name], err_msg=name)
    assert a.nfev == b.nfev


def both(plant, x0, cfg, settings, **kw):
    compiled = sim_closed_loop.simulate_closed_loop(plant, P, x0, cfg, settings, engine="compiled", **kw)
    reference = sim_closed_loop.simulate_closed_loop(plant, P, x0, cfg, settings, engine="numpy", **kw)
    return compiled, reference


CASES = {
    "smc-MM-sgn": ControllerConfig(model=Model.MODIFIED, params=P),
    "smc-CM-sgn": ControllerConfig(model=Model.CONVENTIONAL, params=P),
    "smc-boundary-layer": ControllerConfig(model=Model.MODIFIED, params=P, boundary_layer=0.05),
    "smc-limit": ControllerConfig(model=Model.MODIFIED, params=P, torque_limit=1.0),
    "smc-own-params-gains": ControllerConfig(model=Model.MODIFIED, params=P_OTHER, theta_dot_d=-0.5, gamma_d=0.02,
                                             gains=Gains(k1=3.0, k3=0.7, c2=0.9)),
    "lqr-continuous": LqrConfig(model=Model.MODIFIED, params=P),
    "lqr-discrete-limit": LqrConfig(model=Model.MODIFIED, params=P, design="discrete", torque_limit=2.0, u_d=0.3),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_kernel_is_the_numpy_loop_over_the_paper_start(name: str) -> None:
    """The paper's start (gamma0 = pi/4, the turn at 1 rad/s), its first 1.5 s: the tilt is
    brought up, the torques saturate or chatter; every record equal."""
    a, b = both(Model.MODIFIED, PAPER_X0, CASES[name], IntegrationSettings(t_end=1.5, sample_dt=0.01))
    assert_same_run(a, b)
    assert np.ptp(a.extra["tau1"]) > 0.1 and np.ptp(a.extra["work"]) > 0.1  # the run did something


def test_kernel_substeps_and_a_cm_plant() -> None:
    cfg = ControllerConfig(model=Model.CONVENTIONAL, params=P, boundary_layer=0.02)
    a, b = both(Model.CONVENTIONAL, PAPER_X0, cfg, IntegrationSettings(t_end=1.0, sample_dt=0.005), substeps=3)
    assert_same_run(a, b)


def test_kernel_limit_clips_and_lqr_sliding_variables_are_nan() -> None:
    """The limit binds (both engines hold ``|tau_i| <= limit`` with ``tau_v`` beyond it), and an
    LQR run records NaN sliding variables and envelopes, as the reference does."""
    cfg = LqrConfig(model=Model.MODIFIED, params=P, torque_limit=1.5)
    a, b = both(Model.MODIFIED, PAPER_X0, cfg, IntegrationSettings(t_end=0.5, sample_dt=0.01))
    assert_same_run(a, b)
    assert np.max(np.abs(a.extra["tau1"])) == 1.5 and np.max(np.abs(a.extra["tau_v"])) > 3.0
    assert np.all(np.isnan(a.extra["s1"])) and np.all(np.isnan(a.extra["s3_hi"]))


@pytest.mark.slow
def test_kernel_is_the_numpy_loop_over_the_paper_run() -> None:
    """The whole 30 s of the paper's sgn run (MM controller): equal at every output sample."""
    a, b = both(Model.MODIFIED, PAPER_X0, CASES["smc-MM-sgn"], IntegrationSettings(t_end=30.0, sample_dt=0.01))
    assert_same_run(a, b)
    assert np.max(np.abs(a.extra["work_energy_residual"])) < 1e-6


def test_diverging_case_fails_alike() -> None:
    """The MM controller on a CM plant runs away (tests/test_control.py): both engines raise at
    the same time with the same partial run."""
    cfg = ControllerConfig(model=Model.MODIFIED, params=RobotParams())
    settings = IntegrationSettings(t_end=3.0, sample_dt=0.01)
    errors = []
    for engine in ("compiled", "numpy"):
        with pytest.raises(SimulationError) as info:
            sim_closed_loop.simulate_closed_loop(Model.CONVENTIONAL, RobotParams(), PAPER_X0, cfg, settings,
                                                 label="mm-on-cm", engine=engine)
        errors.append(info.value)
    assert str(errors[0]) == str(errors[1]) and errors[0].t_fail == errors[1].t_fail
    assert errors[0].trajectory.t.size > 10
    assert_same_run(errors[0].trajectory, errors[1].trajectory)


def test_engine_choice() -> None:
    """``auto`` falls back to the numpy loop where the kernel cannot run (no numba; array-valued
    settings); ``compiled`` says why it cannot; an unknown engine is refused."""
    settings = IntegrationSettings(t_end=0.05, sample_dt=0.01)
    swept = ControllerConfig(model=Model.MODIFIED, params=P, gains=Gains(k1=np.array([2.0])))
    with pytest.raises(ValueError, match="array-valued"):
        sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, swept, settings, engine="compiled")
    with pytest.raises(ValueError, match="engine must be one of"):
        sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, CASES["smc-MM-sgn"], settings, engine="jit")


def test_without_numba_the_numpy_loop_runs(monkeypatch) -> None:
    monkeypatch.setattr(sim_closed_loop, "_numba_available", lambda: False)
    settings = IntegrationSettings(t_end=0.05, sample_dt=0.01)
    with pytest.raises(ValueError, match="numba is not installed"):
        sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, CASES["smc-MM-sgn"], settings, engine="compiled")
    calls = []
    monkeypatch.setattr(sim_closed_loop, "_simulate_compiled", lambda *a: calls.append(a))
    tr = sim_closed_loop.simulate_closed_loop("MM", P, PAPER_X0, CASES["smc-MM-sgn"], settings)
    assert not calls and tr.states.shape == (7, 6)


def test_kernels_compile_where_no_cache_location_is_writable(monkeypatch) -> None:
    """A read-only install with a read-only home (and no NUMBA_CACHE_DIR): numba refuses
    ``cache=True`` at import; the kernels then compile uncached instead of failing the import."""
    import numba

    from twbr_cli.sim import jit as sim_jit

    uncached = []
    real_njit = numba.njit

    def njit(*args, **kwargs):
        if kwargs.get("cache"):
            raise RuntimeError("cannot cache function 'f': no locator available for file 'case_kernels.py'")
        uncached.append(args)
        return real_njit(*args, **kwargs)

    monkeypatch.setattr(numba, "njit", njit)
    double = sim_jit.njit(lambda v: 2.0 * v)
    assert double(1.5) == 3.0 and len(uncached) == 1
