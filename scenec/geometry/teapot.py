"""The Utah teapot: Newell's 32 bicubic Bézier patches tessellated into one smooth mesh.

The patch data (scenec/data/teapot_bezier_patches.txt) is z-up; the mesh is y-up, turned by a
proper rotation so the winding stays counter-clockwise seen from outside.
"""

from __future__ import annotations

from functools import cache
from importlib.resources import files

import numpy as np

from scenec.geometry import ops
from scenec.geometry.mesh import Mesh

__all__ = ["bernstein3", "load_patches", "teapot"]

# Rotation by -90 degrees about x: data (x, y, z) with z up -> (x, z, -y) with y up.
_YUP_FROM_ZUP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


@cache
def _patches_text() -> str:
    return (files("scenec") / "data" / "teapot_bezier_patches.txt").read_text(encoding="utf-8")


def load_patches() -> np.ndarray:
    """(32, 4, 4, 3) float control points, [patch, u row, v column, xyz], z up, as stored."""
    rows = [line.split() for line in _patches_text().splitlines()
            if line.strip() and not line.lstrip().startswith("#")]
    return np.asarray(rows, dtype=np.float64).reshape(-1, 4, 4, 3)


def bernstein3(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(len(t), 4) float cubic Bernstein basis B_i(t) and its derivative dB_i/dt."""
    t = np.asarray(t, dtype=np.float64)[:, None]
    s = 1.0 - t
    basis = np.hstack([s**3, 3 * t * s**2, 3 * t**2 * s, t**3])
    derivative = np.hstack([-3 * s**2, 3 * s**2 - 6 * t * s, 6 * t * s - 3 * t**2, 3 * t**2])
    return basis, derivative


def _tessellate(control: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Points (p, n+1, n+1, 3) of every patch on an (n+1)^2 parameter grid, and the faces.

    Faces index the flattened points: patch q's vertex [i, j] is q (n+1)^2 + i (n+1) + j.
    """
    basis, _ = bernstein3(np.linspace(0.0, 1.0, n + 1))
    points = np.einsum("ui,vj,pijk->puvk", basis, basis, control)
    grid = ops.grid_faces(n + 1, n + 1)
    offsets = np.arange(len(control), dtype=np.int64)[:, None, None] * (n + 1) ** 2
    return points, (grid[None] + offsets).reshape(-1, 3)


def teapot(size: float, subdivisions: int) -> Mesh:
    """The teapot `size` tall standing on y = 0, its body axis on the y axis, spout toward +x.

    Each patch becomes a subdivisions x subdivisions grid; coincident vertices of neighbouring
    patches are welded so normals (area-weighted, `ops.smooth_normals`) are smooth across
    seams, and the triangles collapsed at the lid's and bottom's poles are dropped. The patches'
    u x v points inward, so the grid faces are reversed.
    """
    control = load_patches() @ _YUP_FROM_ZUP.T
    points, faces = _tessellate(control, subdivisions)
    vertices = points.reshape(-1, 3)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    scale = size / (hi[1] - lo[1])
    vertices = (vertices - [0.0, lo[1], 0.0]) * scale
    index, first = ops.weld(vertices, 1e-7 * size)
    vertices = vertices[first]
    faces = index[faces][:, ::-1]
    mesh = Mesh(vertices, faces, np.zeros_like(vertices))
    mesh = ops.drop_degenerate(mesh)
    return Mesh(mesh.vertices, mesh.faces, ops.smooth_normals(mesh.vertices, mesh.faces))
