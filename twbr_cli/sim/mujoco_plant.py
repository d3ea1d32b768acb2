r"""The robot simulated by MuJoCo (optional extra ``twbr[mujoco]``): an independent plant whose
wheels roll by contact and may leave the ground.

This module imports mujoco at its top; only :mod:`twbr_cli.kinds.mujoco` (when a case runs)
and the tests import it, late, so that twbr without mujoco installed never touches it.
The model is :func:`twbr_cli.sim.mjcf.mjcf_xml`; the state mapping and the rolling Jacobian
``J`` are in :mod:`twbr_cli.sim.mjcf`.

Reading twbr's state back from MuJoCo's (any attitude, a wheel lifted or not): with the
chassis rotation ``R = [X_3ch Y_3ch Z_3ch]`` (world components) and ``e_z`` up,

- roll ``phi = asin(Y_3ch . e_z)`` (the axle's tilt; 0 while both wheels are down);
- heading ``h = unit(Y_3ch x e_z)``, ``theta = atan2(h_y, h_x)``;
- tilt ``gamma = atan2(Z_3ch . h, X_3ch . h)`` (``R = R_z(theta) R_x(phi) R_y(gamma)``);
- ``(x, y)`` the axle midpoint (the chassis frame's origin), ``u = v_O . h``;
- ``(thetadot, phidot, gammadot)`` from ``omega = thetadot e_z + phidot h + gammadot Y_3ch``.

Angles are unwrapped step by step (not wrapped, as twbr's). Energies are MuJoCo's own
(``mjENBL_ENERGY``: ``data.energy``), the potential shifted to twbr's zero
(:func:`twbr_cli.sim.mjcf.potential_offset`). Normal forces are ``mj_contactForce``'s normal
components of each wheel's contacts, positive up; a wheel *leaves the ground* at the time step
its normal force becomes zero, counted only when that spell without load takes the sphere's
lowest point at least ``lift_clearance`` above the floor (a soft contact's micro-bounces, e.g.
as the contact first takes the load, are not lift-offs); it *lands* at the step its normal
force returns.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..dynamics.params import RobotParams
from ..dynamics.state import N_STATE, Idx
from .mjcf import MujocoSettings, initial_qpos_qvel, mjcf_xml, potential_offset
from .settings import IntegrationSettings, SimulationError


def build(p: RobotParams, s: MujocoSettings) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The compiled model and a fresh data of the robot."""
    model = mujoco.MjModel.from_xml_string(mjcf_xml(p, s))
    return model, mujoco.MjData(model)


def full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """``mj_fullM``'s dense mass matrix (nv x nv) of the current state (after ``mj_forward``)."""
    out = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, out)  # mujoco >= 3.4 / 4.x: (m, d, dst)
    except TypeError:
        mujoco.mj_fullM(model, out, data.qM)  # mujoco 3.x: (m, dst, M)
    return out


def set_state(model: mujoco.MjModel, data: mujoco.MjData, x0: np.ndarray, p: RobotParams,
              tau: tuple[float, float]) -> None:
    """twbr's state ``x0`` on MuJoCo's joints (rolling, both wheels down) and the torques."""
    mujoco.mj_resetData(model, data)
    data.qpos[:], data.qvel[:] = initial_qpos_qvel(x0, p)
    data.ctrl[:] = tau


def _unwrap(value: float, previous: float | None) -> float:
    if previous is None:
        return value
    return value + 2.0 * math.pi * round((previous - value) / (2.0 * math.pi))


def read_state(data: mujoco.MjData, prev: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    """``(twbr state (7,), roll phi [rad], axle height z [m])`` from MuJoCo's (module docstring);
    ``prev`` (the last state read) unwraps theta and gamma."""
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, data.qpos[3:7])
    R = R.reshape(3, 3)
    X, Y, Z = R[:, 0], R[:, 1], R[:, 2]
    roll = math.asin(max(-1.0, min(1.0, Y[2])))
    h = np.array([Y[1], -Y[0], 0.0])  # Y x e_z
    norm = math.hypot(h[0], h[1])
    h = h / norm if norm > 1e-12 else X  # the axle vertical: any heading is as good
    theta = _unwrap(math.atan2(h[1], h[0]), None if prev is None else prev[Idx.theta])
    gamma = _unwrap(math.atan2(Z @ h, X @ h), None if prev is None else prev[Idx.gamma])
    omega = R @ data.qvel[3:6]
    rates = np.linalg.lstsq(np.column_stack([[0.0, 0.0, 1.0], h, Y]), omega, rcond=None)[0]
    u = float(data.qvel[0:3] @ h)
    state = np.array([data.qpos[0], data.qpos[1], theta, gamma, u, rates[0], rates[2]])
    return state, roll, float(data.qpos[2])


def wheel_forces(model: mujoco.MjModel, data: mujoco.MjData, wheel_geoms: tuple[int, int]
                 ) -> np.ndarray:
    """The ground's force on each wheel, world components (2, 3) [N], from ``mj_contactForce``."""
    out = np.zeros((2, 3))
    f6 = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        for w, g in enumerate(wheel_geoms):
            if g in (c.geom1, c.geom2):
                mujoco.mj_contactForce(model, data, i, f6)
                frame = c.frame.reshape(3, 3)  # rows: normal (geom1 -> geom2), two tangents
                force = frame.T @ f6[:3]  # on geom2, by geom1
                out[w] += force if c.geom2 == g else -force
    return out


def wheel_normals(model: mujoco.MjModel, data: mujoco.MjData, wheel_geoms: tuple[int, int],
                  f6: np.ndarray) -> tuple[float, float]:
    """``wheel_forces(...)[:, 2]``, the vertical component of the ground's force on each wheel
    [N], for the time-step loop: the same contacts, the same ``mj_contactForce`` and the same sum
    (``frame.T @ f`` is written out for its third component), without the arrays built per
    contact, and in Python floats rather than numpy scalars (the same IEEE operations in the same
    order: about 3 us a step, against 9 us for ``wheel_forces``). ``f6`` is scratch space of 6
    doubles."""
    ncon = data.ncon
    if not ncon:
        return 0.0, 0.0
    con = data.contact
    n0 = n1 = 0.0
    wheel1, wheel2 = wheel_geoms
    frames = None
    for i, (g1, g2) in enumerate(con.geom.tolist()):  # Python ints and floats: no numpy scalars
        for w, g in ((0, wheel1), (1, wheel2)):
            if g == g1 or g == g2:
                mujoco.mj_contactForce(model, data, i, f6)
                if frames is None:
                    frames = con.frame.tolist()
                frame = frames[i]  # rows: normal, two tangents; elements 2, 5, 8 their z components
                f0, f1, f2 = f6[:3].tolist()
                z = frame[2] * f0 + frame[5] * f1 + frame[8] * f2
                z = z if g2 == g else -z
                if w == 0:
                    n0 += z
                else:
                    n1 += z
    return n0, n1


@dataclass
class MujocoRun:
    """A MuJoCo run at the output samples, and the wheels' lift-offs at time-step resolution.

    ``states`` (7, n) twbr's state read back; ``roll`` [rad], ``z`` [m] the axle's roll and
    height; ``kinetic``, ``potential`` [J] MuJoCo's energies (twbr's potential zero);
    ``forces`` (2, 3, n) the ground's force on each wheel (world components) [N];
    ``lift_times`` / ``land_times``: each wheel's lift-offs and touch-downs [s];
    ``hinges`` (2, n) the wheel hinges' angles [rad] (``qpos[7:9]``: each wheel against the
    chassis, about the axle +Y_3ch, the chassis' tilt gamma's axis).
    """

    t: np.ndarray
    states: np.ndarray
    roll: np.ndarray
    z: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray
    forces: np.ndarray
    lift_times: tuple[list[float], list[float]] = field(default_factory=lambda: ([], []))
    land_times: tuple[list[float], list[float]] = field(default_factory=lambda: ([], []))
    steps: int = 0
    hinges: np.ndarray | None = None


def simulate_mujoco(p: RobotParams, x0: np.ndarray, settings: IntegrationSettings, ms: MujocoSettings,
                    tau: tuple[float, float] = (0.0, 0.0), label: str = "",
                    drive: Callable[[float], tuple[float, float]] | None = None) -> MujocoRun:
    """Run MuJoCo from twbr's ``x0``, sampling every ``settings.sample_dt``.

    The torques are the constants ``tau`` [N m], or, with ``drive`` (``drive(t) -> (tau1,
    tau2)``, e.g. :meth:`twbr_cli.dynamics.torques.Drive.at`), the profiles evaluated at the
    start of each MuJoCo time step and held over it (MuJoCo's controls are constant within a
    step). ``settings.t_end`` and ``sample_dt`` must be whole numbers of ``ms.timestep`` (the
    parser checks). Raises :class:`SimulationError` when MuJoCo's state becomes non-finite; its
    ``run`` attribute is then the :class:`MujocoRun` of the samples before the failure.
    """
    model, data = build(p, ms)
    set_state(model, data, x0, p, drive(0.0) if drive is not None else tau)
    geoms = (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "wheel1"),
             mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "wheel2"))
    t = settings.sample_times()
    n = t.size
    states = np.empty((N_STATE, n))
    roll, z, kin, pot = (np.empty(n) for _ in range(4))
    forces = np.empty((2, 3, n))
    hinges = np.empty((2, n))
    offset = potential_offset(p)
    lifts: tuple[list[float], list[float]] = ([], [])
    lands: tuple[list[float], list[float]] = ([], [])
    loaded = [True, True]  # placed on the floor: a wheel leaves it only once it has carried load
    off_since: list[float | None] = [None, None]  # start of the current unloaded spell
    up = [False, False]  # the current spell has reached the clearance: the wheel is off the ground
    radius = float(p.r_w)
    f6 = np.zeros(6)
    prev = None
    steps = 0
    step, timestep = mujoco.mj_step, ms.timestep
    settled = False  # both wheels loaded and neither off since (the time-step loop's common case)
    for k in range(n):
        if drive is not None:
            data.ctrl[:] = drive(float(t[k]))  # the torques of the sample's time (its forces)
        mujoco.mj_forward(model, data)
        state, roll[k], z[k] = read_state(data, prev)
        if not np.all(np.isfinite(state)):
            err = SimulationError(f"case {label!r}: MuJoCo's state became non-finite at t = {t[k]:.6g} s",
                                  t_fail=float(t[k]))
            err.run = _partial(t, states, roll, z, kin, pot, forces, lifts, lands, steps, k, hinges)
            raise err
        states[:, k], prev = state, state
        hinges[:, k] = data.qpos[7:9]
        pot[k], kin[k] = data.energy[0] - offset, data.energy[1]
        forces[:, :, k] = wheel_forces(model, data, geoms)
        if k == n - 1:
            break
        target = int(round(t[k + 1] / timestep))
        while steps < target:
            time_now = steps * timestep
            if drive is not None:
                data.ctrl[:] = drive(time_now)
            step(model, data)  # contacts and geom positions: those of time_now
            steps += 1
            normal = wheel_normals(model, data, geoms, f6)
            # both wheels loaded, as they were (most steps): the lift test would change nothing
            if not (settled and normal[0] > 0.0 and normal[1] > 0.0):
                settled = _lift_test(normal, time_now, data, geoms, radius, ms.lift_clearance, loaded,
                                     off_since, up, lifts, lands)
            if (steps & 1023) == 0 and not np.all(np.isfinite(data.qvel)):
                err = SimulationError(f"case {label!r}: MuJoCo's state became non-finite near "
                                      f"t = {time_now:.6g} s", t_fail=float(time_now))
                err.run = _partial(t, states, roll, z, kin, pot, forces, lifts, lands, steps, k + 1, hinges)
                raise err
    return MujocoRun(t=t, states=states, roll=roll, z=z, kinetic=kin, potential=pot, forces=forces,
                     lift_times=lifts, land_times=lands, steps=steps, hinges=hinges)


def _lift_test(normal: tuple[float, float], time_now: float, data: mujoco.MjData, geoms: tuple[int, int],
               radius: float, clearance: float, loaded: list[bool], off_since: list[float | None],
               up: list[bool], lifts: tuple[list[float], list[float]],
               lands: tuple[list[float], list[float]]) -> bool:
    """One time step of :func:`simulate_mujoco`'s lift-off bookkeeping, per wheel: a wheel with a
    positive normal force is loaded (a landing when it was up); one without starts an unloaded
    spell (once it has carried load) that is a lift-off from its start when the wheel rises
    ``clearance`` above the floor. Updates the lists in place; returns whether both wheels are
    now loaded with no spell open (then a step with both normal forces positive changes nothing)."""
    for w in (0, 1):
        if normal[w] > 0.0:
            if up[w]:
                lands[w].append(time_now)
            off_since[w], up[w] = None, False
            loaded[w] = True
            continue
        if off_since[w] is None and loaded[w]:
            off_since[w] = time_now
        if (off_since[w] is not None and not up[w]
                and data.geom_xpos[geoms[w], 2] - radius >= clearance):
            up[w] = True
            lifts[w].append(off_since[w])
    return loaded == [True, True] and up == [False, False] and off_since == [None, None]


def _partial(t: np.ndarray, states: np.ndarray, roll: np.ndarray, z: np.ndarray, kin: np.ndarray,
             pot: np.ndarray, forces: np.ndarray, lifts: tuple[list[float], list[float]],
             lands: tuple[list[float], list[float]], steps: int, k: int,
             hinges: np.ndarray | None = None) -> MujocoRun:
    """The run's first ``k`` samples (all finite): what a failed run kept."""
    return MujocoRun(t=t[:k], states=states[:, :k], roll=roll[:k], z=z[:k], kinetic=kin[:k],
                     potential=pot[:k], forces=forces[:, :, :k], lift_times=lifts, land_times=lands,
                     steps=steps, hinges=None if hinges is None else hinges[:, :k])
