"""The cache of compiled report templates (``twbr_cli.report.common.TemplateCache``): a later
environment (a later process's) loads what an earlier one compiled and renders the same page;
a cache that cannot be written or read is a miss, never a failure; ``TWBR_NO_CACHE=1`` turns it
off."""

from __future__ import annotations

import os
from pathlib import Path

import jinja2
import pytest

from twbr_cli.report import common, index


def render(cache: jinja2.BytecodeCache | None) -> tuple[int, str]:
    """``reports/index.html`` of no reports, rendered by a fresh environment (as a new process
    has: no template in memory) with ``cache``: how many templates it compiled, and the page."""
    env = common.ENV.overlay(bytecode_cache=cache)
    env.cache = {}  # (an overlay shares its parent's in-memory templates otherwise)
    compiled: list[str | None] = []
    original = env.compile

    def counting(source, name=None, filename=None, raw=False, defer_init=False):  # noqa: ANN001, ANN202
        compiled.append(name)
        return original(source, name, filename, raw, defer_init)

    env.compile = counting  # type: ignore[method-assign]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(common, "ENV", env)
        mp.setattr(index, "generated", lambda: "2026-01-01 00:00 UTC")  # the page's time stamp
        page = index.render_index([])
    return len(compiled), page


def test_a_later_environment_loads_the_compiled_templates_and_renders_the_same_page(tmp_path: Path) -> None:
    folder = tmp_path / "twbr" / "templates"
    n_plain, plain = render(None)
    n_first, first = render(common.TemplateCache(folder))
    assert n_first == n_plain >= 1 and list(folder.iterdir()) and first == plain
    n_later, later = render(common.TemplateCache(folder))
    assert n_later == 0 and later == plain  # every template loaded from the cache, none compiled


@pytest.mark.parametrize("damage", ["a file where the folder goes", "truncated entries", "foreign entries"])
def test_a_cache_that_cannot_be_used_is_a_miss(tmp_path: Path, damage: str) -> None:
    folder = tmp_path / "twbr" / "templates"
    n_plain, plain = render(None)
    if damage == "a file where the folder goes":
        folder.parent.mkdir(parents=True)
        folder.parent.joinpath("templates").write_text("not a folder")
    else:
        render(common.TemplateCache(folder))
        for entry in folder.iterdir():
            data = entry.read_bytes()
            entry.write_bytes(data[: len(data) // 3] if damage == "truncated entries" else b"j2" + os.urandom(200))
    n, page = render(common.TemplateCache(folder))
    assert n == n_plain and page == plain  # compiled again, the same page


def test_the_cache_folder_and_its_switch(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("TWBR_NO_CACHE", raising=False)
    cache = common.template_cache()
    assert cache is not None and Path(cache.directory) == tmp_path / "twbr" / "templates"
    monkeypatch.setenv("TWBR_NO_CACHE", "1")
    assert common.template_cache() is None
    assert isinstance(common.ENV.bytecode_cache, (common.TemplateCache, type(None)))
