r"""Symbolic derivation of the equations of motion, by Kane's and by Lagrange's method.

The robot is built from the paper's kinematics (Sect. 2.1, Appendix 1) with
:mod:`sympy.physics.mechanics`:

- ``N`` is the inertial frame ``X_0 Y_0 Z_0``; ``F1`` (``X_1 Y_1 Z_1``, eq. 47) is ``N`` turned by
  ``theta`` about ``Z_0``, with origin ``O`` at ``(x, y, r_w)``, the axle midpoint;
- ``C`` (``X_2ch Y_2ch Z_2ch`` = ``X_3ch ...`` directions, eq. 48) is ``F1`` turned by ``gamma`` about
  ``Y_1``; the chassis centre of mass ``G`` is ``h`` along ``Z_3ch`` from ``O`` (eq. 49);
- wheel ``i`` is a disc centred ``+l Y_1`` (wheel 1, left) or ``-l Y_1`` (wheel 2, right) from ``O``,
  its frame ``W_i`` turned by ``phi_i`` about ``Y_1`` (positive ``phi_i``: rolling forward);
  spin inertia ``I_1w`` about the axle, ``I_2w`` about any diameter;
- loads: gravity on the three bodies; motor torque ``tau_i Y_1`` on wheel ``i`` and its
  reaction ``-(tau1 + tau2) Y_1`` on the chassis.

The no-slip constraints (eq. 8) are not typed in: they are the velocity of each wheel's
material point at the ground contact, set to zero (:func:`contact_constraints`), and
:func:`table1_constraints` checks them against the paper's Table 1.

Kane's method uses the speeds ``(u, v, omega_theta, omega_gamma, omega_1, omega_2)`` with
``xdot = u cos(theta) - v sin(theta)``, ``ydot = u sin(theta) + v cos(theta)``; the rolling
constraints make ``(v, omega_1, omega_2)`` dependent speeds. Lagrange's method uses the six
coordinates ``(x, y, theta, gamma, phi1, phi2)``, ``L = T - U`` and one multiplier per
constraint (eq. 9, with the ``f_ij`` of Table 1, the multipliers signed as in eq. 9); its six
equations are projected on the admissible motions ``qdot = S(q) (u, thetadot, gammadot)``,
which removes the multipliers. Both end in ``M(gamma) vdot = f`` over
``v = (u, thetadot, gammadot)``, the canonical form of :mod:`twbr_cli.models`.

Everything slow (the two derivations, the simplifications, Appendix 2: ~9 s) is cached as
``srepr`` text in ``$XDG_CACHE_HOME/twbr`` (default ``~/.cache/twbr``), in a file whose
name holds a hash of this package's source (all its modules) and the sympy version, so a
stale cache cannot be read (a corrupt one is rebuilt). Set ``TWBR_NO_CACHE=1`` to bypass it. The cache holds
the derived expressions only; ``tests/test_derive.py`` also redoes both derivations from
scratch and compares them with it.

Public functions: :func:`derive_kane`, :func:`derive_lagrange` (``-> (M, f)``),
:func:`equations` (cached, MM or CM), :func:`appendix2_coefficients` /
:func:`appendix2_numeric` (eq. 30 and the zero dynamics), :func:`energy_rate_identity`,
:func:`contact_forces` / :func:`contact_forces_numeric` (the ground's forces on the wheels,
Newton-Euler; in process memory only, ~8 s), :func:`check_models` and :func:`render_equations`
(``twbr derive``).

The modules, each importing only those above it in this list (no cycles):

- :mod:`._sympy`: ``sm`` and ``me``, sympy imported on first use; :class:`SympyMissing`
  (exit 2, its line :data:`SYMPY_MISSING`);
- :mod:`.robot`: :func:`symbols`, :class:`Robot` / :func:`build_robot`, the rolling
  constraints (:func:`contact_constraints`, Table 1) and :func:`admissible_motions`;
- :mod:`.kane`: :func:`derive_kane`; :mod:`.lagrange`: :func:`lagrangian`,
  :func:`derive_lagrange_full`, :func:`derive_lagrange`;
- :mod:`.printed`: transcriptions of :mod:`twbr_cli.dynamics.models`' docstring and of the
  paper as printed (:func:`eq14_printed`, :func:`appendix2_printed`, :func:`eq40_printed`);
- :mod:`.coefficients`: algebra on a derived ``(M, f)``: :func:`modified_term_of`, the
  accelerations, Appendix 2's coefficients and the zero dynamics;
- :mod:`.cache`: :func:`_derived`, the slow results computed once and kept on disk;
- :mod:`.derived`: the results read from the cache: :func:`equations`,
  :func:`appendix2_coefficients`, :func:`appendix2_numeric`, :func:`energy_rate_identity`;
- :mod:`.contact`: :func:`contact_forces`, :func:`contact_forces_numeric` (Newton-Euler);
- :mod:`.check`: :func:`check_residuals`, :func:`check_models` (``twbr derive --check``);
- :mod:`.render`: :func:`equation_terms`, :func:`render_equations` (``twbr derive``).

This package needs sympy (the ``derive`` extra: ``pip install twbr[derive]``) for its
functions, but not to be imported: ``import twbr_cli.derive`` does not import sympy (see
:mod:`._sympy`), and the rest of twbr does not import it.
"""

from __future__ import annotations

from ._sympy import SYMPY_MISSING, SympyMissing, me, sm
from .cache import _cache_path as _cache_path
from .cache import _compute_derived as _compute_derived
from .cache import _derived as _derived
from .cache import _deserialise as _deserialise
from .cache import _serialise as _serialise
from .check import CHECK_TOLERANCE, check_models, check_residuals
from .check import _numeric_energy as _numeric_energy
from .check import _numeric_equations as _numeric_equations
from .check import _random_cases as _random_cases
from .coefficients import AFFINE_NAMES, ZERO_DYNAMICS_NAMES, modified_term_of
from .coefficients import _solve_accelerations as _solve_accelerations
from .contact import CONTACT_NAMES, contact_forces, contact_forces_numeric
from .derived import _derived_energy as _derived_energy
from .derived import appendix2_coefficients, appendix2_numeric, energy_rate_identity, equations
from .kane import derive_kane
from .lagrange import derive_lagrange, derive_lagrange_full, lagrangian
from .printed import appendix2_printed, eq14_printed, eq40_printed, models_doc_equations
from .render import equation_terms, render_equations
from .robot import (
    TABLE1_ORDER,
    Robot,
    admissible_motions,
    build_robot,
    contact_constraints,
    symbols,
    table1_constraints,
    table1_qdot_constraints,
)

__all__ = [
    "AFFINE_NAMES", "CHECK_TOLERANCE", "CONTACT_NAMES", "SYMPY_MISSING", "TABLE1_ORDER",
    "ZERO_DYNAMICS_NAMES", "Robot", "SympyMissing", "admissible_motions", "appendix2_coefficients",
    "appendix2_numeric", "appendix2_printed", "build_robot", "check_models", "check_residuals",
    "contact_constraints", "contact_forces", "contact_forces_numeric", "derive_kane", "derive_lagrange",
    "derive_lagrange_full", "energy_rate_identity", "eq14_printed", "eq40_printed", "equation_terms",
    "equations", "lagrangian", "me", "models_doc_equations", "modified_term_of", "render_equations", "sm",
    "symbols", "table1_constraints", "table1_qdot_constraints",
]
