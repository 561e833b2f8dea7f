"""The dashboard in a real browser: Debian's chromium driven by Playwright, against a real fleet.

Skips with the reason where chromium or Playwright is missing (`make test` installs both).
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from tests.integration.conftest import agent_pid, fleet_cmd, series_rows, wait_until

pytestmark = pytest.mark.process

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


TOKEN = "test-token-0123456789abcdef"


def _frame(url: str, token: str = TOKEN) -> dict:
    with urllib.request.urlopen(f"{url}/api/frame?token={token}", timeout=10) as r:
        return json.loads(r.read())


def _status(url: str, path: str, headers: dict | None = None) -> int:
    req = urllib.request.Request(url + path, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as e:
        return e.code


# marks the agents' rows as they are now (``made``) and keeps what happens to the table's rows
ROW_WATCH = """() => {
    window.rowEvents = [];
    for (const tr of document.querySelectorAll('#agents tbody tr')) tr.made = true;
    new MutationObserver((ms) => { for (const m of ms) {
        for (const n of m.removedNodes) window.rowEvents.push(['removed', n.dataset.id]);
        for (const n of m.addedNodes) window.rowEvents.push(['added', n.dataset.id]);
    } }).observe(document.querySelector('#agents tbody'), { childList: true });
}"""

# the agent is selected: its Q-table's label names it and its row alone is highlighted
SELECTED = """(id) => document.getElementById('qsel').textContent === `agent ${id}`
    && document.querySelector(`#agents tbody tr[data-id="${id}"]`).classList.contains('sel')
    && document.querySelectorAll('#agents tbody tr.sel').length === 1"""


def _browser():
    """Playwright's module and Debian's chromium, or a skip saying which is missing."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    if not Path(CHROMIUM).exists():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    return sync_api


def test_dashboard_shows_the_fleet_and_takes_clicks(tmp_path, run_id, spawn):
    sync_api = _browser()
    from fleet.wire.transport import free_port

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    out = tmp_path / "run"
    fleet = spawn(
        fleet_cmd(
            "run",
            "--agents",
            "6",
            "--obstacles",
            "60",
            "--duration",
            "60",
            "--run",
            run_id,
            "--out",
            str(out),
            "--port",
            str(port),
            "--json",
            "--dashboard-token",
            TOKEN,
        )
    )
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            # (the page's Content-Security-Policy forbids eval, which Playwright's polling uses)
            page = browser.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
            page.goto(f"{url}/?token={TOKEN}")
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
            page.locator("#world").click(
                position={"x": wx * box["width"] / 1184, "y": wy * box["height"] / 761}
            )
            page.wait_for_function(
                "window.fleet.lastReply && window.fleet.lastReply.cmd === 'add_obstacle'", timeout=10000
            )
            assert page.evaluate("window.fleet.lastReply.ok") is True
            page.wait_for_function(f"window.fleet.obstacles === {before + 1}", timeout=10000)
            page.wait_for_function(f"window.fleet.status.obstacles === {status_before + 1}", timeout=10000)
            xy = _frame(url)["obstacles"]["xy"]
            assert any(abs(x - wx) < 3 and abs(y - wy) < 3 for x, y in xy)  # the snapshot contains it
            # shift-click on it removes it again
            page.keyboard.down("Shift")
            page.locator("#world").click(
                position={"x": wx * box["width"] / 1184, "y": wy * box["height"] / 761}
            )
            page.keyboard.up("Shift")
            page.wait_for_function(
                "window.fleet.lastReply && window.fleet.lastReply.cmd === 'remove_obstacle'", timeout=10000
            )
            page.wait_for_function(f"window.fleet.obstacles === {before}", timeout=10000)
            # pause stops the ticks, resume restarts them
            page.locator("#pause").click()
            page.wait_for_function("document.getElementById('pause').textContent === 'Resume'", timeout=10000)
            time.sleep(1.5)  # the monitor's status trails the world by up to half a second
            tick = page.evaluate("window.fleet.status.tick")
            time.sleep(1.5)
            assert page.evaluate("window.fleet.status.tick") == tick  # paused: no tick goes by
            page.locator("#pause").click()
            # a pause costs its length once: ticks go on at once (issue 13, item 8: they were frozen
            # for as long again)
            page.wait_for_function(f"window.fleet.status.tick > {tick + 10}", timeout=2500)
            # the charts update
            points = page.evaluate("window.fleet.chartPoints")
            page.wait_for_function(f"window.fleet.chartPoints > {points + 2}", timeout=10000)
            # an agent's Q-table shows as a heatmap
            page.locator("#agents tbody tr").first.click()
            page.wait_for_function(
                "document.getElementById('qinfo').textContent.includes('states visited')", timeout=10000
            )
            # 20 clicks on the agents' rows while frames arrive (a frame before each, the button held
            # 100 ms as a person holds it): each selects its agent, since the rows are updated in
            # place (issue 51: rows rebuilt on every frame were detached under a click, and it missed)
            page.evaluate(ROW_WATCH)
            ids = page.evaluate("[...document.querySelectorAll('#agents tbody tr')].map((r) => r.dataset.id)")
            assert len(ids) == 6
            frames = page.evaluate("window.fleet.frames")
            selected = []
            for k in range(20):
                aid = ids[(k + 1) % len(ids)]  # (each click another agent than the one selected)
                f = page.evaluate("window.fleet.frames")
                page.wait_for_function(f"window.fleet.frames > {f}", timeout=10000)
                page.locator(f'#agents tbody tr[data-id="{aid}"]').click(delay=100)
                selected.append(page.evaluate(SELECTED, aid))
            assert selected == [True] * 20, f"{sum(selected)} of 20 clicks selected their agent: {selected}"
            assert page.evaluate("window.fleet.frames") >= frames + 20
            assert page.evaluate("window.rowEvents") == []  # no row was made again, removed or moved
            # an agent that leaves takes its row with it, and its new process gets a new row; the
            # other rows are the same as before
            victim = ids[-1]
            os.kill(agent_pid(run_id, int(victim)), signal.SIGKILL)
            # (the supervisor restarts it; the table's watcher has seen its row go and come)
            page.wait_for_function("window.rowEvents.length >= 2", timeout=60000)
            assert page.evaluate("window.rowEvents") == [["removed", victim], ["added", victim]]
            rows = page.evaluate(
                "[...document.querySelectorAll('#agents tbody tr')].map((r) => [r.dataset.id, !!r.made])"
            )
            assert sorted(rows) == sorted([i, i != victim] for i in ids)
            shot = tmp_path / "dashboard.png"
            page.screenshot(path=str(shot), full_page=True)
            assert shot.stat().st_size > 20_000
        finally:
            browser.close()
    fleet.terminate()
    fleet.communicate(timeout=30)


def test_the_dashboard_draws_a_scenario_s_stations_and_counts_its_bags(tmp_path, run_id, spawn):
    sync_api = _browser()
    from fleet.wire.transport import free_port

    port = free_port()
    url = f"http://127.0.0.1:{port}"
    out = tmp_path / "run"
    spawn(
        fleet_cmd(
            "run",
            "--scenario",
            "hall",
            "--learner",
            "reactive",
            "--agents",
            "4",
            "--duration",
            "120",
            "--run",
            run_id,
            "--out",
            str(out),
            "--port",
            str(port),
            "--json",
            "--dashboard-token",
            TOKEN,
        )
    )
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
            page.goto(f"{url}/?token={TOKEN}")
            page.wait_for_function("window.fleet.frames > 3 && window.fleet.stations > 0", timeout=20000)
            from fleet.wire.scenario import load_scenario

            assert page.evaluate("window.fleet.stations") == len(load_scenario("hall").stations)
            # a pickup's square is drawn in its colour where the scenario puts it
            st = next(s for s in load_scenario("hall").stations if s.role == "pickup")
            rgb = page.evaluate(
                f"""() => {{ const c = document.getElementById('world');
                return Array.from(c.getContext('2d').getImageData("""
                f"""{int(st.x - st.radius)}, {int(st.y)}, 1, 1).data); }}"""
            )
            assert rgb[1] > rgb[0] and rgb[1] > rgb[2]  # green, the pickups' edge
            page.wait_for_function("window.fleet.delivered >= 1", timeout=60000)  # bags go out at real speed
            assert "bags delivered" in page.inner_text("#figures")
            # contacts, stuck cart-seconds and deadlocks beside the collisions (issue 47), from the status
            figures = page.inner_text("#figures")
            assert all(k in figures for k in ("contacts", "stuck cart-s", "deadlocks"))
            assert page.evaluate(
                "['contacts', 'stuck_seconds', 'deadlocks'].every("
                "(k) => typeof window.fleet.status[k] === 'number')"
            )
            # the throughput chart shows (a scenario's only) and has a line; the heatmap counts
            assert page.is_visible("#c-bags") and page.evaluate("window.fleet.bagsPoints") > 10
            ink = page.evaluate(
                """() => { const c = document.getElementById('c-bags');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0; for (let i = 0; i < d.length; i += 4) """
                """if (d[i] > 150 && d[i + 2] < 100 && d[i + 3]) n++;
                return n; }"""
            )
            assert ink > 20  # the orange line of bags per hour
            page.wait_for_function(
                "window.fleet.heatCells > 0", timeout=30000
            )  # carts wait and collide somewhere
            page.check("#showheat")
            page.wait_for_function("window.fleet.heatDrawn > 0", timeout=10000)  # drawn on the world
        finally:
            browser.close()


def test_only_the_dashboard_s_own_pages_with_the_token_get_in(tmp_path, run_id, spawn):
    """Issue 13, items 1, 2 and 6: no token, a wrong Host, a page on another origin (even one that
    knows the token), a forged snapshot with markup in it: none gets a command through or runs a
    script; every response carries a Content-Security-Policy; the favicon is there."""
    sync_api = _browser()
    from fleet.wire.transport import free_port

    port, zport = free_port(), free_port()
    url = f"http://127.0.0.1:{port}"
    out = tmp_path / "run"
    fleet = spawn(
        fleet_cmd(
            "run",
            "--agents",
            "4",
            "--obstacles",
            "30",
            "--duration",
            "120",
            "--run",
            run_id,
            "--out",
            str(out),
            "--port",
            str(port),
            "--json",
            "--dashboard-token",
            TOKEN,
            "--listen",
            f"tcp/127.0.0.1:{zport}",
        )
    )
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    assert (
        _status(url, "/api/frame") == 403 and _status(url, "/api/frame?token=wrong-token-0123456789") == 403
    )
    assert _status(url, f"/api/frame?token={TOKEN}", {"Host": f"evil.example:{port}"}) == 421  # DNS rebinding
    assert _status(url, "/favicon.ico") == 200
    with urllib.request.urlopen(url + "/", timeout=10) as r:
        assert "script-src 'self'" in r.headers["Content-Security-Policy"]
    obstacles = len(_frame(url)["obstacles"]["id"])

    # a bait the attacker's markup would fetch, and the attacker's page on another origin
    hits = []

    class Bait(BaseHTTPRequestHandler):
        def do_GET(self):
            hits.append(self.path)
            body = ATTACK.replace("PORT", str(port)).replace("TOKEN", TOKEN).encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *a):
            pass

    bait = ThreadingHTTPServer(("127.0.0.1", 0), Bait)
    threading.Thread(target=bait.serve_forever, daemon=True).start()
    evil = f"http://127.0.0.1:{bait.server_address[1]}"
    # a forged snapshot, well formed but for a colour that carries markup fetching the bait
    forge = subprocess.run(
        [sys.executable, "-c", FORGE, f"tcp/127.0.0.1:{zport}", run_id, evil],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert forge.returncode == 0, forge.stderr
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            attacker = browser.new_page()
            attacker.goto(evil + "/attack")
            attacker.wait_for_function("window.outcome !== undefined", timeout=15000)
            assert attacker.evaluate("window.outcome") == "refused"
            page = browser.new_page(bypass_csp=True)
            page.goto(f"{url}/?token={TOKEN}")
            page.wait_for_function("window.fleet.frames > 5", timeout=20000)
            # hostile text handed straight to the page's own drawing code: shown as text, never run
            page.evaluate(
                """() => onFrame({type: 'frame', world: {tick: 1, size: [100, 100], paused: false,
                agents: {id: [0], xy: [[5, 5]], colour: ['red"><img src=x onerror="window.__pwned=1">'],
                heading: [0], waiting: [false], colliding: [false], """
                """misses: ['<img src=x onerror=window.__pwned=1>']}},
                obstacles: {id: [], xy: [], r: [], border: []}, status: {run: '<b>x</b>'}, """
                """chart: [], reports: {},
                alive: [0]})"""
            )
            time.sleep(1.0)
            assert page.evaluate("window.__pwned") is None
            assert page.locator("#agents img").count() == 0 and page.locator("#figures img").count() == 0
        finally:
            browser.close()
    bait.shutdown()
    assert "/pwned" not in hits and "/attack" in hits  # the markup never fetched the bait
    assert len(_frame(url)["obstacles"]["id"]) == obstacles  # the attacker's command never landed
    fleet.terminate()
    fleet.communicate(timeout=30)


#: The attacker's page: it knows the token, and tries the dashboard's WebSocket from its own origin.
ATTACK = """<!doctype html><script>
const ws = new WebSocket("ws://127.0.0.1:PORT/ws?token=TOKEN");
ws.onopen = () => { ws.send(JSON.stringify({type: "command", cmd: "add_obstacle", x: 50, y: 50}));
                    setTimeout(() => { window.outcome = "accepted"; }, 1000); };
ws.onerror = () => { window.outcome = "refused"; };
ws.onclose = () => { if (window.outcome === undefined) window.outcome = "refused"; };
</script>"""

#: A client on the fleet's Zenoh session publishing a forged snapshot (run as its own process).
FORGE = """
import sys, time
from fleet.wire.keys import Keys
from fleet.wire.messages import encode
from fleet.wire.transport import make_config, open_session
ep, run, bait = sys.argv[1:]
hostile = f'#ff0000"><img src="{bait}/pwned" onerror="window.__pwned=1">'
with open_session(make_config("client", connect=[ep])) as s:
    for t in range(10):
        s.put(Keys(run).snapshot, encode("snapshot", tick=10**9 + t, size=[100.0, 100.0],
              obstacles={"id": [], "xy": [], "r": [], "border": []},
              agents={"id": [0], "xy": [[1.0, 1.0]], "colour": [hostile], "heading": [0.0],
                      "waiting": [False], "colliding": [False]}))
        time.sleep(0.1)
"""


def test_a_flood_of_q_table_requests_does_not_hold_up_a_command(tmp_path, run_id, spawn):
    """Issue 13, item 6: 30 pages flooding Q-table requests delayed a command by 9 s. Now each page
    has one request in flight at most, Q-tables have threads of their own, and pages are bounded."""
    import asyncio

    import aiohttp

    from fleet.wire.transport import free_port

    port = free_port()
    out = tmp_path / "run"
    fleet = spawn(
        fleet_cmd(
            "run",
            "--agents",
            "4",
            "--obstacles",
            "30",
            "--duration",
            "120",
            "--run",
            run_id,
            "--out",
            str(out),
            "--port",
            str(port),
            "--json",
            "--dashboard-token",
            TOKEN,
        )
    )
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    ws_url = f"ws://127.0.0.1:{port}/ws?token={TOKEN}"

    async def flood(session):
        async with session.ws_connect(ws_url) as ws:
            for k in range(200):
                await ws.send_json({"type": "qtable", "id": k % 4})
            await asyncio.sleep(3.0)

    async def main():
        async with aiohttp.ClientSession() as session:
            floods = [asyncio.ensure_future(flood(session)) for _ in range(14)]
            await asyncio.sleep(0.5)
            async with session.ws_connect(ws_url) as ws:
                t0 = time.monotonic()
                await ws.send_json({"type": "command", "cmd": "add_obstacle", "x": 100, "y": 100})
                while True:
                    m = await ws.receive_json(timeout=20)
                    if m.get("type") == "reply":
                        took = time.monotonic() - t0
                        break
            refused = 0
            extra = []
            for _ in range(5):  # beyond the bound of pages: refused, not queued
                try:
                    extra.append(await session.ws_connect(ws_url))
                except aiohttp.WSServerHandshakeError as e:
                    refused += e.status == 503
            for ws in extra:
                await ws.close()
            await asyncio.gather(*floods)
            return m, took, refused

    reply, took, refused = asyncio.run(main())
    assert reply["ok"] and took < 3.0, (reply, took)
    assert refused >= 3
    print(f"command answered in {took:.2f} s under a flood of 2,800 Q-table requests")
    fleet.terminate()
    fleet.communicate(timeout=30)


def test_fleet_replay_plays_pauses_seeks_and_shows_a_heatmap(tmp_path, spawn):
    # issue 15: a recorded run in the dashboard's replay mode, in Debian's chromium
    sync_api = _browser()
    pytest.importorskip("mcap")
    from fleet.wire.transport import free_port

    out = tmp_path / "run"
    r = subprocess.run(
        fleet_cmd(
            "run",
            "--transport",
            "inproc",
            "--clock",
            "lockstep",
            "--agents",
            "5",
            "--obstacles",
            "50",
            "--duration",
            "30",
            "--checkpoint-every",
            "625",
            "--record",
            "--out",
            str(out),
            "--no-progress",
        ),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    replay = spawn(fleet_cmd("replay", str(out), "--port", str(port), "--dashboard-token", TOKEN))

    def up() -> bool:
        try:
            return _status(url, "/") == 200
        except urllib.error.URLError:
            return False

    wait_until(up, 30, "fleet replay to serve")
    assert _status(url, "/api/frame") == 403  # the token is needed here too
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 950}, bypass_csp=True)
            page.goto(f"{url}/?token={TOKEN}")
            page.wait_for_function("window.fleet.frames > 2 && window.fleet.replay", timeout=20000)
            assert page.locator("#replaybar").is_visible() and page.locator("#resize").is_disabled()
            # one set of controls (the timeline's), and a badge saying what this is
            assert page.locator("#badge").is_visible() and not page.locator("#pause").is_visible()
            assert "recorded" in page.locator("#run").text_content()
            tick = lambda: int(page.locator("#rtick").text_content())  # noqa: E731
            start = tick()
            page.select_option("#rspeed", "4")
            page.locator("#rplay").click()  # play
            page.wait_for_function(f"window.fleet.replay.tick > {start + 300}", timeout=10000)
            page.locator("#rplay").click()  # pause
            page.wait_for_function("window.fleet.replay.playing === false", timeout=5000)
            paused = tick()
            time.sleep(1.0)
            assert tick() == paused and paused > start
            # seek to the middle with the slider: the displayed tick follows
            page.evaluate("""() => { const s = document.getElementById('rseek'); s.value = '15';
                s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change')); }""")
            page.wait_for_function("Math.abs(window.fleet.replay.tick - 1875) <= 1", timeout=10000)
            page.wait_for_timeout(500)
            assert abs(tick() - 1875) <= 1 and abs(page.evaluate("window.fleet.status.tick") - 1875) <= 1
            page.locator("#rstep").click()  # one frame on
            page.wait_for_function("window.fleet.replay.tick > 1875", timeout=5000)
            # the heatmap of an agent, as of its last checkpoint before that time (tick 1875)
            page.locator("#agents tbody tr").first.click()
            page.wait_for_function(
                "document.getElementById('qinfo').textContent.includes('checkpoint at tick')", timeout=10000
            )
            assert "checkpoint at tick 1875" in page.locator("#qinfo").text_content()
            painted = page.evaluate("""() => { const c = document.getElementById('heat');
                const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
                let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 0) n++; return n; }""")
            assert painted > 1000
            # the world cannot be changed: a click says why, and nothing is sent
            page.locator("#world").click(position={"x": 100, "y": 100})
            assert "cannot be changed" in page.locator("#reply").text_content()
            # the end: a clear end state, and the button plays again
            page.evaluate("""() => { const s = document.getElementById('rseek'); s.value = s.max;
                s.dispatchEvent(new Event('input')); s.dispatchEvent(new Event('change')); }""")
            page.wait_for_timeout(500)
            page.locator("#rplay").click()  # (the slider's step may stop short)
            page.wait_for_function("!document.getElementById('rend').hidden", timeout=15000)
            assert page.locator("#rplay").text_content() == "Play again"
        finally:
            browser.close()
    replay.send_signal(2)
    assert replay.wait(15) == 0


def test_a_dashboard_nobody_watches_takes_no_snapshots_until_a_page_asks_again(tmp_path, run_id, spawn):
    # a world of 2,000 agents sends 800 kB a snapshot, ten a second: not while no page is open
    from fleet.monitor.view import WATCH_IDLE_S
    from fleet.wire.transport import free_port

    port, zport = free_port(), free_port()
    url, out = f"http://127.0.0.1:{port}", tmp_path / "run"
    spawn(
        fleet_cmd(
            "run",
            "--agents",
            "4",
            "--obstacles",
            "30",
            "--clock",
            "realtime",
            "--duration",
            "60",
            "--run",
            run_id,
            "--out",
            str(out),
            "--port",
            str(port),
            "--json",
            "--dashboard-token",
            TOKEN,
            "--listen",
            f"tcp/127.0.0.1:{zport}",
        )
    )
    wait_until(lambda: series_rows(out) >= 1, 60, "the first second of the run")
    assert _frame(url)["world"]["tick"] > 0  # watched from the start
    time.sleep(WATCH_IDLE_S + 3)  # then no page asks for a frame
    f = _frame(url)
    assert f["status"]["tick"] - f["world"]["tick"] > 125  # the last snapshot is seconds old
    wait_until(
        lambda: _frame(url)["world"]["tick"] > f["world"]["tick"], 10, "fresh snapshots once a page asks"
    )
