"""The triangle mesh every stage passes around: plain arrays, no caching, no I/O."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Material:
    """A part's own look (from an MTL, a GLB or a built-in model): a colour, linear RGB in
    [0, 1] as POV-Ray's `color rgb` under `assumed_gamma 1.0`, and how much light passes
    (`transmit`, 1 - alpha)."""

    name: str
    color: tuple[float, float, float]
    transmit: float = 0.0


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh with per-vertex normals and, optionally, a material per face.

    vertices: (n, 3) float64 positions.
    faces:    (m, 3) int64 vertex indices, counter-clockwise seen from outside in a
              right-handed frame (the winding POV-Ray ignores, but normals must agree).
    normals:  (n, 3) float64 unit vertex normals. Sharp creases are made by duplicating
              vertices, so one normal per vertex is always enough.
    parts:    (m,) int64 index into `materials` per face, -1 where the face has no material
              of its own (it takes the object's pigment); None: no face has one.
    materials: the materials `parts` refers to.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    parts: np.ndarray | None = None
    materials: tuple[Material, ...] = ()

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
        if self.parts is not None:
            parts = np.ascontiguousarray(self.parts, dtype=np.int64)
            if parts.shape != (len(self.faces),):
                raise ValueError(f"parts {parts.shape} must be one per face ({len(self.faces)},)")
            if parts.size and (parts.min() < -1 or parts.max() >= len(self.materials)):
                raise ValueError("parts must index `materials` (or be -1)")
            object.__setattr__(self, "parts", parts)
        object.__setattr__(self, "materials", tuple(self.materials))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float: the axis-aligned bounding box [min, max] (one compiled pass: numpy's
        reduction down the rows took 70 ms at 500k vertices, and the stages ask several times;
        min and max are exact, so the same numbers; NaN and zeros, whose sign a tie decides,
        left to numpy)."""
        v = self.vertices
        if v.dtype != np.float64 or not v.flags.c_contiguous or len(v) < 1 << 16:
            return np.stack([v.min(axis=0), v.max(axis=0)])  # small: no kernel call
        from .ops import rows_box  # imported here: ops imports this module

        box = rows_box(v)
        if np.isfinite(box).all() and box.all():
            return box
        return np.stack([v.min(axis=0), v.max(axis=0)])

    def face_parts(self) -> np.ndarray:
        """(m,) int64 material per face, -1 for none (all -1 when `parts` is None)."""
        return self.parts if self.parts is not None else np.full(len(self.faces), -1, np.int64)

    def with_geometry(self, vertices: np.ndarray, faces: np.ndarray, normals: np.ndarray,
                      face_source: np.ndarray | None = None) -> Mesh:
        """A mesh with new arrays and this one's materials; face i of the result comes from face
        face_source[i] of this one (None: the faces correspond one to one)."""
        parts = self.parts
        if parts is not None and face_source is not None:
            parts = parts[np.asarray(face_source, dtype=np.int64)]
        return Mesh(vertices, faces, normals, parts, self.materials)
