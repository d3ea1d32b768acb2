"""Optional extras: the base install needs none of them, and a command that needs one says which.

``dask[distributed]`` is the ``dask`` extra, used only by ``twbr sweep --scheduler``; without it
that option prints one line naming ``pip install 'twbr[dask]'`` and exits 2, writing nothing.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from importlib import metadata
from pathlib import Path

import pytest
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.errors import EXIT_INPUT
from twbr_cli.run import executor

BASE = """\
name: base
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
integration: {t_end: 0.1, sample_dt: 0.01}
cases:
  - {id: MM, model: modified}
"""

GRID = """\
name: grid
base: base.yaml
case: MM
simulation: {path: batch, dt: 0.01, backend: numpy}
grid:
  initial_state.gamma: [0.5, 1.0]
success: {metric: energy_max_rel_drift, below: 1.0}
"""


def _requirements() -> dict[str, str]:
    """``{distribution name: marker}`` of the installed twbr's requirements ('' = always)."""
    out = {}
    for req in metadata.requires("twbr") or []:
        name, _, marker = req.partition(";")
        base = name.split("[")[0].split(">")[0].split("=")[0].split("<")[0].strip().lower()
        out.setdefault(base, marker.strip())
    return out


def test_dask_is_an_extra_not_a_dependency() -> None:
    reqs = _requirements()
    assert "dask" in reqs, "dask[distributed] is declared"
    assert reqs["dask"].replace('"', "'") == "extra == 'dask'"


def test_twbr_imports_without_dask() -> None:
    """Every module of twbr imports with dask and distributed unavailable (the base install)."""
    code = textwrap.dedent("""\
        import importlib, pkgutil, sys
        sys.modules["dask"] = None
        sys.modules["distributed"] = None
        import twbr_cli
        for m in pkgutil.walk_packages(twbr_cli.__path__, "twbr_cli."):
            # derive needs sympy (another extra); __main__ runs the command line
            if ".derive" not in m.name and not m.name.endswith("__main__"):
                importlib.import_module(m.name)
        import twbr_cli.cli
        print("ok")
        """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_scheduler_without_dask_is_one_line_naming_the_extra(tmp_path: Path,
                                                             monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "base.yaml").write_text(BASE, encoding="utf-8")
    spec = tmp_path / "grid.yaml"
    spec.write_text(GRID, encoding="utf-8")
    out = tmp_path / "out"
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` raises ImportError
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--scheduler", "tcp://127.0.0.1:9",
                                   "--quiet"])
    assert res.exit_code == EXIT_INPUT, res.output
    assert res.output.splitlines() == [f"error: {executor.DASK_MISSING}"]
    assert "pip install 'twbr[dask]'" in executor.DASK_MISSING
    assert not (out / "grid").exists() and not list(out.glob(".grid*")), "nothing written"
