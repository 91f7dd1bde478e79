"""Run `povray` on a compiled scene with deterministic settings; relay its errors."""

from __future__ import annotations

import ctypes
import glob
import os
import re
import shutil
import signal
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .emit.files import usual_mode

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


def povray_command(pov: Path, png: Path, width: int, height: int, antialias: bool = True) -> list[str]:
    """The exact command line: PNG output, no display, one thread, no jitter."""
    cmd = [povray_executable(), f"+I{pov.name}", f"+O{png}", f"+W{width}", f"+H{height}",
           "+FN", "-D", "-V", "-P", f"+WT{THREADS}", f"+L{pov.parent}"]
    cmd += list(ANTIALIAS) if antialias else ["-A"]
    return cmd


_MESSAGE = re.compile(r"^File '(?P<file>[^']*)' line (?P<line>\d+): (?P<msg>.*)$")


def povray_messages(output: str) -> list[str]:
    """POV-Ray's own parse errors and warnings as `file:line: message` lines."""
    out: list[str] = []
    for raw in output.splitlines():
        m = _MESSAGE.match(raw)
        if m:
            out.append(f"{m['file']}:{m['line']}: povray: {m['msg']}")
        elif out and raw.startswith(" ") and not raw.startswith("  "):
            out[-1] += raw
        elif raw.startswith(("Fatal error", "Possible Parse Error", "Parse Error")):
            out.append(f"povray: {raw.strip()}")
    return out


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


def render(pov: Path, png: Path, width: int, height: int, antialias: bool = True,
           timeout: float | None = None) -> RenderResult:
    """Render `pov` to `png` atomically (POV-Ray writes a temp file that replaces `png`)."""
    pov = Path(pov).absolute()  # not resolved: messages name build/NAME, not the set behind it
    png = Path(png).absolute()
    png.parent.mkdir(parents=True, exist_ok=True)
    remove_orphans(png)
    fd, tmp = tempfile.mkstemp(prefix=f".{png.name}.{os.getpid()}.", suffix=".png", dir=png.parent)
    os.close(fd)
    usual_mode(tmp)
    try:
        cmd = povray_command(pov, Path(tmp), width, height, antialias)
        try:
            proc = subprocess.run(cmd, cwd=pov.parent, capture_output=True, text=True,
                                  timeout=timeout, errors="replace",
                                  preexec_fn=_die_with_parent(os.getpid()))
        except subprocess.TimeoutExpired:
            raise PovrayError(f"povray took longer than {timeout:g} s on {pov}") from None
        output = proc.stdout + proc.stderr
        messages = povray_messages(output)
        if proc.returncode != 0 or os.path.getsize(tmp) == 0:
            tail = output.strip().splitlines()[-1:]
            detail = "\n".join(messages or tail)
            raise PovrayError(f"povray failed on {pov} (exit {proc.returncode}):\n{detail}")
        os.replace(tmp, png)
        tmp = None
        return RenderResult(png, tuple(m for m in messages if "Warning" in m))
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
