"""Sane bounds on what an input file may ask for, checked before anything is allocated or run.

Each :class:`Limit` has a **soft** bound (a request past it is refused unless the user says
they mean it: ``--force`` on the command line, ``force=True`` in the API) and a **hard** bound
(memory safety or a parser that cannot go further: never passed). The loaders compute the
size of a request from the file alone (output samples ``t_end / sample_dt``, control samples
``t_end * rate_hz``, RK4 steps, a sweep's grid product, the file's bytes, the YAML tree's
depth and its size with every alias expanded, a number's digits) and report a request past a
bound as one ``FILE:LINE: key.path: message`` line naming the key.

:func:`forced` sets, for the code it wraps, whether the soft bounds are lifted (a context
variable: the loaders read it wherever they are called from, the CLI sets it once).
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator
from dataclasses import dataclass


@dataclass(frozen=True)
class Limit:
    """One bound: ``what`` is counted (a noun phrase for the message), ``soft`` and ``hard`` its
    bounds (``None``: no such bound)."""

    name: str
    what: str
    soft: float | None
    hard: float | None
    doc: str = ""


MIB = 1 << 20

#: Every bound, by name (``docs/formats.md`` and the README list them).
LIMITS: dict[str, Limit] = {lim.name: lim for lim in (
    Limit("file_bytes", "bytes", 4 * MIB, 64 * MIB,
          "size of a scenario or sweep file (the shipped ones are under 4 KiB)"),
    Limit("depth", "levels of nesting", None, 64, "nesting of mappings and lists in a file"),
    Limit("nodes", "YAML values with every alias expanded", None, 1_000_000,
          "values of a file, each use of an alias counted again (a 'billion laughs' bomb stops here)"),
    Limit("number_chars", "characters in a number", None, 100, "length of one number literal"),
    Limit("samples", "output samples per case", 2_000_000, 50_000_000,
          "t_end / sample_dt + 1 (each sample is a CSV row, kept in memory)"),
    Limit("control_samples", "control samples per case", 10_000_000, 500_000_000,
          "t_end * rate_hz of a closed loop (one controller evaluation and one recorded row each)"),
    Limit("steps", "integrator steps per case", 20_000_000, None,
          "the steps a case implies: t_end / max_step (adaptive), t_end * rate_hz * substeps (closed "
          "loop), t_end / timestep (MuJoCo)"),
    Limit("turns", "turns of the fastest initial rotation over the run", 1_000_000, None,
          "t_end * max(|theta_dot|, |gamma_dot|) / 2 pi: an adaptive integrator needs "
          "several steps per turn"),
    Limit("sweep_samples", "samples in a sweep", 2_000_000, 50_000_000,
          "the grid's product or random.samples (a results row each)"),
    Limit("sweep_steps", "RK4 steps in a sweep", 50_000_000_000, None,
          "samples times each sample's steps (the shipped sweep-roa: 1e8)"),
    Limit("axis_values", "values on one grid axis", None, 10_000_000, "num of one grid axis"),
)}

_FORCE: contextvars.ContextVar[bool] = contextvars.ContextVar("twbr_force_limits", default=False)


@contextlib.contextmanager
def forced(on: bool = True) -> Iterator[None]:
    """Lift the soft bounds (``on``) for the code inside the ``with`` block."""
    token = _FORCE.set(bool(on))
    try:
        yield
    finally:
        _FORCE.reset(token)


def is_forced() -> bool:
    return _FORCE.get()


def _fmt(value: float) -> str:
    return f"{value:,.0f}" if value < 1e15 else f"{value:.3g}"


def exceeds(name: str, value: float, detail: str = "", verb: str = "asks for") -> str | None:
    """Why ``value`` is past the bound ``name`` (a message for the located line), or ``None``.

    ``detail`` says how the value was computed (``"t_end 100 s / sample_dt 1e-09 s"``).
    A value past the hard bound is refused even when :func:`forced`.
    """
    lim = LIMITS[name]
    how = f" ({detail})" if detail else ""
    if lim.hard is not None and not value <= lim.hard:
        return (f"{verb} {_fmt(value)} {lim.what}{how}; the limit is {_fmt(lim.hard)} "
                "(a hard limit, for memory safety: --force does not lift it)")
    if lim.soft is not None and not value <= lim.soft and not is_forced():
        return (f"{verb} {_fmt(value)} {lim.what}{how}; the limit is {_fmt(lim.soft)} "
                "(pass --force to go past it)")
    return None
