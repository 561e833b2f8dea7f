"""The progress line: the current speed (not an average dragged down by the start-up) and an ETA."""

import io

import pytest

from fleet.run import progress
from fleet.run.progress import Progress, format_eta


def test_speed_is_measured_since_the_last_line_and_gives_the_eta(monkeypatch):
    clock = iter([0.0, 5.0, 6.0, 8.0])  # created at 0; 5 s of start-up; then 125 ticks/s
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    out = io.StringIO()
    p = Progress(1250, 125.0, stream=out, every=0.0)
    p.update(0, {"alive": 0})
    p.update(125, {"alive": 25})
    p.update(375, {"alive": 25})
    lines = out.getvalue().splitlines()
    assert "0 ticks/s" in lines[0] and "ETA" not in lines[0]
    assert "125 ticks/s" in lines[1] and "ETA 9s" in lines[1] and "alive 25" in lines[1]
    assert "125 ticks/s" in lines[2] and "ETA 7s" in lines[2] and "( 30%)" in lines[2]


def test_no_eta_without_a_duration(monkeypatch):
    clock = iter([0.0, 1.0])
    monkeypatch.setattr(progress.time, "monotonic", lambda: next(clock))
    out = io.StringIO()
    Progress(None, 125.0, stream=out, every=0.0).update(125, {})
    assert "125 ticks/s" in out.getvalue() and "ETA" not in out.getvalue()


@pytest.mark.parametrize(
    "seconds,text", [(0.4, "0s"), (59.4, "59s"), (65, "1m05s"), (3599, "59m59s"), (7800, "2h10m")]
)
def test_format_eta(seconds, text):
    assert format_eta(seconds) == text
