"""Animation (issue 14): the per-frame compile's cost, and frames per second of the local pool
with 1 and with 2 povray processes and of a 2-worker Dask LocalCluster, measured in the same
run on scenes/snake_slide.place made N frames long (the machine is shared: read the ratios);
and the springs' per-frame cost warm-started from the previous frame against cold (from the taut
string), on scenes/snake_bridge.place with its height keyed so that every frame relaxes a
different surface.

    .venv/bin/python bench/animate.py            # 8 frames at 320x240
    .venv/bin/python bench/animate.py 12 160 120 # frames, width, height
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from scenec.animate.frames import render_frames
from scenec.animate.keys import at_frame
from scenec.compile import compile_scene
from scenec.lang.resolve import Overrides, load_scene

ROOT = Path(__file__).resolve().parents[1]


def warm_vs_cold(frames: int) -> None:
    """Per-frame springs seconds and solver iterations, warm start against cold, same run."""
    from scenec.animate.compile import place_frames

    text = (ROOT / "scenes" / "snake_bridge.place").read_text()
    text = re.sub(r"frames \d+", f"frames {frames}", text)
    text = text.replace("span 0 0.5 at 0, 0.5 1 at 3", f"span 0 0.5 at 0, 0.5 1 at {frames - 1}\n"
                        f"  height 0.16 at 0, 0.2 at {frames - 1}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "snake_bridge.place"
        path.write_text(text)
        scene = load_scene(path, Overrides(160, 120))
        place_frames(scene)  # warm up
        print(f"springs over {frames} frames, every frame a different surface (height keyed):")
        print(f"{'start':<6} {'seconds':>8} {'s/frame':>8} {'iterations':>11} {'passes':>7} {'relaxed':>8}")
        for label, warm in (("cold", False), ("warm", True)):
            _, placed, _ = place_frames(scene, warm_start=warm)
            reports = [p.report for p in placed[0]]
            seconds = sum(r["seconds"].get("springs", 0.0) for r in reports)
            spring = [r["springs"] for r in reports]
            print(f"{label:<6} {seconds:8.3f} {seconds / frames:8.3f} "
                  f"{sum(s['iterations'] for s in spring):>11} {sum(s['rounds'] for s in spring):>7} "
                  f"{sum(bool(s['converged']) for s in spring):>5}/{frames}")


def main(frames: int = 8, width: int = 320, height: int = 240) -> None:
    warm_vs_cold(frames)
    text = (ROOT / "scenes" / "snake_slide.place").read_text()
    text = re.sub(r"frames \d+", f"frames {frames}", text)
    text = text.replace("at 3\n", f"at {frames - 1}\n")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        scene_path = tmp / "snake_slide.place"
        scene_path.write_text(text)
        scene = load_scene(scene_path, Overrides(width, height))
        still = load_scene(scene_path, Overrides(width, height))
        # warm up (imports, numba's cached kernels) so that neither side pays for it
        compile_scene(replace(still, animation=None), tmp / "warm", scene_path.name)
        start = time.perf_counter()
        result = compile_scene(scene, tmp / "out", scene_path.name)
        animated = time.perf_counter() - start
        stills = []
        for k in range(frames):  # each frame as a still scene: the baseline per frame
            frame_k = replace(still, animation=None,
                              placements=tuple(at_frame(p, k) for p in still.placements))
            start = time.perf_counter()
            compile_scene(frame_k, tmp / f"still{k}", scene_path.name)
            stills.append(time.perf_counter() - start)
        one = sum(stills)
        print(f"compile: {frames} frames as one animation {animated:.2f} s "
              f"({animated / frames:.2f} s/frame); as {frames} still scenes {one:.2f} s; "
              f"ratio {animated / one:.2f}")
        rows = []
        for jobs in (1, 2):
            r = render_frames(result.pov, tmp / "out", scene.name, frames, scene.animation.fps,
                              width, height, jobs=jobs)
            rows.append((f"local, {jobs} povray", r.seconds, frames / r.seconds))
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            LocalCluster = None
        if LocalCluster is not None:
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                r = render_frames(result.pov, tmp / "out", scene.name, frames,
                                  scene.animation.fps, width, height, scheduler=client,
                                  report=result.report)
                rows.append(("dask, 2 workers", r.seconds, frames / r.seconds))
        base = rows[0][2]
        print(f"render {frames} frames at {width}x{height} ({os.cpu_count()} cores), incl. GIF+MP4:")
        print(f"{'':<16} {'seconds':>8} {'frames/s':>9} {'vs local 1':>11}")
        for what, seconds, fps in rows:
            print(f"{what:<16} {seconds:8.2f} {fps:9.2f} {fps / base:11.2f}")


if __name__ == "__main__":
    main(*[int(a) for a in sys.argv[1:]])
