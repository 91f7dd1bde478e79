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


def _tessellate(control: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points (p, n+1, n+1, 3) of every patch on an (n+1)^2 parameter grid, their exact
    unnormalised normals S_u x S_v (same shape; zero where a patch edge collapses to a pole),
    and the faces.

    Faces index the flattened points: patch q's vertex [i, j] is q (n+1)^2 + i (n+1) + j.
    """
    basis, slope = bernstein3(np.linspace(0.0, 1.0, n + 1))
    points = np.einsum("ui,vj,pijk->puvk", basis, basis, control)
    du = np.einsum("ui,vj,pijk->puvk", slope, basis, control)
    dv = np.einsum("ui,vj,pijk->puvk", basis, slope, control)
    grid = ops.grid_faces(n + 1, n + 1)
    offsets = np.arange(len(control), dtype=np.int64)[:, None, None] * (n + 1) ** 2
    return points, np.cross(du, dv), (grid[None] + offsets).reshape(-1, 3)


def teapot(size: float, subdivisions: int, smooth: float = 30.0) -> Mesh:
    """The teapot `size` tall standing on y = 0, its body axis on the y axis, spout toward +x.

    Each patch becomes a subdivisions x subdivisions grid with the patches' exact normals
    (-(S_u x S_v): the patches' u x v points inward, so the grid faces are reversed too).
    Coincident vertices of neighbouring patches are welded where their normals are within
    `smooth` degrees (the seams where the patches join smoothly) and kept apart where they meet
    at a crease (the lid's rim, the body's). Where a patch edge collapses to a pole (the lid's
    knob, the bottom) S_u x S_v vanishes and the area-weighted normal of the faces is used; the
    triangles collapsed there are dropped.
    """
    control = load_patches() @ _YUP_FROM_ZUP.T
    points, exact, faces = _tessellate(control, subdivisions)
    vertices = points.reshape(-1, 3)
    exact = -exact.reshape(-1, 3)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    scale = size / (hi[1] - lo[1])
    vertices = (vertices - [0.0, lo[1], 0.0]) * scale
    length = np.linalg.norm(exact, axis=1)
    pole = length <= 1e-9 * max(float(length.max()), 1e-300)
    unit = np.where(pole[:, None], 0.0, ops.normalize(exact))  # zero: no normal, joins any
    index, first = ops.weld(vertices, 1e-7 * size, unit, np.cos(np.radians(max(smooth, 0.0))))
    summed = np.stack([np.bincount(index, unit[:, k], minlength=len(first)) for k in range(3)],
                      axis=1)
    faces = index[faces][:, ::-1]
    normals = ops.normalize(summed)
    at_pole = np.linalg.norm(summed, axis=1) <= 1e-12  # only poles met there
    normals[at_pole] = ops.smooth_normals(vertices[first], faces)[at_pole]
    return ops.drop_degenerate(Mesh(vertices[first], faces, normals))
