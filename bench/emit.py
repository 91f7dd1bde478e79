"""mesh2 writer throughput: the compiled formatter (emit._text) against Python's `%` over the
flattened array (the writer before it, same bytes), in the same run, at two sizes for linearity.

Run: .venv/bin/python bench/emit.py [max_triangles]. Goal (issue 11): >= 2 M triangles/s, linear.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from scenec.emit._text import float_rows, int_rows
from scenec.emit.pov import EmitObject, mesh2_include_bytes
from scenec.geometry.mesh import Mesh
from scenec.ir import Appearance


def python_rows(array: np.ndarray, fmt: str) -> str:
    line = "  <" + ",".join([fmt] * array.shape[1]) + ">"
    return (",\n".join([line] * len(array))) % tuple(array.ravel().tolist())


def write(vertices, normals, faces, rows, irows) -> int:
    return len(rows(vertices)) + len(rows(normals)) + len(irows(faces))


def main(max_triangles: int = 1_000_000) -> None:
    rng = np.random.default_rng(0)
    float_rows(np.ones((2, 3)))  # load the numba cache
    int_rows(np.ones((2, 3), dtype=np.int64))
    print(f"{'triangles':>10} {'ours M tri/s':>13} {'python %':>9} {'ratio':>6}  goal >= 2 M/s")
    for m in (max_triangles // 4, max_triangles):
        n = m // 2  # a closed mesh has about half as many vertices as triangles
        vertices = rng.normal(size=(n, 3))
        normals = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
        faces = rng.integers(0, n, size=(m, 3))
        best = []
        for rows, irows in [(float_rows, int_rows),
                            (lambda a: python_rows(a, "%.9g"), lambda a: python_rows(a, "%d"))]:
            times = []
            for _ in range(2):
                start = time.perf_counter()
                write(vertices, normals, faces, rows, irows)
                times.append(time.perf_counter() - start)
            best.append(min(times))
        print(f"{m:>10,} {m / best[0] / 1e6:>13.2f} {m / best[1] / 1e6:>9.2f} {best[1] / best[0]:>6.1f}")


def include_rows(sizes=(1_000_000, 4_000_000), repeats: int = 3) -> None:
    """The whole NAME.inc as a compile makes it (mesh2_include_parts: checks, degenerate faces,
    normals, rows; the pieces are written one after another, never joined; rows formatted a
    piece at a time as they are written, where the checkout does so) against the str path
    it replaced (text rows in one f-string, then encoded). On a checkout without the pieces
    (--against in scale.py's sense: run this file from another checkout) mesh2_include_bytes."""
    from scenec.emit import pov
    from scenec.emit.pov import drop_degenerate_faces

    parts = getattr(pov, "mesh2_include_parts", mesh2_include_bytes)

    def ours(obj: EmitObject, scene_file: str) -> int:
        """The include's bytes as a compile writes them: each piece, or each chunk of a piece
        that is formatted as it is written (emit._text.Rows), counted."""
        total = 0
        for piece in parts(obj, scene_file):
            if isinstance(piece, (bytes, bytearray, memoryview)):
                total += len(piece)
            else:
                total += sum(len(chunk) for chunk in piece)
        return total

    def text_path(obj: EmitObject) -> bytes:
        mesh = obj.mesh
        faces = drop_degenerate_faces(mesh)
        normals = mesh.normals / np.linalg.norm(mesh.normals, axis=1, keepdims=True)
        return (f"head\n{float_rows(mesh.vertices)}\n{float_rows(normals)}\n{int_rows(faces)}\n"
                .encode())

    rng = np.random.default_rng(1)
    print(f"\n{'include':>10} {'bytes M tri/s':>14} {'str+encode':>11} {'ratio':>6}"
          "  goal >= 2 M/s, linear to 4M")
    for m in sizes:
        n = m // 2
        vertices = rng.normal(size=(n, 3))
        # faces over neighbouring vertices, as a real mesh's (random ones would measure cache
        # misses of the degenerate-face test that no model makes)
        faces = (np.arange(m)[:, None] // 2 + np.array([[0, 1, 2]])) % n
        mesh = Mesh(vertices, faces, vertices)
        obj = EmitObject("tube", mesh, Appearance(), "bench")
        best = []
        for fn in (ours, lambda o, _: text_path(o)):
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                fn(obj, "bench.place")
                times.append(time.perf_counter() - start)
            best.append(min(times))
        print(f"{m:>10,} {m / best[0] / 1e6:>14.2f} {m / best[1] / 1e6:>11.2f} {best[1] / best[0]:>6.2f}")


if __name__ == "__main__":
    main(*(int(x) for x in sys.argv[1:2]))
    include_rows()
