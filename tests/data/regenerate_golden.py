"""Regenerate tests/data/paper-open-loop.json from a run of scenarios/paper-open-loop.yaml.

Run only when a change is *meant* to move the numbers, and say why in the commit:
    .venv/bin/python tests/data/regenerate_golden.py
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from twbr_cli.run.scenario import run_scenario_file

ROOT = Path(__file__).resolve().parents[2]
TOLERANCES = {
    "_why": (
        "Initial energies are closed-form: rel 1e-12. CM's drift is physical (dE/dt = m_ch h sin(g) thdot^2 u), "
        "so it must reproduce: rel 1e-5 (it moves < 1e-7 when rtol/atol go from 1e-10 to 1e-11). MM's drift is "
        "integrator error only: it may not grow beyond 4x the golden value (nor beyond the scenario's 1e-8). "
        "Final states after 100 s move ~1e-5 when the tolerances change tenfold: abs 1e-4 + rel 1e-6. "
        "Contact (min N [N], first lift time [s]) is read off the early samples (the lift is before 1 s): abs 1e-6."
    ),
    "initial_rel": 1e-12,
    "cm_drift_rel": 1e-5,
    "mm_drift_factor": 4.0,
    "final_abs": 1e-4,
    "final_rel": 1e-6,
    "contact_abs": 1e-6,
}


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        result = run_scenario_file(ROOT / "scenarios/paper-open-loop.yaml", tmp)
        summary = json.loads((Path(tmp) / result.scenario.name / "summary.json").read_text())
    golden = {
        "scenario": summary["scenario"],
        "versions": summary["versions"],
        "tolerances": TOLERANCES,
        "cases": {
            cid: {"model": c["model"], "energy": c["energy"], "final_state": c["final_state"],
                  "contact": c["contact"]}
            for cid, c in summary["cases"].items()
        },
    }
    out = Path(__file__).with_name("paper-open-loop.json")
    out.write_text(json.dumps(golden, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
