"""Optional extras: the base install needs none of them, and a command that needs one says which.

``dask[distributed]`` is the ``dask`` extra, used only by ``twbr sweep --scheduler``; without it
that option prints one line naming ``pip install 'twbr[dask]'`` and exits 2, writing nothing.
``sympy`` is the ``derive`` extra: without it ``twbr derive`` (and ``--check``) prints one line
naming ``pip install 'twbr[derive]'`` and exits 2, never 1, which is a failed check.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from importlib import metadata
from pathlib import Path

import pytest
from typer.testing import CliRunner

from twbr_cli import derive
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


def _norm(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


def _plain_install() -> set[str]:
    """The distributions a plain ``pip install twbr`` brings: twbr, its requirements that no
    extra guards, theirs, and so on (platform markers are not evaluated: more, never fewer)."""
    seen: set[str] = set()
    todo = ["twbr"]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        try:
            reqs = metadata.requires(name) or []
        except metadata.PackageNotFoundError:  # (a platform's requirement, not installed here)
            continue
        for req in reqs:
            spec, _, marker = req.partition(";")
            if "extra" not in marker:
                base = spec.split("[")[0].split("(")[0]
                for cut in "<>=!~ ":
                    base = base.split(cut)[0]
                todo.append(_norm(base.strip()))
    return seen


#: Modules that import an extra at their top, loaded only when a command needs it (and
#: ``twbr_cli.derive``: sympy); ``__main__`` runs the command line when imported.
_NEEDS_AN_EXTRA = ("sim.mujoco_plant", "__main__")


def test_twbr_needs_nothing_a_plain_install_does_not_bring() -> None:
    """With every module of an installed distribution that ``pip install twbr`` would not bring
    made unimportable (the extras, the test tools, and what those pulled in, such as the click
    that dask requires), every module of twbr imports and the command line runs, its errors
    included. A twbr module importing such a module at its top fails here, before a user's plain
    install does."""
    plain = _plain_install()
    blocked = sorted(module for module, dists in metadata.packages_distributions().items()
                     if module.isidentifier() and not any(_norm(d) in plain for d in dists))
    assert "click" in blocked or "click" not in metadata.packages_distributions(), "click came with dask only"
    code = textwrap.dedent(f"""\
        import importlib, pkgutil, sys
        for name in {blocked!r}:
            sys.modules[name] = None
        import twbr_cli
        for m in pkgutil.walk_packages(twbr_cli.__path__, "twbr_cli."):
            if not m.name.endswith({_NEEDS_AN_EXTRA!r}) and ".derive" not in m.name:
                importlib.import_module(m.name)
        from twbr_cli.cli import main
        sys.argv = ["twbr"] + sys.argv[1:]
        main()
        """)
    version = subprocess.run([sys.executable, "-c", code, "--version"], capture_output=True, text=True, timeout=120)
    assert version.returncode == 0 and version.stdout.startswith("twbr "), version.stderr
    usage = subprocess.run([sys.executable, "-c", code, "run"], capture_output=True, text=True, timeout=120)
    assert usage.returncode == 2 and "Traceback" not in usage.stderr, usage.stderr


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


class _NoSympy:
    """An import finder that refuses sympy, as an install without the ``derive`` extra does."""

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        if name == "sympy" or name.startswith("sympy."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


@pytest.mark.parametrize("args", [["derive"], ["derive", "--check", "--samples", "5"],
                                  ["derive", "--format", "latex", "--model", "CM"]])
def test_derive_without_sympy_is_one_line_naming_the_extra(args: list[str],
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    for name in [m for m in sys.modules if m == "sympy" or m.startswith("sympy.")]:
        monkeypatch.delitem(sys.modules, name)  # imported by another test: forgotten for this one
    monkeypatch.setattr(sys, "meta_path", [_NoSympy(), *sys.meta_path])
    res = CliRunner().invoke(app, args)
    assert res.exit_code == EXIT_INPUT, res.output  # not 1: that is a declared check that failed
    assert res.output.splitlines() == [f"error: {derive.SYMPY_MISSING}"]
    assert "pip install 'twbr[derive]'" in derive.SYMPY_MISSING
