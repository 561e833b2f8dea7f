"""A recorded run played back: the player's clock and what the dashboard shows at its time. Pure
(no Zenoh, no aiohttp): ``fleet replay`` (fleet.run.replay) serves ``ReplayView``'s three
callables through the same ``Dashboard`` (fleet.monitor.dashboard) as a live run.

``Player`` is the timeline: a position in simulated seconds that moves with the wall clock
while playing, ``speed`` times as fast (0.25x to 16x), stops at the end, and can be paused,
stepped by one frame (the next snapshot) or seeked. ``ReplayView.frame()`` is the live
dashboard's frame as of the player's position: the snapshot at or before it, the trails of the
snapshots before, the charts up to it, the status figures of the events up to it, each agent's
last report; ``qtable(aid)`` the agent's table from its last checkpoint before it (and that
checkpoint's tick). Commands that would change the world are refused with the reason.
"""

from __future__ import annotations

import bisect
import math
import threading
import time

__all__ = ["MAX_SPEED", "MIN_SPEED", "REFUSED", "TRAIL", "WORLD_COMMANDS", "Player", "ReplayView"]

#: Playback speeds a page may ask for.
MIN_SPEED, MAX_SPEED = 0.25, 16.0
#: Snapshots a trail spans (as the live view's TRAIL).
TRAIL = 40
#: Commands that would change the world: a replay refuses them.
WORLD_COMMANDS = ("add_obstacle", "remove_obstacle", "resize", "stop")
REFUSED = "this is a replay of a recorded run: its world cannot be changed"


class Player:
    """A timeline over [start, end] simulated seconds; ``clock`` is the wall clock (seconds)."""

    def __init__(self, start: float, end: float, clock=time.monotonic) -> None:
        self.start, self.end, self.clock = float(start), max(float(start), float(end)), clock
        self._pos = self.start
        self._at = clock()
        self.playing = False
        self.speed = 1.0
        self._lock = threading.Lock()

    def position(self) -> float:
        """The current simulated second (advancing while playing; at the end, it stops)."""
        with self._lock:
            return self._advance()

    def _advance(self) -> float:
        now = self.clock()
        if self.playing:
            self._pos = min(self.end, self._pos + (now - self._at) * self.speed)
            if self._pos >= self.end:
                self.playing = False
        self._at = now
        return self._pos

    def play(self) -> None:
        with self._lock:
            self._advance()
            if self._pos >= self.end:
                self._pos = self.start  # play again from the start
            self.playing = True

    def pause(self) -> None:
        with self._lock:
            self._advance()
            self.playing = False

    def set_speed(self, speed: float) -> None:
        if not (isinstance(speed, (int, float)) and math.isfinite(speed) and MIN_SPEED <= speed <= MAX_SPEED):
            raise ValueError(f"speed must be {MIN_SPEED:g}x to {MAX_SPEED:g}x, got {speed!r}")
        with self._lock:
            self._advance()
            self.speed = float(speed)

    def seek(self, second: float) -> None:
        if not (isinstance(second, (int, float)) and math.isfinite(second)):
            raise ValueError(f"cannot seek to {second!r}")
        with self._lock:
            self._advance()
            self._pos = min(self.end, max(self.start, float(second)))

    def step_to(self, second: float) -> None:
        """Pause at ``second`` (the next frame's time)."""
        with self._lock:
            self._advance()
            self.playing = False
            self._pos = min(self.end, max(self.start, float(second)))


class ReplayView:
    """The dashboard's callables over a Recording (``fleet.recording``)."""

    def __init__(self, recording, clock=time.monotonic) -> None:
        self.rec = recording
        r = recording
        self.tick_rate = r.tick_rate
        self.player = Player(r.first_tick / r.tick_rate, r.duration, clock)
        self.run = (r.config or {}).get("run") or r.meta.get("run", "")
        self.clock_mode = (r.config or {}).get("clock", "")
        self._chart_cache: tuple[int, list] = (-1, [])
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ the timeline
    def tick_now(self) -> int:
        return int(math.floor(self.player.position() * self.tick_rate + 1e-9))

    def command(self, fields: dict) -> dict:
        cmd = fields.get("cmd")
        p = self.player
        try:
            if cmd in WORLD_COMMANDS:
                return {"ok": False, "error": REFUSED}
            if cmd in ("play", "resume"):
                p.play()
            elif cmd == "pause":
                p.pause()
            elif cmd == "speed":
                p.set_speed(fields.get("speed"))
            elif cmd == "seek":
                p.seek(fields.get("t"))
            elif cmd == "step":
                ticks = self.rec.snapshot_ticks
                i = bisect.bisect_right(ticks, self.tick_now())
                p.step_to(ticks[i] / self.tick_rate if i < len(ticks) else p.end)
            else:
                return {
                    "ok": False,
                    "error": f"a replay takes play, pause, speed, seek and step, not {cmd!r}",
                }
        except ValueError as e:
            return {"ok": False, "error": str(e)}
        return {"ok": True, "result": self.timeline()}

    def timeline(self) -> dict:
        p = self.player
        pos = p.position()
        return {
            "t": round(pos, 3),
            "tick": int(math.floor(pos * self.tick_rate + 1e-9)),
            "start": p.start,
            "end": p.end,
            "playing": p.playing,
            "speed": p.speed,
            "complete": not self.rec.warnings,
            "warnings": list(self.rec.warnings),
        }

    # ------------------------------------------------------------------ what the page shows
    def frame(self) -> dict:
        r = self.rec
        line = self.timeline()
        tick = line["tick"]
        with self._lock:
            snaps = r.snapshots(tick - TRAIL * self._snap_step(), tick)
            chart = self._chart(tick)
        tot = r.totals_at(tick)
        reports = r.reports_at(tick)
        snap = snaps[-1][1] if snaps else r.snapshot_at(tick)
        dist = tot["distance"]
        status = {
            "run": self.run,
            "clock": self.clock_mode,
            "tick": tick,
            "sim_seconds": round(tick / self.tick_rate, 3),
            "agents_alive": tot["alive"],
            "obstacles": tot["obs"],
            "collisions": tot["collisions"],
            "leaves": tot["leaves"],
            "collisions_per_distance": round(tot["collisions"] / dist, 6) if dist else 0.0,
            "contacts": tot["contacts"],
            "stuck_seconds": tot["stuck_seconds"],
            "deadlocks": tot["deadlocks"],
            "deadline_misses": tot["late"],
            "rejected_messages": tot["rej"],
        }
        f = {
            "mode": "replay",
            "replay": line,
            "status": status,
            "chart": chart,
            "approach": r.approach,
            "states": r.n_states,
            "reports": {
                str(a): {"coverage": m["coverage"], "rss": m["rss"], "steps": m["steps"]}
                for a, m in reports.items()
            },
            "alive": sorted(snap["agents"]["id"]) if snap else [],
        }
        if snap is not None:
            obs = snap["obstacles"]
            f["world"] = {
                "tick": snap["tick"],
                "size": snap["size"],
                "agents": snap["agents"],
                "paused": not line["playing"],
            }
            trails: dict[str, list] = {}
            for _, s in snaps:
                for aid, xy in zip(s["agents"]["id"], s["agents"]["xy"]):
                    trails.setdefault(str(aid), []).append(xy)
            alive = {str(a) for a in snap["agents"]["id"]}
            f["trails"] = {a: t for a, t in trails.items() if a in alive}
            f["obstacles"] = obs
            f["obstacles_version"] = [len(obs["id"]), obs["id"][-1] if obs["id"] else -1, *snap["size"]]
        return f

    def _snap_step(self) -> int:
        t = self.rec.snapshot_ticks
        return max(1, t[1] - t[0]) if len(t) > 1 else 1

    def _chart(self, tick: int) -> list:
        """The charts up to ``tick`` (cached per simulated second)."""
        sec = int(tick // max(1, round(self.tick_rate)))
        if self._chart_cache[0] != sec:
            self._chart_cache = (sec, self.rec.chart(tick))
        return self._chart_cache[1]

    def qtable(self, aid: int) -> dict | None:
        """Agent ``aid``'s table as of now: its last checkpoint at or before the player's tick."""
        tick = self.tick_now()
        m = self.rec.checkpoint_at(aid, tick)
        if m is None:
            return None
        return {
            "approach": m["approach"],
            "states": m["states"],
            "q": m["q"],
            "visits": m["visits"],
            "tick": m["t"],
        }
