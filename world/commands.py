"""Runtime commands (docs/protocol.md, ``world/command``), applied to a World between ticks.

Pure: ``apply_command`` changes the World and returns the reply the caller sends back, and
what the command asks of the tick loop (pause, resume, stop), which the World knows nothing of.
"""

from __future__ import annotations

from fleet.wire.errors import CommandError

__all__ = [
    "MAX_ADDED_OBSTACLES",
    "PAUSE",
    "RESUME",
    "STOP",
    "apply_command",
]

#: Obstacles a running world takes by command (the dashboard's clicks), over its own.
MAX_ADDED_OBSTACLES = 1_000
#: What a command asks of the tick loop beyond the World.
PAUSE, RESUME, STOP = "pause", "resume", "stop"


def apply_command(world, m: dict) -> tuple[dict, str | None]:
    """Apply a decoded ``command`` message; returns (reply fields, effect for the loop). A
    refused command changes nothing and says why in the reply's ``error``."""
    cmd = m["cmd"]
    try:
        if cmd == "add_obstacle":
            if "x" not in m or "y" not in m:
                raise CommandError("add_obstacle needs x and y")
            added = getattr(world, "_added_by_command", 0)
            if added >= MAX_ADDED_OBSTACLES:
                raise CommandError(
                    f"no more obstacles: {added} added while running (at most {MAX_ADDED_OBSTACLES})"
                )
            oid = world.add_obstacle(m["x"], m["y"], m.get("r"))
            world._added_by_command = added + 1
            return {"ok": True, "result": {"id": oid}}, None
        if cmd == "remove_obstacle":
            return {
                "ok": True,
                "result": {"id": world.remove_obstacle(m.get("id"), m.get("x"), m.get("y"))},
            }, None
        if cmd == "resize":
            if "w" not in m or "h" not in m:
                raise CommandError("resize needs w and h")
            return {"ok": True, "result": world.resize(m["w"], m["h"])}, None
        if cmd in (PAUSE, RESUME, STOP):
            return {"ok": True}, cmd
        raise CommandError(f"unknown command {cmd!r}")
    except CommandError as e:
        return {"ok": False, "error": str(e)}, None
