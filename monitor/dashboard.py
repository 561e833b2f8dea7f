"""The live dashboard: an aiohttp server with one WebSocket, served from the monitor process.

It knows nothing of Zenoh: the monitor gives it three callables, ``frame()`` (what the page
shows, as plain data), ``command(fields)`` (send a runtime command to the world, return its
reply) and ``qtable(agent_id)``; ``fleet replay`` gives it a recording's (``mode="replay"``:
``fleet.recording.replay``, whose commands drive the timeline). Every asset ships in
``monitor/static`` (no CDN: it works offline). The page gets one frame at ``hz`` per second,
whatever the tick rate.

Who may use it (docs/protocol.md, "The dashboard"):

- a per-run secret **token** (``?token=`` in the address the monitor prints, as Jupyter does)
  is needed for the WebSocket, the frames and every command; compared in constant time;
- the **Host** header must name the address served (a DNS-rebinding page names its own), and
  the WebSocket's **Origin** must be the dashboard's own (a page on another origin, even one
  that knows the token, is refused);
- ``read_only``: frames for anyone who may see them, no commands at all (without a token only
  on a loopback address: serving the network needs a token);
- every response carries a Content-Security-Policy (scripts and styles of this origin only,
  no inline script) and no-referrer, so the token does not leak;
- at most ``max_clients`` pages at once; Q-table requests one at a time per page, in their own
  threads, so a flood of them cannot delay a command.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import logging
import math
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable
from urllib.parse import urlsplit

from aiohttp import WSMsgType, web

from fleet.runtime import json_text
from fleet.wire.errors import ConfigError

__all__ = ["CSP", "HEADERS", "STATIC", "Dashboard", "check_access", "command_number", "is_loopback"]

log = logging.getLogger("fleet.dashboard")
STATIC = Path(__file__).with_name("static")

#: Fields a page may send with a command, and their types.
_COMMAND_FIELDS = {
    "x": float,
    "y": float,
    "r": float,
    "w": float,
    "h": float,
    "id": int,
    "t": float,
    "speed": float,
}
CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; connect-src 'self'; "
    "base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
)
HEADERS = {
    "Content-Security-Policy": CSP,
    "Referrer-Policy": "no-referrer",
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    "Cache-Control": "no-store",
}


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def check_access(host: str, token: str | None, read_only: bool) -> None:
    """Refuse a dashboard that anyone on the network could drive or read (ConfigError)."""
    if token is not None and len(token) < 16:
        raise ConfigError("a dashboard token must be at least 16 characters")
    if token is None and not read_only:
        raise ConfigError("a dashboard that takes commands needs a token")
    if token is None and not is_loopback(host):
        raise ConfigError(
            f"serving the dashboard on {host} needs a token (--dashboard-token), even --read-only"
        )


def command_number(typ, v):
    """A command field as ``typ``, finite and of a sane size; ValueError otherwise."""
    if isinstance(v, bool):
        raise ValueError("not a number")
    x = float(v)
    if not math.isfinite(x) or abs(x) > 1e9:
        raise ValueError("not a finite number")
    if typ is int:
        if not x.is_integer() or x < 0:
            raise ValueError("not a non-negative integer")
        return int(x)
    return x


class Dashboard:
    def __init__(
        self,
        frame: Callable[[], dict],
        command: Callable[[dict], dict],
        qtable: Callable[[int], dict | None],
        host: str = "127.0.0.1",
        port: int = 0,
        hz: float = 10.0,
        token: str | None = None,
        read_only: bool = False,
        max_clients: int = 16,
        mode: str = "live",
    ) -> None:
        check_access(host, token, read_only)
        self.mode = mode  # live, or replay (fleet replay: the commands drive its timeline)
        self.frame, self.command, self.qtable = frame, command, qtable
        self.host, self.port, self.hz = host, port, hz
        self.token, self.read_only, self.max_clients = token, read_only, max_clients
        self.url: str | None = None
        self.bad_messages = (
            0  # refused requests and malformed messages from pages (in the monitor's rejected count)
        )
        self._clients = 0
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, name="dashboard", daemon=True)
        self._commands = ThreadPoolExecutor(2, thread_name_prefix="dash-cmd")
        self._qtables = ThreadPoolExecutor(2, thread_name_prefix="dash-q")

    # ------------------------------------------------------------------ lifecycle
    def start(self, timeout: float = 10.0) -> str:
        """Serve; returns the page's address (with the token, when there is one)."""
        self._thread.start()
        if not self._started.wait(timeout) or self._error is not None:
            raise ConfigError(f"the dashboard did not start on {self.host}:{self.port}: {self._error}")
        return self.url + (f"/?token={self.token}" if self.token else "/")

    def stop(self) -> None:
        if self._loop is not None and self._runner is not None:
            fut = asyncio.run_coroutine_threadsafe(self._runner.cleanup(), self._loop)
            try:
                fut.result(5)
            except Exception:  # shutting down anyway
                pass
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5)
        self._commands.shutdown(wait=False, cancel_futures=True)
        self._qtables.shutdown(wait=False, cancel_futures=True)

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        asyncio.set_event_loop(loop)
        try:
            app = web.Application(middlewares=[self._guard])
            app.router.add_get("/", self.index)
            app.router.add_get("/favicon.ico", self.favicon)
            app.router.add_get("/ws", self.ws)
            app.router.add_get("/api/frame", self.api_frame)
            app.router.add_static("/static/", STATIC)
            self._runner = web.AppRunner(app, access_log=None)
            loop.run_until_complete(self._runner.setup())
            site = web.TCPSite(self._runner, self.host, self.port)
            loop.run_until_complete(site.start())
            self.port = site._server.sockets[0].getsockname()[1]  # the bound port when 0 was asked
            shown = "127.0.0.1" if self.host in ("0.0.0.0", "::", "") else self.host
            if ":" in shown:  # an IPv6 address goes in brackets in a URL (http://[::1]:8080)
                shown = f"[{shown}]"
            self.url = f"http://{shown}:{self.port}"
        except BaseException as e:  # reported by start()
            self._error = e
            self._started.set()
            return
        self._started.set()
        loop.run_forever()
        loop.close()

    # ------------------------------------------------------------------ who may ask
    def _host_ok(self, request: web.Request) -> bool:
        """The Host header names this server: its own address, or loopback names when it
        serves loopback (a page of another name resolving here is refused)."""
        host, _, port = request.host.rpartition(":")
        host = host.strip("[]")
        if port != str(self.port):
            return False
        if self.host in ("0.0.0.0", "::", ""):
            return True  # any address of this machine; the token guards it
        if is_loopback(self.host):
            return host in (self.host.strip("[]"), "localhost", "127.0.0.1", "::1")
        return host == self.host.strip("[]")

    def _token_ok(self, request: web.Request) -> bool:
        if self.token is None:
            return True
        given = request.query.get("token", "")
        return hmac.compare_digest(given.encode(), self.token.encode())

    def _origin_ok(self, request: web.Request) -> bool:
        """A WebSocket opened by a page of this dashboard: Origin is http://<its Host>."""
        origin = request.headers.get("Origin")
        if origin is None:
            return True  # not a browser (a script with the token): the token decides
        o = urlsplit(origin)
        return o.scheme == "http" and o.netloc == request.host

    @web.middleware
    async def _guard(self, request: web.Request, handler):
        if not self._host_ok(request):
            self.bad_messages += 1
            return web.Response(status=421, text="wrong host\n", headers=HEADERS)
        needs_token = request.path in ("/ws", "/api/frame") and not (self.read_only and self.token is None)
        if needs_token and not self._token_ok(request):
            self.bad_messages += 1
            return web.Response(
                status=403, text="a token is needed: use the address the monitor printed\n", headers=HEADERS
            )
        if request.path == "/ws" and not self._origin_ok(request):
            self.bad_messages += 1
            return web.Response(
                status=403, text="this dashboard only talks to its own pages\n", headers=HEADERS
            )
        try:
            resp = await handler(request)
        except web.HTTPException as e:  # aiohttp's own answers (404, 403, 405...) carry the headers too
            e.headers.update(HEADERS)
            raise
        resp.headers.update(HEADERS)
        return resp

    # ------------------------------------------------------------------ handlers
    async def index(self, request: web.Request) -> web.Response:
        return web.FileResponse(STATIC / "index.html")

    async def favicon(self, request: web.Request) -> web.Response:
        return web.FileResponse(STATIC / "favicon.svg", headers={"Content-Type": "image/svg+xml"})

    async def api_frame(self, request: web.Request) -> web.Response:
        return web.json_response(self._safe_frame(), dumps=_dumps)

    def _safe_frame(self) -> dict:
        try:
            return self.frame()
        except Exception as e:  # a bad frame is skipped, the page keeps its last one
            self.bad_messages += 1
            log.warning("frame skipped: %s: %s", type(e).__name__, e)
            return {}

    async def ws(self, request: web.Request) -> web.WebSocketResponse:
        if self._clients >= self.max_clients:
            return web.Response(status=503, text="too many dashboard pages open\n")
        ws = web.WebSocketResponse(heartbeat=20, max_msg_size=64 * 1024)
        await ws.prepare(request)
        self._clients += 1
        acked = asyncio.Event()
        acked.set()
        sender = asyncio.ensure_future(self._push(ws, acked))
        q_want: list = [None]  # the Q-table this page asked for last (one slot: coalesced)
        q_task = None
        loop = asyncio.get_running_loop()
        await ws.send_json({"type": "hello", "read_only": self.read_only, "mode": self.mode})
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    m = json.loads(msg.data)
                    kind = m["type"]
                except (
                    ValueError,
                    KeyError,
                    TypeError,
                    RecursionError,
                ):  # (30,000 nested lists: RecursionError)
                    self.bad_messages += 1
                    continue
                if kind == "ack":  # the page drew the last frame: it may have the next
                    acked.set()
                elif kind == "command":
                    reply = await self._command(m, loop)
                    await ws.send_json({"type": "reply", "cmd": str(m.get("cmd", ""))[:32], **reply})
                elif kind == "qtable":
                    try:
                        q_want[0] = command_number(int, m["id"])
                    except (KeyError, TypeError, ValueError, OverflowError):
                        self.bad_messages += 1
                        continue
                    if q_task is None or q_task.done():  # one at a time per page; a newer request
                        q_task = asyncio.ensure_future(
                            self._qtable(ws, q_want, loop)
                        )  # replaces a waiting one
                else:
                    self.bad_messages += 1
        finally:
            sender.cancel()
            if q_task is not None:
                q_task.cancel()
            self._clients -= 1
        return ws

    async def _qtable(self, ws: web.WebSocketResponse, want: list, loop) -> None:
        """Answer a page's Q-table requests, the latest first, one at a time."""
        while want[0] is not None and not ws.closed:
            aid, want[0] = want[0], None
            table = await loop.run_in_executor(self._qtables, self.qtable, aid)
            try:
                await ws.send_str(_dumps({"type": "qtable", "id": aid, "table": table}))
            except (ConnectionResetError, RuntimeError):
                return

    async def _command(self, m: dict, loop) -> dict:
        if self.read_only:
            return {"ok": False, "error": "this dashboard is read-only: it takes no commands"}
        fields = {"cmd": str(m.get("cmd", ""))[:32]}
        try:
            for k, typ in _COMMAND_FIELDS.items():
                if m.get(k) is not None:
                    fields[k] = command_number(typ, m[k])
        except (TypeError, ValueError, OverflowError):
            self.bad_messages += 1
            return {"ok": False, "error": "bad command values"}
        return await loop.run_in_executor(self._commands, self.command, fields)

    async def _push(self, ws: web.WebSocketResponse, acked: asyncio.Event) -> None:
        """Frames at most ``hz`` per second, each only once the page has drawn the one before:
        a slow page gets fewer, fresh frames instead of a growing queue of stale ones."""
        sent_obstacles = None
        period = 1.0 / self.hz
        while not ws.closed:
            try:
                await asyncio.wait_for(acked.wait(), timeout=5.0)
            except asyncio.TimeoutError:
                pass  # an old page without acks, or a stalled one: send anyway, at a slow pace
            acked.clear()
            f = self._safe_frame()
            key = f.get("obstacles_version")
            if key == sent_obstacles:
                f = {k: v for k, v in f.items() if k != "obstacles"}
            else:
                sent_obstacles = key
            try:
                await ws.send_str(_dumps({"type": "frame", **f}))
            except (ConnectionResetError, RuntimeError):
                return
            await asyncio.sleep(period)


def _dumps(obj) -> str:
    """JSON for a page: a figure that is not finite goes out as null (never as Infinity)."""
    return json_text(obj)
