"""A world's snapshot as a page may draw it: ``check_snapshot`` (agents and obstacles) and
``check_cargo`` (a scenario's stations, tasks and bags), the checks past the message's schema
(``fleet.wire.messages``). The live view (``fleet.monitor.view``) and the recording reader
(``fleet.recording``) pass a snapshot to the page only once it passed here. Stdlib only."""

from __future__ import annotations

import math
import re

__all__ = ["check_cargo", "check_snapshot"]

_COLOUR = re.compile(r"^#[0-9a-f]{6}$")
_AGENT_LISTS = ("id", "xy", "colour", "heading", "waiting", "colliding")
_OBSTACLE_LISTS = ("id", "xy", "r", "border")


def check_snapshot(snap: dict) -> None:
    """ValueError unless a snapshot is what a world sends: equal-length lists of agents and
    obstacles, finite positions, ids, colours as #rrggbb. The page draws only what passed here
    (and puts none of it into HTML)."""
    size, agents, obs = snap["size"], snap["agents"], snap["obstacles"]
    if len(size) != 2 or not all(0 < v <= 1e6 for v in size):
        raise ValueError("bad size")
    for part, names in ((agents, _AGENT_LISTS), (obs, _OBSTACLE_LISTS)):
        lists = [part[k] for k in names]
        if not all(isinstance(v, list) for v in lists) or len({len(v) for v in lists}) != 1:
            raise ValueError("lists of different lengths")
        for name in ("action", "reward", "misses", "jam"):
            if (
                part is agents
                and name in part
                and (not isinstance(part[name], list) or len(part[name]) != len(lists[0]))
            ):
                raise ValueError(f"bad {name}")
    for part in (agents, obs):
        if not all(type(a) is int for a in part["id"]):
            raise ValueError("bad id")
        for xy in part["xy"]:
            if len(xy) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in xy):
                raise ValueError("bad position")
    if not all(isinstance(c, str) and _COLOUR.match(c) for c in agents["colour"]):
        raise ValueError("bad colour")
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (*agents["heading"], *obs["r"])):
        raise ValueError("bad number")
    if "jam" in agents and not all(type(v) is int and 0 <= v <= 2 for v in agents["jam"]):
        raise ValueError("bad jam")
    if "cargo" in snap:
        check_cargo(snap["cargo"], len(agents["id"]))


def check_cargo(c: dict, n_agents: int) -> None:
    """ValueError unless a snapshot's ``cargo`` is what a world sends (fleet.baggage.cargo.view):
    stations with names as a scenario gives them (1-64 printable characters; the page draws
    them on its canvas, never into HTML), roles, finite places and radii, waiting counts;
    a task per agent; counts of bags."""
    st = c["stations"]
    lists = [st[k] for k in ("name", "role", "xy", "r", "waiting")]
    if (
        not all(isinstance(v, list) for v in lists)
        or len({len(v) for v in lists}) != 1
        or len(st["name"]) > 4096
    ):
        raise ValueError("bad stations")
    if not all(isinstance(n, str) and 0 < len(n) <= 64 and n.isprintable() for n in st["name"]) or not all(
        r in ("pickup", "dropoff") for r in st["role"]
    ):
        raise ValueError("bad station")
    for xy in st["xy"]:
        if (
            not isinstance(xy, list)
            or len(xy) != 2
            or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in xy)
        ):
            raise ValueError("bad station position")
    if not all(isinstance(v, (int, float)) and math.isfinite(v) and v > 0 for v in st["r"]) or not all(
        type(v) is int and v >= 0 for v in st["waiting"]
    ):
        raise ValueError("bad station figure")
    if (
        not isinstance(c["task"], list)
        or len(c["task"]) != n_agents
        or not all(t in (0, 1, 2) and type(t) is int for t in c["task"])
    ):
        raise ValueError("bad tasks")
    if not all(type(c[k]) is int and c[k] >= 0 for k in ("bags", "delivered")):
        raise ValueError("bad bag counts")
