"""twbr: reproduce, check and extend Ghaffari, Shariati & Shamekhi's modified dynamics
of two-wheeled self-balancing robots (models, derivation, control, sweeps, reports).

Layers, lowest first; a module imports only from its own layer or lower ones, at module
top (``tests/test_layout.py`` holds this):

=============  ================================================================
``errors``     the error types and exit codes
``process``    interrupts held over a swap; worker processes that die with their parent
``schema``     the located-YAML layer (lines and key paths of every value)
``dynamics``   state, parameters, MM and CM equations, energy, contact forces (numpy)
``derive``     the symbolic derivation (sympy, optional) the models are held to
``control``    control laws (the sliding-mode controller, the linearisation and LQR)
``sim``        integration: open loop, closed loop, metrics, batches; the MuJoCo plant
``records``    plain records: what a study asks, what it gave
``analysis``   paper comparison, ledger, errata, path shape
``report``     presentation: pages, figures, one jinja environment
``kinds``      kinds of case (open loop, closed loop, MuJoCo), one module each, one registry
``config``     scenario and sweep files
``run``        the only writers: run, reproduce-paper, sweep, export mjcf; the case engine
``api``        the Python API: load_scenario, run_scenario (arrays, summary, figures)
``cli``        the ``twbr`` command; all console output
=============  ================================================================

The API's names are importable from the package itself (``from twbr_cli import
load_scenario, run_scenario``); they load :mod:`twbr_cli.api` on first use, so ``import
twbr_cli`` stays light (the version, this table) and the layers above stay importable from
the ones below without a cycle.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

#: Names of :mod:`twbr_cli.api` the package exports.
__all__ = ["CaseRun", "StudyRun", "load_scenario", "parse_scenario", "run_scenario"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from . import api  # lazily: the API sits on top of every layer (see the table above)

        return getattr(api, name)
    raise AttributeError(f"module 'twbr_cli' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
