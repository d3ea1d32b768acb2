"""Scenario files: one YAML file is one study (parameters, initial state, integration, cases).

Format (every key is checked; unknown keys, wrong types and missing fields are errors; the key
tables, :data:`TOP_TABLE` and those of the kinds, are rendered in ``docs/formats.md``)::

    name: paper-open-loop            # [A-Za-z0-9_.-]+ (<= 100, no leading .), names the report folder
    title: ...                       # optional, one line
    description: ...                 # optional
    params:                          # the paper's symbols (Table 5), SI units
      base: table5                   # optional: table5 (default) or eq14 (I_1w = m_w r_w^2/2)
      m_ch: 3.99                     # any of PARAM_KEYS, overriding the base
    initial_state:                   # every state component, SI units, radians
      {x: 0, y: 0, theta: 0, gamma: pi/2, u: 4, theta_dot: pi/5, gamma_dot: pi/10}
    integration:                     # all optional; defaults of IntegrationSettings
      {t_end: 100, sample_dt: 0.01, method: DOP853, rtol: 1.0e-10, atol: 1.0e-10, max_step: .inf}
    paper:                           # optional: the study reproduces the paper (only then does the
      reproduces: Sect. 2.4, Figs. 4-6 #   report show the paper's sections and wording)
      claims: [fig4-cm-circle]       # optional: ledger claims it checks (analysis.ledger.CLAIMS)
      initial_kinetic: 57.57         # optional: numbers the paper prints, compared in the report
      initial_potential: 9.78
      initial_total: 67.35
    cases:
      - id: MM                       # a name as above, unique; names trajectory-<id>.csv
        kind: open_loop              # optional: open_loop (default) | closed_loop | mujoco (below)
        model: modified              # modified | conventional (MM | CM) | mujoco (kind mujoco)
        params: {h: 0.25}            # optional per-case overrides
        initial_state: {u: 2}        # optional per-case overrides
        integration: {rtol: 1.0e-8}  # optional per-case overrides
        tau: [0, 0]                  # optional constant torques (tau1, tau2) [N m]
        expect: conserved            # optional: conserved | not-conserved
        tolerance: 1.0e-8            # with expect: bound on max |E - E0| / |E0| (relative)

The keys ``tau``/``expect``/``tolerance`` are the open-loop kind's
(:mod:`twbr_cli.kinds.open_loop`); a ``kind: closed_loop`` case takes ``controller`` and
``checks`` instead, with an optional top-level ``controller:`` section of defaults
(:mod:`twbr_cli.kinds.closed_loop`, whose docstring shows the format); ``model: mujoco`` makes
the case a MuJoCo plant (:mod:`twbr_cli.kinds.mujoco`: ``tau``, ``mujoco:``, and a top-level
``mujoco:`` section of defaults).

Numbers may be written as YAML numbers or as short arithmetic strings over ``pi``
(``"pi/2"``, ``"-pi/10"``, ``"3*pi/4"``, ``"1e-8"``), evaluated by a tiny AST walker
(numbers, ``pi``, ``+ - * /``, unary minus, parentheses; never ``eval``).

Loading composes the YAML with ``yaml.SafeLoader`` (no arbitrary tags) and keeps every
node's line, so each problem is reported as ``FILE:LINE: key.path: what is wrong``;
all problems are collected and raised together as one :class:`InputError`.

Extending: a kind of case is one module of :mod:`twbr_cli.kinds` registered in
:data:`twbr_cli.kinds.KINDS`; its keys, parser and top-level sections are read from it here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..analysis.ledger import CLAIMS
from ..kinds import DEFAULT_KIND, KINDS
from ..kinds.base import (
    COMMON_CASE_KEYS,
    NAME_DOC,
    CaseContext,
    parse_common,
    parse_params,
    parse_settings,
    parse_state,
    read_name,
)
from ..records import Case, Scenario
from ..schema.limits import forced
from ..schema.located import (
    Node,
    Problems,
    compose,
    describe,
    join,
    read_file,
    read_list,
    read_mapping,
    read_number,
    read_string,
)
from ..schema.reference import Key, names, required_names
from .bounds import check_case

#: The paper's numbers a ``paper:`` section may list (compared in the "paper vs this run" table).
PAPER_NUMBERS: tuple[str, ...] = ("initial_kinetic", "initial_potential", "initial_total")

#: ``paper:``: the study reproduces part of the paper. Only a study with this section gets the
#: paper's sections in its report (the comparison, the claims, the errata) and its wording.
PAPER_TABLE: tuple[Key, ...] = (
    Key("reproduces", "string", doc="which of the paper's sections and figures the study reproduces "
        "(e.g. `Sect. 3.4, Figs. 7-10`); shown at the top of the report"),
    Key("claims", "list of strings", doc="ids of the paper ledger's claims the study checks "
        "(`twbr_cli.analysis.ledger.CLAIMS`); the report lists them with the paper's words",
        choices=tuple(c.id for c in CLAIMS)),
    Key("initial_kinetic", "number", doc="the paper's initial kinetic energy", unit="J"),
    Key("initial_potential", "number", doc="the paper's initial potential energy", unit="J"),
    Key("initial_total", "number", doc="the paper's initial total energy", unit="J"),
)

PAPER_KEYS: tuple[str, ...] = names(PAPER_TABLE)
_CLAIM_IDS: tuple[str, ...] = tuple(c.id for c in CLAIMS)


def _parse_paper(node: Node, problems: Problems) -> tuple[dict[str, float], str, tuple[str, ...]]:
    """``(numbers, reproduces, claims)`` of a ``paper:`` section (an empty mapping is allowed)."""
    if node.value is None:
        return {}, "", ()
    mapping = read_mapping(node, problems, PAPER_KEYS)
    numbers: dict[str, float] = {}
    reproduces, claims = "", []
    for key, child in (mapping or {}).items():
        if key in PAPER_NUMBERS:
            value = read_number(child, problems)
            if value is not None:
                numbers[key] = value
        elif key == "reproduces":
            reproduces = read_string(child, problems) or ""
        elif key == "claims":
            for item in read_list(child, problems, what="a non-empty list of claim ids") or []:
                claim = read_string(item, problems, choices=_CLAIM_IDS)
                if claim is not None and claim not in claims:
                    claims.append(claim)
    return numbers, reproduces, tuple(claims)


#: The top level of a scenario file (besides the kinds' sections, e.g. ``controller:``).
TOP_TABLE: tuple[Key, ...] = (
    Key("name", "name", doc=f"{NAME_DOC}; names the report folder", required=True),
    Key("title", "string", "the name", "one line, the report's heading"),
    Key("description", "string", doc="shown in the report"),
    Key("params", "mapping", doc="the robot's parameters, the paper's symbols (Table 5), SI units",
        required=True),
    Key("initial_state", "mapping", doc="every state component, SI units, radians", required=True),
    Key("integration", "mapping", doc="integration settings (all optional)"),
    Key("paper", "mapping", doc="the study reproduces the paper: what it reproduces, the claims it checks, "
        "the numbers the paper prints; only then does the report show the paper's sections"),
    Key("cases", "list of mappings", doc="the cases, at least one", required=True),
)

_TOP_KEYS = names(TOP_TABLE)
_TOP_REQUIRED = required_names(TOP_TABLE)
#: Top-level sections the kinds read (e.g. ``controller:``), with their parsers.
_SECTIONS: dict[str, Any] = {key: parse for kind in KINDS.values() for key, parse in kind.sections.items()}


def _parse_case(node: Node, problems: Problems, ctx: CaseContext) -> Case | None:
    """One case: the keys every kind shares here, the rest by its kind (:data:`KINDS`)."""
    if not isinstance(node.value, dict):
        problems.add(node, node.path, f"must be a mapping, got {describe(node.value)}")
        return None
    kind_name = DEFAULT_KIND
    model_value = getattr(node.value.get("model"), "value", None)
    by_model = {k.model_name: k.name for k in KINDS.values() if k.model_name}
    if isinstance(model_value, str) and model_value.strip().lower() in by_model:
        kind_name = by_model[model_value.strip().lower()]
    if "kind" in node.value:
        kind_name = read_string(node.value["kind"], problems, choices=tuple(KINDS))
        if kind_name is None:
            return None
    kind = KINDS[kind_name]
    mapping = read_mapping(node, problems, COMMON_CASE_KEYS + kind.keys, required=("id", "model"))
    if mapping is None:
        return None
    common = parse_common({k: v for k, v in mapping.items() if k in COMMON_CASE_KEYS}, node, problems, ctx,
                          kind.read_plant)
    return kind.parse(mapping, node, problems, common, ctx)


def sweep_marker(root: Node) -> Node | None:
    """The ``base:`` node of a file that is a sweep file (a top-level ``base:`` and ``grid:`` or
    ``random:``, and no ``cases:``), else None.

    A sweep file given where a scenario is expected (``twbr run``, ``linearize``, ``animate``,
    ``export mjcf``, a ``reproduce-paper`` folder, :func:`load_scenario`) is told so in one line
    instead of a line for each of its keys (``base: unknown key``, ..., ``cases: missing``),
    which would send the user to fix a file that is right."""
    top = root.value if isinstance(root.value, dict) else {}
    if "base" in top and ("grid" in top or "random" in top) and "cases" not in top:
        return top["base"]
    return None


def scenario_marker(root: Node) -> Node | None:
    """The ``cases:`` node of a file that is a scenario (a top-level ``cases:`` and none of a
    sweep's ``base:``, ``grid:``, ``random:``), else None: :func:`sweep_marker`'s converse, for
    ``twbr sweep`` given a scenario."""
    top = root.value if isinstance(root.value, dict) else {}
    if "cases" in top and not {"base", "grid", "random"} & set(top):
        return top["cases"]
    return None


def parse_scenario(text: str, source: str = "<scenario>", force: bool | None = None) -> Scenario:
    """Validate scenario text; raise :class:`InputError` listing every problem.

    Parameters
    ----------
    text : str
        The YAML text.
    source : str
        Name used in the messages (usually the file path).
    force : bool, optional
        Lift the soft bounds of :mod:`twbr_cli.schema.limits` (``--force``); ``None`` keeps the
        caller's setting (:func:`twbr_cli.schema.limits.forced`).
    """
    if force is not None:
        with forced(force):
            return parse_scenario(text, source)
    root = compose(text, source)
    problems = Problems(source)
    marker = sweep_marker(root)
    if marker is not None:
        problems.add(marker, "", "this is a sweep file (base: with grid: or random:, no cases:), not a "
                     "scenario: run it with twbr sweep")
        problems.raise_if_any()
    top = read_mapping(root, problems, _TOP_KEYS + tuple(_SECTIONS), _TOP_REQUIRED)
    if top is None:
        problems.raise_if_any()
    assert top is not None
    name = read_name(top["name"], problems, names_folder=True) if "name" in top else None
    title = read_string(top["title"], problems) if "title" in top else None
    description = read_string(top["description"], problems) if "description" in top else None
    params, base = (None, "")
    if "params" in top:
        params, base = parse_params(top["params"], problems, None, allow_base=True)
    x0 = parse_state(top["initial_state"], problems, None) if "initial_state" in top else None
    settings = parse_settings(top.get("integration"), problems)
    paper, reproduces, claims = _parse_paper(top["paper"], problems) if "paper" in top else ({}, "", ())
    sections = {key: parse(top[key], problems) for key, parse in _SECTIONS.items() if key in top}
    disc = (base == "eq14" and isinstance(top["params"].value, dict) and "I_1w" not in top["params"].value
            if "params" in top else False)
    ctx = CaseContext(params=params, x0=x0, settings=settings, sections=sections, disc_wheels=disc)

    cases: list[Case] = []
    if "cases" in top:
        c_node = top["cases"]
        if not isinstance(c_node.value, list) or not c_node.value:
            problems.add(c_node, c_node.path,
                         f"must be a non-empty list of cases, got {describe(c_node.value)}")
        else:
            seen: dict[str, int] = {}
            for item in c_node.value:
                case = _parse_case(item, problems, ctx)
                if case is None:
                    continue
                if case.id in seen:
                    problems.add(item, join(item.path, "id"),
                                 f"duplicate case id {case.id!r} (first on line {seen[case.id]})")
                    continue
                seen[case.id] = item.line
                check_case(case, item, root, problems)
                cases.append(case)
    problems.raise_if_any()
    assert name is not None and params is not None and x0 is not None and settings is not None
    return Scenario(
        name=name, title=title or name, description=description or "", params=params, param_base=base,
        x0=x0, settings=settings, cases=tuple(cases), paper=paper, sections=sections,
        source=source, text=text, paper_declared="paper" in top, reproduces=reproduces, claims=claims,
    )


def load_scenario(path: Path | str, force: bool | None = None) -> Scenario:
    """Read and validate a scenario file (see the module docstring for the format); ``force``
    lifts the soft bounds (as :func:`parse_scenario`)."""
    if force is not None:
        with forced(force):
            return load_scenario(path)
    return parse_scenario(read_file(path), str(path))
