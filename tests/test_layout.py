"""The package's shape, as its docstring states it: layers import downward only, at module top.

Read from the source with ``ast`` (nothing is imported), so a violation names the file and line:
- every twbr import goes to the importer's own layer or a lower one (:data:`LAYERS`);
- no import cycle between modules;
- no twbr module imported inside a function, except :data:`LATE_IMPORTS` (the CLI defers its
  commands' imports to keep ``--help`` fast; the numba kernels import numba, an optional heavy
  package, only when a batch asks for them; the MuJoCo plant imports mujoco, an optional
  extra, only when a MuJoCo case runs);
- the one upward import is :data:`LAZY_EXPORTS`: the package root re-exports the API (the top
  layer but the CLI) from inside its module ``__getattr__``, on first use;
- no module over :data:`MAX_LINES` lines.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "twbr_cli"

#: Lowest first: a module may import from its own layer and the layers before it.
LAYERS: tuple[str, ...] = (
    "errors", "process", "schema", "dynamics", "derive", "control", "sim", "records", "analysis", "report",
    "kinds", "config", "run", "api", "cli",
)
#: Modules that are not a layer of their own: the package root (version) and ``python -m twbr_cli``.
ROOT_MODULES = {"__init__": -1, "__main__": len(LAYERS)}

#: ``(importing module, imported module)`` pairs allowed inside a function, with the reason.
LATE_IMPORTS: dict[tuple[str, str], str] = {
    ("sim.batch", "sim.batch_kernels"): "importing the kernels imports numba (optional, heavy)",
    ("sim.closed_loop", "sim.case_kernels"): "the single case's kernel imports numba (heavy): only a "
    "closed-loop case that runs loads it",
    ("sim.batch", "sim.sweep_kernels"): "the vectorised sweep kernels import numba too",
    ("sim.open_loop", "sim.dop853"): "the compiled DOP853 imports numba (heavy): only a case that runs "
    "compiled loads it, and the scipy path runs without it",
    ("__main__", "process"): "the console script takes SIGTERM and SIGHUP as Ctrl-C inside its import "
    "guard, before it imports the CLI",
    ("__main__", "run.engine"): "the console script forks the case engine's worker before it imports "
    "the CLI (typer: 0.15-0.2 s), for the commands that run cases",
    ("__main__", "cli"): "the console script enters here, then imports the CLI, so that a Ctrl-C while "
    "typer imports ends in one line, not a traceback",
    ("kinds.open_loop", "report.open_loop"): "a report imports matplotlib (0.35 s): the page and figures are "
    "imported when asked for, so that the case engine (run.engine), which parses and runs cases, never loads it",
    ("kinds.closed_loop", "report.closed_loop"): "as kinds.open_loop's report: matplotlib only for a page",
    ("kinds.mujoco", "report.crosscheck"): "as kinds.open_loop's report: matplotlib only for a page",
    ("run.engine", "kinds"): "the CLI imports the engine and forks its worker before anything heavy is "
    "imported; the kinds (numpy and the case modules) are imported after, in both processes",
    ("run.engine", "sim.jit"): "numba's set-up, in the engine's worker only",
    ("report.pool", "report.raster"): "raster imports matplotlib; a sweep imports the pool before its "
    "workers start and matplotlib only once they compute (run.sweep._report_imports)",
    ("run.sweep", "report.sweep"): "the sweep page imports matplotlib (0.35-0.6 s): imported once the "
    "chunks compute, on the CPU they leave, not before the workers start",
    ("kinds.mujoco", "sim.mujoco_plant"): "the plant imports mujoco (the optional extra twbr[mujoco]) at "
    "its top; only a MuJoCo case that runs loads it, so twbr without mujoco imports and runs",
}
#: Upward imports allowed, each inside a function, with the reason. ``from twbr_cli import
#: run_scenario`` is the API users are told to write (README), so the root must reach the top
#: layer; doing it lazily (PEP 562 module ``__getattr__``) keeps ``import twbr_cli`` from loading
#: numpy/scipy/matplotlib and every layer, and keeps the graph acyclic: every module imports
#: ``twbr_cli`` first (its version), which must not import them back at import time.
LAZY_EXPORTS: dict[tuple[str, str], str] = {
    ("__init__", "api"): "the package re-exports the API on first attribute access",
}
MAX_LINES = 700


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" and len(rel.parts) > 1 else rel.parts
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _layer(module: str) -> int:
    if module in ROOT_MODULES:
        return ROOT_MODULES[module]
    return LAYERS.index(module.split(".")[0])


def _resolve(importer: str, path: Path, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The twbr modules an import statement names (``pkg.mod`` without the ``twbr_cli.`` prefix)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names if a.name == "twbr_cli" or a.name.startswith("twbr_cli.")]
        return [n.removeprefix("twbr_cli").lstrip(".") or "__init__" for n in names]
    if node.level == 0:
        if node.module is None or not (node.module == "twbr_cli" or node.module.startswith("twbr_cli.")):
            return []
        base = node.module.removeprefix("twbr_cli").lstrip(".")
    else:
        package = importer.split(".") if path.name == "__init__.py" else importer.split(".")[:-1]
        if importer in ROOT_MODULES:
            package = []
        package = package[: len(package) - (node.level - 1)] if node.level > 1 else package
        base = ".".join([*package, *([node.module] if node.module else [])])
    out = []
    for alias in node.names:
        candidate = f"{base}.{alias.name}" if base else alias.name
        out.append(candidate if candidate in MODULES else (base or "__init__"))
    return out


def _imports() -> list[tuple[str, str, int, bool]]:
    """``(importer, imported, line, inside a function)`` for every twbr import in the package."""
    found = []
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        late: set[int] = set()
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                late |= {id(n) for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))}
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in _resolve(module, path, node):
                    if target != module:
                        found.append((module, target, node.lineno, id(node) in late))
    return found


IMPORTS = _imports()


def test_every_module_is_in_a_layer() -> None:
    for module in MODULES:
        assert module in ROOT_MODULES or module.split(".")[0] in LAYERS, module


def test_imports_go_downward() -> None:
    upward = [f"twbr_cli/{MODULES[a].relative_to(PACKAGE)}:{line}: {a} imports {b}"
              for a, b, line, is_late in IMPORTS
              if _layer(b) > _layer(a) and not (is_late and (a, b) in LAZY_EXPORTS)]
    assert not upward, "\n".join(upward)


def test_no_twbr_import_inside_a_function() -> None:
    late = [f"twbr_cli/{MODULES[a].relative_to(PACKAGE)}:{line}: {a} imports {b} inside a function"
            for a, b, line, is_late in IMPORTS
            if is_late and a.split(".")[0] != "cli" and (a, b) not in LATE_IMPORTS and (a, b) not in LAZY_EXPORTS]
    assert not late, "\n".join(late)


def test_no_import_cycle() -> None:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for a, b, _, is_late in IMPORTS:
        if not is_late and b in graph:
            graph[a].add(b)
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                pytest.fail("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_modules_stay_small() -> None:
    big = {m: n for m, p in MODULES.items() if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not big, f"modules over {MAX_LINES} lines: {big}"


def test_the_layer_table_is_the_package_docstring() -> None:
    """The docstring of twbr_cli lists the layers in the order this test enforces."""
    import twbr_cli

    listed = [line.split("``")[1] for line in twbr_cli.__doc__.splitlines() if line.startswith("``")]
    assert tuple(listed) == LAYERS


def test_lazy_exports_stay_lazy_and_work() -> None:
    """``import twbr_cli`` loads no layer; its exported names resolve to the API's objects."""
    import subprocess
    import sys

    code = ("import sys, twbr_cli; loaded = [m for m in sys.modules if m.startswith('twbr_cli.')]; "
            "assert not loaded, loaded; assert 'numpy' not in sys.modules; "
            "from twbr_cli import load_scenario, run_scenario; import twbr_cli.api as api; "
            "assert run_scenario is api.run_scenario and load_scenario is api.load_scenario; "
            "assert set(twbr_cli.__all__) <= set(dir(twbr_cli))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
