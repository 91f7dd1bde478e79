"""What `render --frames` reports per frame: a tqdm bar of the command line's Console (frames
done of all, rate, ETA), or lines to a plain callable; nothing without a terminal or with -q."""

from __future__ import annotations

import io
import re
import time

from scenec.animate.frames import frame_progress
from scenec.progress import REDRAW, Console


def test_a_console_gets_a_bar_with_the_count_and_the_eta():
    stream = io.StringIO()
    bar = frame_progress(Console(stream, bars=True, delay=0.0), 3, "on the cluster")
    for _ in range(2):
        time.sleep(REDRAW + 0.05)  # a bar redraws at most every REDRAW seconds
        bar.advance(1)
    text = stream.getvalue()
    bar.close()
    assert "render frames on the cluster" in text
    assert re.search(r"2/3 \[\d\d:\d\d<\d\d:\d\d", text), text  # elapsed < remaining (the ETA)


def test_no_terminal_or_quiet_shows_nothing():
    for console in (Console(io.StringIO()), Console(io.StringIO(), quiet=True, bars=True)):
        bar = frame_progress(console, 3)
        bar.advance(3)
        bar.close()
        assert console.stream.getvalue() == ""


def test_a_callable_gets_lines():
    said: list[str] = []
    lines = frame_progress(said.append, 2)
    lines.advance(1)
    lines.advance(1)
    assert [re.sub(r"\d+ s", "# s", s) for s in said] == [
        "scenec: rendered 1/2 frames, # s, ETA # s", "scenec: rendered 2/2 frames, # s, ETA # s"]
    assert frame_progress(None, 2) is None
