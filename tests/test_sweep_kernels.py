"""The closed loop in lanes (sweep_kernels.closed_loop_lanes) against the per-case kernel it restructures
(batch_kernels.closed_loop, itself held to control/ and dynamics/ by test_batch.py).

The two differ only where the polynomial sine/cosine and the C library's differ (by an ulp):
on smooth loops (a boundary layer) that stays at rounding level. With sgn switching the loop
chatters and amplifies any last-bit difference (as it would a 1-ulp change of the initial
state), so there the test is the one a sweep reports: the same outcome for every start.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twbr_cli.control import sliding_mode
from twbr_cli.control.lqr import LqrConfig
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.sim import batch, batch_kernels, sweep_kernels
from twbr_cli.sim import metrics as sim_metrics

P = RobotParams.eq14()


def _both(c, plant, x0, cfg, t_end, substeps=1):
    args = batch.closed_loop_kernel_args(np.asarray(c, float), plant, x0, cfg, t_end, substeps)
    lanes = sweep_kernels.closed_loop_lanes(*args)
    dt = args[10]
    per_case = batch_kernels.closed_loop(*args[:10], np.full(x0.shape[1], dt), *args[11:])
    return lanes, per_case


def _grid(n_g: int, n_gd: int, g=(-1.5, 1.5), gd=(-4.0, 4.0)) -> np.ndarray:
    G, GD = np.meshgrid(np.linspace(*g, n_g), np.linspace(*gd, n_gd))
    x0 = np.zeros((7, G.size))
    x0[3], x0[6] = G.ravel(), GD.ravel()
    return x0


def _close(a: np.ndarray, b: np.ndarray, rtol: float) -> bool:
    """Equal to ``rtol`` (relative to ``1 + |b|``), NaN where the other is NaN."""
    same_nan = np.array_equal(np.isnan(a), np.isnan(b))
    ok = np.isnan(b) | (np.abs(a - b) <= rtol * (1.0 + np.abs(b)))
    return bool(same_nan and ok.all())


@pytest.mark.parametrize("substeps", [1, 3])
def test_lanes_equal_per_case_on_smooth_loops(make_params, substeps: int) -> None:
    """37 cases (two blocks and a partial one), random plants and controllers, MM and CM plants,
    boundary layer, torque limit, per-case gains: equal to rounding."""
    rng = np.random.default_rng(11)
    n = 37
    x0 = _grid(1, n, g=(-0.6, 0.6), gd=(-1.0, 1.0))
    x0[3] = rng.uniform(-0.6, 0.6, n)
    x0[2] = rng.uniform(-3.0, 3.0, n)
    plant = make_params(rng, n, spread=(0.9, 1.1))
    cfg = sliding_mode.ControllerConfig(model="MM", params=make_params(rng, n, spread=(0.9, 1.1)),
                                        boundary_layer=np.linspace(0.02, 0.1, n), torque_limit=8.0,
                                        gains=sliding_mode.Gains(k2=np.linspace(2, 6, n)))
    c = np.array([1.0, 0.0] * 18 + [1.0])
    (fa, Ma), (fb, Mb) = _both(c, plant, x0, cfg, 1.5, substeps)
    assert _close(fa, fb, 1e-11)
    assert _close(Ma, Mb, 1e-9)


def test_lanes_equal_per_case_with_lqr() -> None:
    x0 = _grid(6, 5, g=(-0.4, 0.4), gd=(-1.0, 1.0))
    cfg = LqrConfig(model="MM", params=P, theta_dot_d=0.5, torque_limit=6.0)
    (fa, Ma), (fb, Mb) = _both(np.ones(30), P, x0, cfg, 2.0)
    assert _close(fa, fb, 1e-11)
    assert _close(Ma, Mb, 1e-9)


def test_lanes_give_the_same_outcomes_with_sgn_switching() -> None:
    """The paper's loop (sgn) on a grid over the region-of-attraction sweep's range, 10 s: the
    same balanced bit and outcome for every start, the metrics of the balanced starts close.

    Not compared: which of the starts that fell leave the finite numbers (the controller's
    torque grows without bound past |gamma| = 2.58 rad, and when it overflows depends on the
    chattering history to the last bit); they are 'lost' either way."""
    x0 = _grid(12, 10)
    cfg = sliding_mode.ControllerConfig(model="MM", params=P)
    a = batch.simulate_closed_loop_batch("MM", P, x0, cfg, 10.0)
    args = batch.closed_loop_kernel_args(np.ones(x0.shape[1]), P, x0, cfg, 10.0, 1)
    f, M = batch_kernels.closed_loop(*args[:10], np.full(x0.shape[1], args[10]), *args[11:])
    assert np.array_equal(a.metrics["balanced"], M[8])
    outcome = sim_metrics.classify_outcome(M[0], M[11], M[10])
    assert np.array_equal(a.metrics["outcome"], outcome)
    ok = M[8] == 1.0
    assert ok.sum() >= 10
    np.testing.assert_allclose(a.metrics["final_abs_gamma"][ok], M[0, ok], rtol=1e-3, atol=1e-9)
    np.testing.assert_allclose(a.metrics["peak_abs_tau1"][ok], M[4, ok], rtol=1e-6)


def test_diverging_lanes_stop_as_the_per_case_kernel_does() -> None:
    """Lanes of a block whose torque overflows (a gain of 1e305): they get NaN metrics, balanced 0
    and their first non-finite state, as in the per-case kernel; the other lanes run on."""
    x0 = _grid(16, 1, g=(-0.5, 0.5), gd=(0.0, 0.0))
    k1 = np.full(16, 2.0)
    k1[::3] = 1e305
    cfg = sliding_mode.ControllerConfig(model="MM", params=P, boundary_layer=0.05,
                                        gains=sliding_mode.Gains(k1=k1))
    (fa, Ma), (fb, Mb) = _both(np.ones(16), P, x0, cfg, 1.0)
    bad = ~np.isfinite(fb).all(axis=0)
    assert bad[::3].all() and bad.sum() == 6
    # the same components non-finite at the same step (inf or NaN may differ: an FMA rounds
    # inf * 0 + x otherwise than a multiply and an add), the finite ones equal
    fin = np.isfinite(fb[:, bad])
    assert np.array_equal(np.isfinite(fa[:, bad]), fin)
    assert np.array_equal(fa[:, bad][fin], fb[:, bad][fin])
    assert np.all(Ma[8, bad] == 0.0) and np.all(np.isnan(np.delete(Ma[:, bad], 8, axis=0)))
    assert _close(Ma[:, ~bad], Mb[:, ~bad], 1e-9)
    assert _close(fa[:, ~bad], fb[:, ~bad], 1e-11)


def test_lanes_use_libm_beyond_the_polynomials_range() -> None:
    """A heading of 3e6 rad (beyond SINCOS_MAX): sin/cos of theta come from the C library, so the
    track x, y equals the per-case kernel's (the polynomial would be off by ~1e-9 there)."""
    x0 = _grid(4, 1, g=(-0.3, 0.3), gd=(0.0, 0.0))
    x0[2] = 3e6 + np.arange(4)
    assert x0[2].min() > 1.5 * 2**20
    cfg = sliding_mode.ControllerConfig(model="MM", params=P, boundary_layer=0.05)
    (fa, _), (fb, _) = _both(np.ones(4), P, x0, cfg, 1.0)
    assert np.max(np.abs(fa[:2] - fb[:2])) < 1e-13


def test_switch_select_equals_switch() -> None:
    s = np.array([-math.inf, -2.0, -1e-3, -0.0, 0.0, 1e-3, 2.0, math.inf, math.nan])
    for phi in (0.0, 0.05, 1.0, -1.0):
        for v in s:
            a = batch_kernels._switch(v, phi)
            b = batch_kernels._switch_select(v, phi)
            assert (a == b) or (math.isnan(a) and math.isnan(b)), (v, phi)


_ONE_SWEEP = """
import hashlib, sys
import numpy as np
from twbr_cli.control import sliding_mode
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.sim import batch
P = RobotParams.eq14()
G, GD = np.meshgrid(np.linspace(-1.5, 1.5, 8), np.linspace(-4.0, 4.0, 8))
x0 = np.zeros((7, G.size))
x0[3], x0[6] = G.ravel(), GD.ravel()
r = batch.simulate_closed_loop_batch("MM", P, x0, sliding_mode.ControllerConfig(model="MM", params=P), 3.0)
h = hashlib.sha256()
for k in sorted(r.metrics):
    h.update(k.encode() + np.ascontiguousarray(r.metrics[k]).tobytes())
print(h.hexdigest())
"""


@pytest.mark.slow
def test_a_sweep_compiled_fresh_gives_the_cached_kernels_bytes(tmp_path) -> None:
    """The same sgn sweep (which amplifies any last-bit difference) in a process that compiles
    the kernels into an empty cache and in one that loads them from it: the same bytes. With
    FMA contraction the two differed (the fresh compile inlines the helpers and fuses other
    multiplies), so a sweep's first run after install disagreed with every later one."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    runs = [subprocess.run([sys.executable, "-c", _ONE_SWEEP], env=env, capture_output=True, text=True,
                           check=True).stdout.strip() for _ in range(2)]
    assert any((tmp_path / "cache").rglob("*.nbi")), "the first process should have filled the cache"
    assert runs[0] == runs[1] and len(runs[0]) == 64
