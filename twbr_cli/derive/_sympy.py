"""sympy, the optional extra ``derive``, imported the first time it is used.

``sm`` and ``me`` stand for ``sympy`` and ``sympy.physics.mechanics``: the modules of
:mod:`twbr_cli.derive` write ``sm.Symbol``, ``me.KanesMethod``, ... as with the modules
themselves, and the import happens when the first such attribute is read. So
``import twbr_cli.derive`` does not import sympy (~0.35 s), and works without it; every
public entry point calls :func:`_require_sympy` first, which raises :class:`SympyMissing`
when sympy cannot be imported.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from ..errors import InputError

#: The one line ``twbr derive`` prints when sympy is not installed (it is an optional extra).
SYMPY_MISSING = "twbr derive needs sympy, which is not installed: pip install 'twbr[derive]'"


class SympyMissing(InputError):
    """sympy is not installed: the derivation needs the ``derive`` extra.

    An input error (exit 2), as a missing mujoco, Dask or ffmpeg is: exit 1 is a declared check
    that failed, and ``twbr derive --check`` must not look like a failed check without sympy.
    """


class _LazyModule:
    """Stands for the module ``name``, imported when one of its attributes is first read."""

    def __init__(self, name: str) -> None:
        self._lazy_name = name
        self._lazy_module: ModuleType | None = None

    def __getattr__(self, attr: str) -> Any:  # only for names not set in __init__
        return getattr(self._lazy_load(), attr)

    def _lazy_load(self) -> ModuleType:
        if self._lazy_module is None:
            self._lazy_module = importlib.import_module(self._lazy_name)
        return self._lazy_module

    def __repr__(self) -> str:
        return f"<lazy module {self._lazy_name!r}>"


sm: Any = _LazyModule("sympy")
me: Any = _LazyModule("sympy.physics.mechanics")


def sympy_module() -> ModuleType:
    """The ``sympy`` module itself (for ``vars``), imported if it was not yet."""
    return sm._lazy_load()


def _require_sympy() -> None:
    """Raise :class:`SympyMissing` unless sympy (and its mechanics package) can be imported.

    Asks the import system each time (a ``sys.modules`` look-up once imported), so that a
    test can hide sympy with ``sys.modules["sympy"] = None``.
    """
    try:
        importlib.import_module("sympy")
        importlib.import_module("sympy.physics.mechanics")
    except ImportError:
        raise SympyMissing(SYMPY_MISSING) from None
