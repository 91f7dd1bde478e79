"""Atomic, all-or-nothing output: every file goes to a temp name first, then `os.replace`."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

_UMASK = os.umask(0)
os.umask(_UMASK)


def usual_mode(path: str | Path) -> None:
    """Give a mkstemp file (0600) the mode a plain `open` would have given it."""
    os.chmod(path, 0o666 & ~_UMASK)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write one file so that readers see the old file or the whole new one, never a part."""
    write_all({path: data})


def write_all(files: Mapping[Path, str | bytes]) -> None:
    """Write many files; if any write fails, none of the new files appears."""
    temps: list[tuple[str, Path]] = []
    try:
        for path, data in sorted(files.items(), key=lambda kv: str(kv[0])):
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            temps.append((tmp, path))
            usual_mode(tmp)
            with os.fdopen(fd, "wb") as f:
                f.write(data.encode("utf-8") if isinstance(data, str) else data)
        for tmp, path in temps:
            os.replace(tmp, path)
        temps.clear()
    finally:
        for tmp, _ in temps:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
