"""The compiled open loop (sim/dop853.py, sim/open_kernels.py) held to the scipy reference:
the right-hand side, torques and motor power term by term, whole runs within a small multiple
of the tolerance with the same samples and evaluation count, and what it hands to scipy."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("numba")

from twbr_cli.dynamics import models  # noqa: E402
from twbr_cli.dynamics.params import RobotParams  # noqa: E402
from twbr_cli.dynamics.torques import Constant, Drive, Ramp, Sine, Step, Table  # noqa: E402
from twbr_cli.sim import dop853, open_kernels  # noqa: E402
from twbr_cli.sim.open_loop import compiled_unsupported, scalar_rhs, simulate_open_loop  # noqa: E402
from twbr_cli.sim.settings import IntegrationSettings, SimulationError  # noqa: E402

P = RobotParams.table5()
X0 = np.array([0.0, 0.0, 0.0, 0.4, 0.5, 0.2, 0.1])
SETTINGS = IntegrationSettings(t_end=4.0, sample_dt=0.01)
_TT = tuple(np.round(np.linspace(0.0, 3.9, 27), 6))

DRIVES = {
    "free": Drive(Constant(0.0), Constant(0.0)),
    "constant": Drive(Constant(0.1), Constant(-0.1)),
    "sine": Drive(Sine(0.1, 0.5), Sine(0.05, 1.0, 0.3, 0.02)),
    "step": Drive(Step(1.3, 0.0, 0.1), Step(2.7, 0.05, -0.1)),
    "ramp": Drive(Ramp(0.5, 2.0, 0.0, 0.2), Constant(-0.05)),
    "table": Drive(Table((0.0, 1.25, 2.5, 3.0), (0.0, 0.1, -0.1, 0.05)), Constant(0.02)),
    "long-table": Drive(Table(_TT, tuple(0.1 * np.sin(np.arange(len(_TT))))), Sine(0.03, 2.0)),
}


def _points(drive: Drive, n: int = 300) -> tuple[np.ndarray, np.ndarray]:
    """Random times (the breakpoints themselves included) and states."""
    rng = np.random.default_rng(7)
    t = np.concatenate([rng.uniform(-0.5, 4.5, n), drive.breakpoints(-1.0, 10.0), [0.0, 4.0]])
    x = rng.normal(size=(7, t.size)) * np.array([[2.0, 2.0, 3.0, 3.0, 2.0, 2.0, 4.0]]).T
    return t, x


@pytest.mark.parametrize("model", ["modified", "conventional"])
@pytest.mark.parametrize("name", list(DRIVES))
def test_rhs_is_scalar_rhs_term_by_term(model: str, name: str) -> None:
    """Same formulas in the same order: the compiled right-hand side equals scalar_rhs's
    (measured: bit for bit)."""
    d = DRIVES[name]
    t, x = _points(d)
    m = models.as_model(model)
    got = open_kernels.rhs_many(t, x, open_kernels.pack_constants(P, m), *open_kernels.pack_drive(d))
    fun = scalar_rhs(P, model=m.coupling, drive=d)
    want = np.column_stack([fun(float(tk), x[:, k]) for k, tk in enumerate(t)])
    assert np.allclose(got, want, rtol=1e-15, atol=0.0)


@pytest.mark.parametrize("name", list(DRIVES))
def test_torques_are_the_profiles(name: str) -> None:
    """The RHS's torque is the profile's scalar at(), at its breakpoints too."""
    d = DRIVES[name]
    t, _ = _points(d)
    packed = open_kernels.pack_drive(d)
    for i, prof in enumerate((d.tau1, d.tau2)):
        at = np.array([open_kernels.torque_at(i, float(tk), *packed) for tk in t])
        assert np.array_equal(at, [prof.at(float(tk)) for tk in t])


def test_dense_output_is_scipys_interpolant() -> None:
    """The kept interpolants evaluate as scipy's OdeSolution: at the step boundaries, inside
    the steps, and (clipped) outside the run."""
    from scipy.integrate import solve_ivp

    d = DRIVES["sine"]
    m = models.Model.MODIFIED
    fun = scalar_rhs(P, model=m.coupling, drive=d)
    sol = solve_ivp(fun, (0.0, 1.0), X0, method="DOP853", rtol=1e-10, atol=1e-10, dense_output=True)
    _, dense, nfev, status, _, _ = dop853.integrate_piece(
        open_kernels.pack_constants(P, m), open_kernels.pack_drive(d), X0, 0.0, 1.0, np.array([0.0, 1.0]),
        1e-10, 1e-10, math.inf, True)
    assert status == dop853.OK and nfev == sol.nfev and np.array_equal(dense.ts, sol.t)
    tq = np.concatenate([sol.t, np.linspace(-0.1, 1.1, 777)])
    assert np.allclose(dense(tq), sol.sol(tq), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize(("model", "name"), [("modified", n) for n in DRIVES]
                         + [("conventional", "free"), ("conventional", "sine")])
def test_compiled_run_equals_scipy_within_the_tolerance(model: str, name: str) -> None:
    """The same steps up to rounding: the same samples and evaluation count, states and work
    within 10 rtol of scipy's (measured ~1e-12 at rtol = atol = 1e-10)."""
    d = DRIVES[name]
    ref = simulate_open_loop(model, P, X0, SETTINGS, drive=d, engine="scipy")
    got = simulate_open_loop(model, P, X0, SETTINGS, drive=d, engine="compiled")
    assert np.array_equal(got.t, ref.t)
    assert got.nfev == ref.nfev
    scale = np.max(np.abs(ref.states), axis=1, keepdims=True) + SETTINGS.atol
    assert np.max(np.abs(got.states - ref.states) / scale) < 10 * SETTINGS.rtol
    w = ref.extra["work"]
    assert np.max(np.abs(got.extra["work"] - w)) <= 10 * SETTINGS.rtol * (np.max(np.abs(w)) + 1.0)
    assert np.array_equal(got.extra["tau1"], ref.extra["tau1"])
    if name == "free":
        assert np.array_equal(got.extra["work"], np.zeros(got.t.size))


def test_constant_tau_and_max_step_and_a_short_run() -> None:
    """Constant tau (no drive), a max_step that binds, and a run of one sample interval."""
    for settings, kw in ((dataclasses.replace(SETTINGS, max_step=0.003, t_end=1.0), {"tau": (0.1, -0.05)}),
                         (IntegrationSettings(t_end=0.01, sample_dt=0.01, rtol=1e-8, atol=1e-9), {})):
        ref = simulate_open_loop("modified", P, X0, settings, engine="scipy", **kw)
        got = simulate_open_loop("modified", P, X0, settings, engine="compiled", **kw)
        assert got.nfev == ref.nfev and np.array_equal(got.t, ref.t)
        assert np.allclose(got.states, ref.states, rtol=10 * settings.rtol, atol=10 * settings.atol)


def test_what_it_does_not_take_goes_to_scipy() -> None:
    """Other methods and subclasses of Drive (or of a profile) run in scipy under auto, and
    engine='compiled' refuses them, saying why."""

    class Custom(Drive):
        pass

    class Sine2(Sine):
        def at(self, t: float) -> float:
            return 2 * super().at(t)

    cases = [(dataclasses.replace(SETTINGS, method="RK45", t_end=1.0), DRIVES["sine"], "method RK45"),
             (SETTINGS, Custom(Sine(0.1, 0.5), Constant(0.0)), "Custom"),
             (SETTINGS, Drive(Sine2(0.1, 0.5), Constant(0.0)), "Sine2")]
    for settings, drive, why in cases:
        assert why in compiled_unsupported(P, settings, drive)
        auto = simulate_open_loop("modified", P, X0, settings, drive=drive)
        ref = simulate_open_loop("modified", P, X0, settings, drive=drive, engine="scipy")
        assert np.array_equal(auto.states, ref.states) and auto.nfev == ref.nfev
        with pytest.raises(ValueError, match=why):
            simulate_open_loop("modified", P, X0, settings, drive=drive, engine="compiled")
    assert compiled_unsupported(P, SETTINGS, DRIVES["long-table"]) is None
    with pytest.raises(ValueError, match="engine"):
        simulate_open_loop("modified", P, X0, SETTINGS, engine="fast")


def test_a_failure_is_scipys() -> None:
    """A state that overflows: the kernel reports a too-small step, and the case raises scipy's
    error (its time, message and partial trajectory), whatever the engine."""
    x0 = X0.copy()
    x0[6] = 1e154  # gammadot^2 overflows
    y, _, _, status, _, done = dop853.integrate_piece(
        open_kernels.pack_constants(P, models.Model.MODIFIED), open_kernels.pack_drive(DRIVES["free"]), x0,
        0.0, 1.0, np.array([0.0, 0.5, 1.0]), 1e-10, 1e-10, math.inf, False)
    assert status == dop853.TOO_SMALL_STEP and done == 0 and np.all(np.isnan(y))
    errors = []
    for engine in ("scipy", "auto"):
        with pytest.raises(SimulationError) as err:
            simulate_open_loop("modified", P, x0, SETTINGS, engine=engine)
        errors.append((str(err.value), err.value.t_fail, err.value.trajectory.t.size))
    assert errors[0] == errors[1]
    assert "Required step size" in errors[0][0]


def test_the_written_out_tableau_is_scipys_bit_for_bit() -> None:
    """sim/dop853_tableau.py (so that a compiled run imports no scipy.integrate) holds scipy's
    DOP853 coefficients exactly."""
    from scipy.integrate._ivp import dop853_coefficients as scipy_tableau

    from twbr_cli.sim import dop853_tableau as ours

    for name in ("A", "B", "C", "E3", "E5", "D"):
        theirs = np.asarray(getattr(scipy_tableau, name), dtype=float)
        mine = getattr(ours, name)
        assert mine.shape == theirs.shape and mine.tobytes() == theirs.tobytes(), name
    for name in ("N_STAGES", "N_STAGES_EXTENDED", "INTERPOLATOR_POWER"):
        assert getattr(ours, name) == getattr(scipy_tableau, name), name


def test_a_compiled_open_loop_run_imports_no_scipy_integrate() -> None:
    """The import that costs half a second of every run is made only where scipy integrates."""
    import subprocess
    import sys

    code = ("import sys, numpy as np\n"
            "from twbr_cli.dynamics.params import RobotParams\n"
            "from twbr_cli.sim.open_loop import simulate_open_loop\n"
            "from twbr_cli.sim.settings import IntegrationSettings\n"
            "x = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])\n"
            "simulate_open_loop('MM', RobotParams.eq14(), x, IntegrationSettings(t_end=0.5, sample_dt=0.01))\n"
            "print('scipy.integrate' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stderr


def test_a_compiled_run_loads_scipys_blas_wrappers_alone_and_gets_the_same_numbers() -> None:
    """numba's BLAS check (its CPU target's first load) and the kernels' ``np.dot`` find
    ``scipy.linalg.cython_blas`` loaded from its file (:func:`twbr_cli.sim.jit.load_blas_wrappers`),
    so a fresh process runs a compiled case without importing the package ``scipy.linalg`` (0.14-0.3 s
    here). Its numbers are this process's, where ``scipy.linalg`` was imported the usual way; and
    ``scipy.linalg`` imported after it still offers the module."""
    import subprocess
    import sys

    import scipy.linalg  # noqa: F401 (here: the usual import, before any compiled call)

    x = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])
    here = simulate_open_loop("MM", RobotParams.eq14(), x, IntegrationSettings(t_end=0.5, sample_dt=0.01))
    code = ("import sys, numpy as np\n"
            "from twbr_cli.dynamics.params import RobotParams\n"
            "from twbr_cli.sim.open_loop import simulate_open_loop\n"
            "from twbr_cli.sim.settings import IntegrationSettings\n"
            "x = np.array([0, 0, 0, np.pi / 2, 4.0, np.pi / 5, np.pi / 10])\n"
            "r = simulate_open_loop('MM', RobotParams.eq14(), x, IntegrationSettings(t_end=0.5, sample_dt=0.01))\n"
            "print('scipy.linalg' in sys.modules, 'scipy.linalg.cython_blas' in sys.modules)\n"
            "sys.stdout.write(r.states.tobytes().hex() + '\\n')\n"
            "import scipy.linalg\n"
            "from scipy.linalg import cython_blas\n"
            "print(cython_blas is sys.modules['scipy.linalg.cython_blas'], float(scipy.linalg.blas.ddot([1., 2.], [3., 4.])))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded, y, after = out.stdout.splitlines()
    assert loaded == "False True", out.stderr
    assert bytes.fromhex(y) == here.states.tobytes()
    assert after == "True 11.0"
