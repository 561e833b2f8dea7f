"""The cost of contact physics per tick (world/contact.py) at the paper's density, beside the
world's own tick (sense and step, ``contact = "pass"``) on the same machine:
python scripts/bench_contact.py [--ticks N] [--sizes 25,1000,2000].

Each size is a World at lab/bench.py's ``paper_density`` (10 obstacles per cart, the paper's
1184 x 761 px per 25 carts); the Contact holds its random obstacles and a solid border of the
border's discs' radius. Its carts start where the world placed them and keep going, one in ten
turning each tick and every blocked one turning, so that crowds form and dissolve. The two
ticks are timed in alternation (interleaved), their medians and least times printed, the ratio
(world + settle) / world of the medians; nothing is asserted."""

import argparse
import statistics
import sys
import time

import numpy as np

from fleet.lab.bench import paper_density
from fleet.wire.actions import KEEP_GOING, TURN_LEFT, TURN_RIGHT
from fleet.wire.arith import turn_table
from fleet.wire.world_config import WorldConfig, parse_size
from fleet.world.contact import Contact
from fleet.world.sim import World


def world_of(n: int, seed: int) -> World:
    """The world of ``n`` carts at the paper's density (``paper_density``'s options)."""
    opts = paper_density(n)
    width, height = parse_size(opts[opts.index("--size") + 1])
    cfg = WorldConfig(width=width, height=height, n_obstacles=10 * n, n_agents=n, seed=seed)
    return World(cfg)


def bench(n: int, ticks: int, seed: int) -> dict:
    """Per-tick medians (us) of the world's tick and of Contact.settle, for ``n`` carts."""
    world = world_of(n, seed)
    cfg = world.config
    t0 = time.perf_counter()
    keep = ~world.obs_border
    contact = Contact(
        cfg.agent_size / 2,
        world.width,
        world.height,
        world.obs_xy[keep],
        world.obs_r[keep],
        border=cfg.obstacle_radius,
    )
    build = time.perf_counter() - t0
    cos, sin = (np.array(v) for v in turn_table(world.directions))
    rng = np.random.default_rng(seed)
    p = world.pos.copy()
    h = world.turns.copy()
    assert not contact.static_overlaps(p).any() and not len(contact.overlaps(p)[0])
    world_us, settle_us, blocked = [], [], 0
    for _ in range(ticks):
        acts = rng.choice([KEEP_GOING, TURN_LEFT, TURN_RIGHT], len(world.ids), p=[0.8, 0.1, 0.1])
        t0 = time.perf_counter()
        world.sense()
        world.step(acts)
        world_us.append((time.perf_counter() - t0) * 1e6)
        e = p + cfg.speed * np.column_stack([cos[h], sin[h]])
        t0 = time.perf_counter()
        got = contact.resolve(p, e)
        settle_us.append((time.perf_counter() - t0) * 1e6)
        p = got.positions(p, e)
        blocked += int(got.blocked.sum())
        turn = rng.choice([-1, 0, 1], n, p=[0.1, 0.8, 0.1])
        turn[got.blocked] = rng.choice([-3, 3], int(got.blocked.sum()))
        h = (h + turn) % world.directions
    assert not contact.static_overlaps(p).any() and not len(contact.overlaps(p)[0])
    return {
        "carts": n,
        "obstacles": int(keep.sum()),
        "size": f"{world.width:g}x{world.height:g}",
        "build_ms": build * 1e3,
        "world_us": statistics.median(world_us),
        "settle_us": statistics.median(settle_us),
        "world_min": min(world_us),
        "settle_min": min(settle_us),
        "blocked": blocked / ticks,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=400)
    ap.add_argument("--sizes", default="25,1000,2000")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    print("per tick, in microseconds: the median (and the least) of the ticks")
    print(
        f"{'carts':>6} {'obstacles':>9} {'world px':>11} {'index ms':>8} {'world tick':>14} "
        f"{'settle':>12} {'ratio':>5} {'blocked/tick':>12}"
    )
    for n in (int(s) for s in args.sizes.split(",")):
        r = bench(n, args.ticks, args.seed)
        ratio = (r["world_us"] + r["settle_us"]) / r["world_us"]
        world = f"{r['world_us']:.0f} ({r['world_min']:.0f})"
        settle = f"{r['settle_us']:.0f} ({r['settle_min']:.0f})"
        print(
            f"{r['carts']:>6} {r['obstacles']:>9} {r['size']:>11} {r['build_ms']:>8.1f} {world:>14} "
            f"{settle:>12} {ratio:>5.2f} {r['blocked']:>12.1f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
