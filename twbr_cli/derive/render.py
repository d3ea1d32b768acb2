"""The derived equations in the form of eq. (14), as text, Markdown or LaTeX (``twbr derive``)."""

from __future__ import annotations

from typing import Any

from ..errors import InputError
from ._sympy import _require_sympy, sm
from .cache import _derived
from .coefficients import modified_term_of
from .derived import equations
from .robot import _acc_syms, _model_key, symbols

_PRETTY = {"theta_dot": r"\dot\theta", "gamma_dot": r"\dot\gamma", "u_dot": r"\dot u",
           "theta_ddot": r"\ddot\theta", "gamma_ddot": r"\ddot\gamma", "gamma": r"\gamma",
           "theta": r"\theta", "tau1": r"\tau_1", "tau2": r"\tau_2", "m_ch": r"m_{ch}", "m_w": r"m_w",
           "I_xx": r"I_{xx}", "I_yy": r"I_{yy}", "I_zz": r"I_{zz}", "I_1w": r"I_{1w}", "I_2w": r"I_{2w}",
           "r_w": r"r_w"}


def _paper_form(coef: Any) -> Any:
    """A mass-matrix entry grouped as the paper writes it: ``I_zz cos^2`` rather than
    ``I_zz - I_zz sin^2``, then collected in ``sin^2(gamma)`` (the value is unchanged)."""
    s = symbols()
    sin2 = sm.sin(s["gamma"]) ** 2
    e = sm.expand(coef)
    if (-s["I_zz"] * sin2) in sm.Add.make_args(e) and s["I_zz"] in sm.Add.make_args(e):
        e = e + s["I_zz"] * sin2 - s["I_zz"] + s["I_zz"] * sm.cos(s["gamma"]) ** 2
    return sm.collect(e, sin2)


def equation_terms(model: str = "modified") -> list[dict[str, Any]]:
    """The three derived equations in the form of eq. (14): ``lhs terms = rhs``.

    Returns
    -------
    list of dict
        One per equation (u, theta, gamma), with ``"lhs"`` (list of ``(term, is_modified)``:
        the acceleration terms ``M_ij a_j`` first, then the velocity and gravity terms
        ``-f_i`` at zero torque) and ``"rhs"`` (the torque terms of ``f_i``).
    """
    s = symbols()
    M, f = equations(model)
    acc = _acc_syms()
    mod = modified_term_of(_derived()["kane_f"])
    out = []
    for i in range(3):
        lhs: list[tuple[Any, bool]] = []
        for j in range(3):
            if M[i, j] != 0:
                lhs.append((_paper_form(M[i, j]) * acc[j], False))
        f0 = sm.expand(f[i].subs({s["tau1"]: 0, s["tau2"]: 0}))
        rest = -f0
        if i == 1 and rest.has(s["u"]):
            rest = sm.expand(rest - mod)
        for term in sm.Add.make_args(sm.collect(rest, [s["theta_dot"], s["gamma_dot"]])):
            if term != 0:
                lhs.append((sm.factor_terms(sm.trigsimp(term)), False))
        if i == 1 and _model_key(model) == "modified":
            lhs.append((mod, True))
        rhs = sm.expand(f[i] - f[i].subs({s["tau1"]: 0, s["tau2"]: 0}))
        out.append({"lhs": lhs, "rhs": rhs})
    return out


def render_equations(fmt: str = "text", model: str = "modified") -> str:
    """The derived equations of motion as text, Markdown or LaTeX, the modified term marked.

    Parameters
    ----------
    fmt : "text", "markdown" or "latex"
    model : "modified" or "conventional"
    """
    fmt = fmt.strip().lower()
    if fmt not in ("text", "markdown", "latex"):
        raise InputError(f"--format: expected text, markdown or latex, got {fmt!r}")
    _require_sympy()
    try:
        model = _model_key(model)
    except ValueError:
        raise InputError(f"--model: expected modified (MM) or conventional (CM), got {model!r}") from None
    s = symbols()
    eqs = equation_terms(model)
    names = ("longitudinal (14a)", "yaw (14b)", "tilt (14c)")
    latex_names = {s[k]: sm.Symbol(v) for k, v in _PRETTY.items() if k in s}

    def tex(e: Any) -> str:
        return sm.latex(e.subs(latex_names))

    def txt(e: Any) -> str:
        return sm.sstr(e)

    def join(parts: list[str]) -> str:
        out = parts[0]
        for part in parts[1:]:
            out += f" - {part[1:].lstrip()}" if part.startswith("-") else f" + {part}"
        return out

    note_i1w = ("with a general wheel spin inertia I_1w; eq. (14) as printed is the case "
                "I_1w = m_w r_w^2/2 (then m_ch + 2 m_w + 2 I_1w/r_w^2 = m_ch + 3 m_w)")
    # Said from the terms themselves, so that it holds for either model: CM has nothing to mark.
    marked = any(m for eq in eqs for _, m in eq["lhs"])
    absent = ("The conventional model has no modified term: MM's m_ch h sin(gamma) thetadot u is "
              "absent (twbr derive --model MM marks it).")
    lines: list[str] = []
    if fmt == "text":
        lines.append(f"Equations of motion ({_model_key(model)} model), derived by Kane = Lagrange,")
        lines.append(note_i1w + ".")
        lines.append("[[ ... ]] marks the modified term m_ch h sin(gamma) thetadot u (absent in CM)."
                     if marked else absent)
        lines.append("")
        for name, eq in zip(names, eqs):
            lhs = " + ".join(f"[[ {txt(t)} ]]" if m else f"({txt(t)})" for t, m in eq["lhs"])
            lines.append(f"{name}:")
            lines.append(f"    {lhs}")
            lines.append(f"    = {txt(eq['rhs'])}")
            lines.append("")
    elif fmt == "markdown":
        lines.append(f"## Equations of motion ({_model_key(model)} model)")
        lines.append("")
        lines.append(f"Derived by Kane's and Lagrange's methods (identical), {note_i1w}. "
                     + ("The **modified term** is boxed." if marked else absent))
        lines.append("")
        for name, eq in zip(names, eqs):
            lhs = join([rf"\boxed{{{tex(t)}}}" if m else tex(t) for t, m in eq["lhs"]])
            lines.append(f"**{name}**")
            lines.append("")
            lines.append(f"$$ {lhs} = {tex(eq['rhs'])} $$")
            lines.append("")
    else:
        lines.append(f"% Equations of motion ({_model_key(model)} model), Kane = Lagrange; {note_i1w}.")
        lines.append(r"% \underbrace marks the modified term." if marked else f"% {absent}")
        lines.append(r"\begin{align}")
        rows = []
        for eq in eqs:
            lhs = join([rf"\underbrace{{{tex(t)}}}_{{\text{{modified term}}}}" if m else tex(t)
                        for t, m in eq["lhs"]])
            rows.append(f"  {lhs} &= {tex(eq['rhs'])}")
        lines.append(" \\\\\n".join(rows))
        lines.append(r"\end{align}")
    return "\n".join(lines).rstrip() + "\n"
