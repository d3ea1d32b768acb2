"""Which variant of the paper's open-loop computation draws Fig. 4's "triangles"?

Sect. 2.4 of the paper says that from Table 6 the conventional model (CM) "moves on a
circle" while the modified model (MM) has a path "similar to congruent rotated equilateral
triangles" (Fig. 4; the figure itself is not available). twbr's MM (held to a sympy Kane /
Lagrange derivation) draws a precessing loop instead. This script runs plausible variants
of the paper's computation (a slipped sign, another parameter, another unit, the printed
Appendix 2 coefficients as equations, coarse output sampling, loose tolerances) and scores
each path's "triangle-ness" objectively.

The measure works on the path as drawn (the polyline through the output samples), so that
a plotting artefact counts as much as the dynamics. Along the path the heading ``phi`` of
each segment and the arc length ``s`` give the radius of curvature as a function of heading,
``rho(phi) = ds/dphi`` (``u / thetadot`` for a densely sampled path). A circle has constant
``rho``; a path made of rounded equilateral triangles has three long straight-ish sides per
turn of heading, i.e. ``rho`` peaks three times per ``2 pi`` of heading. The script resamples
``rho`` on a uniform heading grid and reports its spectrum in cycles per turn of heading:

- ``depth``: ``std(rho) / mean(rho)``, how far from a circle (0 for a circle);
- ``f_peak``: the dominant frequency [corners per turn] (3 for triangles);
- ``P3``: the share of the fluctuation power of ``rho`` in the band 2.5-3.5 corners/turn;
- ``tri = depth * P3``: the score (high only for a strongly modulated path whose corners come
  three per turn).

The measure itself is :func:`twbr_cli.pathshape.path_shape` (also used by the paper ledger of
``make reproduce-paper``). It also reports the largest relative energy drift ``max |E - E0| / E0`` (from
:func:`twbr_cli.models.total_energy`): the paper says MM conserves energy, so a variant
that does not is less likely to be what it computed.

Run: ``.venv/bin/python docs/fig4_variants.py --out DIR`` writes ``DIR/fig4-variants.png``
(a grid of the paths) and ``DIR/fig4-variants.md`` (the table).
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twbr_cli.analysis.pathshape import Shape, path_shape
from twbr_cli.dynamics import models as dynamics_models
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.dynamics.state import Idx
from twbr_cli.sim.open_loop import integrate, scalar_rhs
from twbr_cli.sim.settings import IntegrationSettings

#: Table 6 initial state (x, y, theta, gamma, u, theta_dot, gamma_dot).
TABLE6 = np.array([0.0, 0.0, 0.0, math.pi / 2, 4.0, math.pi / 5, math.pi / 10])
DEG = math.pi / 180.0

ForcingExtra = Callable[[np.ndarray, RobotParams], tuple[Any, Any, Any]]


@dataclass(frozen=True)
class Variant:
    """One way the paper might have computed Fig. 4.

    Parameters
    ----------
    id, label : str
        Short name (table, test) and a one-line description.
    coupling : float
        Factor ``c`` of the modified term in :func:`twbr_cli.models.forcing` (1 MM, 0 CM).
    params : RobotParams
    x0 : ndarray, shape (7,)
    extra : callable or None
        ``extra(state, p) -> (df_u, df_theta, df_gamma)`` added to the model's forcing
        (a sign slip in one term), or None.
    appendix2 : bool
        Integrate the paper's printed Appendix 2 coefficients (eq. 30 with zero torque)
        instead of :mod:`twbr_cli.models`.
    settings : IntegrationSettings
        Integration (and output sampling) of the run; the path is drawn through the samples.
    """

    id: str
    label: str
    coupling: float = 1.0
    params: RobotParams = field(default_factory=RobotParams.eq14)
    x0: np.ndarray = field(default_factory=lambda: TABLE6.copy())
    extra: ForcingExtra | None = None
    appendix2: bool = False
    settings: IntegrationSettings = IntegrationSettings(t_end=100.0, sample_dt=0.01)


def _gravity_flipped(state: np.ndarray, p: RobotParams) -> tuple[Any, Any, Any]:
    # U = -m g h cos(gamma) with the rest of eq. (14) unchanged: f_gamma's m g h sin(gamma) flips.
    return 0.0, 0.0, -2.0 * p.m_ch * p.g * p.h * np.sin(state[Idx.gamma])


def _eq13f_gyro_flipped(state: np.ndarray, p: RobotParams) -> tuple[Any, Any, Any]:
    # Eq. (13f) as printed: -1/2 [-I_xx - m h^2 + I_zz] thdot^2 sin(2g), the opposite sign of (14c).
    g_ = state[Idx.gamma]
    return 0.0, 0.0, -p.K_gamma * np.sin(2.0 * g_) * state[Idx.theta_dot] ** 2


def variants() -> list[Variant]:
    """The variants of the paper's computation, MM then CM for each, in table order."""
    eq14 = RobotParams.eq14()
    deg_rates = TABLE6.copy()
    deg_rates[Idx.theta_dot] *= DEG
    deg_rates[Idx.gamma_dot] *= DEG
    neg_gd = TABLE6.copy()
    neg_gd[Idx.gamma_dot] *= -1.0
    matlab = IntegrationSettings(t_end=100.0, sample_dt=0.01, method="RK45", rtol=1e-3, atol=1e-6)
    out = [
        Variant("MM", "MM as twbr derives it (eq. 14, c = 1)"),
        Variant("CM", "CM (c = 0)", coupling=0.0),
        Variant("MM-c-1", "modified term with its sign flipped (c = -1)", coupling=-1.0),
        Variant("MM-c2", "modified term doubled (c = 2)", coupling=2.0),
        Variant("MM-c0.5", "modified term halved (c = 1/2)", coupling=0.5),
        Variant("MM-I1w", "Table 5 I_1w = 0.009 literally", params=RobotParams.table5()),
        Variant("CM-I1w", "CM, Table 5 I_1w = 0.009", coupling=0.0, params=RobotParams.table5()),
        Variant("MM-h0.25", "h = 0.25 m (fits the printed energies)", params=eq14.replace(h=0.25)),
        Variant("CM-h0.25", "CM, h = 0.25 m", coupling=0.0, params=eq14.replace(h=0.25)),
        Variant("MM-h0.25-20s", "h = 0.25 m, first 20 s only", params=eq14.replace(h=0.25),
                settings=IntegrationSettings(t_end=20.0, sample_dt=0.01)),
        Variant("MM-h0.25-I1w", "h = 0.25 m with Table 5 I_1w = 0.009",
                params=RobotParams.table5().replace(h=0.25)),
        Variant("MM-grav", "gravity torque sign flipped (U = -m g h cos gamma)", extra=_gravity_flipped),
        Variant("CM-grav", "CM, gravity torque sign flipped", coupling=0.0, extra=_gravity_flipped),
        Variant("MM-gd0neg", "gamma from the downward vertical: gammadot0 = -pi/10", x0=neg_gd),
        Variant("MM-deg", "thetadot0, gammadot0 = pi/5, pi/10 deg/s", x0=deg_rates),
        Variant("MM-app2", "Appendix 2 printed coefficients as the equations", appendix2=True),
        Variant("CM-app2", "CM, Appendix 2 printed (Lambda_theta = 0)", coupling=0.0, appendix2=True),
        Variant("MM-13f", "eq. (13f) sign of the gyroscopic term", extra=_eq13f_gyro_flipped),
        Variant("CM-13f", "CM, eq. (13f) sign of the gyroscopic term", coupling=0.0,
                extra=_eq13f_gyro_flipped),
        Variant("MM-ode45", "MATLAB ode45 defaults (RK45, rtol 1e-3, atol 1e-6)", settings=matlab),
        Variant("MM-20s", "only 20 s simulated",
                settings=IntegrationSettings(t_end=20.0, sample_dt=0.01)),
    ]
    for dt in (0.1, 0.5, 1.0):
        out.append(Variant(f"MM-dt{dt:g}", f"drawn through samples every {dt:g} s",
                           settings=IntegrationSettings(t_end=100.0, sample_dt=dt)))
        out.append(Variant(f"CM-dt{dt:g}", f"CM drawn through samples every {dt:g} s", coupling=0.0,
                           settings=IntegrationSettings(t_end=100.0, sample_dt=dt)))
    return out


def _appendix2_rhs(p: RobotParams, coupling: float) -> Callable[[float, np.ndarray], np.ndarray]:
    """Eq. (30) with the printed Appendix 2 coefficients and zero torque, as a ``solve_ivp`` rhs."""
    import sympy as sm

    from twbr_cli import derive
    from twbr_cli.dynamics.params import PARAM_KEYS

    s = derive.symbols()
    printed = derive.appendix2_printed()
    names = ("Lambda_u", "Psi_u", "Phi_u", "Lambda_gamma", "Psi_gamma", "Phi_gamma",
             "Lambda_theta", "Psi_theta")
    args = [s["gamma"]] + [s[k] for k in PARAM_KEYS]
    fns = {n: sm.lambdify(args, printed[n], "math") for n in names}
    pv = [float(getattr(p, k)) for k in PARAM_KEYS]
    g = float(p.g)

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        _, _, th, ga, u, thd, gd = x.tolist()
        c = {n: f(ga, *pv) for n, f in fns.items()}
        udot = c["Lambda_u"] * thd**2 + c["Psi_u"] * gd**2 + c["Phi_u"] * g
        gdd = c["Lambda_gamma"] * thd**2 + c["Psi_gamma"] * gd**2 + c["Phi_gamma"] * g
        thdd = coupling * c["Lambda_theta"] * thd * u + c["Psi_theta"] * gd * thd
        return np.array([u * math.cos(th), u * math.sin(th), thd, gd, udot, thdd, gdd])

    return fun


def _extra_rhs(
    p: RobotParams, coupling: float, extra: ForcingExtra
) -> Callable[[float, np.ndarray], np.ndarray]:
    """:func:`twbr_cli.models.forcing` plus ``extra``, solved with the model's mass matrix."""

    def fun(t: float, x: np.ndarray) -> np.ndarray:
        M_u, B, J, A = dynamics_models.mass_matrix_entries(x[Idx.gamma], p)
        f_u, f_th, f_g = dynamics_models.forcing(x, p, 0.0, 0.0, coupling)
        d_u, d_th, d_g = extra(x, p)
        f_u, f_th, f_g = f_u + d_u, f_th + d_th, f_g + d_g
        det = M_u * A - B * B
        th, u = x[Idx.theta], x[Idx.u]
        return np.array([u * math.cos(th), u * math.sin(th), x[Idx.theta_dot], x[Idx.gamma_dot],
                         (A * f_u - B * f_g) / det, f_th / J, (M_u * f_g - B * f_u) / det])

    return fun


def run(v: Variant) -> tuple[np.ndarray, np.ndarray]:
    """Integrate a variant: ``(t, states)`` at its sample times, states ``(7, n)``."""
    if v.appendix2:
        fun = _appendix2_rhs(v.params, v.coupling)
    elif v.extra is not None:
        fun = _extra_rhs(v.params, v.coupling, v.extra)
    else:
        fun = scalar_rhs(v.params, (0.0, 0.0), v.coupling)
    sol = integrate(fun, v.x0, v.settings, v.id, t_eval=v.settings.sample_times())
    return sol.t, sol.y


def energy_drift(v: Variant, states: np.ndarray) -> float:
    """``max |E - E0| / E0`` along the run, with the eq. (11)-(12) energy of twbr's models."""
    E = dynamics_models.total_energy(states, v.params)
    return float(np.max(np.abs(E - E[0])) / E[0])


#: Values of h [m] for the scan of corners per turn against h (MM, Table 6 start).
H_SCAN: tuple[float, ...] = (0.15, 0.2, 0.22, 0.24, 0.25, 0.26, 0.28, 0.3)


def h_scan() -> list[tuple[float, Shape, Shape]]:
    """``(h, shape with eq. (14) wheels, shape with Table 5 I_1w)`` for each h of :data:`H_SCAN`."""
    out = []
    for h in H_SCAN:
        shapes = []
        for base in (RobotParams.eq14(), RobotParams.table5()):
            _, states = run(Variant("scan", "scan", params=base.replace(h=h)))
            shapes.append(path_shape(states[Idx.x], states[Idx.y]))
        out.append((h, shapes[0], shapes[1]))
    return out


#: Factors applied to one Table 5 parameter at a time in :func:`param_scan`.
FACTORS: tuple[float, ...] = (0.5, 0.75, 1.25, 1.5, 2.0)


def param_scan(t_end: float = 40.0) -> list[tuple[str, float, list[float]]]:
    """``(symbol, eq. (14) value, f_peak per factor of FACTORS)``: one parameter changed at a time.

    Runs of ``t_end`` seconds (40 s gives the same corner counts as 100 s to about 0.02).
    """
    from twbr_cli.dynamics.params import PARAM_KEYS

    base = RobotParams.eq14()
    settings = IntegrationSettings(t_end=t_end, sample_dt=0.01)
    out = []
    for key in PARAM_KEYS:
        counts = []
        for factor in FACTORS:
            p = base.replace(**{key: getattr(base, key) * factor})
            _, states = run(Variant("scan", "scan", params=p, settings=settings))
            counts.append(path_shape(states[Idx.x], states[Idx.y]).f_peak)
        out.append((key, float(getattr(base, key)), counts))
    return out


def param_table(scan: list[tuple[str, float, list[float]]]) -> str:
    """The Markdown table of corners per turn with one parameter scaled."""
    lines = ["| parameter | eq. (14) value | " + " | ".join(f"x {f:g}" for f in FACTORS) + " |",
             "|---|---:|" + "---:|" * len(FACTORS)]
    for key, value, counts in scan:
        lines.append(f"| {key} | {value:.4g} | " + " | ".join(f"{c:.2f}" for c in counts) + " |")
    return "\n".join(lines)


def draw(results: list[tuple[Variant, np.ndarray, Shape]], path: Path) -> None:
    """A grid of the variant paths (object API), saved to ``path``."""
    from matplotlib.figure import Figure

    from twbr_cli.report.raster import png_bytes

    n = len(results)
    cols = 5
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(2.6 * cols, 2.8 * rows), dpi=60, layout="constrained")
    for k, (v, states, shape) in enumerate(results):
        ax = fig.add_subplot(rows, cols, k + 1)
        ax.plot(states[Idx.x], states[Idx.y], lw=0.6, color="C0" if v.coupling else "C1")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{v.id}: {shape.f_peak:.2f} corners/turn\ntri = {shape.tri:.2f}", fontsize=8)
        ax.tick_params(labelsize=6)
    fig.suptitle(
        "Fig. 4 variants: paths in the x-y plane [m] (Table 6 start unless noted; MM blue, CM orange)",
        fontsize=9,
    )
    path.write_bytes(png_bytes(fig, fig.dpi))  # laid out and drawn once, lines reduced to the pixels


def table(rows: list[tuple[Variant, Shape, float]]) -> str:
    """The Markdown table of the measure per variant."""
    lines = [
        "| variant | what | turns | depth | f_peak [/turn] | P3 | tri | max dE/E0 |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for v, s, drift in rows:
        lines.append(
            f"| {v.id} | {v.label} | {s.turns:.1f} | {s.depth:.3f} | {s.f_peak:.2f} | {s.P3:.3f} | "
            f"{s.tri:.3f} | {drift:.1e} |"
        )
    return "\n".join(lines)


def scan_table(scan: list[tuple[float, Shape, Shape]]) -> str:
    """The Markdown table of corners per turn against h."""
    lines = [
        "| h [m] | f_peak, eq. (14) wheels [/turn] | tri | f_peak, Table 5 I_1w [/turn] | tri |",
        "|---:|---:|---:|---:|---:|",
    ]
    for h, a, b in scan:
        lines.append(f"| {h:.2f} | {a.f_peak:.2f} | {a.tri:.3f} | {b.f_peak:.2f} | {b.tri:.3f} |")
    return "\n".join(lines)


def document(rows: list[tuple[Variant, Shape, float]], scan: list[tuple[float, Shape, Shape]]) -> str:
    """``docs/fig4-variants.md``: the question, the measure, the findings (numbers from this run)."""
    by_id = {v.id: (s, d) for v, s, d in rows}
    mm, cm, mmh = by_id["MM"][0], by_id["CM"][0], by_id["MM-h0.25"][0]
    near3 = [v.id for v, s, _ in rows if v.coupling != 0 and 2.5 <= s.f_peak <= 3.5]
    head = f"""# Fig. 4: which computation draws MM's "congruent rotated equilateral triangles"?

<!-- Generated by `.venv/bin/python docs/fig4_variants.py --out docs`; do not edit by hand. -->

Sect. 2.4 of the paper: from Table 6, CM "moves on a circle" and MM's path "is similar to
congruent rotated equilateral triangles path" (Fig. 4, not available). twbr's MM (eq. 14 with
I_1w = m_w r_w^2/2, held to a sympy Kane = Lagrange derivation) draws a precessing loop instead.
`docs/fig4_variants.py` runs variants of the computation and scores each drawn path.

**Measure.** Along the drawn polyline, the radius of curvature as a function of heading,
rho(phi) = ds/dphi (u / thetadot for a dense path), averaged on 64 cells per turn of heading.
A circle has constant rho; rounded equilateral triangles have rho peaking 3 times per turn.
`f_peak` is the dominant frequency of rho(phi) in corners per turn (a triangle path: about 3,
rotating from loop to loop when not exactly 3), `depth` = std(rho)/mean(rho), `P3` the share of
rho's fluctuation power in 2.5-3.5 corners per turn, `tri` = depth * P3. `max dE/E0` is the
energy drift with twbr's eq. (11)-(12) energy: the paper says MM conserves energy.
The measure is checked on synthetic paths of known rho(phi) in `tests/test_fig4_variants.py`.

## Findings

- twbr's MM (Table 5, h = 0.2 m) has **{mm.f_peak:.2f} corners per turn** (rounded squares that
  rotate from loop to loop: panel MM-20s), not 3; CM has a weak ripple at {cm.f_peak:.1f} per
  turn on a circle (depth {cm.depth:.2f}), as the paper says.
- None of the slips in the equations gives triangles: the modified term's sign flipped or scaled
  (c = -1, 1/2, 2), the gravity torque's sign (U = -m g h cos gamma), gamma from the downward
  vertical (gammadot0 = -pi/10), the printed Appendix 2 coefficients as the equations (Lambda_u's
  slip), eq. (13f)'s gyroscopic sign, Table 5's I_1w = 0.009 ({by_id["MM-I1w"][0].f_peak:.2f}
  per turn), nor the drawing (samples every 0.1-1 s, 20 s instead of 100 s) or MATLAB's default
  ode45 tolerances (which do not conserve energy and wander off). The rates in deg/s make the
  robot barely turn ({by_id["MM-deg"][0].turns:.1f} turns in 100 s).
- **h = 0.25 m gives {mmh.f_peak:.2f} corners per turn**: a ring of congruent rounded triangles,
  each rotated a little from the last (panel MM-h0.25-20s), while CM stays a circle, and MM
  still conserves energy. h = 0.25 m is also the value that reproduces the paper's printed
  initial energies (57.57 J and 9.78 J, truncated; errata `initial-potential-energy`).
  MM variants with 2.5-3.5 corners per turn: {", ".join(near3)}.
- The corner count varies continuously with h (table below): about 3 for h from 0.24 to 0.26 m
  with eq. (14)'s wheels. So this is a coincidence of two independent checks (energies and
  the path's shape) on one hypothesis, not a proof: the paper gives no way to confirm h = 0.25 m,
  and another parameter slip could also move the count to 3. It is recorded as *unexplained*
  (errata `fig4-triangle-path`).

The grid of paths: `fig4-variants.png` (same command; MM blue, CM orange).

## The measure per variant (Table 6 start, 100 s, DOP853 rtol = atol = 1e-10 unless noted)

"""
    tail = "\n\n## Corners per turn of the MM path against h (Table 6 start, 100 s)\n\n"
    tail2 = """

## Corners per turn with one parameter scaled (eq. (14) wheels, Table 6 start, 40 s)

Other single changes reach 3 corners per turn too (m_ch about x 1.75, I_yy above x 2, g x 0.75,
l x 0.7, I_2w below x 0.5). But the printed potential energy m_ch g h (1 + cos gamma0) = 9.78 J
pins the product m_ch g h, and of h, m_ch and g only h = 0.25 m also gives the printed kinetic
energy 57.57 J (57.575 J; m_ch = 4.99 kg gives 65.54 J through M_u, g = 12.26 leaves 57.55 J).
And only h then gives about 3 corners (m_ch x 1.25: 3.68; g x 1.25: 5.23, table below).

"""
    return (head + table(rows) + tail + scan_table(scan) + tail2 + param_table(param_scan()) + "\n")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="output folder (created)")
    parser.add_argument("--only", nargs="*", help="variant ids to run (default: all)")
    args = parser.parse_args(argv)
    chosen = [v for v in variants() if not args.only or v.id in args.only]
    results, rows = [], []
    for v in chosen:
        _, states = run(v)
        shape = path_shape(states[Idx.x], states[Idx.y])
        results.append((v, states, shape))
        rows.append((v, shape, energy_drift(v, states)))
        print(f"{v.id:12s} turns {shape.turns:6.1f} depth {shape.depth:.3f} f_peak {shape.f_peak:6.2f} "
              f"P3 {shape.P3:.3f} tri {shape.tri:.3f} drift {rows[-1][2]:.1e}", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out, prefix=".fig4-"))
    draw(results, tmp / "fig4-variants.png")
    if args.only:
        text = table(rows) + "\n"
    else:
        text = document(rows, h_scan())
    (tmp / "fig4-variants.md").write_text(text)
    for name in ("fig4-variants.png", "fig4-variants.md"):
        os.replace(tmp / name, out / name)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
