"""The scenario loader: the shipped files, safe expressions, and every kind of bad input
(each error must name the key path and the file line, one line per problem)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from twbr_cli.config.scenario import load_scenario, parse_scenario
from twbr_cli.dynamics.models import Model
from twbr_cli.dynamics.params import RobotParams
from twbr_cli.errors import InputError
from twbr_cli.schema.located import eval_expression

ROOT = Path(__file__).resolve().parents[1]

VALID = """\
name: demo
params:
  base: table5
  h: 0.2
initial_state:
  x: 0
  y: 0
  theta: 0
  gamma: pi/2
  u: 4
  theta_dot: pi/5
  gamma_dot: pi/10
integration:
  t_end: 1
  sample_dt: 0.1
cases:
  - id: MM
    model: modified
    expect: conserved
    tolerance: 1.0e-8
  - id: CM
    model: conventional
"""


def problems_of(text: str) -> list[str]:
    with pytest.raises(InputError) as info:
        parse_scenario(text, "s.yaml")
    assert info.value.exit_code == 2
    return info.value.problems


def test_valid_scenario_parses() -> None:
    s = parse_scenario(VALID, "s.yaml")
    assert s.name == "demo"
    assert [c.id for c in s.cases] == ["MM", "CM"]
    assert [c.model for c in s.cases] == [Model.MODIFIED, Model.CONVENTIONAL]
    assert s.x0[3] == pytest.approx(math.pi / 2)
    assert s.cases[0].checks.kind == "conserved" and s.cases[0].checks.tolerance == 1e-8
    assert s.cases[1].checks is None
    assert s.settings.t_end == 1.0 and s.settings.method == "DOP853"


def test_shipped_paper_scenarios() -> None:
    eq14 = load_scenario(ROOT / "scenarios/paper-open-loop.yaml")
    t5 = load_scenario(ROOT / "scenarios/paper-open-loop-table5.yaml")
    assert eq14.params == RobotParams.eq14()
    assert t5.params == RobotParams.table5()
    table6 = np.array([0, 0, 0, math.pi / 2, 4, math.pi / 5, math.pi / 10])
    np.testing.assert_array_equal(eq14.x0, table6)
    np.testing.assert_array_equal(t5.x0, table6)
    for s in (eq14, t5):
        assert {c.model for c in s.cases} == {Model.MODIFIED, Model.CONVENTIONAL}
        assert s.settings.t_end == 100 and s.settings.method == "DOP853"
        assert s.paper == {"initial_kinetic": 57.57, "initial_potential": 9.78, "initial_total": 67.35}


def test_eq14_base_follows_overridden_wheel() -> None:
    s = parse_scenario(VALID.replace("base: table5", "base: eq14").replace("h: 0.2", "m_w: 2.0"), "s.yaml")
    assert s.params.I_1w == pytest.approx(0.5 * 2.0 * 0.3**2)


def test_case_overrides() -> None:
    text = VALID.replace("  - id: CM\n", "  - id: CM\n    params: {h: 0.25}\n    initial_state: {u: 2}\n    tau: [0.1, -0.1]\n")
    s = parse_scenario(text, "s.yaml")
    cm = s.cases[1]
    assert cm.params.h == 0.25 and s.params.h == 0.2
    assert cm.x0[4] == 2.0 and cm.x0[3] == pytest.approx(math.pi / 2)
    assert cm.tau == (0.1, -0.1)


def test_case_integration_overrides_merge_over_the_scenario() -> None:
    text = VALID.replace("  - id: CM\n", "  - id: CM\n    integration: {rtol: 1.0e-6, method: RK45}\n")
    s = parse_scenario(text, "s.yaml")
    mm, cm = s.cases
    assert mm.settings == s.settings
    assert (cm.settings.rtol, cm.settings.method) == (1e-6, "RK45")
    assert (cm.settings.t_end, cm.settings.sample_dt, cm.settings.atol) == (1.0, 0.1, s.settings.atol)


def test_case_integration_override_errors_name_the_case() -> None:
    text = VALID.replace("  - id: CM\n", "  - id: CM\n    integration: {rtol: -1}\n")
    problems = problems_of(text)
    assert len(problems) == 1 and "cases[1].integration.rtol: must be positive" in problems[0], problems
    assert problems[0].startswith(f"s.yaml:{line_of(text, 'rtol: -1')}: ")


@pytest.mark.parametrize(
    ("text", "value"),
    [("pi/2", math.pi / 2), ("-pi/10", -math.pi / 10), ("3*pi/4", 3 * math.pi / 4), ("1e-8", 1e-8),
     ("(1 + 2) * pi", 3 * math.pi), ("-(pi)", -math.pi), ("2", 2.0), ("+pi", math.pi)],
)
def test_expressions(text: str, value: float) -> None:
    assert eval_expression(text) == pytest.approx(value, rel=1e-15)


@pytest.mark.parametrize(
    "text",
    ["__import__('os')", "pi**2", "e", "tau", "sin(pi)", "pi if 1 else 2", "[1]", "1/0", "'a'", "True", "pi // 2",
     "1j", "x.y", "", "1e999", "9" * 120],
)
def test_expressions_reject_anything_else(text: str) -> None:
    with pytest.raises(ValueError):
        eval_expression(text)


def line_of(text: str, needle: str) -> int:
    """1-based line of the first line containing needle."""
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize(
    ("old", "new", "needle", "expected"),
    [
        ("  h: 0.2", "  h: -0.2", "h: -0.2", "params.h: must be positive, got -0.2"),
        ("  h: 0.2", "  m_w: 0", "m_w: 0", "params.m_w: must be positive, got 0"),
        ("  h: 0.2", "  I_xx: -1", "I_xx", "params.I_xx: must be positive"),
        ("  h: 0.2", "  r_w: 0.0", "r_w", "params.r_w: must be positive"),
        ("  h: 0.2", "  l: -0.1", "l: -0.1", "params.l: must be positive"),
        ("  h: 0.2", "  hh: 0.2", "hh: 0.2", "params.hh: unknown key"),
        ("  h: 0.2", "  h: tall", "h: tall", "params.h: must be a number or an expression like pi/2"),
        ("  h: 0.2", "  h: true", "h: true", "params.h: must be a number, got a boolean"),
        ("  h: 0.2", "  h: [1]", "h: [1]", "params.h: must be a number, got a list"),
        ("  h: 0.2", "  h: .nan", "h: .nan", "params.h: must be finite"),
        ("  base: table5", "  base: eq13", "base: eq13", "params.base: must be one of table5, eq14"),
        ("  gamma: pi/2", "  gamma: pi/2 + sin(1)", "gamma:", "initial_state.gamma: must be a number or an expression"),
        ("  gamma: pi/2", "  gama: pi/2", "gama", "initial_state.gama: unknown key"),
        ("  u: 4\n", "", "initial_state:", "initial_state.u: missing"),
        ("  t_end: 1", "  t_end: -1", "t_end", "integration.t_end: must be positive"),
        ("  t_end: 1", "  t_end: 1\n  method: Euler", "method", "integration.method: must be one of DOP853"),
        ("  t_end: 1", "  t_end: 0.05", "integration:", "sample_dt (0.1) must not exceed t_end (0.05)"),
        ("    model: modified", "    model: modifed", "model: modifed", "cases[0].model: must be modified or conventional"),
        ("  - id: CM", "  - id: MM", "  - id: MM\n    model: conv", "cases[1].id: duplicate case id 'MM'"),
        ("  - id: CM", "  - id: C M", "C M", "cases[1].id: must match"),
        ("    tolerance: 1.0e-8", "    tolerance: -1", "tolerance: -1", "cases[0].tolerance: must be positive"),
        ("    tolerance: 1.0e-8\n", "", "  - id: MM", "cases[0].tolerance: missing (expect needs a relative tolerance)"),
        ("    expect: conserved", "    expect: constant", "expect: constant", "cases[0].expect: must be one of conserved, not-conserved"),
        ("    model: conventional", "    model: conventional\n    colour: red", "colour", "cases[1].colour: unknown key"),
        ("    model: conventional", "    model: conventional\n    tau: [1]", "tau: [1]", "cases[1].tau: must be a list [tau1, tau2]"),
        ("    model: conventional", "    model: conventional\n    kind: feedback", "kind:", "cases[1].kind: must be one of open_loop"),
        ("name: demo", "name: my demo", "name:", "name: must match"),
        ("name: demo", "name: demo\nextra: 1", "extra: 1", "extra: unknown key"),
    ],
)
def test_each_error_names_key_path_and_line(old: str, new: str, needle: str, expected: str) -> None:
    assert old in VALID
    text = VALID.replace(old, new, 1)
    problems = problems_of(text)
    matching = [p for p in problems if expected in p]
    assert len(matching) == 1, problems
    # a renamed key also leaves the right one missing; nothing else may be reported
    assert len(problems) == 1 or (expected.endswith("unknown key") and len(problems) == 2), problems
    line = line_of(text, needle.split("\n")[0])
    if "duplicate case id" in expected:
        line = [i for i, s in enumerate(text.splitlines(), 1) if s == "  - id: MM"][1]
    assert matching[0].startswith(f"s.yaml:{line}: "), matching[0]


def test_all_problems_reported_together_one_line_each() -> None:
    text = VALID.replace("  h: 0.2", "  h: -1\n  m_ch: zero").replace("  u: 4\n", "").replace("modified", "mod")
    problems = problems_of(text)
    joined = "\n".join(problems)
    assert len(problems) == 4, joined
    assert "params.h: must be positive" in joined
    assert "params.m_ch: must be a number or an expression" in joined
    assert "initial_state.u: missing" in joined
    assert "cases[0].model:" in joined
    assert all("\n" not in p for p in problems)
    assert str(InputError(problems)).count("\n") == 3


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", "s.yaml:1: the file is empty"),
        ("name: [unclosed", "not valid YAML"),
        ("- 1\n- 2\n", "s.yaml:1: must be a mapping, got a list"),
        ("name: demo\nname: again\n", "s.yaml:2: name: duplicate key"),
        ("!!python/object/apply:os.system ['true']", "s.yaml:1: unsupported YAML tag tag:yaml.org,2002:python/object/apply:os.system"),
        ("name: !!python/name:os.system demo", "not valid YAML"),
        ("params: !!set {a, b}", "params: unsupported YAML tag"),
    ],
)
def test_broken_files(text: str, expected: str) -> None:
    joined = "\n".join(problems_of(text))
    assert expected in joined


def test_missing_top_level_sections() -> None:
    problems = problems_of("name: demo\n")
    assert problems == [
        "s.yaml:1: params: missing",
        "s.yaml:1: initial_state: missing",
        "s.yaml:1: cases: missing",
    ]


def test_empty_case_list() -> None:
    text = VALID[: VALID.index("cases:")] + "cases: []\n"
    assert problems_of(text) == [f"s.yaml:{line_of(text, 'cases:')}: cases: must be a non-empty list of cases, got a list"]


def test_missing_file_and_folder(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_scenario(tmp_path / "nope.yaml")
    with pytest.raises(InputError, match="is a folder"):
        load_scenario(tmp_path)


def test_a_sweep_file_is_named_as_one(tmp_path: Path) -> None:
    path = tmp_path / "sweep.yaml"
    path.write_text("name: s\nbase: base.yaml\ncase: MM\nrandom: {samples: 4, seed: 1}\nsuccess: balanced\n")
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.problems == [f"{path}:2: this is a sweep file (base: with grid: or random:, no cases:), "
                                   "not a scenario: run it with twbr sweep"]
    with pytest.raises(InputError) as info:  # a scenario with a stray base: is still checked key by key
        parse_scenario(VALID + "base: x.yaml\n", "s.yaml")
    assert info.value.problems[0].startswith("s.yaml:") and "base: unknown key" in info.value.problems[0]


def test_file_problems_carry_the_path(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(VALID.replace("  h: 0.2", "  h: 0"))
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.problems == [f"{path}:4: params.h: must be positive, got 0"]


@pytest.mark.parametrize("rtol", ["1", "10"])
def test_an_rtol_of_one_or_more_is_refused(rtol: str) -> None:
    """rtol: 10 was accepted; DOP853 then failed at the first step ('Required step size is less
    than spacing between numbers') and the page called it a simulation failure."""
    text = VALID.replace("  - id: CM\n", f"  - id: CM\n    integration: {{rtol: {rtol}}}\n")
    problems = problems_of(text)
    assert len(problems) == 1 and "rtol must be below 1 (a relative error of 100 % or more)" in problems[0], problems


def test_on_eq14_a_cases_own_wheel_keeps_eq14s_wheel_inertia() -> None:
    """base: eq14 sets I_1w = m_w r_w^2/2; a case's params: {m_w: 2, r_w: 0.5} kept the top
    level's I_1w (0.0479 instead of 0.25) while its page still said 'base: eq14'."""
    from twbr_cli.config.scenario import parse_scenario

    text = """\
name: w
params: {base: eq14}
initial_state: {x: 0, y: 0, theta: 0, gamma: 0.1, u: 0, theta_dot: 0, gamma_dot: 0}
integration: {t_end: 0.1, sample_dt: 0.01}
cases:
  - {id: a, model: modified}
  - {id: b, model: modified, params: {m_w: 2, r_w: 0.5}}
  - {id: c, model: modified, params: {m_w: 2, I_1w: 0.01}}
"""
    a, b, c = (case.params for case in parse_scenario(text, "w.yaml").cases)
    assert a.I_1w == pytest.approx(0.5 * a.m_w * a.r_w**2)
    assert b.I_1w == pytest.approx(0.25)
    assert c.I_1w == 0.01  # set by the case: kept
    table5 = parse_scenario(text.replace("base: eq14", "base: table5"), "w.yaml").cases
    assert table5[1].params.I_1w == table5[0].params.I_1w  # Table 5's I_1w is a number of its own
