"""The triangle mesh every stage passes around: plain arrays, no caching, no I/O."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh with per-vertex normals.

    vertices: (n, 3) float64 positions.
    faces:    (m, 3) int64 vertex indices, counter-clockwise seen from outside in a
              right-handed frame (the winding POV-Ray ignores, but normals must agree).
    normals:  (n, 3) float64 unit vertex normals. Sharp creases are made by duplicating
              vertices, so one normal per vertex is always enough.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "vertices", np.ascontiguousarray(self.vertices, dtype=np.float64))
        object.__setattr__(self, "faces", np.ascontiguousarray(self.faces, dtype=np.int64))
        object.__setattr__(self, "normals", np.ascontiguousarray(self.normals, dtype=np.float64))
        if self.vertices.ndim != 2 or self.vertices.shape[1] != 3:
            raise ValueError(f"vertices must be (n, 3), got {self.vertices.shape}")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise ValueError(f"faces must be (m, 3), got {self.faces.shape}")
        if self.normals.shape != self.vertices.shape:
            raise ValueError(f"normals {self.normals.shape} must match vertices {self.vertices.shape}")

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float: the axis-aligned bounding box [min, max]."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])
