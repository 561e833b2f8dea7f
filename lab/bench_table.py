"""What `fleet bench` prints and draws: the figures as a table, the step-time plot, the machine."""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

from fleet.lab.plots import pyplot

__all__ = ["machine_info", "plot_step_times", "table"]


def machine_info() -> dict:
    """The machine a bench ran on: its CPUs, architecture, Python and the date."""
    return {
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d"),
    }


def plot_step_times(rows: list[dict], path: Path) -> None:
    """The world's step time against its size (``rows``: the bench's ``world_step_ms``), on log
    axes beside a line linear in agents, written to ``path`` (nothing without matplotlib)."""
    plt = pyplot()
    if plt is None:
        return
    f, ax = plt.subplots(figsize=(6, 4))
    xs = [r["agents"] for r in rows]
    ax.plot(xs, [r["step_ms"] for r in rows], "o-", label="world step (sense + step)")
    ax.plot(xs, [rows[0]["step_ms"] * x / xs[0] for x in xs], "k:", label="linear in agents")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("agents (obstacles = 10 x agents, area scaled: constant density)")
    ax.set_ylabel("ms per tick")
    ax.set_title("World step time as the world grows")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)


def table(res: dict) -> str:
    z, i = res["zenoh_lockstep"], res["inproc_lockstep"]
    e = res.get("echo_lockstep") or {}
    rows = [
        ("in-process lockstep, 25 agents / 250 obstacles (ticks/s)", i["ticks_per_s"]),
        ("zenoh lockstep, 25 agent processes (ticks/s)", z["ticks_per_s"]),
        ("  ratio to in-process", z["ratio_to_inproc"]),
        ("echo floor, lockstep 25 agents (ticks/s)", e.get("ticks_per_s")),
        ("  zenoh lockstep / echo floor", z["ratio_to_echo"]),
    ]
    for r in res["realtime"]:
        lat = r["latency_ms"] or {}
        n = r["agents"]
        rows += [
            (
                f"realtime 125 Hz, {n} agents: deadline misses",
                f"{r['deadline_misses']} ({100 * r['miss_rate']:.3f}%)",
            ),
            ("  sense to last action, p50 / p99 (ms)", f"{lat.get('p50')} / {lat.get('p99')}"),
            (
                "  echo floor: ticks over 8 ms, all acts p99 (ms)",
                f"{r.get('echo_over_8ms_ticks')}, {r.get('echo_all_acts_ms_p99')}",
            ),
        ]
    if "largest_realtime_fleet" in res:
        rows.append(
            ("largest fleet holding 125 Hz with <= 1% misses", res["largest_realtime_fleet"]["agents"])
        )
    for w in res["world_step_ms"]:
        rows.append((f"world step, {w['agents']} agents / {w['obstacles']} obstacles (ms)", w["step_ms"]))
    if "hosts_lockstep" in res:
        r = res["hosts_realtime"]
        for h in res["hosts_lockstep"]:
            rows += [
                (f"zenoh lockstep, 25 agents on {h['hosts']} learner host(s) (ticks/s)", h["ticks_per_s"]),
                (
                    "  / echo floor; same digest as 1 per process",
                    f"{h['ratio_to_echo']}; {h['digest_equal']}",
                ),
            ]
        rows += [
            (
                f"realtime 125 Hz, {r['agents']} agents on {r['hosts']} hosts: misses",
                f"{r['deadline_misses']} ({100 * r['miss_rate']:.3f}%)",
            ),
            (
                "  sense to last action, p50 / p99 (ms)",
                f"{(r['latency_ms'] or {}).get('p50')} / {(r['latency_ms'] or {}).get('p99')}",
            ),
            ("  peak RSS MiB of a learner host", r["rss_mb"]["agent_max"]),
        ]
    if "hosts_realtime_2000" in res:
        h = res["hosts_realtime_2000"]
        rows.append(
            (
                f"realtime 125 Hz, 2,000 agents on 2 hosts ({h['scan']} scan), {len(h['runs'])} x "
                f"{h['seconds']:g} s: "
                "misses (ticks/s)",
                ", ".join(f"{100 * r['miss_rate']:.2f}% ({r['ticks_per_s']})" for r in h["runs"])
                + (" - met" if h["met"] else " - not met"),
            )
        )
    if "hall_hosts_realtime" in res:
        h = res["hall_hosts_realtime"]
        for name, r in (("the baggage hall", h["hall"]), ("the paper's world", h["paper_world"])):
            rows.append(
                (
                    f"realtime 125 Hz, {name}, {h['carts']} carts on {h['hosts']} hosts: misses",
                    f"{r['deadline_misses']} ({100 * r['miss_rate']:.3f}%)"
                    + (f", {r['bags_per_hour']} bags/h" if "bags_per_hour" in r else ""),
                )
            )
    for r in res.get("env_parallel") or []:
        rows.append((f"fleet.env ParallelEnv, {r['agents']} agents (agent-steps/s)", r["agent_steps_per_s"]))
    if res.get("magent2"):
        m = res["magent2"]
        rows.append((f"MAgent2 battle_v4, {m['agents']} agents (agent-steps/s)", m["agent_steps_per_s"]))
        for key, how in (("env_vs_magent2_fair", ""), ("env_vs_magent2_compiled", " (compiled scan)")):
            for v in res.get(key) or []:
                rows.append(
                    (
                        f"  fleet.env{how} / MAgent2 at {v['agents']} agents, step alone, median of "
                        f"{len(v['fleet'])} pairs",
                        f"{v['ratio']} ({v['range'][0]}-{v['range'][1]})",
                    )
                )
        for v in res.get("env_arrays_vs_magent2_engine") or []:
            how = " (compiled scan)" if v["compiled"] else ""
            rows.append(
                (
                    f"  fleet.env step_arrays{how} / MAgent2's engine at {v['agents']} agents, median of "
                    f"{len(v['fleet'])} pairs",
                    f"{v['ratio']} ({v['range'][0]}-{v['range'][1]})",
                )
            )
    for v in res.get("env_vs_rware") or []:
        rows.append(
            (
                f"fleet.env / RWARE at {v['agents']} robots, step alone, median of {len(v['fleet'])} pairs",
                f"{v['ratio']} ({v['range'][0]}-{v['range'][1]})",
            )
        )
    for v in res.get("env_vs_vmas") or []:
        rows.append(
            (
                f"fleet.env / VMAS (CPU) at {v['agents']} agents, step alone, median of "
                f"{len(v['fleet'])} pairs",
                f"{v['ratio']} ({v['range'][0]}-{v['range'][1]})",
            )
        )
    rec = res.get("recording")
    if rec:
        zr, ir, rr, sz = (
            rec["zenoh_lockstep_ticks_per_s"],
            rec["inproc_lockstep_ticks_per_s"],
            rec["realtime_25_misses"],
            rec["size_300s_25_agents"],
        )
        rows += [
            (
                "--record: zenoh lockstep ticks/s, median ratio with / without (pairs)",
                f"x{zr['ratio']} ({zr['with']} / {zr['without']})",
            ),
            (
                "--record: in-process lockstep ticks/s, median ratio with / without",
                f"x{ir['ratio']} ({len(ir['with'])} pairs)",
            ),
            (
                f"--record: realtime 25 agents, misses in {rr['ticks']} ticks with / without",
                f"{rr['with']} / {rr['without']}",
            ),
            (f"--record: 300 s of 25 agents ({sz['source']}), MB", sz["mb"]),
        ]
    sc = res.get("scale")
    if sc:
        a, b = sc["inproc_25"], sc["inproc_1000"]
        rows += [
            (
                "scale: in-process 25 agents, batch / scalar learners (median of pairs)",
                f"x{a['ratio']} ({a['batch']} / {a['scalar']} ticks/s)",
            ),
            (
                "scale: in-process 1,000 agents / 10,000 obstacles, batch / scalar",
                f"x{b['ratio']} ({b['batch']} / {b['scalar']} ticks/s; same digest {b['digest_equal']})",
            ),
            ("scale: build 1,000 agents among 2,500 obstacles (s)", sc["build_1000_2500_s"]),
            (
                "scale: an impossible density refused in (s; the CLI, interpreter included)",
                f"{sc['refused']['seconds']}; {sc['refused']['cli_seconds']} (exit "
                f"{sc['refused']['cli_exit']})",
            ),
            (
                f"scale: in-process {sc['inproc_big']['agents']} agents (ticks/s; world peak RSS MiB)",
                f"{sc['inproc_big']['ticks_per_s']}; {sc['inproc_big']['world_rss_mb']}",
            ),
        ]
        if "largest_realtime_on_hosts" in sc:
            lr = sc["largest_realtime_on_hosts"]
            probes = ", ".join(f"{t['agents']}: {100 * t['miss_rate']:.2f}%" for t in lr["tried"])
            rows.append(
                (
                    "scale: largest realtime fleet on 2 learner hosts with <= 1% misses (30 s probes)",
                    f"{lr['agents']} ({probes})",
                )
            )
        if "hosts_big" in sc:
            hb = sc["hosts_big"]
            rows.append(
                (
                    f"scale: zenoh lockstep {hb['agents']} agents on {hb['hosts']} hosts "
                    "(ticks/s; same digest)",
                    f"{hb['ticks_per_s']}; {hb['digest_equal']}",
                )
            )
    if res.get("hosts_lockstep") and "ratio_to_inproc" in res["hosts_lockstep"][-1]:
        rows.append(
            ("zenoh lockstep, 25 agents on 1 host / in-process", res["hosts_lockstep"][-1]["ratio_to_inproc"])
        )
    ct = res.get("contact")
    if ct:
        for c in ct["pairs"]:
            rows.append(
                (
                    f"contact: block / pass time a tick, {c['agents']} agents in process (median of pairs)",
                    f"{c['block_cost']}x ({len(c['pass_ticks_per_s'])} pairs)",
                )
            )
        h = ct["hosts_realtime"]
        rows.append(
            (
                f"contact: realtime under block, {h['agents']} agents on {h['hosts']} hosts "
                f"({h['scan']} scan; missed, bound 1%)",
                f"{100 * h['miss_rate']:.2f}% ({'met' if h['met'] else 'NOT met'})",
            )
        )
    vb = res.get("versus_baseline")
    if vb:
        base = vb["baseline"]
        for name, r in vb.items():
            if name == "baseline":
                continue
            rows.append(
                (
                    f"{r.get('label', name)}: this build / baseline {base['version']} at {base['path']} "
                    "(median of pairs)",
                    f"{r['ratio']}x ({len(r['this'])} pairs; same digest: {r['digest_equal']})",
                )
            )
    rss = res["rss_mb"]
    rows.append(
        (
            "peak RSS MiB: world / monitor / agent (max)",
            f"{rss['world']} / {rss['monitor']} / {rss['agent_max']}",
        )
    )
    rows.append((f"busiest key {z['busiest_key']} (msg/s)", z["busiest_key_msgs_per_s"]))
    width = max(len(label) for label, _ in rows) + 2
    return "\n".join(f"{label:{width}}{value}" for label, value in rows)
