"""The run's final summary (docs: ../shared/interface.md) and its digest. Pure."""

from __future__ import annotations

import hashlib

__all__ = [
    "JAM_KEYS",
    "SUMMARY_KEYS",
    "build_summary",
    "negotiation_figures",
    "run_digest",
]

#: Keys every summary has, in the order they are printed.
SUMMARY_KEYS = (
    "run",
    "approach",
    "agents",
    "obstacles",
    "ticks",
    "sim_seconds",
    "wall_seconds",
    "collisions",
    "collision_events",
    "leaves",
    "distance",
    "collisions_per_distance",
    "deadline_misses",
    "processes",
    "rss_mb",
    "digest",
)


#: The summary's contact and jam figures (after ``agent_collisions``; 0 under contact "pass"
#: but the stuck carts'): cart-steps blocked, stuck cart-seconds, deadlocks, deadlocked
#: cart-seconds.
JAM_KEYS = ("contacts", "stuck_seconds", "deadlocks", "deadlocked_seconds")


def run_digest(world_digest: bytes, q_digests: dict[int, bytes]) -> str:
    """SHA-256 over the world's state and every learner's Q-table, in agent-id order."""
    h = hashlib.sha256(b"fleet-digest-v1")
    h.update(world_digest)
    for aid in sorted(q_digests):
        h.update(aid.to_bytes(8, "little"))
        h.update(q_digests[aid])
    return h.hexdigest()


def negotiation_figures(sent: int, heard: int, yields: int, agent_ticks: float) -> dict:
    """What negotiation cost and did: intents sent and heard, yields, and messages (sent and
    heard) per agent per tick."""
    return {
        "intents_sent": int(sent),
        "intents_heard": int(heard),
        "yields": int(yields),
        "messages_per_agent_tick": round((sent + heard) / agent_ticks, 4) if agent_ticks else 0.0,
    }


def build_summary(
    *,
    run: str,
    approach: str,
    agents: int,
    obstacles: int,
    border_obstacles: int,
    ticks: int,
    tick_rate: float,
    wall: float,
    totals: dict,
    deadline_misses: int,
    processes: int,
    rss_mb: dict,
    digest: str | None,
    transport: str,
    clock: str,
    seed: int,
    out: str,
    **extra,
) -> dict:
    """The final summary, the same for both transports: the interface's keys (SUMMARY_KEYS)
    first, then fleet's own, then ``extra`` (transport-specific figures)."""
    summary = {
        "run": run,
        "approach": approach,
        "agents": agents,
        "obstacles": obstacles,
        "ticks": ticks,
        "sim_seconds": round(ticks / tick_rate, 6),
        "wall_seconds": round(wall, 3),
        **{
            k: totals[k]
            for k in ("collisions", "collision_events", "leaves", "distance", "collisions_per_distance")
        },
        "deadline_misses": deadline_misses,
        "processes": processes,
        "rss_mb": rss_mb,
        "digest": digest,
        "transport": transport,
        "clock": clock,
        "seed": seed,
        "ticks_per_second": round(ticks / wall, 1) if wall > 0 else None,
        "decisions": totals["decisions"],
        "mean_reward": totals["mean_reward"],
        "negative_rewards": totals["negative_rewards"],
        "agent_seconds": totals["agent_seconds"],
        "collisions_per_agent_second": totals["collisions_per_agent_second"],
        "obstacle_collisions": totals["obstacle_collisions"],
        "agent_collisions": totals["agent_collisions"],
        # contact and jams (fleet.world.jams; docs/formats.md, "Contacts, stuck carts and deadlocks")
        **{k: totals[k] for k in JAM_KEYS},
        "border_obstacles": border_obstacles,
        **extra,
        "out": out,
    }
    return summary
