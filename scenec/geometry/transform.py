"""4x4 affine transforms in POV-Ray's sense: `scale`, `rotate`, `translate` in the order written.

POV-Ray applies object modifiers left to right, each acting on the already transformed object,
so `world_from_object = M_last @ ... @ M_first`. Its `rotate <a, b, c>` turns by a degrees about
x, then b about y, then c about z. The rotation matrices here are the usual right-handed ones;
POV-Ray's picture is left-handed, but the same matrix applied to the same coordinates gives the
same points, so nothing is mirrored (the handedness lives only in the camera).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .mesh import Mesh
from .ops import normalize


def scale_matrix(factors: np.ndarray) -> np.ndarray:
    """(4, 4) float scaling by (3,) float factors."""
    m = np.eye(4)
    m[0, 0], m[1, 1], m[2, 2] = np.asarray(factors, dtype=np.float64)
    return m


def translate_matrix(offset: np.ndarray) -> np.ndarray:
    """(4, 4) float translation by (3,) float offset."""
    m = np.eye(4)
    m[:3, 3] = np.asarray(offset, dtype=np.float64)
    return m


def _axis_rotation(axis: int, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(4)
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


def rotate_matrix(degrees: np.ndarray) -> np.ndarray:
    """(4, 4) float: POV-Ray's `rotate <x, y, z>`, i.e. Rz @ Ry @ Rx (x applied first)."""
    ax, ay, az = np.asarray(degrees, dtype=np.float64)
    return _axis_rotation(2, az) @ _axis_rotation(1, ay) @ _axis_rotation(0, ax)


def compose(matrices: Sequence[np.ndarray]) -> np.ndarray:
    """The transform that applies `matrices` in the order given (first element first)."""
    out = np.eye(4)
    for m in matrices:
        out = m @ out
    return out


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(n, 3) float points mapped by the (4, 4) affine `matrix`."""
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def transform_mesh(mesh: Mesh, matrix: np.ndarray) -> Mesh:
    """The mesh moved by `matrix`; normals by the inverse transpose; a mirror flips the winding."""
    if np.allclose(matrix, np.eye(4), rtol=0.0, atol=0.0):
        return mesh
    linear = matrix[:3, :3]
    normals = normalize(mesh.normals @ np.linalg.inv(linear))  # n' = M^-T n, row-vector form
    faces = mesh.faces if np.linalg.det(linear) > 0 else mesh.faces[:, ::-1]
    return mesh.with_geometry(transform_points(matrix, mesh.vertices), faces, normals)
