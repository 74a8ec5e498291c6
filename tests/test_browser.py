"""The viewer and the reports as a person sees them: loaded in headless Chromium (Debian's
``chromium``, driven by Playwright), with no console errors, and an animation that advances.

Skipped where no Chromium is installed, unless ``PREDGAIT_REQUIRE_BROWSER=1`` (``.ci/run``
sets it after installing Debian's chromium), which turns a missing browser into a failure.
"""
from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

RECORDS = Path(__file__).resolve().parents[1] / "benchmarks" / "results" / "paper" / "runs"
PERSONALIZED, GENERIC = RECORDS / "case_01", RECORDS / "case_03"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-sandbox"]

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        if os.environ.get("PREDGAIT_REQUIRE_BROWSER") == "1":
            pytest.fail("PREDGAIT_REQUIRE_BROWSER=1 but no chromium on PATH")
        pytest.skip("no chromium on PATH")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


def _open(browser, path: Path, width=1200, height=640):
    page = browser.new_page(viewport={"width": width, "height": height})
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
    page.goto(path.as_uri())
    return page, errors


def _pixels(png: bytes) -> np.ndarray:
    import matplotlib.image as mpimg
    import io

    return mpimg.imread(io.BytesIO(png), format="png")


@pytest.fixture(scope="module")
def viewer_page(tmp_path_factory):
    from predgait.cli import main

    out = tmp_path_factory.mktemp("viewer") / "view.html"
    assert main(["view", str(PERSONALIZED), str(GENERIC), "--out", str(out)]) == 0
    return out


def test_viewer_plays_two_records_offline(browser, viewer_page):
    html = viewer_page.read_text(encoding="utf-8")
    assert "http://" not in html.split("const DATA", 1)[0].split("<script>", 1)[0]   # nothing fetched
    page, errors = _open(browser, viewer_page)
    page.wait_for_function("window.__viewer && window.__viewer.frames > 5", timeout=60_000)
    state = page.evaluate("({n: window.__viewer.scenes, meshes: window.__scenes.map(s => s.s.geoms.length)})")
    assert state["n"] == 2
    assert min(state["meshes"]) >= 40, "the child's bone meshes are drawn"
    first = page.screenshot()
    t0 = page.evaluate("window.__viewer.t")
    page.wait_for_timeout(600)
    second = page.screenshot()
    assert page.evaluate("window.__viewer.t") != t0
    a, b = _pixels(first), _pixels(second)
    assert a.shape == b.shape and np.abs(a - b).max() > 0.1, "the animation advances"
    assert not errors, errors


def test_viewer_controls(browser, viewer_page):
    page, errors = _open(browser, viewer_page)
    page.wait_for_function("window.__viewer && window.__viewer.frames > 3", timeout=60_000)
    page.click("#play")                       # pause: time stands still
    t0 = page.evaluate("window.__viewer.t")
    page.wait_for_timeout(300)
    assert page.evaluate("window.__viewer.t") == t0
    page.fill("#scrub", "500")                # scrub to the middle of the loop
    page.dispatch_event("#scrub", "input")
    page.wait_for_function(f"window.__viewer.t !== {t0!r}", timeout=20_000)   # the next frame shows it
    for cam in ("frontal", "free", "sagittal"):
        page.select_option("#camera", cam)
        page.wait_for_timeout(100)
    page.select_option("#sync", "phase")
    page.wait_for_timeout(100)
    assert not errors, errors
