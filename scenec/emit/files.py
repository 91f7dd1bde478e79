"""Atomic, all-or-nothing output.

One file: a temp name first, then `os.replace`. A compile's whole set of files (`write_set`):
written into a fresh folder `.NAME.sets/set-XXXX` beside the output folder, which is a link
switched to the new set with one `os.replace`, so a reader (or a killed compile) sees the old
complete set or the new complete set, never a mix, and no temporary file in it. A lock file
serialises concurrent compiles into one folder; each removes the sets no link points to.

    build/stairs -> .stairs.sets/set-k2j4   (the path users and tests use: build/stairs/stairs.pov)
    build/.stairs.sets/lock, set-k2j4/stairs.pov, set-k2j4/floor.inc, ...
"""

from __future__ import annotations

import fcntl
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

# Files a compile, render, preview or export writes: a real output folder holding nothing else
# may be turned into a link to a set (it is moved into the sets as the old set, then removed).
OUR_SUFFIXES = (".pov", ".inc", ".json", ".png", ".npz", ".ini", ".obj", ".ply", ".glb", ".tmp",
                ".gif", ".mp4")

_UMASK = os.umask(0)
os.umask(_UMASK)

#: What a file holds: text (written as UTF-8), bytes, or a tuple of pieces (bytes-like, or an
#: iterable of bytes-like chunks).
FileData = str | bytes | tuple


def usual_mode(path: str | Path) -> None:
    """Give a mkstemp file (0600) the mode a plain `open` would have given it."""
    os.chmod(path, 0o666 & ~_UMASK)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Write one file so that readers see the old file or the whole new one, never a part."""
    write_all({path: data})


def write_all(files: Mapping[Path, FileData]) -> None:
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
                _write_data(f, data)
        for tmp, path in temps:
            os.replace(tmp, path)
        temps.clear()
    finally:
        for tmp, _ in temps:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass


def sets_folder(outdir: Path) -> Path:
    """The hidden folder beside `outdir` that holds its sets and the lock."""
    return outdir.parent / f".{outdir.name}.sets"


def _ours(folder: Path) -> bool:
    """A real folder that only holds files scenec writes (no subfolders, no other files)."""
    return all(p.is_file() and not p.is_symlink() and p.suffix in OUR_SUFFIXES
               for p in folder.iterdir())


def _write_into(folder: Path, files: Mapping[str, FileData]) -> None:
    for name, data in sorted(files.items()):
        _write_file(folder / name, data)


def _write_file(path: Path, data: str | bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    with os.fdopen(fd, "wb") as f:
        _write_data(f, data)


def _write_data(f, data: FileData) -> None:
    """A file's data: text (UTF-8), bytes, or a tuple of pieces written in order (a large
    mesh2 include, never joined in memory): bytes-like, or an iterable of bytes-like chunks
    (emit._text.Rows: rows formatted a piece at a time as the file is written)."""
    if isinstance(data, tuple):
        for piece in data:
            if isinstance(piece, (bytes, bytearray, memoryview)):
                f.write(piece)
            else:
                for chunk in piece:
                    f.write(chunk)
    else:
        f.write(data.encode("utf-8") if isinstance(data, str) else data)


def write_set(outdir: Path, files: Mapping[Path, FileData]) -> None:
    """Replace the set of files in `outdir` (all directly inside it) at once: the new set is
    written into a fresh folder and the link `outdir` is switched to it (module docstring).

    A real folder that holds other things than scenec's outputs is never moved: there each
    file is replaced atomically on its own (`write_all`).
    """
    outdir = Path(outdir)
    names = {}
    for path, data in files.items():
        if Path(path).parent != outdir:
            raise ValueError(f"{path} is not directly inside {outdir}")
        names[Path(path).name] = data
    outdir.parent.mkdir(parents=True, exist_ok=True)
    real = Path(os.path.abspath(outdir))
    here = Path.cwd()
    if (outdir.is_dir() and not outdir.is_symlink()
            and (not _ours(outdir) or real == here or real in here.parents)):
        write_all(files)  # a folder with other things, or the one we stand in: file by file
        return
    store = sets_folder(outdir)
    store.mkdir(exist_ok=True)
    with open(store / "lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, or the process dies
        if outdir.is_dir() and not outdir.is_symlink():  # an older real folder: the old set
            os.replace(outdir, tempfile.mkdtemp(prefix="old-", dir=store))
        new = Path(tempfile.mkdtemp(prefix="set-", dir=store))
        new.chmod(0o777 & ~_UMASK)
        _write_into(new, names)
        link = store / f"link-{new.name}"
        os.symlink(os.path.relpath(new, outdir.parent), link)
        os.replace(link, outdir)
        _remove_stale(store, keep=new)


def _remove_stale(store: Path, keep: Path) -> None:
    """Every set and half-made link in `store` but `keep` (the caller holds the lock)."""
    for entry in store.iterdir():
        if entry.name == "lock" or entry == keep:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
