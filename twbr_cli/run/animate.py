"""``twbr animate``: a scenario's cases run and drawn as the study page's animation, to a file.

GIF through Pillow; MP4 through ``ffmpeg`` when it is on ``PATH`` (else a one-line error, exit
2, checked before anything runs). The frames are :func:`twbr_cli.report.player.frames`: the same
top and side views, every case side by side on one clock, played in real time (at most
:data:`twbr_cli.report.player.FPS` frames a second and :data:`twbr_cli.report.player.MAX_FRAMES`
in all). The file is written to a temporary sibling and moved into place.

A case whose simulation fails is drawn up to its failure and stands still after it; the
animation is written all the same, and ``on_case`` hands each case's result to the caller
(the CLI names a failed case with its time and exits 3, as ``twbr run`` does).
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from collections.abc import Callable
from pathlib import Path

from ..analysis.crosscheck import MUJOCO_KIND
from ..config.scenario import load_scenario
from ..errors import InputError, Interrupted, TwbrError
from ..records import CaseResult, Scenario
from ..report.crosscheck import player_styles
from ..report.player import animation_data, case_styles, frames
from .files import atomic_write, check_output_file
from .scenario import run_scenario

FORMATS = (".gif", ".mp4")


def animate_scenario(path: Path | str, case_id: str | None = None, out: Path | str | None = None,
                     size: int = 260, on_case: Callable[[CaseResult], None] | None = None) -> Path:
    """Run ``path``'s cases (or only ``case_id``) and write the animation; return the file.

    ``on_case(result)`` is called with each case's result as it finishes (a failed simulation
    is a result with ``failure`` set, not an exception: module docstring)."""
    scenario = load_scenario(path)
    if case_id is not None:
        ids = [c.id for c in scenario.cases]
        if case_id not in ids:
            raise InputError(f"--case: no case {case_id!r} in the scenario (cases: {', '.join(ids)})",
                             str(path))
        scenario = dataclasses.replace(scenario, cases=tuple(c for c in scenario.cases if c.id == case_id))
    if out is None:
        out = f"{scenario.name}{'-' + case_id if case_id else ''}.gif"
    check_output_file(out)  # a regular file or nothing (not a folder: --out .), in a folder that exists
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:  # named whole: a folder-like name (x/..) has no .name to show
        raise InputError(f"--out: {out}: the animation is written as .gif or .mp4")
    ffmpeg = shutil.which("ffmpeg")
    if suffix == ".mp4" and ffmpeg is None:
        raise InputError("--out: an .mp4 needs ffmpeg on PATH, and there is none; write a .gif instead")
    try:
        _animate(scenario, out, suffix, ffmpeg, size, on_case)
    except KeyboardInterrupt:
        raise Interrupted(f"interrupted: {out} left as it was") from None
    return out


def _animate(scenario: Scenario, out: Path, suffix: str, ffmpeg: str | None, size: int,
             on_case: Callable[[CaseResult], None] | None) -> None:
    def write(tmp: Path) -> None:  # the temporary file exists first: a folder that cannot be
        result = run_scenario(scenario, on_case=on_case)  # written is said before the cases run
        mujoco = any(c.case.kind == MUJOCO_KIND for c in result.cases)  # named as the study page does
        data = animation_data(result.cases, player_styles(result) if mujoco else case_styles(result.cases))
        images = frames(data, size=size)
        fps = data["fps"]
        if suffix == ".gif":
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=max(20, round(1000 / fps)), loop=0, optimize=False)
            return
        w, h = images[0].size
        cmd = [str(ffmpeg), "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24",
               "-s", f"{w}x{h}", "-r", f"{fps:.6g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
               "-pix_fmt", "yuv420p", "-f", "mp4", str(tmp)]
        proc = subprocess.run(cmd, input=b"".join(im.tobytes() for im in images), capture_output=True)
        if proc.returncode != 0:
            last = proc.stderr.decode(errors="replace").strip().splitlines()[-1:]
            raise TwbrError(f"ffmpeg failed: {' '.join(last) or proc.returncode}")

    atomic_write(out, write)
