"""The snake-on-stairs scene with a ~100k-triangle snake, compiled end to end: seconds per stage
(from report.json), and ray casting of the contact grid against raw embreex in the same run.

    .venv/bin/python bench/placement.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from scenec.compile import compile_scene
from scenec.lang.resolve import load_scene
from scenec.raycast import Raycaster

ROOT = Path(__file__).resolve().parent.parent
SCENE = (ROOT / "scenes" / "snake_stairs.place").read_text().replace(
    "snake { length 4.2  radius 0.11 }", "snake { length 4.2  radius 0.11  rings 1600  segments 32 }")


def _best(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def raycast_ratio(scene) -> tuple[float, float]:
    """(scenec rays/s, raw embreex rays/s) on the camera's rays through every pixel.

    Raw embreex gets the same float64 rays and returns float32 distances (`query="DISTANCE"`);
    scenec also returns points, normals, in/out and mesh ids, with the distance solved again in
    double precision against the hit triangle's plane."""
    from embreex.mesh_construction import TriangleMesh
    from embreex.rtcore_scene import EmbreeScene

    cam = scene.camera
    pixels = cam.pixel_grid()[:: max(1, cam.width * cam.height // 200_000)]
    origins, directions = cam.rays(pixels)
    caster = Raycaster([s.mesh for s in scene.solids])
    raw = EmbreeScene(robust=True)
    for s in scene.solids:
        TriangleMesh(scene=raw, vertices=(s.mesh.vertices - caster.centre).astype(np.float32),
                     indices=s.mesh.faces.astype(np.int32))
    centre = caster.centre

    def raw_query():
        # what a caller with the camera's float64 rays does: convert, ask for the distances
        return raw.run((origins - centre).astype(np.float32), directions.astype(np.float32),
                       query="DISTANCE")

    ours = _best(lambda: caster.first_hits(origins, directions))
    theirs = _best(raw_query)
    return len(origins) / ours, len(origins) / theirs


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "snake_stairs.place"
        path.write_text(SCENE)
        scene = load_scene(path)
        print(f"snake: {len(scene.models[0].mesh.faces):,} triangles")
        compile_scene(scene, Path(tmp) / "warm", "bench")  # numba cache, imports
        start = time.perf_counter()
        result = compile_scene(scene, Path(tmp) / "out", "bench")
        total = time.perf_counter() - start
        entry = next(iter(result.report["placements"].values()))
        for stage, seconds in entry["seconds"].items():
            print(f"  {stage:<10} {seconds:8.3f} s")
        print(f"  {'emit+rest':<10} {total - sum(entry['seconds'].values()):8.3f} s")
        clearance = entry["seconds"].get("clearance", 0.0)
        print(f"compile end to end: {total:.2f} s (goal <= 1 s); clearance {clearance:.3f} s = "
              f"{100 * clearance / total:.0f}% of it (goal <= 10%)")
        ours, raw = raycast_ratio(scene)
        print(f"ray casting: {ours / 1e6:.2f} M rays/s vs raw embreex {raw / 1e6:.2f} M rays/s "
              f"= {100 * ours / raw:.0f}% (target >= 90%)")


if __name__ == "__main__":
    main()
