"""``twbr export mjcf``: a scenario case's robot as a MuJoCo model (MJCF text), written
atomically or returned for standard output. No mujoco needed: the text is
:func:`twbr_cli.sim.mjcf.mjcf_xml`.
"""

from __future__ import annotations

from pathlib import Path

from ..config.scenario import load_scenario
from ..dynamics.torques import Drive
from ..errors import InputError, Interrupted
from ..kinds.mujoco import MujocoOptions
from ..sim.mjcf import MujocoSettings, inertia_problems, mjcf_xml
from .files import check_output_file, write_text


def mjcf_of_scenario(path: Path | str, case_id: str | None = None) -> str:
    """The MJCF of a scenario's case (``case_id``; default: its first MuJoCo case, else the first
    case) with that case's parameters, MuJoCo settings (a twbr case: the top-level ``mujoco:``
    section's, else the defaults) and its initial state as the keyframe ``initial``."""
    scenario = load_scenario(path)
    cases = {c.id: c for c in scenario.cases}
    if case_id is not None and case_id not in cases:
        raise InputError(f"{path}: --case: no case {case_id!r} (cases: {', '.join(cases)})")
    if case_id is None:
        mj = [c for c in scenario.cases if isinstance(c.options, MujocoOptions)]
        case = mj[0] if mj else scenario.cases[0]
    else:
        case = cases[case_id]
    problems = inertia_problems(case.params)
    if problems:
        raise InputError([f"case {case.id}: {m}" for m in problems], str(path))
    settings = case.options.settings if isinstance(case.options, MujocoOptions) else MujocoSettings(
        **scenario.sections.get("mujoco", {}))
    drive = case.options if isinstance(case.options, Drive) else getattr(case.options, "drive", None)
    tau = drive.at(0.0) if drive is not None else tuple(case.tau)  # a profile: its torques at t = 0
    return mjcf_xml(case.params, settings, name=f"{scenario.name}-{case.id}", x0=case.x0, tau=tau)


def export_mjcf(path: Path | str, case_id: str | None = None, out: Path | str | None = None) -> str:
    """:func:`mjcf_of_scenario`, written to ``out`` atomically when given; returns the text.

    ``out`` must be absent or a regular file (replaced), in a folder that exists: a folder, a
    symlink (never written through) or a device is an :class:`InputError`, checked first."""
    if out is not None:
        check_output_file(out, "--output")
    text = mjcf_of_scenario(path, case_id)
    if out is not None:
        try:
            write_text(out, text)
        except KeyboardInterrupt:
            raise Interrupted(f"interrupted: {out} left as it was") from None
    return text
