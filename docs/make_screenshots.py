"""Screenshots of the viewer and the run report for the README (headless Chromium via Playwright).

    python docs/make_screenshots.py        # writes docs/img/viewer.png and docs/img/report.png
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RUNS = ROOT / "benchmarks" / "results" / "paper" / "runs"
ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--no-sandbox"]


def main() -> None:
    from playwright.sync_api import sync_playwright

    tmp = Path(tempfile.mkdtemp())
    view = tmp / "view.html"
    subprocess.run([sys.executable, "-m", "predgait.cli", "view", str(RUNS / "case_01"), str(RUNS / "case_03"),
                    "--out", str(view)], check=True)
    run = tmp / "case_01"
    shutil.copytree(RUNS / "case_01", run)
    subprocess.run([sys.executable, "-m", "predgait.cli", "report", str(run)], check=False)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=shutil.which("chromium"), args=ARGS)
        page = b.new_page(viewport={"width": 1400, "height": 700})
        page.goto(view.as_uri())
        page.wait_for_function("window.__viewer && window.__viewer.frames > 5", timeout=60_000)
        page.click("#play")
        page.fill("#scrub", "110")
        page.dispatch_event("#scrub", "input")
        page.wait_for_timeout(300)
        page.screenshot(path=str(ROOT / "docs" / "img" / "viewer.png"))
        if (run / "report.html").is_file():
            page = b.new_page(viewport={"width": 1200, "height": 1400})
            page.goto((run / "report.html").as_uri())
            page.wait_for_timeout(1500)
            page.screenshot(path=str(ROOT / "docs" / "img" / "report.png"))
        b.close()


if __name__ == "__main__":
    main()
