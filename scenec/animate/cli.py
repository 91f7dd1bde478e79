"""`scenec render --frames`: the command's output for an animated scene (frames.py does the work)."""

from __future__ import annotations

import sys
from pathlib import Path


def render_frames_command(args, scene, result, outdir: Path) -> int:
    from .frames import render_frames

    n = scene.animation.frames
    if not args.quiet:
        print(f"scenec: rendering {n} frames at {scene.width}x{scene.height} with povray ...",
              file=sys.stderr)
    gif = args.output
    if gif is not None and gif.suffix != ".gif":
        gif = gif.with_suffix(".gif")
    frames = render_frames(result.pov, outdir, scene.name, n, scene.animation.fps, scene.width,
                           scene.height, antialias=not args.no_antialias, jobs=args.jobs,
                           gif=gif, progress=args.console, scheduler=args.scheduler,
                           report=result.report)
    for message in frames.warnings:
        args.console.warning(message)
    made = f"{frames.gif}" + (f" and {frames.mp4}" if frames.mp4 else " (no MP4: imageio-ffmpeg "
                              "is not installed)")
    where = f" on the Dask cluster at {args.scheduler}" if args.scheduler else ""
    reused = f", {frames.reused} unchanged since the last run" if frames.reused else ""
    if not args.quiet:  # -q prints nothing but errors, as for a still render
        print(f"scenec: rendered {n} frames{where}{reused} to {frames.pngs[0].parent} and {made} in "
              f"{frames.seconds:.1f} s")
    return 0
