"""The live dashboard: an aiohttp server with one WebSocket, served from the monitor process.

It knows nothing of Zenoh: the monitor gives it three callables, ``frame()`` (the latest
world snapshot, labels, trails, status and chart history as plain data), ``command(fields)``
(send a runtime command to the world, return its reply) and ``qtable(agent_id)``. Every
asset ships in ``monitor/static`` (no CDN: it works offline). The page gets one frame at
``hz`` per second, whatever the tick rate; obstacles only when they changed.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
from pathlib import Path
from typing import Callable

from aiohttp import WSMsgType, web

log = logging.getLogger("fleet.dashboard")
STATIC = Path(__file__).with_name("static")

#: Fields a page may send with a command, and their types.
_COMMAND_FIELDS = {"x": float, "y": float, "r": float, "w": float, "h": float, "id": int}


class Dashboard:
    def __init__(self, frame: Callable[[], dict], command: Callable[[dict], dict],
                 qtable: Callable[[int], dict | None], host: str = "127.0.0.1", port: int = 0, hz: float = 10.0) -> None:
        self.frame, self.command, self.qtable = frame, command, qtable
        self.host, self.port, self.hz = host, port, hz
        self.url: str | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._runner: web.AppRunner | None = None
        self._started = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, name="dashboard", daemon=True)
        self.bad_messages = 0  # malformed messages from pages (in the monitor's rejected count)

    # ------------------------------------------------------------------ lifecycle
    def start(self, timeout: float = 10.0) -> str:
        self._thread.start()
        if not self._started.wait(timeout) or self._error is not None:
            raise RuntimeError(f"the dashboard did not start: {self._error}")
        return self.url

    def stop(self) -> None:
        if self._loop is not None and self._runner is not None:
            fut = asyncio.run_coroutine_threadsafe(self._runner.cleanup(), self._loop)
            try:
                fut.result(5)
            except Exception:  # noqa: BLE001 - shutting down anyway
                pass
            self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(5)

    def _serve(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        asyncio.set_event_loop(loop)
        try:
            app = web.Application()
            app.router.add_get("/", self.index)
            app.router.add_get("/ws", self.ws)
            app.router.add_get("/api/frame", self.api_frame)
            app.router.add_static("/static/", STATIC)
            self._runner = web.AppRunner(app, access_log=None)
            loop.run_until_complete(self._runner.setup())
            site = web.TCPSite(self._runner, self.host, self.port)
            loop.run_until_complete(site.start())
            port = site._server.sockets[0].getsockname()[1]  # the bound port when 0 was asked
            self.url = f"http://{self.host}:{port}"
        except BaseException as e:  # noqa: BLE001 - reported by start()
            self._error = e
            self._started.set()
            return
        self._started.set()
        loop.run_forever()
        loop.close()

    # ------------------------------------------------------------------ handlers
    async def index(self, request: web.Request) -> web.Response:
        return web.FileResponse(STATIC / "index.html")

    async def api_frame(self, request: web.Request) -> web.Response:
        return web.json_response(self.frame())

    async def ws(self, request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=20)
        await ws.prepare(request)
        acked = asyncio.Event()
        acked.set()
        sender = asyncio.ensure_future(self._push(ws, acked))
        loop = asyncio.get_running_loop()
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    m = json.loads(msg.data)
                    kind = m["type"]
                except (ValueError, KeyError, TypeError):
                    self.bad_messages += 1
                    continue
                if kind == "ack":  # the page drew the last frame: it may have the next
                    acked.set()
                elif kind == "command":
                    fields = {"cmd": str(m.get("cmd", ""))}
                    try:
                        for k, typ in _COMMAND_FIELDS.items():
                            if m.get(k) is not None:
                                fields[k] = typ(m[k])
                    except (TypeError, ValueError):
                        self.bad_messages += 1
                        await ws.send_json({"type": "reply", "ok": False, "error": "bad command values"})
                        continue
                    reply = await loop.run_in_executor(None, self.command, fields)
                    await ws.send_json({"type": "reply", "cmd": fields["cmd"], **reply})
                elif kind == "qtable":
                    try:
                        aid = int(m["id"])
                    except (KeyError, TypeError, ValueError):
                        self.bad_messages += 1
                        continue
                    table = await loop.run_in_executor(None, self.qtable, aid)
                    await ws.send_json({"type": "qtable", "id": aid, "table": table})
                else:
                    self.bad_messages += 1
        finally:
            sender.cancel()
        return ws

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
            f = self.frame()
            key = f.get("obstacles_version")
            if key == sent_obstacles:
                f = {k: v for k, v in f.items() if k != "obstacles"}
            else:
                sent_obstacles = key
            try:
                await ws.send_str(json.dumps({"type": "frame", **f}))
            except (ConnectionResetError, RuntimeError):
                return
            await asyncio.sleep(period)
