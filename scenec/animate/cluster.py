"""`scenec render --frames --scheduler ADDRESS`: frames rendered as tasks on a Dask distributed
cluster instead of the local pool (frames.py).

A task carries everything its frame needs, so workers need no shared folder: the bytes of the
scene's still files (sent once, as one task all frames depend on) and of the frame's own
`.fNNN.inc` files; it renders with the same povray command as the local pool and returns the
PNG's bytes. The task key is the SHA-256 of those bytes and the render settings, so a frame
whose inputs did not change is the same task: Dask computes one result per key while a client
holds it, and across runs frames.FrameCache keeps the rendered frames by the same digest. A
worker that dies takes its task back to the scheduler, which runs it on another worker (Dask's
own retry); a povray failure is retried `retries` times, then reported.
"""

from __future__ import annotations

import hashlib
import tempfile
from pathlib import Path

from ..progress import Task
from ..render import PovrayError

CONNECT_TIMEOUT = "20s"  # how long to try reaching a scheduler


class ClusterError(PovrayError):
    """The cluster cannot be used (not installed, not reachable); exit 3 like povray's failures."""


def _per_frame_files(report: dict) -> dict[str, dict[str, dict]]:
    """{dispatcher .inc: {frame file: its report entry ("frames": [...])}}: each changing
    placement's and, with a keyed camera or light, the view's (animate/compile.py)."""
    animation = report["animation"]
    files = {f"{placement}.inc": entries for placement, entries in animation["changing"].items()}
    view = animation.get("view")
    if view:
        files[view["dispatcher"]] = view["files"]
    return files


def frame_inputs(outdir: Path, report: dict, frames: int) -> tuple[dict[str, bytes], list[dict[str, bytes]]]:
    """(still, per_frame): the bytes of the files every frame reads (the .pov, the solids', the
    unchanged placements' and the dispatchers' .inc), and per frame its own .fNNN.inc files
    (the meshes of the changing placements, the view's camera and lights)."""
    changing = _per_frame_files(report)
    frame_files = {name for files in changing.values() for name in files}
    still = {p.name: p.read_bytes() for p in sorted(Path(outdir).iterdir())
             if p.suffix in (".pov", ".inc") and p.name not in frame_files}
    per_frame: list[dict[str, bytes]] = [{} for _ in range(frames)]
    for files in changing.values():
        for name, info in files.items():
            data = (Path(outdir) / name).read_bytes()
            for k in info["frames"]:
                per_frame[k][name] = data
    return still, per_frame


def frame_picks(report: dict) -> dict[str, str]:
    """{frame file: the dispatcher `.inc` that includes it}, from the compile report."""
    return {name: dispatcher for dispatcher, files in _per_frame_files(report).items()
            for name in files}


def _without_header(data: bytes) -> bytes:
    """A generated file's bytes less its leading `//` lines (POV-Ray skips comments; the header
    names the frames a file is for, which a regrouping changes)."""
    lines = data.split(b"\n")
    first = next((i for i, line in enumerate(lines) if not line.startswith(b"//")), len(lines))
    return b"\n".join(lines[first:])


def frame_digest(still: dict[str, bytes], own: dict[str, bytes], pov: str, frame: int,
                 frames: int, width: int, height: int, antialias: bool,
                 picks: dict[str, str] | None = None) -> str:
    """SHA-256 over a frame's input files (names and bytes, sorted) and its render settings.

    picks (frame_picks): the digest of what POV-Ray renders for this frame rather than of the
    files' bytes: the dispatchers are left out, and each of the frame's own files counts by its
    dispatcher's name and its bytes less the header. Which frames share a file, and so the
    dispatchers and the files' names and headers, changes with an edit to any frame; a frame
    whose meshes did not change keeps its digest (frame number, clock and .pov are in it)."""
    h = hashlib.sha256()
    if picks is not None:
        dispatchers = set(picks.values())
        still = {name: data for name, data in still.items() if name not in dispatchers}
        own = {picks[name]: _without_header(data) for name, data in own.items()}
    for name, data in sorted({**still, **own}.items()):
        h.update(name.encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    h.update(repr((pov, frame, frames, width, height, antialias)).encode())
    return h.hexdigest()


def _inputs(files: dict[str, bytes]) -> dict[str, bytes]:
    return files


def render_task(still: dict[str, bytes], own: dict[str, bytes], pov: str, frame: int,
                frames: int, width: int, height: int, antialias: bool) -> tuple[bytes, tuple]:
    """On a worker: write the inputs into a private folder, render the frame; (the PNG's
    bytes, POV-Ray's warnings)."""
    from .frames import render_frame

    with tempfile.TemporaryDirectory(prefix="scenec-frame-") as tmp:
        tmp = Path(tmp)
        for name, data in {**still, **own}.items():
            (tmp / name).write_bytes(data)
        warnings = render_frame(tmp / pov, tmp / "out.png", frame, frames, width, height,
                                antialias)
        return (tmp / "out.png").read_bytes(), warnings


def check_reachable(address: str, seconds: float = 5.0) -> None:
    """Raise ClusterError unless a TCP connection to the scheduler at `address` (tcp://HOST:PORT
    or HOST:PORT) opens within `seconds`: checked before a compile, so an unreachable cluster is
    said at once, not after every frame is placed. Other schemes (inproc://, tls://) are left to
    Dask's own connect."""
    import socket
    from urllib.parse import urlsplit

    text = address if "://" in address else f"tcp://{address}"
    parts = urlsplit(text)
    if parts.scheme != "tcp":
        return
    try:
        host, port = parts.hostname, parts.port or 8786
    except ValueError as exc:
        raise ClusterError(f"cannot read the Dask scheduler address {address!r}: {exc}") from None
    if not host:
        raise ClusterError(f"cannot read the Dask scheduler address {address!r}: no host")
    try:
        socket.create_connection((host, port), timeout=seconds).close()
    except OSError as exc:
        raise ClusterError(f"cannot reach the Dask scheduler at {address}: {exc}") from None


def render_on_cluster(address, pov: Path, outdir: Path, report: dict, frames: int, width: int,
                      height: int, antialias: bool, pngs: list[Path],
                      progress: Task | None = None, retries: int = 2,
                      warnings: set | None = None, todo: list[int] | None = None) -> None:
    """Render every frame on the cluster at `address` (a scheduler address or a Client) into
    `pngs`, atomically each (only the frames `todo`, when given); POV-Ray's warnings go into
    `warnings`."""

    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ClusterError("--scheduler needs Dask's `distributed` package: "
                           "pip install 'scenec[cluster]' (or pip install distributed)") from None

    from ..emit.files import write_atomic

    if isinstance(address, Client):
        client = address
    else:
        try:
            client = Client(address, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        still, per_frame = frame_inputs(outdir, report, frames)
        picks = frame_picks(report)
        # one task holds the still files for every frame's task: unlike scattered data, a task's
        # result lost with its worker is recomputed (the bytes travel in the task, once)
        still_key = "scenec-still-" + frame_digest(still, {}, pov.name, -1, frames, 0, 0, False)
        still_future = client.submit(_inputs, still, key=still_key, pure=True)
        futures = {}
        todo = list(range(frames)) if todo is None else todo
        if not todo:
            return
        for k in todo:
            key = "scenec-frame-" + frame_digest(still, per_frame[k], pov.name, k, frames, width,
                                                 height, antialias, picks)
            future = client.submit(render_task, still_future, per_frame[k], pov.name, k, frames,
                                   width, height, antialias, key=key, retries=retries, pure=True)
            futures[future] = k
        for future in as_completed(list(futures)):
            png, said = future.result()
            write_atomic(pngs[futures[future]], png)
            if warnings is not None:
                warnings.update(said)
            if progress:
                progress.advance(1)
    finally:
        if client is not address:
            client.close()
