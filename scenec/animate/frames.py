"""`scenec render --frames`: every frame rendered by its own povray process, a pool of them over
the machine's cores, then assembled into an animated GIF and an MP4.

Each frame is rendered with POV-Ray's own animation options narrowed to that one frame
(`+KFI0 +KFF{N-1} +KI0 +KF1 +SF{k} +EF{k}`), so `frame_number` and `clock` are exactly what
`povray NAME.ini` gives frame k. The pool is threads that each wait on one povray subprocess
(+WT1, deterministic): the work runs in the povray processes, one per core. GIF and MP4 come
from imageio (Pillow writes the GIF; imageio-ffmpeg ships its own ffmpeg binary for the MP4).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..emit.files import usual_mode, write_atomic
from ..progress import Progress, Task
from ..render import PovrayError, _die_with_parent, povray_command, povray_messages
from .compile import frame_digits


@dataclass(frozen=True)
class FramesResult:
    pngs: tuple[Path, ...]
    gif: Path
    mp4: Path | None  # None when imageio-ffmpeg is not installed
    warnings: tuple[str, ...]
    seconds: float
    reused: int = 0  # frames whose inputs an earlier run rendered already (FrameCache)


class FrameCache:
    """Rendered frames by the SHA-256 of their inputs (cluster.frame_digest: the frame's files
    and render settings), in `.OUTDIR.frames/` beside the output folder, outside the compile's
    sets: a frame whose inputs did not change since the last run is copied, not rendered. Only
    the current run's frames are kept. Without a compile report (which names each frame's
    files) nothing is cached."""

    def __init__(self, outdir: Path, name: str, report: dict | None, frames: int, pov: str,
                 width: int, height: int, antialias: bool):
        real = Path(os.path.abspath(outdir))
        self.folder = real.parent / f".{real.name}.frames"  # beside .NAME.sets (emit/files.py)
        self.digests: list[str] | None = None
        if report is not None and "animation" in report:
            from .cluster import frame_digest, frame_inputs, frame_picks

            still, own = frame_inputs(outdir, report, frames)
            picks = frame_picks(report)
            self.digests = [frame_digest(still, own[k], pov, k, frames, width, height, antialias, picks)
                            for k in range(frames)]

    def restore(self, pngs: list[Path]) -> list[int]:
        """Copy the cached frames into `pngs`; returns the frames still to render."""
        if self.digests is None:
            return list(range(len(pngs)))
        todo = []
        for k, digest in enumerate(self.digests):
            cached = self.folder / f"{digest}.png"
            if cached.is_file():
                write_atomic(pngs[k], cached.read_bytes())
            else:
                todo.append(k)
        return todo

    def store(self, pngs: list[Path], rendered: list[int]) -> None:
        if self.digests is None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        for k in rendered:
            write_atomic(self.folder / f"{self.digests[k]}.png", pngs[k].read_bytes())
        keep = {f"{d}.png" for d in self.digests}
        for old in self.folder.glob("*.png"):
            if old.name not in keep:
                old.unlink(missing_ok=True)


def frame_png(outdir: Path, name: str, frame: int, frames: int) -> Path:
    return outdir / f"{name}.f{frame:0{frame_digits(frames)}d}.png"


def frame_command(pov: Path, png: Path, frame: int, frames: int, width: int, height: int,
                  antialias: bool = True) -> list[str]:
    """povray's command line for frame `frame` of 0 .. frames-1 (clock 0 .. 1)."""
    return povray_command(pov, png, width, height, antialias) + [
        "+KFI0", f"+KFF{frames - 1}", "+KI0", "+KF1", f"+SF{frame}", f"+EF{frame}"]


def render_frame(pov: Path, png: Path, frame: int, frames: int, width: int, height: int,
                 antialias: bool = True, timeout: float | None = None) -> tuple[str, ...]:
    """Render one frame to `png` atomically; returns POV-Ray's warnings. POV-Ray appends the
    frame number to its output name, so it writes into a private folder, moved into place."""
    pov, png = Path(pov).absolute(), Path(png).absolute()
    work = Path(tempfile.mkdtemp(prefix=f".{png.name}.", dir=png.parent))
    try:
        cmd = frame_command(pov, work / "frame.png", frame, frames, width, height, antialias)
        try:
            proc = subprocess.run(cmd, cwd=pov.parent, capture_output=True, text=True,
                                  timeout=timeout, errors="replace",
                                  preexec_fn=_die_with_parent(os.getpid()))
        except subprocess.TimeoutExpired:
            raise PovrayError(f"povray took longer than {timeout:g} s on frame {frame} of {pov}") from None
        output = proc.stdout + proc.stderr
        messages = povray_messages(output)
        made = sorted(work.glob("*.png"))
        if proc.returncode != 0 or len(made) != 1 or made[0].stat().st_size == 0:
            detail = "\n".join(messages or output.strip().splitlines()[-1:])
            raise PovrayError(f"povray failed on frame {frame} of {pov} (exit {proc.returncode}):"
                              f"\n{detail}")
        usual_mode(made[0])
        os.replace(made[0], png)
        return tuple(m for m in messages if "Warning" in m)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def render_frames(pov: Path, outdir: Path, name: str, frames: int, fps: float, width: int,
                  height: int, antialias: bool = True, jobs: int | None = None,
                  gif: Path | None = None, progress: Callable[[str], None] | None = None,
                  scheduler=None, report: dict | None = None) -> FramesResult:
    """Every frame to `NAME.fNNN.png` in `outdir` on `jobs` povray processes (default: the
    machine's cores), or on the Dask cluster at `scheduler` (an address or a Client; `report`
    is the compile's report.json, which names each frame's files), then `NAME.gif` (or `gif`)
    and, with imageio-ffmpeg, the MP4 beside it."""
    start = time.perf_counter()
    pngs = [frame_png(outdir, name, k, frames) for k in range(frames)]
    warnings: set[str] = set()
    cache = FrameCache(outdir, name, report, frames, Path(pov).name, width, height, antialias)
    todo = cache.restore(pngs)
    progress = frame_progress(progress, len(todo), "on the cluster" if scheduler is not None else "")
    try:
        if scheduler is not None:
            from .cluster import render_on_cluster

            render_on_cluster(scheduler, Path(pov), outdir, report, frames, width, height,
                              antialias, pngs, progress, warnings=warnings, todo=todo)
        else:
            _render_local(pov, pngs, frames, width, height, antialias, jobs, warnings, progress,
                          todo)
    finally:
        if progress is not None:
            progress.close()
    cache.store(pngs, todo)
    gif = gif or outdir / f"{name}.gif"
    images = [_read_rgb(p) for p in pngs]
    write_atomic(gif, gif_bytes(images, fps))
    mp4 = write_mp4(gif.with_suffix(".mp4"), images, fps)
    return FramesResult(tuple(pngs), gif, mp4, tuple(sorted(warnings)),
                        time.perf_counter() - start, frames - len(todo))


def _render_local(pov, pngs, frames, width, height, antialias, jobs, warnings, progress,
                  todo: list[int]) -> None:
    """The local pool: `jobs` threads, each waiting on one povray process at a time, render
    the frames `todo`."""
    if not todo:
        return
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(todo)))
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(render_frame, pov, pngs[k], k, frames, width, height, antialias)
                   for k in todo]
        try:
            for future in as_completed(futures):
                warnings.update(future.result())
                if progress:
                    progress.advance(1)
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _read_rgb(png: Path) -> np.ndarray:
    import imageio.v3 as iio

    image = iio.imread(png)
    if image.ndim == 2:
        image = np.stack([image] * 3, axis=-1)
    if image.dtype != np.uint8:  # 16-bit PNGs
        image = (image.astype(np.float64) / np.iinfo(image.dtype).max * 255 + 0.5).astype(np.uint8)
    return image[..., :3]


def gif_bytes(images: list[np.ndarray], fps: float) -> bytes:
    """An animated GIF that loops forever, each frame shown 1/fps s (Pillow, through imageio)."""
    import imageio.v3 as iio

    return iio.imwrite("<bytes>", np.stack(images), extension=".gif",
                       duration=round(1000.0 / fps), loop=0)


def write_mp4(path: Path, images: list[np.ndarray], fps: float) -> Path | None:
    """An H.264 MP4 (yuv420p, so players everywhere take it) through imageio-ffmpeg's own
    ffmpeg binary, written atomically; None when imageio-ffmpeg is missing. Odd sizes are
    padded by one edge row or column (4:2:0 needs even ones)."""
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    h, w = images[0].shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".mp4", dir=path.parent)
    os.close(fd)
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp, (w + w % 2, h + h % 2), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
            macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-fflags", "+bitexact", "-flags:v", "+bitexact", "-threads", "1"])
        writer.send(None)
        for image in images:
            writer.send(np.ascontiguousarray(np.pad(image, pad, mode="edge")))
        writer.close()
        usual_mode(tmp)
        os.replace(tmp, path)
        tmp = None
    finally:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)
    return path


class _Lines(Task):
    """Frames done as lines `scenec: rendered k/N frames, T s, ETA E s` to a plain callable."""

    def __init__(self, say: Callable[[str], None], total: int, where: str):
        self._say, self._total, self._where = say, total, f" {where}" if where else ""
        self._done, self._start = 0, time.perf_counter()

    def advance(self, n: int = 1, stage: str | None = None) -> None:
        self._done += n
        elapsed = time.perf_counter() - self._start
        eta = elapsed / self._done * (self._total - self._done)
        self._say(f"scenec: rendered {self._done}/{self._total} frames{self._where}, "
                  f"{elapsed:.0f} s, ETA {eta:.0f} s")


def frame_progress(progress, total: int, where: str = "") -> Task | None:
    """What the frames rendered report to: a bar of a Progress (scenec/progress.py: tqdm on a
    terminal, frames done of `total`, rate and ETA), lines to a plain callable, or None."""
    if progress is None:
        return None
    if isinstance(progress, Progress):
        return progress.task(f"render frames{' ' + where if where else ''}", total=total,
                             unit="frame")
    return _Lines(progress, total, where)
