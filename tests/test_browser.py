"""Every report page opened in headless Chromium (Playwright): the shipped paper studies (via
``reproduce-paper``, so the index and its ledger too) and one small sweep, generated in a
temporary folder.

A page fails on: a console error or uncaught page error; any network request (everything but
``file:``, ``data:``, ``blob:``, ``about:`` is aborted and reported); an image that does not
decode; a link to a local file that does not exist or to an anchor the target lacks; an
element wider than the window at 1280 px (a box that scrolls sideways on its own holds its
content); sideways scrolling of the page itself at 390 px (a phone). On each study page the
test presses play on the animation and checks that the frame moves.

Chromium: ``$TWBR_CHROMIUM``, else ``.venv/browser/chromium-path`` (``make browser``), else
Playwright's own. Without one the module is skipped with a one-line reason.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from twbr_cli.errors import InputError
from twbr_cli.run.scenario import run_scenario_file
from twbr_cli.run.sweep import run_sweep_file

ROOT = Path(__file__).resolve().parents[1]
LOCAL = {"file", "data", "blob", "about"}
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-extensions", "--mute-audio"]

# slow; and on the worker that makes the installed wheel's reports (``pages`` starts from them)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("installed-wheel")]

SMALL_SWEEP = """\
name: sweep-small
title: "Tilt and tilt rate, a 4 x 3 grid (browser test)"
base: {base}
case: MM-controller
simulation: {{path: batch, t_end: 2, substeps: 1, backend: numpy, chunk_size: 50}}
grid:
  initial_state.gamma: {{start: -1.2, stop: 1.2, num: 4}}
  initial_state.gamma_dot: {{start: -3, stop: 3, num: 3}}
success: balanced
report:
  heatmaps:
    - {{x: initial_state.gamma, y: initial_state.gamma_dot, value: balanced}}
    - {{x: initial_state.gamma, y: initial_state.gamma_dot, value: final_abs_gamma}}
  success:
    - {{x: initial_state.gamma, bins: 4}}
"""


def _chromium() -> str | None:
    env = os.environ.get("TWBR_CHROMIUM")
    if env:
        return env
    path = ROOT / ".venv" / "browser" / "chromium-path"
    if path.is_file():
        return path.read_text().strip()
    return None


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright not installed (make browser)")
    exe = _chromium()
    pw = sync_api.sync_playwright().start()
    try:
        b = pw.chromium.launch(headless=True, args=ARGS, **({"executable_path": exe} if exe else {}))
    except Exception as err:  # noqa: BLE001  (no browser: skip, with the reason on one line)
        pw.stop()
        pytest.skip(f"no headless Chromium ({str(err).splitlines()[0][:120]}); run `make browser`")
    yield b
    b.close()
    pw.stop()


@pytest.fixture(scope="module")
def pages(tmp_path_factory, installed_wheel) -> list[Path]:
    tmp = tmp_path_factory.mktemp("browser")
    scen = tmp / "scenarios"
    shutil.copytree(ROOT / "scenarios", scen)
    out = tmp / "reports"
    # reproduce-paper's folder, made once per session (conftest's installed_wheel, which
    # tests/test_shipped.py and tests/test_ledger.py read too), copied to add the rest to
    assert installed_wheel.reproduced.returncode == 0, installed_wheel.reproduced.stderr
    shutil.copytree(installed_wheel.reports, out)
    # every other shipped study too (reproduce-paper runs the paper's and, with their extras, the
    # beyond-the-paper ones): a new kind of page is checked the day it ships
    done = {p.parent.name for p in out.glob("*/index.html")}
    for f in sorted(scen.glob("*.yaml")):
        if not f.stem.startswith(("paper-", "sweep-")) and f.stem not in done:
            try:
                run_scenario_file(f, out)
            except InputError as err:  # a kind whose optional extra is missing here
                assert "install" in str(err), err
    (scen / "sweep-small.yaml").write_text(SMALL_SWEEP.format(base="paper-closed-loop.yaml"), encoding="utf-8")
    run_sweep_file(scen / "sweep-small.yaml", out, workers=1)
    found = [out / "index.html", *sorted(out.glob("*/index.html"))]
    assert any(p.parent.name == "sweep-small" for p in found)
    return found


#: Elements sticking out of the window, outermost only, skipping content of a box that scrolls.
_WIDE_JS = r"""() => {
  const cw = document.documentElement.clientWidth, out = [];
  const scrolls = el => { for (let p = el.parentElement; p; p = p.parentElement) {
      const o = getComputedStyle(p).overflowX; if (o === 'auto' || o === 'scroll' || o === 'hidden') return true; }
    return false; };
  for (const el of document.body.querySelectorAll('*')) {
    const r = el.getBoundingClientRect();
    if (r.width > 0 && r.right > cw + 1 && !scrolls(el) && !out.some(o => o.el.contains(el)))
      out.push({el, d: el.tagName.toLowerCase() + (el.id ? '#' + el.id : '') + (el.className ? '.' + el.className : '') + ' right=' + Math.round(r.right)});
  }
  return {cw, page: document.documentElement.scrollWidth, wide: out.map(o => o.d)};
}"""

_IMAGES_JS = r"""async () => {
  const imgs = Array.from(document.images);
  await Promise.all(imgs.map(i => i.decode().catch(() => null)));
  return imgs.filter(i => !i.complete || i.naturalWidth === 0).map(i => i.alt || i.src.slice(0, 60));
}"""


def _ids(path: Path) -> set[str]:
    return set(re.findall(r'\bid="([^"]+)"', path.read_text(encoding="utf-8")))


def _open(browser, path: Path, width: int):
    ctx = browser.new_context(viewport={"width": width, "height": 900})
    page = ctx.new_page()
    problems: list[str] = []
    page.on("console", lambda m: problems.append(f"console {m.type}: {m.text}") if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))

    def route(r):
        if urlparse(r.request.url).scheme in LOCAL:
            r.continue_()
        else:
            problems.append(f"network request: {r.request.url}")
            r.abort()

    page.route("**/*", route)
    page.goto(path.as_uri(), wait_until="load")
    return ctx, page, problems


def test_every_page_in_a_browser(browser, pages):
    problems: list[str] = []
    for path in pages:
        where = path.relative_to(path.parents[1])
        ctx, page, found = _open(browser, path, 1280)
        found += [f"image does not decode: {a}" for a in page.evaluate(_IMAGES_JS)]
        wide = page.evaluate(_WIDE_JS)
        found += [f"wider than the 1280 px window: {d}" for d in wide["wide"]]
        own = _ids(path)
        for href in page.eval_on_selector_all("a[href]", "els => els.map(e => e.getAttribute('href'))"):
            u = urlparse(href)
            if u.scheme and u.scheme not in LOCAL:
                found.append(f"remote link: {href}")
                continue
            if not u.path:
                if u.fragment and unquote(u.fragment) not in own:
                    found.append(f"dangling anchor: {href}")
                continue
            target = (path.parent / unquote(u.path)).resolve()
            if not target.exists():
                found.append(f"dangling link: {href}")
            elif u.fragment and target.suffix == ".html" and unquote(u.fragment) not in _ids(target):
                found.append(f"dangling anchor: {href}")
        if page.locator(".player .play").count():
            before = page.inner_html(".player-cases")
            clock = page.inner_text(".player .clock")
            page.click(".player .play")
            page.wait_for_timeout(700)
            if page.inner_text(".player .clock") == clock or page.inner_html(".player-cases") == before:
                found.append("animation: play does not move the frame")
        elif path.parent.name.startswith("paper-"):
            found.append("no animation player on a study page")
        ctx.close()
        ctx, page, more = _open(browser, path, 390)
        narrow = page.evaluate(_WIDE_JS)
        if narrow["page"] > narrow["cw"] + 1:
            more.append(f"page scrolls sideways at 390 px ({narrow['page']} px wide): {narrow['wide'][:3]}")
        ctx.close()
        problems += [f"{where}: {p}" for p in found + more]
    assert not problems, "\n".join(problems)


def test_a_tap_shows_a_figure_at_its_own_size_on_a_phone(browser, pages):
    """At 390 px a 1177 px figure is shown at a third of its size (its text ~3 px): a tap shows
    it at its size on the card, in a box that scrolls sideways (the page does not); a second tap
    fits it again. On a desktop a tap changes nothing."""
    study = next(p for p in pages if p.parent.name == "paper-open-loop")
    ctx, page, problems = _open(browser, study, 390)
    try:
        img = page.locator("figure img").first
        drawn = int(img.get_attribute("width"))
        assert img.evaluate("i => i.clientWidth") < drawn
        img.click()
        assert img.evaluate("i => [i.clientWidth, i.closest('figure').classList.contains('zoomed')]") == [drawn, True]
        assert page.evaluate("document.documentElement.scrollWidth") <= 391
        img.click(force=True)
        assert img.evaluate("i => i.clientWidth") < drawn
        assert not problems, problems
    finally:
        ctx.close()
    ctx, page, problems = _open(browser, study, 1280)
    try:
        img = page.locator("figure img").first
        img.click()
        assert not img.evaluate("i => i.closest('figure').classList.contains('zoomed')")
    finally:
        ctx.close()
