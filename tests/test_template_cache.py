"""The cache of compiled report templates (``twbr_cli.report.common.TemplateCache``): a later
process loads what an earlier one compiled and renders the same page; a cache that cannot be
written or read is a miss, never a failure; ``TWBR_NO_CACHE=1`` turns it off."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# Renders the index page from a fixed context in a fresh process; prints how many templates
# that process compiled, then the page.
RENDER = """
import jinja2
compiled = []
original = jinja2.Environment.compile
def counting(self, source, name=None, filename=None, raw=False, defer_init=False):
    compiled.append(name)
    return original(self, source, name, filename, raw, defer_init)
jinja2.Environment.compile = counting
from twbr_cli.report import index
index.generated = lambda: "2026-01-01 00:00 UTC"  # (the page's time stamp: the rest is the template's)
html = index.render_index([])
print(len(compiled))
print(html)
"""


def render(env: dict[str, str]) -> tuple[int, str]:
    out = subprocess.run([sys.executable, "-c", RENDER], capture_output=True, text=True, check=True,
                         env={**os.environ, **env}).stdout
    count, page = out.split("\n", 1)
    return int(count), page


def test_a_later_process_loads_the_compiled_templates_and_renders_the_same_page(tmp_path: Path) -> None:
    env = {"XDG_CACHE_HOME": str(tmp_path / "cache"), "TWBR_NO_CACHE": ""}
    n_first, first = render(env)
    assert n_first >= 1 and list((tmp_path / "cache" / "twbr" / "templates").iterdir())
    n_later, later = render(env)
    assert n_later == 0  # every template loaded from the cache, none compiled
    assert later == first
    n_off, off = render({**env, "TWBR_NO_CACHE": "1"})
    assert n_off == n_first and off == first


@pytest.mark.parametrize("damage", ["a file where the folder goes", "truncated entries", "foreign entries"])
def test_a_cache_that_cannot_be_used_is_a_miss(tmp_path: Path, damage: str) -> None:
    cache = tmp_path / "cache"
    env = {"XDG_CACHE_HOME": str(cache), "TWBR_NO_CACHE": ""}
    _, expected = render({**env, "TWBR_NO_CACHE": "1"})
    if damage == "a file where the folder goes":
        cache.mkdir()
        (cache / "twbr").write_text("not a folder")
    else:
        render(env)
        for entry in (cache / "twbr" / "templates").iterdir():
            data = entry.read_bytes()
            entry.write_bytes(data[: len(data) // 3] if damage == "truncated entries" else b"j2" + os.urandom(200))
    n, page = render(env)
    assert n >= 1 and page == expected  # compiled again, the same page
