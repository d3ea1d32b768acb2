"""Property-based: mutations of the shipped scenarios and sweeps (dropped, duplicated and retyped
keys, extreme numbers, NaN and inf, long strings, odd unicode, deep nesting, control characters,
alias bombs) run through the CLI in-process. Whatever a mutation does, the command ends in a
documented exit code with no traceback and no "internal error"; on exit 2 nothing under --out
changed (a previous report stays byte-identical, no new file or folder); on any exit the other
studies' reports are intact.

Spans are capped (t_end at most 0.05 s, sweep grids of at most 2 values per axis, 3 random
samples) so that a fair share of the examples run end to end, fast. The profile is fixed
(``derandomize=True``): the same examples every run, in CI too.
"""

from __future__ import annotations

import hashlib
import shutil
import warnings
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from twbr_cli.cli import app
from twbr_cli.errors import EXIT_CHECK_FAILED, EXIT_INPUT, EXIT_OK, EXIT_SIMULATION_FAILED

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
#: The outcomes a mutation may have (70, a bug, and a traceback are what this test looks for).
ALLOWED = {EXIT_OK, EXIT_CHECK_FAILED, EXIT_INPUT, EXIT_SIMULATION_FAILED}
T_END = 0.05

pytestmark = pytest.mark.slow


def _capped(data: Any, sweep: bool) -> Any:
    """The file's data with short spans (the mutations come after, and may undo this)."""
    if sweep:
        sim = data.setdefault("simulation", {})
        sim["t_end"] = T_END
        sim["chunk_size"] = 4
        sim.pop("backend", None)
        for axis in (data.get("grid") or {}).values():
            if isinstance(axis, dict) and "num" in axis:
                axis["num"] = min(axis["num"], 2)
            elif isinstance(axis, list):
                del axis[2:]
        if isinstance(data.get("random"), dict):
            data["random"]["samples"] = min(data["random"].get("samples", 3), 3)
        data.pop("compare", None)
        return data
    holders = [data] + [c for c in data.get("cases", []) if isinstance(c, dict)]
    for h in holders:
        if isinstance(h.get("integration"), dict) or h is data:
            integ = h.setdefault("integration", {})
            integ["t_end"] = min(float(integ.get("t_end", T_END)), T_END)
            integ["sample_dt"] = 0.01
            if h is data or "t_end" in integ:
                integ["t_end"] = T_END
    return data


def _paths(value: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(value, dict):
        for k, v in value.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            out += _paths(v, prefix + (i,))
    return out


def _holder(data: Any, path: tuple) -> tuple[Any, Any]:
    for key in path[:-1]:
        data = data[key]
    return data, path[-1]


EXTREMES = [0, -0.0, 1e308, -1e308, 1e-320, 2 ** 64, -1, float("nan"), float("inf"), float("-inf"),
            1e155, 1e-300, 1e10, 0.5, 3]
ODD = ["", " ", "x" * 5000, "\u202e\u0627\u200b", "é😀", "\ufeff", "pi/0", "1e999", "../../etc/passwd",
       "a\nb", "yes", "null", "*", "&a"]


def _value(draw: Any) -> Any:
    kind = draw(st.sampled_from(["number", "string", "list", "mapping", "none", "bool", "nested"]))
    if kind == "number":
        return draw(st.sampled_from(EXTREMES))
    if kind == "string":
        return draw(st.sampled_from(ODD))
    if kind == "list":
        return draw(st.lists(st.sampled_from(EXTREMES[:7]), max_size=3))
    if kind == "mapping":
        return {draw(st.sampled_from(["zz", "name", "id", "t_end"])): draw(st.sampled_from(EXTREMES))}
    if kind == "bool":
        return draw(st.booleans())
    if kind == "nested":
        depth = draw(st.sampled_from([3, 70]))
        value: Any = 1
        for _ in range(depth):
            value = [value]
        return value
    return None


def _mutate_data(draw: Any, data: Any) -> Any:
    for _ in range(draw(st.integers(0, 3))):
        paths = _paths(data)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        holder, key = _holder(data, path)
        op = draw(st.sampled_from(["drop", "retype", "retype", "duplicate", "extreme"]))
        if op == "drop":
            del holder[key]
        elif op == "duplicate" and isinstance(holder, list):
            holder.append(holder[key])
        elif op == "extreme":
            holder[key] = draw(st.sampled_from(EXTREMES))
        else:
            holder[key] = _value(draw)
    return data


def _mutate_text(draw: Any, text: str) -> str:
    op = draw(st.sampled_from(["none", "none", "none", "duplicate-key", "control", "digits", "bomb",
                               "deep", "unicode-key", "truncate"]))
    lines = text.splitlines()
    at = draw(st.integers(0, max(len(lines) - 1, 0)))
    if op == "duplicate-key" and lines:
        lines.insert(at, lines[at])
    elif op == "control":
        char = draw(st.sampled_from(["\x00", "\x07", "\x1b", "\x7f", "\ufffe"]))
        lines[at] = lines[at] + char
    elif op == "digits":
        lines.append("zz: " + "7" * draw(st.sampled_from([400, 5000])))
    elif op == "bomb":
        head = 'b0: &b0 ["l","l","l","l","l","l","l","l","l"]\n'
        for i in range(1, 9):
            head += f"b{i}: &b{i} [" + ",".join([f"*b{i - 1}"] * 9) + "]\n"
        return head + text
    elif op == "deep":
        lines.append("zz: " + "[" * 3000 + "]" * 3000)
    elif op == "unicode-key":
        lines.append("\u00e9t\u00e9: 1")
    elif op == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    return "\n".join(lines) + "\n"


def _tree(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` and its digest (folders as entries too)."""
    out: dict[str, str] = {}
    if folder.exists():
        for p in sorted(folder.rglob("*")):
            rel = str(p.relative_to(folder))
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
    return out


SHIPPED = sorted(p.name for p in SCENARIOS.glob("*.yaml") if p.name != "crosscheck-mujoco.yaml")


def test_mutated_inputs_end_in_one_line(tmp_path_factory: pytest.TempPathFactory) -> None:
    work = tmp_path_factory.mktemp("mutations")
    folder = work / "scenarios"
    shutil.copytree(SCENARIOS, folder)
    out = work / "out"
    # A previous report that must survive every refused run (its name is no shipped one's).
    previous = folder / "previous.yaml"
    data = _capped(yaml.safe_load((SCENARIOS / "paper-open-loop.yaml").read_text()), sweep=False)
    data["name"] = "previous-report"
    previous.write_text(yaml.safe_dump(data), encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = CliRunner().invoke(app, ["run", str(previous), "--out", str(out), "-q"])
    assert res.exit_code in (EXIT_OK, EXIT_CHECK_FAILED), res.output  # CM drifts little in 0.05 s
    kept = {k: v for k, v in _tree(out).items() if k.startswith("previous-report")}
    codes: list[int] = []

    @settings(max_examples=60, derandomize=True, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.data())
    def check(draw_data: st.DataObject) -> None:
        draw = draw_data.draw
        name = draw(st.sampled_from(SHIPPED))
        sweep = name.startswith("sweep-")
        data = _capped(yaml.safe_load((SCENARIOS / name).read_text(encoding="utf-8")), sweep)
        data = _mutate_data(draw, data) if isinstance(data, dict) else data
        text = _mutate_text(draw, yaml.safe_dump(data, allow_unicode=True, sort_keys=False))
        path = folder / f"mutated-{name}"
        path.write_text(text, encoding="utf-8")
        before = _tree(out)
        args = ["sweep", "--workers", "1"] if sweep else ["run"]
        with warnings.catch_warnings():  # pytest turns warnings into errors; a user sees them as lines
            warnings.simplefilter("ignore")
            res = CliRunner().invoke(app, [*args, str(path), "--out", str(out), "-q"])
        codes.append(res.exit_code)
        shown = res.output
        assert res.exit_code in ALLOWED, f"{name}: exit {res.exit_code}\n{shown}\n--- input:\n{text[:2000]}"
        assert "Traceback" not in shown and "internal error" not in shown, shown
        assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
        after = _tree(out)
        if res.exit_code == EXIT_INPUT:
            assert after == before, f"{name}: exit 2 but --out changed\n{shown}"
            assert all(line.startswith("error: ") for line in shown.splitlines() if line.strip()), shown
        assert {k: v for k, v in after.items() if k.startswith("previous-report")} == kept

    check()
    print("exit codes of the mutated runs:", {c: codes.count(c) for c in sorted(set(codes))})
    ran = sum(c != EXIT_INPUT for c in codes)
    assert ran >= len(codes) // 10, f"only {ran} of {len(codes)} examples ran end to end: {codes}"
