"""Writes stairs.obj and stairs.mtl (scenes/obj_blocks.place): 3 steps with shared corners,
treads and risers in MTL materials, the sides, back and bottom in none. Run from the repository
root: `.venv/bin/python scenes/parts/make_stairs.py`."""

from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
N, RISE, RUN, HALF = 3, 0.3, 0.4, 0.6


def main() -> None:
    poly = [(0.0, 0.0), (N * RUN, 0.0), (N * RUN, N * RISE)]
    for i in range(N - 1, 0, -1):
        poly += [(i * RUN, (i + 1) * RISE), (i * RUN, i * RISE)]
    poly = np.array(poly + [(0.0, RISE)])
    m = len(poly)
    vertices = np.concatenate([np.c_[poly, np.full(m, -HALF)], np.c_[poly, np.full(m, HALF)]])
    faces, kinds = [], []
    k = (2 + np.arange(m - 2)) % m  # the sides: fans from the bottom-back corner (vertex 1)
    for a, b in zip(k, (k + 1) % m, strict=True):
        faces += [(1 + m, a + m, b + m), (1, b, a)]
        kinds += ["", ""]
    for e in range(m):  # one quad per profile edge, outward (counter-clockwise seen from outside)
        f = (e + 1) % m
        d = poly[f] - poly[e]
        kind = "tread" if d[1] == 0 and d[0] < 0 else "riser" if d[0] == 0 and d[1] < 0 else ""
        faces += [(e, f, f + m), (e, f + m, e + m)]
        kinds += [kind, kind]
    lines = ["# A staircase of 3 steps with shared corners (scenes/obj_blocks.place), written by",
             "# make_stairs.py: treads and risers in MTL materials, the other faces in none.",
             "mtllib stairs.mtl"]
    lines += [f"v {x:g} {y:g} {z:g}" for x, y, z in vertices]
    current = None
    for i in sorted(range(len(faces)), key=lambda i: kinds[i]):
        if kinds[i] != current:
            current = kinds[i]
            lines.append(f"usemtl {current}" if current else "g plain")
        lines.append("f " + " ".join(str(v + 1) for v in faces[i]))
    (HERE / "stairs.obj").write_text("\n".join(lines) + "\n")
    (HERE / "stairs.mtl").write_text(
        "# stairs.obj's materials: Kd, linear RGB (POV-Ray's `color rgb` with assumed_gamma 1)\n"
        "newmtl tread\nKd 0.72 0.52 0.3\nnewmtl riser\nKd 0.92 0.9 0.85\n")


if __name__ == "__main__":
    main()
