"""Whole compile against model size (issue 11): a ringed tube (an OBJ file) placed on the
snake-on-stairs scene at 10k, 100k, 1M and 4M triangles, each compiled by `scenec compile` in its
own process, with its wall time, peak resident memory (os.wait4's ru_maxrss) and the stage
seconds of report.json.

Same-run baselines: the seconds per million triangles against the 100k row (linearity), and the
peak memory of a process that only imports the compiler (its fixed cost, subtracted before the
bytes per triangle, B/tri); "B/tri>10k" is the slope above the 10k row's peak instead, (peak -
peak at 10k) / (triangles - 10k): what each triangle adds once numba, its kernels and scipy are
loaded (~130 MB that a process importing the compiler has not paid yet).

    .venv/bin/python bench/scale.py [max_triangles] [--against CHECKOUT]

max_triangles defaults to 4000000 (OBJ files are cached). --against runs every compile a second
time, right after, with the scenec of another checkout (say `git worktree add /tmp/main main`),
and prints its row below: the same-run baseline for a change (the machines are shared).

Goals: linear, 1M <= 4 s, 4M <= 15 s, peak memory <= 250 bytes per triangle.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CACHE = Path(tempfile.gettempdir()) / "scenec-bench-scale"
SIZES = (10_000, 100_000, 1_000_000, 4_000_000)
GOALS = {1_000_000: 4.0, 4_000_000: 15.0}
SCENE = """\
image  {{ width 320 height 240 }}
camera {{ location <-4.2, 3.4, -5.2>  look_at <0.9, 0.55, 0.2>  angle 55 }}
light  {{ location <-10, 14, -8> }}
solid floor  {{ plane {{ size 80 }} }}
solid stairs {{ stairs {{ steps 5  width 2.4  depth 0.55  rise 0.3 }}  translate <-0.2, 0, 0> }}
model tube {{ mesh "{obj}" }}
path climb {{ fractions <0.12, 0.88> <0.3, 0.8> <0.42, 0.66> <0.5, 0.56> <0.58, 0.43> <0.63, 0.36> }}
place tube along climb {{ samples 160 9  lattice 80 4 2  span 0.02 0.98 }}
"""


def tube(triangles: int, radius: float = 0.11, length: float = 4.2):
    """vertices (n, 3), faces (m, 3) of a capped ringed tube with about `triangles` faces
    (segments ~ sqrt(triangles / 60), so its quads stay roughly square)."""
    segments = max(8, int(round(np.sqrt(triangles / 60.0))) * 2)
    rings = max(2, (triangles - 2 * segments) // (2 * segments) + 1)
    x = np.linspace(0.0, length, rings)
    theta = -0.5 * np.pi + 2.0 * np.pi * np.arange(segments) / segments
    xx, tt = np.meshgrid(x, theta, indexing="ij")
    ring = np.stack([xx, radius + radius * np.sin(tt), radius * np.cos(tt)], -1).reshape(-1, 3)
    vertices = np.concatenate([ring, [[0.0, radius, 0.0], [length, radius, 0.0]]])
    i, k = np.meshgrid(np.arange(rings - 1), np.arange(segments), indexing="ij")
    a, b = i * segments + k, i * segments + (k + 1) % segments
    c, d = a + segments, b + segments
    side = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3),
                           np.stack([b, c, d], -1).reshape(-1, 3)])
    k = np.arange(segments)
    k1, top, first = (k + 1) % segments, (rings - 1) * segments, len(ring)
    caps = np.concatenate([np.stack([np.full(segments, first), k, k1], -1),
                           np.stack([np.full(segments, first + 1), top + k1, top + k], -1)])
    return vertices, np.concatenate([side, caps])


def obj_file(triangles: int) -> Path:
    """The tube's OBJ (cached across runs: writing 4M triangles with `%` takes a while)."""
    path = CACHE / f"tube_{triangles}.obj"
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        vertices, faces = tube(triangles)
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w") as f:
            for start in range(0, len(vertices), 1 << 16):
                block = vertices[start : start + (1 << 16)]
                f.write(("v %.9g %.9g %.9g\n" * len(block)) % tuple(block.ravel()))
            for start in range(0, len(faces), 1 << 16):
                block = faces[start : start + (1 << 16)] + 1
                f.write(("f %d %d %d\n" * len(block)) % tuple(block.ravel()))
        os.replace(tmp, path)
    return path


def run(argv: list[str], root: Path = ROOT) -> tuple[float, int, int, float]:
    """(wall seconds, peak RSS bytes, exit status, CPU seconds) of one child process that runs
    the scenec of checkout `root`."""
    start = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(root))
    proc = subprocess.Popen(argv, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env=env)
    err = proc.stderr.read().decode(errors="replace")  # before waiting: a full pipe blocks
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        print(err, file=sys.stderr)
    return wall, usage.ru_maxrss * 1024, proc.returncode, usage.ru_utime + usage.ru_stime


def main(max_triangles: int = SIZES[-1], against: Path | None = None) -> None:
    python = sys.executable
    _, idle_rss, _, _ = run([python, "-c", "import scenec.compile, scenec.lang.resolve, numpy"])
    print(f"fixed cost (a process that imports the compiler): {idle_rss / 2**20:.0f} MB")
    print(f"{'triangles':>10} {'wall s':>7} {'CPU s':>6} {'s/M tri':>8} {'vs 100k':>8} {'peak MB':>8} "
          f"{'B/tri':>6} {'B/tri>10k':>9}  {'goal':<24} stages (s)")
    per_m_100k = {}
    with tempfile.TemporaryDirectory() as tmp:
        for size in [s for s in SIZES if s <= max_triangles]:
            obj = obj_file(size)
            scene = Path(tmp) / f"tube_{size}.place"
            scene.write_text(SCENE.format(obj=obj))
            for label, root in [("", ROOT)] + ([("  against", against)] if against else []):
                out = Path(tmp) / f"out_{size}{label.strip()}"
                row = _row(python, scene, out, size, idle_rss, root, per_m_100k, label)
                print(row)


def _row(python, scene: Path, out: Path, size: int, idle_rss: int, root: Path,
         per_m_100k: dict, label: str) -> str:
    """One printed row: a compile of `scene` by the scenec of checkout `root`."""
    wall, rss, rc, cpu = run([python, "-m", "scenec", "compile", str(scene), "-o", str(out),
                              "--memory", "64G"], root)
    if rc:
        return f"{size:>10,} compile failed ({rc}){label}"
    report = json.loads((out / "report.json").read_text())
    entry = next(iter(report["placements"].values()))
    m = entry.get("triangles_out") or size
    per_m = wall / (size / 1e6)
    if size == 100_000:
        per_m_100k[root] = per_m
    if size == 10_000:
        per_m_100k[(root, "peak")] = rss
    low = per_m_100k.get((root, "peak"))
    slope = f"{(rss - low) / (size - 10_000):.0f}" if low and size > 10_000 else "-"
    base = per_m_100k.get(root)
    ratio = f"{per_m / base:.2f}" if base and size > 100_000 else "-"
    per_tri = (rss - idle_rss) / size
    goal = (f"<= {GOALS[size]:g} s, <= 250 B/tri" if size in GOALS else "linear")
    seconds = entry["seconds"]
    rest = wall - sum(seconds.values())  # start-up, imports, loading, emit, writing
    stages = " ".join(f"{k} {v:.2f}" for k, v in seconds.items() if v >= 0.01)
    stages += f" other {rest:.2f}"
    return (f"{size:>10,} {wall:>7.2f} {cpu:>6.2f} {per_m:>8.2f} {ratio:>8} {rss / 2**20:>8.0f} "
            f"{per_tri:>6.0f} {slope:>9}  {goal:<24} {stages} (out {m:,}){label}")


def load_rows(size: int = 1_000_000, repeats: int = 2) -> None:
    """Mesh loading alone, in this process: load_mesh (the vectorised OBJ reader) against the
    same function's trimesh path (trimesh.load_scene), both with the same crease normals."""
    from scenec.geometry import ops
    from scenec.geometry.load import _trimesh_pieces, load_mesh
    from scenec.geometry.mesh import Mesh

    path = obj_file(size)

    def through_trimesh():
        vertices, faces, parts, materials = _trimesh_pieces(path)
        return ops.crease_normals(Mesh(vertices, faces, np.zeros_like(vertices), parts,
                                       materials), 30.0)

    times = []
    for fn in (lambda: load_mesh(path), through_trimesh):
        best = np.inf
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - start)
        times.append(best)
    print(f"\nOBJ load {size:,} triangles: load_mesh {times[0]:.2f} s, through trimesh "
          f"{times[1]:.2f} s, {times[1] / times[0]:.1f}x (min of {repeats}; both with crease normals)")


if __name__ == "__main__":
    from _against import split_against  # bench/_against.py (bench/ is the script's folder)

    args, base = split_against(sys.argv[1:])
    main(*(int(x) for x in args[:1]), against=base)
    load_rows()
