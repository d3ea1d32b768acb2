"""The format reference of the input files (``docs/formats.md``), generated from the key tables
the validators derive their allowed keys from.

Regenerate with ``.venv/bin/python -m twbr_cli.config.formats > docs/formats.md``;
``tests/test_formats.py`` fails when the file differs from :func:`render_formats`.
"""

from __future__ import annotations

import sys

from ..kinds.base import CASE_TABLE, PARAMS_TABLE, SETTINGS_TABLE, STATE_TABLE
from ..kinds.closed_loop import CHECKS_TABLE, CLOSED_LOOP_TABLE, CONTROLLER_TABLE, GAINS_TABLE
from ..kinds.mujoco import MUJOCO_CASE_TABLE, MUJOCO_TABLE
from ..kinds.open_loop import OPEN_LOOP_TABLE
from ..kinds.torques import PROFILE_TABLE, TAU_TABLE
from ..schema.reference import Key, Section, render_document
from .scenario import PAPER_TABLE, TOP_TABLE
from .sweep import SWEEP_SECTIONS

COMMAND = ".venv/bin/python -m twbr_cli.config.formats > docs/formats.md"

#: Top-level sections a kind adds to a scenario file (the keys of ``CaseKind.sections``).
CLOSED_LOOP_TOP_TABLE: tuple[Key, ...] = (
    Key("controller", "mapping", doc="defaults of every closed-loop case's controller: (same keys); "
        "a case's controller: overrides them key by key, gains gain by gain"),
)

MUJOCO_TOP_TABLE: tuple[Key, ...] = (
    Key("mujoco", "mapping", doc="defaults of every MuJoCo case's mujoco: (same keys); a case's mujoco: "
        "overrides them key by key"),
)

INTRO = f"""\
Generated from the key tables the validators use (`twbr_cli/config/scenario.py`,
`twbr_cli/kinds/`, `twbr_cli/config/sweep.py`, `twbr_cli/config/sweep_report.py`,
`twbr_cli/config/sampling.py`); do not edit by hand. Regenerate with

    {COMMAND}

(`tests/test_formats.py` fails when this file is out of date).

Every key is checked: an unknown key, a duplicate key, a wrong type or a missing required key
is an error, reported as one line `FILE:LINE: key.path: what is wrong`, all problems at once,
exit code 2. Numbers may be YAML numbers or short arithmetic strings over `pi` (`"pi/2"`,
`"-3*pi/4"`, `"1e-8"`). "required" in the Default column means the key must be given;
`[i]` in a key path is an item of a list.
"""

SCENARIO_SECTIONS: tuple[Section, ...] = (
    Section("Top level", "", TOP_TABLE),
    Section("params", "params", PARAMS_TABLE,
            "A case's `params:` takes the same symbols (not `base`) and overrides the top level's."),
    Section("initial_state", "initial_state", STATE_TABLE,
            "At the top level every component is required; a case's `initial_state:` overrides some."),
    Section("integration", "integration", SETTINGS_TABLE,
            "The same keys in a case's `integration:` override the top level's."),
    Section("paper", "paper", PAPER_TABLE),
    Section("cases[i]: keys of every case", "cases[i]", CASE_TABLE),
)

#: Top-level sections the open-loop kind adds.
OPEN_LOOP_TOP_TABLE: tuple[Key, ...] = (
    Key("tau", "[tau1, tau2] or mapping", "[0, 0]", "default torques of every open-loop and MuJoCo "
        "case (same form as a case's tau); a case's tau replaces it", unit="N m"),
)

OPEN_LOOP_SECTIONS: tuple[Section, ...] = (
    Section("Top level: the open-loop section", "", OPEN_LOOP_TOP_TABLE),
    Section("cases[i] with kind: open_loop", "cases[i]", OPEN_LOOP_TABLE,
            "An open-loop case (the default kind) adds these keys to the keys of every case."),
    Section("tau as a mapping", "tau, cases[i].tau", TAU_TABLE,
            "Both torques are required; two numbers are the same as the list form."),
    Section("PROFILE: one motor's torque", "tau.tau1, tau.tau2", PROFILE_TABLE,
            "A number, or a mapping of exactly one of these kinds. Times in seconds from the "
            "start, values in N m. The run is integrated piece by piece between the profile's "
            "jumps and kinks (step time, ramp ends, table points), so no integrator step straddles "
            "one. `expect: work-energy` checks max |E - E0 - W| / |E0|, W the motors' work."),
)

CLOSED_LOOP_SECTIONS: tuple[Section, ...] = (
    Section("Top level: the closed-loop section", "", CLOSED_LOOP_TOP_TABLE),
    Section("cases[i] with kind: closed_loop", "cases[i]", CLOSED_LOOP_TABLE,
            "A closed-loop case adds these keys to the keys of every case (`expect` and `tolerance` "
            "are open-loop keys and refused here)."),
    Section("controller", "controller, cases[i].controller", CONTROLLER_TABLE,
            "`integration.t_end` and `sample_dt` must be whole numbers of control periods."),
    Section("controller.gains", "controller.gains, cases[i].controller.gains", GAINS_TABLE),
    Section("checks", "cases[i].checks", CHECKS_TABLE),
)


MUJOCO_SECTIONS: tuple[Section, ...] = (
    Section("Top level: the MuJoCo section", "", MUJOCO_TOP_TABLE),
    Section("cases[i] with model: mujoco", "cases[i]", MUJOCO_CASE_TABLE,
            "`model: mujoco` makes a case a MuJoCo plant (kind `mujoco`; needs the extra "
            "`pip install 'twbr[mujoco]'`, checked when the case runs). It adds these keys to the keys of "
            "every case; `integration.t_end` and `sample_dt` must be whole numbers of `mujoco.timestep` "
            "(`method`, `rtol`, `atol`, `max_step` do not apply), and the parameters must be a rigid "
            "body's (each principal inertia at most the sum of the other two). The trajectory CSV adds "
            "`tau1,tau2,N1,N2,roll,z` (MuJoCo's normal forces; no `work`: the soft contact dissipates). "
            "`tau` takes profiles as an open-loop case's, each evaluated at the start of a MuJoCo time "
            "step and held over it."),
    Section("mujoco", "mujoco, cases[i].mujoco", MUJOCO_TABLE,
            "How MuJoCo simulates the robot (`twbr export mjcf` writes the same model)."),
)


def render_formats() -> str:
    """The whole ``docs/formats.md``."""
    return render_document("Input file formats", INTRO, (
        ("Open-loop scenario file", "A scenario file is one study: `twbr run SCENARIO.yaml`. "
         "Open-loop cases integrate the free, constant-torque or driven response of one model.",
         SCENARIO_SECTIONS + OPEN_LOOP_SECTIONS),
        ("Closed-loop scenario file", "The same file format: every key of the open-loop scenario "
         "file above except the open-loop case keys, plus the following (cases with "
         "`kind: closed_loop`; open- and closed-loop cases may share a file).",
         CLOSED_LOOP_SECTIONS),
        ("MuJoCo cases", "The same file format; cases with `model: mujoco` run the robot in MuJoCo "
         "(`twbr_cli/kinds/mujoco.py`, the model in `twbr_cli/sim/mjcf.py`), beside open-loop cases of "
         "the same start, which the cross-check page compares with it.",
         MUJOCO_SECTIONS),
        ("Sweep file", "`twbr sweep SWEEP.yaml`: one base case, many variations, a CSV row per "
         "sample. A varied key uses the scenario's own key names: `model`, `params.<symbol>`, "
         "`initial_state.<component>`, `integration.<field>` (with `simulation.path: single`), "
         "`tau1`, `tau2`, and for closed-loop cases `controller.model`, `controller.params.<symbol>`, "
         "`controller.gains.<gain>`, `controller.<option>`.",
         SWEEP_SECTIONS),
    ))


if __name__ == "__main__":
    sys.stdout.write(render_formats())
