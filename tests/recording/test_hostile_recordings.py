"""Hostile recordings (tests/recording/hostile.py) are refused in one line, quickly, in bounded
memory: by the reader (unit), and by `fleet replay` and `fleet video` (processes)."""

import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("mcap", reason="the record extra is not installed (pip install 'fleet[record]')")

sys.path.insert(0, str(Path(__file__).parent))
from hostile import HOSTILE, SKIPPED, sane_start, write  # noqa: E402

from fleet.recording import RecordingError, open_recording  # noqa: E402

QUICK = [name for name in HOSTILE if name != "tiny-messages"]  # (that one reads a million messages: ~4 s)


@pytest.fixture(scope="module")
def hostile_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    for name, (build, _) in {**HOSTILE, **SKIPPED}.items():
        build(d / f"{name}.mcap")
    return d


def test_the_hostile_files_start_as_a_recording_that_replays(tmp_path):
    # (so that each refusal below is the hostile part's, not a broken start's)
    r = open_recording(write(tmp_path / "sane.mcap", sane_start()))
    assert len(r.ticks) == 10 and r.config["run"] == "hostile" and r.rejected == 0


@pytest.mark.parametrize("name", QUICK)
def test_the_reader_refuses_each_hostile_file_in_one_line(hostile_dir, name):
    words = HOSTILE[name][1]
    with pytest.raises(RecordingError, match=words) as e:
        open_recording(hostile_dir / f"{name}.mcap")
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("name", list(SKIPPED))
def test_a_forged_message_in_a_run_s_recording_is_skipped_with_a_warning(hostile_dir, name):
    r = open_recording(hostile_dir / f"{name}.mcap")
    assert any(SKIPPED[name][1] in w for w in r.warnings) and r.rejected == 1
    assert list(r.ticks) == list(range(10)) and r.snapshot_ticks == [0] and r.duration < 1  # the run's own


@pytest.mark.slow
def test_the_reader_refuses_a_million_tiny_messages(hostile_dir):
    t0 = time.perf_counter()
    with pytest.raises(RecordingError, match=HOSTILE["tiny-messages"][1]):
        open_recording(hostile_dir / "tiny-messages.mcap")
    print(f"refused after {time.perf_counter() - t0:.1f} s")


#: Runs ``fleet ARGS`` and prints its exit code and peak RSS (MB): from a small process, since
#: a child's peak RSS starts at its parent's (Linux keeps it over fork and exec).
_MEASURE = (
    "import resource, subprocess, sys\n"
    "rc = subprocess.run([sys.executable, '-m', 'fleet', *sys.argv[1:]], "
    "stdout=subprocess.DEVNULL).returncode\n"
    "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024)\n"
)


def _fleet(*args, timeout=60):
    """Run ``fleet ARGS``: (exit code, stderr, seconds, peak RSS in MB of that process)."""
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, "-c", _MEASURE, *args], capture_output=True, text=True, timeout=timeout
    )
    rc, rss = r.stdout.split()
    return int(rc), r.stderr, time.monotonic() - t0, float(rss)


@pytest.mark.process
@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("command", ["replay", "video"])
def test_replay_and_video_refuse_each_hostile_file_within_10_s_and_500_mb(hostile_dir, tmp_path, command):
    pytest.importorskip("imageio_ffmpeg", reason="the video extra is not installed")
    for name, (_, words) in HOSTILE.items():
        extra = ["--port", "0"] if command == "replay" else ["--out", str(tmp_path / f"{name}.mp4")]
        rc, err, secs, rss = _fleet(command, str(hostile_dir / f"{name}.mcap"), *extra)
        print(f"{command} {name}: exit {rc}, {secs:.1f} s, {rss:.0f} MB")
        lines = [line for line in err.splitlines() if line.strip()]
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("fleet: error:") and words in lines[0], (
            name,
            err,
        )
        assert secs < 10, (name, secs)
        assert rss < 500, (name, rss)
    if command == "video":  # a forged message in a run's recording: skipped, the run's part made
        for name, (_, words) in SKIPPED.items():
            rc, err, secs, rss = _fleet(
                command, str(hostile_dir / f"{name}.mcap"), "--out", str(tmp_path / f"{name}.mp4")
            )
            print(f"{command} {name}: exit {rc}, {secs:.1f} s, {rss:.0f} MB")
            assert rc == 0 and words in err and secs < 10 and rss < 500, (name, err)
