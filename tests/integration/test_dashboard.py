"""The dashboard in a real browser: Debian's chromium driven by Playwright, against a real fleet.

Skips with the reason where chromium or Playwright is missing (`make test` installs both).
"""

import json
import shutil
import time
import urllib.request
from pathlib import Path

import pytest

from tests.integration.conftest import fleet_cmd, series_rows, wait_until

pytestmark = pytest.mark.process

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]


def _frame(url: str) -> dict:
    with urllib.request.urlopen(url + "/api/frame", timeout=10) as r:
        return json.loads(r.read())


def test_dashboard_shows_the_fleet_and_takes_clicks(tmp_path, run_id, spawn):
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    from fleet.wire.transport import free_port

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    out = tmp_path / "run"
    fleet = spawn(fleet_cmd("run", "--agents", "6", "--obstacles", "60", "--duration", "60", "--run", run_id,
                            "--out", str(out), "--port", str(port), "--json"))
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 950})
            page.goto(url + "/")
            page.wait_for_function("window.fleet.frames > 3 && window.fleet.agents === 6", timeout=20000)
            # agents are drawn and move
            first = page.evaluate("window.fleet.positions")
            time.sleep(1.0)
            later = page.evaluate("window.fleet.positions")
            assert len(first) == 6 and first != later
            drawn = page.evaluate("""() => { const c = document.getElementById('world');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 0) n++; return n; }""")
            assert drawn > 1000  # obstacles, agents and trails are on the canvas
            # a click on the canvas adds an obstacle that the world then reports
            before = page.evaluate("window.fleet.obstacles")
            status_before = page.evaluate("window.fleet.status.obstacles")
            box = page.locator("#world").bounding_box()
            wx, wy = 400.0, 300.0
            page.locator("#world").click(position={"x": wx * box["width"] / 1184, "y": wy * box["height"] / 761})
            page.wait_for_function("window.fleet.lastReply && window.fleet.lastReply.cmd === 'add_obstacle'",
                                   timeout=10000)
            assert page.evaluate("window.fleet.lastReply.ok") is True
            page.wait_for_function(f"window.fleet.obstacles === {before + 1}", timeout=10000)
            page.wait_for_function(f"window.fleet.status.obstacles === {status_before + 1}", timeout=10000)
            xy = _frame(url)["obstacles"]["xy"]
            assert any(abs(x - wx) < 3 and abs(y - wy) < 3 for x, y in xy)  # the snapshot contains it
            # shift-click on it removes it again
            page.keyboard.down("Shift")
            page.locator("#world").click(position={"x": wx * box["width"] / 1184, "y": wy * box["height"] / 761})
            page.keyboard.up("Shift")
            page.wait_for_function("window.fleet.lastReply && window.fleet.lastReply.cmd === 'remove_obstacle'",
                                   timeout=10000)
            page.wait_for_function(f"window.fleet.obstacles === {before}", timeout=10000)
            # pause stops the ticks, resume restarts them
            page.locator("#pause").click()
            page.wait_for_function("document.getElementById('pause').textContent === 'Resume'", timeout=10000)
            time.sleep(1.5)  # the monitor's status trails the world by up to half a second
            tick = page.evaluate("window.fleet.status.tick")
            time.sleep(1.5)
            assert page.evaluate("window.fleet.status.tick") == tick  # paused: no tick goes by
            page.locator("#pause").click()
            page.wait_for_function(f"window.fleet.status.tick > {tick + 10}", timeout=10000)
            # the charts update
            points = page.evaluate("window.fleet.chartPoints")
            page.wait_for_function(f"window.fleet.chartPoints > {points + 2}", timeout=10000)
            # an agent's Q-table shows as a heatmap
            page.locator("#agents tbody tr").first.click()
            page.wait_for_function("document.getElementById('qinfo').textContent.includes('states visited')",
                                   timeout=10000)
            shot = tmp_path / "dashboard.png"
            page.screenshot(path=str(shot), full_page=True)
            assert shot.stat().st_size > 20_000
        finally:
            browser.close()
    fleet.terminate()
    fleet.communicate(timeout=30)
