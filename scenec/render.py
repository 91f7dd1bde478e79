"""Run `povray` on a compiled scene with deterministic settings; relay its errors."""

from __future__ import annotations

import ctypes
import glob
import os
import posixpath
import re
import select
import shutil
import signal
import subprocess
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path

from .emit.files import usual_mode
from .lang.errors import Diagnostic, SceneError
from .progress import NULL, Progress

# One render thread: POV-Ray's output is pixel-deterministic with +WT1 (DESIGN.md). Antialiasing
# uses the non-jittered adaptive method, so it is deterministic too.
THREADS = 1
ANTIALIAS = ("+A0.1", "+AM2", "+R2", "-J")


class PovrayError(Exception):
    """POV-Ray is missing or failed; the message is what the user should read."""


@dataclass(frozen=True)
class RenderResult:
    png: Path
    warnings: tuple[str, ...]


def povray_executable() -> str:
    exe = shutil.which("povray")
    if exe is None:
        raise PovrayError("povray is not installed: install Debian's package `povray` "
                          "(apt-get install -y povray), or run ./run setup")
    return exe


def povray_command(pov: Path, png: Path, width: int, height: int, antialias: bool = True,
                   verbose: bool = False) -> list[str]:
    """The exact command line: PNG output, no display, one thread, no jitter; `verbose` (+V)
    adds only POV-Ray's "Rendered N of M pixels" lines, which follow_povray reads."""
    cmd = [povray_executable(), f"+I{pov.name}", f"+O{png}", f"+W{width}", f"+H{height}",
           "+FN", "-D", "+V" if verbose else "-V", "-P", f"+WT{THREADS}", f"+L{pov.parent}"]
    cmd += list(ANTIALIAS) if antialias else ["-A"]
    return cmd


_MESSAGE = re.compile(r"^File '(?P<file>[^']*)' line (?P<line>\d+): (?P<msg>.*)$")


@dataclass(frozen=True)
class PovMessage:
    """One message of POV-Ray's: `file` and `line` as it printed them (None for a message
    about no line, e.g. "Fatal error in parser")."""

    file: str | None
    line: int | None
    text: str

    @property
    def is_warning(self) -> bool:
        return "Warning" in self.text and "Error" not in self.text

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}: " if self.file is not None else ""
        return f"{where}povray: {self.text}"


def parse_messages(output: str) -> list[PovMessage]:
    """POV-Ray's own parse errors and warnings, continuation lines joined."""
    out: list[PovMessage] = []
    for raw in output.splitlines():
        m = _MESSAGE.match(raw)
        if m:
            out.append(PovMessage(m["file"], int(m["line"]), m["msg"]))
        elif out and raw.startswith(" ") and not raw.startswith("  ") and out[-1].file is not None:
            out[-1] = PovMessage(out[-1].file, out[-1].line, out[-1].text + raw)
        elif raw.startswith(("Fatal error", "Possible Parse Error", "Parse Error")):
            out.append(PovMessage(None, None, raw.strip()))
    return out


def povray_messages(output: str) -> list[str]:
    """POV-Ray's own parse errors and warnings as `file:line: povray: message` lines."""
    return [str(m) for m in parse_messages(output)]


def _mapped(message: PovMessage, sources, pov: Path) -> tuple[Diagnostic, bool] | None:
    """The message as a Diagnostic at the .place line that produced its line (and whether
    that text is the user's own SDL), or None where the source map does not know the line."""
    if sources is None or message.file is None:
        return None
    found = sources.locate(message.file, message.line)
    if found is None:
        return None
    block, loc = found
    culprit = None if message.is_warning else sources.culprit(block)
    if culprit is not None:  # an unclosed `{` of the user's, noticed in scenec's text after it
        hint = (f"the {culprit.what} leaves {culprit.open_braces} `{{` open, so POV-Ray read on "
                f"into the {block.what}; close it")
        note = f"POV-Ray stopped at generated {_shown(pov)}:{message.line}"
        return Diagnostic(culprit.loc, f"povray: {message.text}", hint, "error", note), True
    name = posixpath.basename(message.file)
    shown = f"{_shown(pov.parent / name)}:{message.line}"
    if name == sources.pov:
        note = f"generated {shown}"
    elif block.raw:
        note = f"in {shown}, scenec's copy of the {block.what}"
    else:
        note = f"in {shown}, which scenec writes for the {block.what}"
    hint = (f"POV-Ray reads the {block.what} as written: fix its POV-Ray SDL" if block.raw else
            f"scenec generated this text for the {block.what}: please report it")
    severity = "warning" if message.is_warning else "error"
    return Diagnostic(loc, f"povray: {message.text}", hint, severity, note), block.raw


def _shown(path: Path) -> str:
    """A path as the user would type it: relative to the working folder when inside it."""
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _die_with_parent(parent: int):
    """A preexec_fn: the child gets SIGKILL when scenec dies (Linux prctl PR_SET_PDEATHSIG),
    so a killed render never leaves povray running."""
    def setup() -> None:
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
        except (OSError, AttributeError):  # not Linux: povray outlives a killed scenec
            return
        if os.getppid() != parent:  # the parent died before prctl took effect
            os.kill(os.getpid(), signal.SIGKILL)
    return setup


_PR_SET_PDEATHSIG = 1


def remove_orphans(png: Path) -> None:
    """Delete temporary PNGs of `png` left by renders that were killed (their process is gone)."""
    for tmp in png.parent.glob(f".{glob.escape(png.name)}.*.png"):
        pid = tmp.name[len(png.name) + 2:].split(".", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            tmp.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


_RENDERED = re.compile(rb"Rendered (\d+) of (\d+) pixels")
_PHASES = ((b"==== [Parsing...]", "parsing"), (b"==== [Rendering...]", "tracing"))
_WAKE = 0.25  # seconds between status calls while povray is silent (a long parse)


def follow_povray(cmd: list[str], cwd: Path, timeout: float | None,
                  status=None) -> tuple[int, str, bool]:
    """Run povray, reading its output as it comes: (exit code, all its output, timed out).
    status(pixels done, phase) is called on each of its "Rendered N of M pixels" lines (+V), and
    every _WAKE seconds while it is silent; phase is "parsing" or "tracing" once it says so."""
    proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            preexec_fn=_die_with_parent(os.getpid()))
    expired = threading.Event()

    def expire() -> None:
        expired.set()
        proc.kill()

    timer = threading.Timer(timeout, expire) if timeout is not None else None
    if timer:
        timer.start()
    chunks: list[bytes] = []
    carry, done, phase = b"", 0, None
    try:
        while True:
            if status is not None and not select.select([proc.stdout], [], [], _WAKE)[0]:
                status(done, phase)  # silent: the bar's clock still moves
                continue
            chunk = proc.stdout.read1(65536)
            if not chunk:
                break
            chunks.append(chunk)
            if status is not None:
                text = carry + chunk
                carry = text[-64:]  # a status line split between two reads
                found = _RENDERED.findall(text)
                done = int(found[-1][0]) if found else done
                phase = next((name for mark, name in reversed(_PHASES) if mark in text), phase)
                status(done, phase)
        code = proc.wait()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    finally:
        if timer:
            timer.cancel()
        proc.stdout.close()
    return code, b"".join(chunks).decode(errors="replace"), expired.is_set()


def render(pov: Path, png: Path, width: int, height: int, antialias: bool = True,
           timeout: float | None = None, sources=None, progress: Progress = NULL) -> RenderResult:
    """Render `pov` to `png` atomically (POV-Ray writes a temp file that replaces `png`).

    `sources` (emit.pov_scene.SourceMap, from the compile) maps POV-Ray's messages back to
    the .place lines: an error in the user's own SDL (`pov`, `pov_include`, `texture "..."`)
    is raised as a SceneError at that line, any other failure as a PovrayError; warnings come
    back located too. progress: where its steps are shown, a task "render WxH" counts the
    pixels as POV-Ray reports them (its +V lines)."""
    pov = Path(pov).absolute()  # not resolved: messages name build/NAME, not the set behind it
    png = Path(png).absolute()
    png.parent.mkdir(parents=True, exist_ok=True)
    remove_orphans(png)
    fd, tmp = tempfile.mkstemp(prefix=f".{png.name}.{os.getpid()}.", suffix=".png", dir=png.parent)
    os.close(fd)
    usual_mode(tmp)
    try:
        following = progress.follows_steps
        cmd = povray_command(pov, Path(tmp), width, height, antialias, verbose=following)
        with progress.task(f"render {width}x{height}", total=width * height, unit="px") as task:
            shown = [0]

            def status(done: int, phase: str | None) -> None:
                task.advance(done - shown[0], stage=phase)
                shown[0] = done

            returncode, output, expired = follow_povray(cmd, pov.parent, timeout,
                                                        status if following else None)
        if expired:
            raise PovrayError(f"povray took longer than {timeout:g} s on {pov}")
        messages = parse_messages(output)
        mapped = [_mapped(m, sources, pov) for m in messages]
        if returncode != 0 or os.path.getsize(tmp) == 0:
            errors = [found for m, found in zip(messages, mapped, strict=True)
                      if found is not None and not m.is_warning]
            if any(raw for _, raw in errors):
                raise SceneError([d for d, _ in errors])
            tail = output.strip().splitlines()[-1:]
            detail = "\n".join([found[0].format() if found else str(m)
                                for m, found in zip(messages, mapped, strict=True)] or tail)
            raise PovrayError(f"povray failed on {_shown(pov)} (exit {returncode}):\n{detail}")
        os.replace(tmp, png)
        tmp = None
        return RenderResult(png, tuple(found[0].format() if found else str(m)
                                       for m, found in zip(messages, mapped, strict=True)
                                       if m.is_warning))
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
