r"""The robot as a MuJoCo model: MJCF text from twbr's parameters, and twbr's state on MuJoCo's
joints. Pure text and numpy: this module never imports mujoco (``twbr export mjcf`` works
without it); :mod:`twbr_cli.sim.mujoco_plant` runs the model.

Bodies, frames and parameters (the paper's Table 5 symbols, :mod:`twbr_cli.dynamics.params`;
frames of :mod:`twbr_cli.dynamics.contact`)::

    world                      z up, gravity (0, 0, -g); floor: the plane z = 0
    chassis  (free joint)      frame origin O = the axle midpoint; axes = the chassis frame
                               X_3ch (forward when upright), Y_3ch (the axle, towards wheel 1,
                               left), Z_3ch (along the chassis, up when upright)
        inertial               mass m_ch at (0, 0, h); diaginertia (I_xx, I_yy, I_zz) about
                               X_3ch, Y_3ch, Z_3ch: I_yy is the pitch inertia about the axle
        wheel1 (hinge, axis +Y_3ch) at (0, +l, 0): the left wheel, twbr's wheel 1
        wheel2 (hinge, axis +Y_3ch) at (0, -l, 0): the right wheel, twbr's wheel 2
            inertial           mass m_w at the hub; diaginertia (I_2w, I_1w, I_2w): I_1w about
                               the spin axis (the axle, the wheel's y), I_2w about the two
                               diameters (x, z)
            collision          one sphere of radius r_w: it touches the floor at one point,
                               straight below the hub, whatever the wheel's roll (no spurious
                               spin friction; condim 3)
    motors   tau1, tau2        torque on hinge 1, 2 [N m] (gear 1): the motor between chassis
                               and wheel, so the chassis gets -tau_i (twbr's convention: virtual
                               work tau_i (dphi_i - dgamma))

No joint damping, armature or friction loss; the chassis carries only a visual geom (no
contact, as twbr's chassis may swing through the floor plane's side of the axle when
h < r_w). Rolling is not imposed: it comes from the contacts (friction ``mu``, the noslip
solver, a stiff ``solref`` time constant and a small time step, :class:`MujocoSettings`).

twbr's state on MuJoCo's 8 speeds ``qvel = (v_O in world [3], omega in chassis axes [3],
hinge1 rate, hinge2 rate)`` under rolling (no side slip, no lift), with ``s, c`` of gamma::

    v_O     = u (cos theta, sin theta, 0)
    omega   = (-thetadot s, gammadot, thetadot c)          (chassis axes)
    hinge_i = phi_i_dot - gammadot,   r_w phi1dot = u - l thetadot,  r_w phi2dot = u + l thetadot

i.e. ``qvel = J(gamma, theta) v`` with ``v = (u, thetadot, gammadot)`` (:func:`rolling_jacobian`);
``qpos = (x, y, r_w, quat(R_z(theta) R_y(gamma)), 0, 0)`` (the hinge angles
``phi_i - gamma`` start at 0). ``tests/test_mujoco.py`` holds MM's equations to MuJoCo's
through this ``J``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dynamics.params import RobotParams
from ..dynamics.state import Idx

INTEGRATORS: tuple[str, ...] = ("RK4", "implicitfast", "implicit", "Euler")
CONES: tuple[str, ...] = ("elliptic", "pyramidal")


@dataclass(frozen=True)
class MujocoSettings:
    """How MuJoCo simulates the robot (the scenario's ``mujoco:`` section).

    Parameters
    ----------
    timestep : float
        MuJoCo's fixed time step [s].
    integrator : str
        One of :data:`INTEGRATORS`.
    friction : float
        Sliding friction coefficient of wheel and floor (high: no slip).
    timeconst : float
        ``solref`` time constant of the contact [s] (smaller: stiffer; MuJoCo needs it
        >= 2 timestep to stay stable, checked by the parser).
    dampratio : float
        ``solref`` damping ratio of the contact (1: critical).
    noslip_iterations : int
        Iterations of MuJoCo's noslip solver (0: off), which removes the soft contact's creep.
    cone : str
        Friction cone, one of :data:`CONES`.
    lift_clearance : float
        A wheel has left the ground when a spell without normal force lifts it this far
        above the floor [m] (read by :mod:`twbr_cli.sim.mujoco_plant`, not in the MJCF).
    """

    timestep: float = 1e-4
    integrator: str = "RK4"
    friction: float = 2.0
    timeconst: float = 0.002
    dampratio: float = 1.0
    noslip_iterations: int = 20
    cone: str = "elliptic"
    lift_clearance: float = 1e-3

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}")
        if self.cone not in CONES:
            raise ValueError(f"cone must be one of {', '.join(CONES)}")
        for key in ("timestep", "friction", "timeconst", "dampratio", "lift_clearance"):
            if not getattr(self, key) > 0:
                raise ValueError(f"{key} must be positive")
        if self.noslip_iterations < 0:
            raise ValueError("noslip_iterations must be >= 0")

    def as_dict(self) -> dict[str, float | int | str]:
        return {"timestep": self.timestep, "integrator": self.integrator, "friction": self.friction,
                "timeconst": self.timeconst, "dampratio": self.dampratio,
                "noslip_iterations": self.noslip_iterations, "cone": self.cone,
                "lift_clearance": self.lift_clearance}


def inertia_problems(p: RobotParams) -> list[str]:
    """Why no rigid body has these principal inertias (MuJoCo refuses them): each must be at
    most the sum of the other two. twbr's equations accept any positive values."""
    out = []
    for what, (a, b, c), names in (("chassis", (p.I_xx, p.I_yy, p.I_zz), ("I_xx", "I_yy", "I_zz")),
                                   ("wheel", (p.I_2w, p.I_1w, p.I_2w), ("I_2w", "I_1w", "I_2w"))):
        for i in range(3):
            others = [v for j, v in enumerate((a, b, c)) if j != i]
            if float((a, b, c)[i]) > float(sum(others)) * (1 + 1e-12):
                out.append(f"{what} inertia {names[i]} = {float((a, b, c)[i]):g} exceeds the sum of the "
                           f"other two ({float(sum(others)):g}): no rigid body has it, MuJoCo refuses it")
                break
    return out


def _f(x: float) -> str:
    return repr(float(x))


def mjcf_xml(p: RobotParams, s: MujocoSettings = MujocoSettings(), name: str = "twbr",
             x0: np.ndarray | None = None, tau: tuple[float, float] = (0.0, 0.0)) -> str:
    """The MJCF text of the robot (see the module docstring for every body and parameter).

    ``x0`` (twbr's state, optional) adds a keyframe ``initial`` with the state on MuJoCo's
    joints (:func:`initial_qpos_qvel`) and ``tau`` as its controls.
    """
    # here, not at the top: xml.sax.saxutils imports urllib.request, http.client and ssl (about
    # 70 ms), which every command importing this module paid for one quoted model name
    from xml.sax.saxutils import quoteattr

    r, l, h = float(p.r_w), float(p.l), float(p.h)
    wheel_w = min(0.3 * r, 0.8 * l)
    key = ""
    if x0 is not None:
        qpos, qvel = initial_qpos_qvel(x0, p)
        key = (f'  <keyframe>\n    <key name="initial" qpos="{" ".join(map(_f, qpos))}"\n'
               f'         qvel="{" ".join(map(_f, qvel))}" ctrl="{_f(tau[0])} {_f(tau[1])}"/>\n'
               "  </keyframe>\n")

    def wheel(i: int, y: float) -> str:
        return (f'      <body name="wheel{i}" pos="0 {_f(y)} 0">\n'
                f'        <joint name="wheel{i}" type="hinge" axis="0 1 0" damping="0" armature="0"/>\n'
                f'        <inertial pos="0 0 0" mass="{_f(p.m_w)}" '
                f'diaginertia="{_f(p.I_2w)} {_f(p.I_1w)} {_f(p.I_2w)}"/>\n'
                f'        <geom name="wheel{i}" type="sphere" size="{_f(r)}" contype="1" conaffinity="0" '
                f'condim="3" friction="{_f(s.friction)} 0 0" rgba="0.2 0.2 0.2 0.35"/>\n'
                f'        <geom name="disc{i}" type="cylinder" size="{_f(r)} {_f(wheel_w / 2)}" '
                f'euler="{_f(math.pi / 2)} 0 0" contype="0" conaffinity="0" mass="0" group="1" '
                f'rgba="0.1 0.1 0.1 1"/>\n'
                "      </body>\n")

    return (
        f"<mujoco model={quoteattr(name)}>\n"
        "  <!-- generated by twbr export mjcf from the scenario's parameters (twbr_cli/sim/mjcf.py) -->\n"
        '  <compiler angle="radian" inertiafromgeom="false"/>\n'
        f'  <option timestep="{_f(s.timestep)}" gravity="0 0 {_f(-p.g)}" integrator="{s.integrator}" '
        f'cone="{s.cone}" noslip_iterations="{s.noslip_iterations}">\n'
        '    <flag energy="enable"/>\n'
        "  </option>\n"
        "  <default>\n"
        f'    <geom solref="{_f(s.timeconst)} {_f(s.dampratio)}"/>\n'
        "  </default>\n"
        "  <worldbody>\n"
        '    <light pos="0 0 5" dir="0 0 -1"/>\n'
        f'    <geom name="floor" type="plane" size="0 0 1" contype="0" conaffinity="1" condim="3" '
        f'friction="{_f(s.friction)} 0 0" rgba="0.8 0.8 0.75 1"/>\n'
        f'    <body name="chassis" pos="0 0 {_f(r)}">\n'
        '      <freejoint name="chassis"/>\n'
        f'      <inertial pos="0 0 {_f(h)}" mass="{_f(p.m_ch)}" '
        f'diaginertia="{_f(p.I_xx)} {_f(p.I_yy)} {_f(p.I_zz)}"/>\n'
        f'      <geom name="chassis" type="capsule" fromto="0 0 0 0 0 {_f(h)}" size="{_f(0.1 * min(h, l))}" '
        'contype="0" conaffinity="0" mass="0" group="1" rgba="0.6 0.3 0.2 1"/>\n'
        f'      <geom name="axle" type="capsule" fromto="0 {_f(-l)} 0 0 {_f(l)} 0" '
        f'size="{_f(0.05 * min(h, l))}" contype="0" conaffinity="0" mass="0" group="1"/>\n'
        + wheel(1, l) + wheel(2, -l) +
        "    </body>\n"
        "  </worldbody>\n"
        "  <actuator>\n"
        '    <motor name="tau1" joint="wheel1" gear="1"/>\n'
        '    <motor name="tau2" joint="wheel2" gear="1"/>\n'
        "  </actuator>\n"
        + key +
        "</mujoco>\n"
    )


def chassis_quat(theta: float, gamma: float) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` of ``R_z(theta) R_y(gamma)`` (MuJoCo's order)."""
    qz = np.array([math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2)])
    qy = np.array([math.cos(gamma / 2), 0.0, math.sin(gamma / 2), 0.0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qy
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def rolling_jacobian(gamma: float, theta: float, p: RobotParams) -> np.ndarray:
    """``J`` (8 x 3): MuJoCo's ``qvel = J v`` for twbr's speeds ``v = (u, thetadot, gammadot)``
    under the rolling constraints (module docstring)."""
    s, c = math.sin(gamma), math.cos(gamma)
    r, l = float(p.r_w), float(p.l)
    return np.array([
        [math.cos(theta), 0.0, 0.0],
        [math.sin(theta), 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, -s, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, c, 0.0],
        [1.0 / r, -l / r, -1.0],
        [1.0 / r, l / r, -1.0],
    ])


def rolling_jacobian_rate(state: np.ndarray) -> np.ndarray:
    """``Jdot v`` (8,): the rate of ``J`` along the motion times ``v`` (theta and gamma move)."""
    th, g = state[Idx.theta], state[Idx.gamma]
    u, thd, gd = state[Idx.u], state[Idx.theta_dot], state[Idx.gamma_dot]
    return np.array([-u * math.sin(th) * thd, u * math.cos(th) * thd, 0.0,
                     -thd * math.cos(g) * gd, 0.0, -thd * math.sin(g) * gd, 0.0, 0.0])


def initial_qpos_qvel(x0: np.ndarray, p: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """twbr's state ``x0`` (7,) on MuJoCo's ``qpos`` (9,) and ``qvel`` (8,), rolling (module docstring)."""
    x0 = np.asarray(x0, dtype=float)
    qpos = np.concatenate([[x0[Idx.x], x0[Idx.y], float(p.r_w)],
                           chassis_quat(x0[Idx.theta], x0[Idx.gamma]), [0.0, 0.0]])
    qvel = rolling_jacobian(x0[Idx.gamma], x0[Idx.theta], p) @ x0[[Idx.u, Idx.theta_dot, Idx.gamma_dot]]
    return qpos, qvel


def potential_offset(p: RobotParams) -> float:
    """MuJoCo's potential (``sum m g z``) minus twbr's ``m_ch g h (1 + cos gamma)`` with the
    wheels on the floor: ``m_ch g (r_w - h) + 2 m_w g r_w`` [J]."""
    return float(p.m_ch * p.g * (p.r_w - p.h) + 2.0 * p.m_w * p.g * p.r_w)
