"""``reports/index.html``: the paper ledger and one line per study report."""

from __future__ import annotations

from typing import Any

from ..analysis.ledger import STATUSES
from ..records import IndexEntry
from .common import generated, render_page, stylesheet, versions


def render_index(entries: list[IndexEntry], ledger: dict[str, Any] | None = None) -> str:
    """``reports/index.html``: the paper ledger (:func:`twbr_cli.analysis.ledger.ledger`, if given) and one
    line per report with its pass/fail state."""
    studies = [e for e in entries if e.kind != "sweep"]
    return render_page(
        "index.html",
        entries=entries,
        studies=studies,
        sweeps=[e for e in entries if e.kind == "sweep"],
        ledger=ledger,
        statuses=STATUSES,
        all_passed=all(e.passed for e in studies),
        status=status_parts(studies, ledger),
        versions=versions(),
        generated=generated(),
        css=stylesheet(),
    )


#: The ledger's statuses as the banner counts them (plural verbs: "7 reproduce").
_COUNT_WORDS = {"reproduces": "reproduce", "reproduces with a difference": "reproduce with a difference",
                "does not reproduce": "do not reproduce", "not checked": "not checked"}


def status_parts(studies: list[IndexEntry], ledger: dict[str, Any] | None) -> dict[str, Any]:
    """The index banner's two halves, each with its own colour: the studies' checks
    (``checks``, ``checks_ok``) and the paper's claims (``paper``, ``paper_ok``: every checked
    claim reproduces; ``paper`` empty without a ledger). Never one word for both."""
    failed = [e for e in studies if not e.passed]
    checks = ("" if not studies  # (a folder of sweeps only: no study declares a check)
              else f"checks: all passed in {len(studies)} studies" if not failed
              else f"checks: {len(failed)} of {len(studies)} studies FAILED")
    counts = (ledger or {}).get("counts", {})
    paper = ", ".join(f"{n} {_COUNT_WORDS.get(s, s)}" for s, n in counts.items() if n)
    bad = counts.get("does not reproduce", 0) + counts.get("reproduces with a difference", 0)
    return {"checks": checks, "checks_ok": not failed,
            "paper": f"paper: {paper} (the ledger)" if paper else "", "paper_ok": not bad}


def status_line(studies: list[IndexEntry], ledger: dict[str, Any] | None) -> str:
    """The index banner as one line of text (:func:`status_parts`)."""
    p = status_parts(studies, ledger)
    return " · ".join(part for part in (p["checks"], p["paper"]) if part) + "."
