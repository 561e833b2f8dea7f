"""`fleet replay` and `fleet video`: a recorded run (``<out>/run.mcap``) watched again.

`fleet replay RUN_DIR` serves the dashboard in replay mode (``recording/replay.py`` over the same
``Dashboard``); `fleet video RUN_DIR --out run.mp4` draws the world view frame by frame with
numpy (``world/render.py``, the environments' renderer) and encodes it with the ffmpeg the
``imageio-ffmpeg`` wheel ships (the video extra).
"""

from __future__ import annotations

import bisect
import math
import secrets
import sys
import threading
from collections import deque
from pathlib import Path

import numpy as np

from fleet.monitor.dashboard import Dashboard
from fleet.recording import Recording, open_recording
from fleet.recording.replay import ReplayView
from fleet.run.options import check_output_file
from fleet.wire.errors import ConfigError
from fleet.world.render import Heat, draw_agents, draw_obstacles, draw_stations, draw_text

__all__ = [
    "MAX_FRAMES",
    "between",
    "frame_ticks",
    "heat_image",
    "make_video",
    "serve_replay",
]


def _say(msg: str) -> None:
    sys.stderr.write(f"fleet: {msg}\n")
    sys.stderr.flush()


def serve_replay(
    run_dir: Path,
    stop: threading.Event,
    port: int = 0,
    host: str = "127.0.0.1",
    token: str | None = None,
    read_only: bool = False,
    on_ready=None,
) -> None:
    """Serve the dashboard over ``run_dir``'s recording until ``stop`` is set."""

    rec = open_recording(run_dir, say=_say)
    view = ReplayView(rec)
    token = token or (None if read_only else secrets.token_urlsafe(18))
    dash = Dashboard(
        view.frame,
        view.command,
        view.qtable,
        host=host,
        port=port,
        token=token,
        read_only=read_only,
        mode="replay",
    )
    url = dash.start()
    try:
        _say(
            f"replaying {run_dir} ({rec.duration:.1f} simulated seconds, {len(rec.snapshot_ticks)} frames, "
            f"{len(rec.checkpoints)} agents' checkpoints) at {url}"
        )
        if on_ready is not None:
            on_ready(url)
        while not stop.wait(0.5):
            pass
    finally:
        dash.stop()
        rec.close()


#: The most frames one video holds (11 hours at 25 fps): past it, --from/--to say which part.
MAX_FRAMES = 1_000_000


def frame_ticks(rec: Recording, fps: float, start: float, end: float) -> list[int]:
    """The tick each video frame shows: frames at ``start + i / fps`` for ``(end - start) * fps``
    frames, each the world as of that simulated time."""
    n = int(round((end - start) * fps))
    return [int(math.floor((start + i / fps) * rec.tick_rate + 1e-9)) for i in range(n)]


def between(a: dict, b: dict, f: float) -> dict:
    """The agents of snapshot ``a`` moved a share ``f`` (0-1) of the way to snapshot ``b``: each
    agent in both, unless it jumped (a respawn), at the interpolated position and heading (the
    shorter way round). The video's frames between two snapshots are drawn from it."""
    if f <= 0.0 or b is None:
        return a["agents"]
    ag, bg = a["agents"], b["agents"]
    at = {aid: k for k, aid in enumerate(bg["id"])}
    xy, heading = list(ag["xy"]), list(ag["heading"])
    for k, aid in enumerate(ag["id"]):
        j = at.get(aid)
        if j is None:
            continue
        (x0, y0), (x1, y1) = ag["xy"][k], bg["xy"][j]
        if (x1 - x0) * (x1 - x0) + (y1 - y0) * (y1 - y0) > 2500.0:  # more than 50 px: a respawn, not a move
            continue
        xy[k] = [x0 + (x1 - x0) * f, y0 + (y1 - y0) * f]
        d = (bg["heading"][j] - ag["heading"][k] + 180.0) % 360.0 - 180.0
        heading[k] = ag["heading"][k] + d * f
    return {**ag, "xy": xy, "heading": heading}


def make_video(
    run_dir: Path,
    out: Path,
    fps: float = 25.0,
    start: float | None = None,
    end: float | None = None,
    scale: float = 1.0,
    progress: bool = True,
    heatmap: bool = False,
) -> dict:
    """Write ``out`` (an .mp4, H.264): the world view of the recording from ``start`` to ``end``
    simulated seconds at ``fps`` frames per simulated second; a scenario's stations and the bags
    delivered so far; the contacts, stuck cart-seconds and deadlocks so far (under contact block,
    in a scenario's world, or if any), stuck carts outlined orange and deadlocked ones purple; and
    with ``heatmap`` where carts collided and waited (the dashboard's).
    Returns what was written."""

    try:
        import imageio_ffmpeg  # lazy: an optional extra
    except ImportError:
        raise ConfigError("fleet video needs the video extra: pip install 'fleet[video]'") from None
    if not (math.isfinite(fps) and 1 <= fps <= 240):
        raise ConfigError(f"--fps must be 1 to 240, got {fps:g}")
    if not (math.isfinite(scale) and 0.05 <= scale <= 4):
        raise ConfigError(f"--scale must be 0.05 to 4, got {scale:g}")
    out = Path(out)
    check_output_file(out, "--out")
    rec = open_recording(run_dir, say=_say)
    try:
        start = 0.0 if start is None else start
        end = rec.duration if end is None else end
        if not (math.isfinite(start) and math.isfinite(end)) or start < 0 or end <= start:
            raise ConfigError(f"--from {start:g} --to {end:g}: need 0 <= from < to")
        if end > rec.duration + 1e-9:
            raise ConfigError(f"--to {end:g} is past the recording's end ({rec.duration:.1f} s)")
        if (end - start) * fps > MAX_FRAMES:
            raise ConfigError(
                f"--from {start:g} --to {end:g} at {fps:g} fps is {(end - start) * fps:,.0f} frames, "
                f"more than a video holds ({MAX_FRAMES:,}): choose a part with --from and --to"
            )
        ticks = frame_ticks(rec, fps, start, end)
        if not ticks:
            raise ConfigError(f"--from {start:g} --to {end:g} at {fps:g} fps is no frame")
        world_cfg = (rec.config or {}).get("world") or {}
        agent_size = float(world_cfg.get("agent_size", 10.0))
        # the jams' line: under contact block, in a scenario's world, or where the events say any
        jams = (
            world_cfg.get("contact") == "block"
            or bool(world_cfg.get("scenario"))
            or any(rec.totals_at(rec.last_tick)[k] for k in ("contacts", "stuck_seconds", "deadlocks"))
        )
        first_snap = rec.snapshot_at(ticks[0])
        if first_snap is None:
            raise ConfigError(f"{run_dir}: the recording holds no snapshot of the world")
        w, h = (max(2, int(round(v * scale))) for v in first_snap["size"])
        w, h = w + w % 2, h + h % 2  # H.264 in yuv420p wants even sides
        out.parent.mkdir(parents=True, exist_ok=True)
        writer = imageio_ffmpeg.write_frames(
            str(out),
            (w, h),
            fps=fps,
            codec="libx264",
            macro_block_size=2,
            pix_fmt_out="yuv420p",
            quality=7,
            ffmpeg_log_level="error",
        )
        writer.send(None)
        background, bg_key = None, None
        trails: dict[int, deque] = {}
        heat = Heat(first_snap["size"]) if heatmap else None
        snap_ticks = rec.snapshot_ticks
        loaded: dict[int, dict] = {}
        shown = None
        done = 0
        try:
            for k, tick in enumerate(ticks):
                i = max(0, bisect.bisect_right(snap_ticks, tick) - 1)
                st = snap_ticks[i]
                st1 = snap_ticks[i + 1] if i + 1 < len(snap_ticks) else None
                if st not in loaded or (
                    st1 is not None and st1 not in loaded
                ):  # the next stretch, read together
                    loaded = dict(rec.snapshots(st, snap_ticks[min(i + 200, len(snap_ticks) - 1)]))
                snap = loaded.get(st) or first_snap
                if st != shown:  # a trail point (and the heatmap's count) per snapshot shown
                    for aid, xy in zip(snap["agents"]["id"], snap["agents"]["xy"]):
                        trails.setdefault(aid, deque(maxlen=40)).append(xy)
                    if heat is not None:
                        heat.count(snap["agents"])
                    shown = st
                obs = snap["obstacles"]
                key = (len(obs["id"]), obs["id"][-1] if obs["id"] else -1, *snap["size"])
                if key != bg_key:
                    bg_key, background = key, _fit(draw_obstacles(snap["size"], obs, scale), w, h)
                    if snap.get("cargo"):
                        draw_stations(background, snap["cargo"], scale)
                img = background.copy()
                if heat is not None:
                    heat.draw(img, scale)
                f = (tick - st) / (st1 - st) if st1 is not None and st1 > st and tick > st else 0.0
                agents = between(snap, loaded.get(st1) if st1 is not None else None, f)
                draw_agents(img, agents, scale, {a: list(t) for a, t in trails.items()}, agent_size)
                px = max(1, int(round(2 * scale)))
                draw_text(img, f"t={tick / rec.tick_rate:.2f}s", 6, 6, px=px)
                line = 1
                if snap.get("cargo"):
                    c = snap["cargo"]
                    draw_text(img, f"b {c.get('delivered', 0)}/{c.get('bags', 0)}", 6, 6 + 9 * px, px=px)
                    line += 1
                if jams:  # contacts, stuck cart-seconds and deadlocks so far
                    tot = rec.totals_at(tick)
                    text = f"blk {tot['contacts']} stk {tot['stuck_seconds']:.0f}s dl {tot['deadlocks']}"
                    draw_text(img, text, 6, 6 + 9 * px * line, px=px)
                writer.send(img.tobytes())
                done = k + 1
                if progress and (k % max(1, int(fps) * 10) == 0 or k == len(ticks) - 1):
                    _say(
                        f"video: frame {k + 1} of {len(ticks)} ({100 * (k + 1) / len(ticks):.0f}%), "
                        f"t = {tick / rec.tick_rate:.1f} s"
                    )
        finally:
            writer.close()
    finally:
        rec.close()
    return {
        "path": str(out),
        "frames": done,
        "fps": fps,
        "from": start,
        "to": end,
        "size": [w, h],
        "bytes": out.stat().st_size,
    }


def heat_image(run_dir: Path, scale: float = 1.0) -> np.ndarray:
    """The layout of a recorded run (obstacles, walls, stations) with its heatmap over the whole
    recording: where carts collided (red) and waited (blue), counted at every snapshot, as
    ``fleet video --heatmap`` counts them. An RGB image (h, w, 3), uint8."""
    rec = open_recording(run_dir, say=_say)
    try:
        ticks = rec.snapshot_ticks
        if not ticks:
            raise ConfigError(f"{run_dir}: the recording holds no snapshot of the world")
        first = rec.snapshot_at(ticks[0])
        heat = Heat(first["size"])
        for lo in range(
            0, len(ticks), 200
        ):  # (a stretch at a time: a long run's snapshots do not all sit in memory)
            for _, snap in rec.snapshots(ticks[lo], ticks[min(lo + 199, len(ticks) - 1)]):
                heat.count(snap["agents"])
        img = draw_obstacles(first["size"], first["obstacles"], scale)
        if first.get("cargo"):
            draw_stations(img, first["cargo"], scale)
        heat.draw(img, scale)
        return img
    finally:
        rec.close()


def _fit(img, w: int, h: int):
    """``img`` padded (white) or cut to w x h."""

    out = np.full((h, w, 3), 255, dtype=np.uint8)
    hh, ww = min(h, img.shape[0]), min(w, img.shape[1])
    out[:hh, :ww] = img[:hh, :ww]
    return out
