"""``reports/index.html``: the paper ledger and one line per study report."""

from __future__ import annotations

from typing import Any

from ..analysis.ledger import STATUSES
from ..records import IndexEntry
from .common import ENV, generated, stylesheet, versions


def render_index(entries: list[IndexEntry], ledger: dict[str, Any] | None = None) -> str:
    """``reports/index.html``: the paper ledger (:func:`twbr_cli.analysis.ledger.ledger`, if given) and one
    line per report with its pass/fail state."""
    return ENV.get_template("index.html").render(
        entries=entries,
        ledger=ledger,
        statuses=STATUSES,
        all_passed=all(e.passed for e in entries),
        versions=versions(),
        generated=generated(),
        css=stylesheet(),
    )
