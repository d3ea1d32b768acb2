"""Robot parameters, named by the paper's symbols (Table 5).

All quantities are SI: masses in kg, inertias in kg m^2, lengths in m, g in m s^-2.
A field may hold a numpy array instead of a float; every model function broadcasts
over it, which is how batch sweeps vary parameters across cases.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Parameter keys in the paper's order (Table 5); the scenario files use these names.
PARAM_KEYS: tuple[str, ...] = (
    "m_ch", "m_w", "I_xx", "I_yy", "I_zz", "I_1w", "I_2w", "g", "r_w", "l", "h",
)

PARAM_DOC: dict[str, tuple[str, str]] = {
    "m_ch": ("kg", "mass of the chassis"),
    "m_w": ("kg", "mass of one wheel"),
    "I_xx": ("kg m^2", "chassis inertia about X_3ch (roll axis, through its centre of mass)"),
    "I_yy": ("kg m^2", "chassis inertia about Y_3ch (the axle direction)"),
    "I_zz": ("kg m^2", "chassis inertia about Z_3ch (along the chassis)"),
    "I_1w": ("kg m^2", "wheel spin inertia, about its axle"),
    "I_2w": ("kg m^2", "wheel inertia about a vertical diameter (yaw)"),
    "g": ("m s^-2", "acceleration of gravity"),
    "r_w": ("m", "wheel radius"),
    "l": ("m", "half the distance between the wheels"),
    "h": ("m", "axle midpoint to the chassis centre of mass"),
}


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the two-wheeled robot (paper Table 5 symbols).

    Parameters
    ----------
    m_ch, m_w : float
        Chassis mass and the mass of one wheel [kg].
    I_xx, I_yy, I_zz : float
        Chassis principal inertias about its centre of mass [kg m^2].
    I_1w : float
        Spin inertia of one wheel about its axle [kg m^2]. The paper's eq. (14)
        is the case ``I_1w = m_w r_w**2 / 2``; see :meth:`with_disc_wheels`.
    I_2w : float
        Inertia of one wheel about a vertical diameter [kg m^2].
    g : float
        Acceleration of gravity [m s^-2].
    r_w, l, h : float
        Wheel radius, half-track and axle-to-centre-of-mass distance [m].
    """

    m_ch: Any = 3.99
    m_w: Any = 1.064
    I_xx: Any = 0.068
    I_yy: Any = 0.043
    I_zz: Any = 0.044
    I_1w: Any = 0.009
    I_2w: Any = 0.043
    g: Any = 9.81
    r_w: Any = 0.3
    l: Any = 0.2
    h: Any = 0.2

    def __post_init__(self) -> None:
        for key in PARAM_KEYS:
            value = np.asarray(getattr(self, key), dtype=float)
            if not np.all(np.isfinite(value)):
                raise ValueError(f"parameter {key} must be finite, got {getattr(self, key)!r}")
            if not np.all(value > 0):
                raise ValueError(f"parameter {key} must be positive, got {getattr(self, key)!r}")

    @classmethod
    def table5(cls) -> RobotParams:
        """Table 5 of the paper, literally (``I_1w = 0.009`` kg m^2)."""
        return cls()

    @classmethod
    def eq14(cls) -> RobotParams:
        """Table 5 with ``I_1w = m_w r_w^2 / 2``: the convention of eq. (14) as printed."""
        return cls().with_disc_wheels()

    def with_disc_wheels(self) -> RobotParams:
        """The same robot with uniform-disc wheels, ``I_1w = m_w r_w^2 / 2``."""
        return dataclasses.replace(self, I_1w=0.5 * self.m_w * self.r_w**2)

    def replace(self, **changes: Any) -> RobotParams:
        """A copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        """Parameters as ``{symbol: value}``, in Table 5 order; arrays become lists."""
        out: dict[str, Any] = {}
        for key in PARAM_KEYS:
            value = getattr(self, key)
            out[key] = np.asarray(value).tolist() if np.ndim(value) else float(value)
        return out

    # Derived quantities are properties, never stored (see STYLE.md).
    @property
    def M_u(self) -> Any:
        """Effective translational mass ``m_ch + 2 m_w + 2 I_1w / r_w^2`` [kg]."""
        return self.m_ch + 2.0 * self.m_w + 2.0 * self.I_1w / self.r_w**2

    @property
    def A_gamma(self) -> Any:
        """Chassis pitch inertia about the axle, ``I_yy + m_ch h^2`` [kg m^2]."""
        return self.I_yy + self.m_ch * self.h**2

    @property
    def K_gamma(self) -> Any:
        """``I_xx + m_ch h^2 - I_zz`` [kg m^2], the gyroscopic coefficient."""
        return self.I_xx + self.m_ch * self.h**2 - self.I_zz

    @property
    def J_0(self) -> Any:
        """Yaw inertia of the wheels about the vertical through the axle midpoint,
        ``2 I_2w + 2 m_w l^2 + 2 I_1w l^2 / r_w^2`` [kg m^2]."""
        return 2.0 * self.I_2w + 2.0 * self.m_w * self.l**2 + 2.0 * self.I_1w * self.l**2 / self.r_w**2
