"""What every report page shares: the one jinja environment (templates are package data in
``twbr_cli/report/templates``, autoescape on, undefined names are errors), its number filters,
the stylesheet, the versions and time stamp of a run, and the sentences shared by study pages.

Compiled templates are kept on disk (:class:`TemplateCache`, jinja's bytecode cache, in
``$XDG_CACHE_HOME/twbr/templates``, default ``~/.cache/twbr/templates``): jinja compiles a
template to Python source and byte code in each process that renders it, 0.1-0.3 CPU s for a
page's templates, and a page is rendered once its figures are in, on the critical path. Kept,
a template loads in a few milliseconds. An entry is keyed by the template's name and file and
checked against the SHA-1 of its source, so an edited template is compiled again.
``TWBR_NO_CACHE=1`` turns the cache off (as for the derivation's).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import platform
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from .. import __version__
from ..dynamics.state import STATE_LABELS, STATE_UNITS
from ..records import ScenarioResult


class TemplateCache(jinja2.FileSystemBytecodeCache):
    """Jinja's file-system bytecode cache that never fails a page: a folder that cannot be made
    or written, or an entry that cannot be read (truncated, foreign), is a cache miss, and
    the template is compiled as without a cache. Entries are written to a temporary file and
    renamed (jinja's own), so concurrent processes never read half an entry."""

    def __init__(self, directory: Path) -> None:
        super().__init__(str(directory))
        self._made = directory.is_dir()

    def load_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            super().load_bytecode(bucket)
        except Exception:  # noqa: BLE001 - whatever the file holds, it is only a cache
            bucket.reset()

    def dump_bytecode(self, bucket: jinja2.bccache.Bucket) -> None:
        try:
            if not self._made:
                Path(self.directory).mkdir(parents=True, exist_ok=True)
                self._made = True
            super().dump_bytecode(bucket)
        except OSError:
            pass


def template_cache() -> TemplateCache | None:
    """The cache of compiled templates (module docstring), or None with ``TWBR_NO_CACHE`` set."""
    if os.environ.get("TWBR_NO_CACHE"):
        return None
    try:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    except RuntimeError:  # no home folder to be found: no cache
        return None
    return TemplateCache(base / "twbr" / "templates")


ENV = jinja2.Environment(
    loader=jinja2.PackageLoader("twbr_cli.report", "templates"),
    autoescape=jinja2.select_autoescape(["html", "xml"], default_for_string=True),
    undefined=jinja2.StrictUndefined,
    trim_blocks=True,
    lstrip_blocks=True,
    bytecode_cache=template_cache(),
)


def fmt(value: Any, digits: int = 6) -> str:
    """A number as the reports print it (``digits`` significant digits; ``0``, ``inf``)."""
    if isinstance(value, (float, np.floating)):
        if value == 0:
            return "0"
        if math.isinf(value):
            return "inf"
        return f"{value:.{digits}g}"
    return str(value)


def fixed(value: Any, digits: int = 3) -> str:
    """``value`` with ``digits`` decimals, as a table of magnitudes reads best; beyond 1e9 (a run
    that left the numbers: a normal force of -8.7e249 N printed 250 digits) or not finite, in
    exponent form instead."""
    v = float(value)
    if math.isfinite(v) and abs(v) < 1e9:
        return f"{v:.{digits}f}"
    return f"{v:.{digits}e}" if math.isfinite(v) else fmt(v)


ENV.filters["g"] = fmt
ENV.filters["e"] = lambda v, d=3: f"{v:.{d}e}"
ENV.filters["f"] = fixed


def versions() -> dict[str, str]:
    """Versions of twbr and the numerical stack this run used."""
    import matplotlib  # here, not at the top: a sweep's index check needs this module, not matplotlib
    import scipy

    return {"twbr": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "matplotlib": matplotlib.__version__, "python": platform.python_version()}


def generated() -> str:
    """The time stamp a page carries (UTC, to the minute)."""
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def wrap_tables(html: str) -> str:
    """Every ``<table>`` inside a box that scrolls sideways on its own (a wide table never makes
    the page scroll; see ``.tscroll`` in ``style.css``)."""
    return html.replace("<table", '<div class="tscroll"><table').replace("</table>", "</table></div>")


def render_page(template: str, **context: Any) -> str:
    """A page from its template, its tables boxed (:func:`wrap_tables`)."""
    return wrap_tables(ENV.get_template(template).render(**context))


def stylesheet() -> str:
    """The stylesheet every page inlines (pages open from disk, no network)."""
    return ENV.loader.get_source(ENV, "style.css")[0]


def state_rows(result: ScenarioResult) -> list[dict[str, Any]]:
    """The Initial state table: each state's scenario value, and the cases that start elsewhere
    (``overrides``: case id -> value)."""
    x0 = result.scenario.x0
    rows = []
    for i, key in enumerate(STATE_LABELS):
        per_case = {c.case_id: float(c.case.x0[i]) for c in result.cases if c.case.x0[i] != x0[i]}
        rows.append({"key": key, "value": float(x0[i]), "unit": STATE_UNITS[key], "overrides": per_case})
    return rows


def settings_rows(result: ScenarioResult) -> list[dict[str, Any]]:
    """The Integration table: each setting the scenario's value, and the cases that set another
    (``overrides``: case id -> value, as the parameter and initial-state tables show theirs)."""
    def words(st: Any) -> dict[str, str]:
        return {"method": st.method, "rtol / atol": f"{fmt(st.rtol)} / {fmt(st.atol)}",
                "max_step": f"{fmt(st.max_step)} s",
                "t_end / sample_dt": f"{fmt(st.t_end)} s / {fmt(st.sample_dt)} s"}

    base = words(result.scenario.settings)
    per_case = {c.case_id: words(c.case.settings) for c in result.cases}
    return [{"key": key, "value": value,
             "overrides": {cid: w[key] for cid, w in per_case.items() if w[key] != value}}
            for key, value in base.items()]


def span_words(result: ScenarioResult) -> str:
    """How long the drawn runs are: ``"4 s"``, or ``"4 s (MM-loose: 8 s)"`` when a case sets
    its own t_end."""
    base = result.scenario.settings.t_end
    other = [f"{c.case_id}: {fmt(float(c.case.settings.t_end))} s" for c in result.cases
             if c.case.settings.t_end != base]
    return f"{fmt(float(base))} s" + (f" ({', '.join(other)})" if other else "")


def contact_sentence(result: ScenarioResult) -> str:
    """One plain sentence per case: does the model's no-lift assumption hold along it (along
    what was computed, for a case whose simulation failed)?"""
    parts = []
    for c in result.cases:
        k = c.contact
        forces = f"min N1 = {fixed(k['min_N1'], 2)} N, min N2 = {fixed(k['min_N2'], 2)} N"
        span = ("the whole run" if c.failure is None else
                f"the run until its simulation failed at t = {c.failure['t']:.6g} s")
        if k["first_lift_time"] is None:
            parts.append(f"{c.case_id} ({c.model.short}): both wheels stay loaded for {span} "
                         f"({forces}), so the model's no-lift assumption holds along it.")
        else:
            parts.append(f"{c.case_id} ({c.model.short}): the normal force on wheel {k['first_lift_wheel']} "
                         f"falls below zero at t = {k['first_lift_time']:.3f} s "
                         f"({forces}): there the ground would have to pull the wheel "
                         "down, so a real robot would lift that wheel and the model's no-lift assumption "
                         "fails; the rest of this trajectory is what the equations give, not what a real "
                         "robot would do.")
    return " ".join(parts)
