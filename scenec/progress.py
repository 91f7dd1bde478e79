"""Progress of long work, from the core to whoever shows it (the core never prints).

The core talks to a `Progress`: `message(text)` for a line of news, `task(label, total, unit)` for
a piece of work counted in steps (a context manager whose `advance(n, stage=…)` counts them), and
`timing(label, seconds)` when a stage ends. The base class shows nothing. The command line's
`Console` draws one tqdm bar per task on stderr, only when stderr is a terminal and only once a
task has run for `delay` seconds; prints messages unless quiet; and prints each stage's seconds
when verbose.

tqdm rather than rich: one small dependency with no dependencies of its own, and it has the three
things wanted here built in: `delay` (no bar for work under a second), `file` (stderr, or a test's
stream), and `write` (a line printed above the open bars without tearing them).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

DELAY = 1.0  # seconds a task runs before its bar appears
REDRAW = 0.2  # seconds between redraws of a bar at most


class Task:
    """A piece of work counted in steps. This one counts nothing; Console's draws a bar."""

    def advance(self, n: int = 1, stage: str | None = None) -> None:
        """n more steps done; `stage` names what runs now (shown after the bar)."""

    def close(self) -> None:
        """The work is over (also on leaving a `with` block, error or not)."""

    def __enter__(self) -> Task:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Progress:
    """Where the core reports progress; this one shows nothing."""

    follows_steps = False  # whether tasks' steps are shown: worth asking povray for its counts

    def message(self, text: str) -> None:
        """A line of news, e.g. `scenec: placing snake_along_climb (1/2)`."""

    def __call__(self, text: str) -> None:
        """A Progress is also the callable of one message that older callers expect."""
        self.message(text)

    def task(self, label: str, total: int | None = None, unit: str = "step") -> Task:
        """A piece of work of `total` steps (None: unknown) to be followed with `advance`."""
        return Task()

    def timing(self, label: str, seconds: float) -> None:
        """A stage named `label` took `seconds`."""


NULL = Progress()


class _Messages(Progress):
    """A plain callable of one string (the core's older interface): messages only."""

    def __init__(self, say: Callable[[str], None]):
        self._say = say

    def message(self, text: str) -> None:
        self._say(text)


def as_progress(progress: Progress | Callable[[str], None] | None) -> Progress:
    """A Progress from None (nothing shown), a Progress, or a callable taking a message."""
    if progress is None:
        return NULL
    if isinstance(progress, Progress):
        return progress
    return _Messages(progress)


class _Bar(Task):
    def __init__(self, console: Console, bar):
        self._console, self._bar = console, bar
        self.shown = False

    def advance(self, n: int = 1, stage: str | None = None) -> None:
        if self._bar is None:  # closed
            return
        if stage is not None:
            self._bar.set_postfix_str(stage, refresh=False)  # drawn by update, after the delay
        if self._bar.update(n) and not self.shown:
            self.shown = True
            for outer in self._console._bars:  # a stage's bar shows its placement's above it
                if outer is not self and not outer.shown:
                    outer.shown = True
                    outer._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._console._bars.remove(self)
            self._bar = None


class Console(Progress):
    """The command line's Progress: bars on a terminal, messages unless quiet, seconds if verbose.

    stream: where everything goes (stderr); bars: None to draw them only when `stream` is a
    terminal, True or False to force it; delay: seconds before a task's bar appears."""

    def __init__(self, stream: TextIO | None = None, quiet: bool = False, verbose: bool = False,
                 bars: bool | None = None, delay: float | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.quiet, self.verbose = quiet, verbose and not quiet
        isatty = getattr(self.stream, "isatty", None)
        self.bars = (bool(isatty and isatty()) if bars is None else bars) and not quiet
        self.follows_steps = self.bars
        self.delay = DELAY if delay is None else delay
        self._bars: list[_Bar] = []  # open, oldest first

    def _line(self, text: str) -> None:
        if self._bars:  # above the open bars, which are redrawn below it
            from tqdm import tqdm

            tqdm.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def message(self, text: str) -> None:
        if not self.quiet:
            self._line(text)

    def warning(self, text: str) -> None:
        """A warning: shown unless quiet (`-q` prints errors only; report.json keeps warnings)."""
        self.message(text)

    def error(self, text: str) -> None:
        """An error: always shown, after the open bars are cleared away."""
        self.close()
        print(text, file=self.stream, flush=True)

    def task(self, label: str, total: int | None = None, unit: str = "step") -> Task:
        if not self.bars:
            return Task()
        from tqdm import tqdm

        bar = _Bar(self, tqdm(desc=label, total=total, unit=unit, file=self.stream, leave=False,
                              delay=self.delay, dynamic_ncols=True, mininterval=REDRAW,
                              unit_scale=unit == "px"))
        self._bars.append(bar)
        return bar

    def timing(self, label: str, seconds: float) -> None:
        if self.verbose:
            self._line(f"scenec: {label:<40} {seconds:8.3f} s")

    def close(self) -> None:
        """Clear every open bar (a task the core left open when an error stopped it)."""
        for bar in reversed(self._bars[:]):  # the innermost first
            bar.close()
