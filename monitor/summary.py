"""The run's final summary (docs: ../shared/interface.md) and its digest. Pure."""

from __future__ import annotations

import hashlib

from world.protocol import peak_rss_mb  # noqa: F401  (re-exported: every process measures the same way)

#: Keys every summary has, in the order they are printed.
SUMMARY_KEYS = (
    "run", "approach", "agents", "obstacles", "ticks", "sim_seconds", "wall_seconds",
    "collisions", "collision_events", "leaves", "distance", "collisions_per_distance",
    "deadline_misses", "processes", "rss_mb", "digest",
)


def run_digest(world_digest: bytes, q_digests: dict[int, bytes]) -> str:
    """SHA-256 over the world's state and every learner's Q-table, in agent-id order."""
    h = hashlib.sha256(b"fleet-digest-v1")
    h.update(world_digest)
    for aid in sorted(q_digests):
        h.update(aid.to_bytes(8, "little"))
        h.update(q_digests[aid])
    return h.hexdigest()
