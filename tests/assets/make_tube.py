"""Write tests/assets/tube.obj: a ringed, capped tube (radius 0.2, length 6 along +x from x = 0).

61 rings at x = 0, 0.1, ..., 6 of 24 vertices each (one straight below the axis, at y = 0), two
cap centres; 2,928 triangles, watertight, outward winding. The axis is y = 0.2, z = 0, so the
tube rests on y = 0. A vertex's ring is its x; the cap centres are the only vertices on the axis.

    .venv/bin/python tests/assets/make_tube.py        # deterministic: same bytes every run
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

RADIUS, LENGTH, RINGS, SEGMENTS = 0.2, 6.0, 61, 24


def tube(radius: float = RADIUS, length: float = LENGTH, rings: int = RINGS,
         segments: int = SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """vertices (rings * segments + 2, 3) float and faces (m, 3) int of the capped tube."""
    x = np.linspace(0.0, length, rings)
    theta = -0.5 * np.pi + 2.0 * np.pi * np.arange(segments) / segments
    xx, tt = np.meshgrid(x, theta, indexing="ij")
    ring = np.stack([xx, radius + radius * np.sin(tt), radius * np.cos(tt)], axis=-1).reshape(-1, 3)
    ends = np.array([[0.0, radius, 0.0], [length, radius, 0.0]])
    vertices = np.concatenate([ring, ends])
    i, k = np.meshgrid(np.arange(rings - 1), np.arange(segments), indexing="ij")
    a, b = i * segments + k, i * segments + (k + 1) % segments
    c, d = a + segments, b + segments
    # theta grows from -y toward +z: (b - a) x (c - a) points outward for this order.
    side = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3), np.stack([b, c, d], -1).reshape(-1, 3)])
    first, last = len(ring), len(ring) + 1
    k = np.arange(segments)
    k1 = (k + 1) % segments
    top = (rings - 1) * segments
    caps = np.concatenate([np.stack([np.full(segments, first), k, k1], -1),
                           np.stack([np.full(segments, last), top + k1, top + k], -1)])
    return vertices, np.concatenate([side, caps]).astype(np.int64)


def obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    """An OBJ file of the mesh, fixed formatting (one `%` format over the flattened arrays)."""
    header = "# scenec test asset: ringed tube, written by tests/assets/make_tube.py\n"
    v = ("v %.9g %.9g %.9g\n" * len(vertices)) % tuple(vertices.ravel())
    f = ("f %d %d %d\n" * len(faces)) % tuple((faces + 1).ravel())
    return header + v + f


if __name__ == "__main__":
    target = Path(__file__).resolve().parent / "tube.obj"
    target.write_text(obj_text(*tube()))
    print(f"wrote {target}")
