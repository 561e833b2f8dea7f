"""fleet.env beside its peers, every side timed alike (issue 33): one timing helper
(``time_steps``) that times ``step`` alone, actions prepared before each step's clock starts,
the same agent counts, interleaved pairs: PettingZoo steps against PettingZoo steps, and
fleet.env's array API (``step_arrays``) against MAgent2's engine under its wrapper. The peers
(MAgent2, RWARE) are the peers extra, VMAS the vmas extra (torch);
fleet.env needs the rl extra, its compiled scan the fast extra. ``fleet bench`` prints these
(lab/bench.py)."""

from __future__ import annotations

import gc
import statistics
import time
import types

import numpy as np

from fleet.rules import compiled as compiled_forms

__all__ = [
    "MAGENT2_MAPS",
    "VMAS_TEAM",
    "bench_env",
    "bench_magent2",
    "bench_magent2_arrays",
    "bench_rware",
    "bench_vmas",
    "env_versus",
    "env_versus_magent2",
    "time_steps",
]


def time_steps(env, actions_of, steps: int, count=len) -> dict:
    """The one timing helper every environment of a comparison goes through, so that both sides
    are timed alike: each step's actions are prepared before its clock starts
    (``actions_of(env, k)``: a dict of the agents alive, or a peer's own form, RWARE's tuple),
    and only ``env.step`` is timed. Returns
    agent-steps per second (the agents acting at each step, summed: ``count(actions)``, their
    number unless a peer's actions are batched, VMAS's) and the steps taken.

    The process's garbage is collected before the clock starts (``gc.collect``), so that no
    side pays for the full collections the other side's objects make due (what they cost
    fleet.env's figure when they fell inside its clock: docs/performance.md)."""
    gc.collect()
    clock, done, taken = 0.0, 0, 0
    for k in range(steps):
        if not env.agents:
            break
        acts = actions_of(env, k)  # outside the clock
        t0 = time.perf_counter()
        env.step(acts)
        clock += time.perf_counter() - t0  # only the step
        done += count(acts)
        taken += 1
    return {
        "agent_steps_per_s": round(done / clock) if clock > 0 else 0,
        "ticks": taken,
        "step_seconds": round(clock, 6),
    }


def bench_env(agents: int, steps: int, compiled_scan: bool = False, arrays: bool = False) -> dict | None:
    """fleet.env's ParallelEnv at the paper's density, random actions: agent-steps per second
    of ``step`` alone (``time_steps``; None without the rl extra); ``compiled``: with the
    compiled scan (world/kernel.py, the fast extra; None without it); ``arrays``: its array API,
    ``step_arrays`` (one action per agent in, arrays out: no dict per agent)."""
    try:
        from fleet.env import parallel_env  # lazy: an optional extra
    except ImportError:
        return None
    if compiled_scan and not compiled_forms.AVAILABLE:
        return None
    was = compiled_forms.enabled()
    compiled_forms.use(compiled_scan)  # (numba compiles or loads the loop at reset: outside the clock)
    try:
        scale = (agents / 25) ** 0.5
        e = parallel_env(
            agents=agents,
            obstacles=10 * agents,
            size=f"{round(1184 * scale)}x{round(761 * scale)}",
            max_cycles=10**9,
        )
        e.reset(seed=1)
        rows = np.random.default_rng(0).integers(0, 4, size=(steps, agents))
        if arrays:  # (its bound step_arrays in a namespace: no adapter inside the clock)
            bare = types.SimpleNamespace(agents=e.possible_agents, step=e.step_arrays)
            r = time_steps(bare, lambda env, k: rows[k], steps)
        else:
            names, rows = e.possible_agents, rows.tolist()
            r = time_steps(e, lambda env, k: dict(zip(names, rows[k])), steps)
    finally:
        compiled_forms.use(was)
    return {"agents": agents, **r, "ticks_per_s": round(r["ticks"] / r["step_seconds"], 1)}


#: MAgent2 battle_v4's map size for about this many agents (98 at 36, 968 at 114, 10,368 at 360).
MAGENT2_MAPS = {100: 36, 1000: 114, 10000: 360}


def bench_magent2(map_size: int = 112, steps: int = 60) -> dict | None:
    """MAgent2's battle_v4 (about 1,000 agents at map size 112) through the same PettingZoo API,
    random actions drawn before each step's clock starts, as fleet.env's are (``time_steps``):
    agent-steps per second of ``step`` alone (None where MAgent2 is not installed:
    pip install 'fleet[peers]')."""
    try:
        from magent2.environments import battle_v4  # lazy: an optional extra
    except ImportError:
        return None

    e = battle_v4.parallel_env(map_size=map_size)
    e.reset(seed=1)
    rng = np.random.default_rng(0)
    n0 = len(e.agents)
    r = time_steps(
        e, lambda env, k: {a: int(rng.integers(0, env.action_space(a).n)) for a in env.agents}, steps
    )
    return {"env": "battle_v4", "map_size": map_size, "agents": n0, **r}


def bench_magent2_arrays(map_size: int = 112, steps: int = 60) -> dict | None:
    """MAgent2's engine itself (battle_v4's ``GridWorld``, under its PettingZoo wrapper), the peer
    of fleet.env's ``step_arrays``: one step is what the wrapper asks of it, without the wrapper's
    dicts: each team's actions set (one flat int32 array of every agent's, drawn before the clock
    starts, cut by the teams' sizes as the wrapper cuts it), the step, each team's observations,
    rewards and alive flags, the dead cleared. Agent-steps per second of that alone
    (``time_steps``; None where MAgent2 is not installed)."""
    try:
        from magent2.environments import battle_v4  # lazy: an optional extra
    except ImportError:
        return None

    e = battle_v4.parallel_env(map_size=map_size)
    e.reset(seed=1)
    g, teams = e.unwrapped.env, e.unwrapped.handles
    n_actions = e.action_space(e.agents[0]).n
    n0 = sum(g.get_num(h) for h in teams)

    def step(acts):
        at = 0
        for h in teams:
            n = g.get_num(h)
            g.set_action(h, acts[at : at + n])
            at += n
        g.step()
        out = [(g.get_observation(h), g.get_reward(h), g.get_alive(h)) for h in teams]
        g.clear_dead()
        return out

    rng = np.random.default_rng(0)
    bare = types.SimpleNamespace(agents=range(n0), step=step)
    r = time_steps(
        bare,
        lambda env, k: rng.integers(0, n_actions, sum(g.get_num(h) for h in teams)).astype(np.int32),
        steps,
    )
    return {"env": "battle_v4 GridWorld", "map_size": map_size, "agents": n0, **r}


def bench_rware(agents: int = 10, steps: int = 200) -> dict | None:
    """RWARE (the multi-robot warehouse, rware 2) with ``agents`` robots, its own ``Warehouse``
    (no Gymnasium checker around it, as fleet.env is timed bare), random actions drawn before
    each step's clock starts (``time_steps``): agent-steps per second of ``step`` alone (None
    where RWARE is not installed: pip install 'fleet[peers]')."""
    try:
        from rware.warehouse import RewardType, Warehouse  # lazy: an optional extra
    except ImportError:
        return None
    rows = max(1, agents // 8)  # (a shelf row per 8 robots: the floor grows with the fleet)
    e = Warehouse(
        shelf_columns=5,
        column_height=8,
        shelf_rows=rows,
        n_agents=agents,
        msg_bits=0,
        sensor_range=1,
        request_queue_size=max(2, agents),
        max_inactivity_steps=None,
        max_steps=None,
        reward_type=RewardType.INDIVIDUAL,
    )
    e.reset(seed=1)
    acts = np.random.default_rng(0).integers(0, 5, size=(steps, agents)).tolist()
    bare = types.SimpleNamespace(
        agents=range(agents), step=e.step
    )  # (its step itself, no adapter in the clock)
    r = time_steps(bare, lambda env, k: tuple(acts[k]), steps)
    return {"env": "rware", "agents": agents, "shelf_rows": rows, **r}


#: VMAS's navigation scenario: agents per environment (its default team); a count of agents is
#: made of that many teams, each an environment of VMAS's batch.
VMAS_TEAM = 4


def bench_vmas(agents: int = 1000, steps: int = 30) -> dict | None:
    """VMAS (the vectorised multi-agent simulator, on the CPU, torch on one thread as fleet.env
    runs on one): its ``navigation`` scenario, teams of ``VMAS_TEAM`` agents, ``agents //
    VMAS_TEAM`` environments in one batch (VMAS's way to many agents: its collisions are checked
    within an environment), discrete actions drawn before each step's clock starts
    (``time_steps``; each agent's action a tensor of one per environment): agent-steps per second
    of ``step`` alone (None where VMAS is not installed: pip install 'fleet[vmas]', torch first)."""
    try:
        import torch  # lazy: an optional extra (VMAS needs torch)
        import vmas  # lazy: the vmas extra
    except ImportError:
        return None
    envs = max(1, agents // VMAS_TEAM)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        e = vmas.make_env(
            scenario="navigation",
            num_envs=envs,
            device="cpu",
            continuous_actions=False,
            n_agents=VMAS_TEAM,
            seed=1,
            max_steps=None,
        )
        e.reset()
        g = torch.Generator().manual_seed(0)
        n_actions = e.action_space[0].n
        acts = [
            [torch.randint(0, n_actions, (envs,), generator=g) for _ in range(VMAS_TEAM)]
            for _ in range(steps)
        ]
        bare = types.SimpleNamespace(
            agents=range(VMAS_TEAM * envs), step=e.step
        )  # (its bound step: no adapter)
        r = time_steps(bare, lambda env, k: acts[k], steps, count=lambda a: len(a) * envs)
    finally:
        torch.set_num_threads(threads)
    return {"env": "vmas navigation", "agents": VMAS_TEAM * envs, "environments": envs, **r}


def env_versus(
    peer, agents: int, pairs: int, steps: int, compiled: bool = False, arrays: bool = False
) -> dict | None:
    """fleet.env (``compiled``: with the compiled scan; ``arrays``: its array API) against a peer
    (``peer(agents, steps)``: its ``time_steps`` figures and the agent count it ran) at about
    ``agents`` agents, timed alike, in ``pairs`` interleaved pairs: the ratio's median and range
    (None without the peer)."""
    ratios, ours, theirs = [], [], []
    for _ in range(pairs):
        m = peer(agents, steps)
        if m is None:
            return None
        e = bench_env(m["agents"], steps, compiled, arrays)  # (the same agent count as the peer's gives)
        if e is None:
            return None
        ours.append(e["agent_steps_per_s"])
        theirs.append(m["agent_steps_per_s"])
        ratios.append(e["agent_steps_per_s"] / m["agent_steps_per_s"])
    return {
        "agents": m["agents"],
        "fleet": ours,
        "peer": theirs,
        "ratio": round(statistics.median(ratios), 3),
        "range": [round(min(ratios), 3), round(max(ratios), 3)],
    }


def env_versus_magent2(
    agents: int, pairs: int, steps: int, compiled: bool = False, arrays: bool = False
) -> dict | None:
    """fleet.env against MAgent2 at about ``agents`` agents (``MAGENT2_MAPS``), timed alike: their
    PettingZoo steps, or (``arrays``) fleet.env's ``step_arrays`` against MAgent2's engine."""
    peer = bench_magent2_arrays if arrays else bench_magent2
    v = env_versus(lambda n, k: peer(MAGENT2_MAPS[n], k), agents, pairs, steps, compiled, arrays)
    if v is not None:
        v["magent2"] = v.pop("peer")
    return v
