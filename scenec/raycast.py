"""First hits of many rays against the scene's solids, through Embree (embreex, robust mode).

Embree works in single precision; the ray parameter it reports is refined in double precision
against the plane of the triangle it hit, so hits lie on the terrain to ~1e-12 relative instead
of ~1e-7 (a placed model then rests on the surface rather than a hair above or below it).
Geometry is shifted to its bounding-box centre before it goes to Embree, for the same reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry.mesh import Mesh

_FAR = 1e30


@dataclass(frozen=True)
class Hits:
    """Per ray: `t` (n,) float distance along the unit direction (inf on a miss), `points` (n, 3),
    `normals` (n, 3) unit geometric normals facing the ray's origin, `mesh` (n,) int index of the
    mesh hit (-1 on a miss), `face` (n,) int triangle index within that mesh, `front` (n,) bool:
    the ray met the outside of the face (its winding normal points back at the ray), so a ray
    whose first hit is not `front` started inside a closed solid."""

    t: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    mesh: np.ndarray
    face: np.ndarray
    front: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.mesh >= 0


class Raycaster:
    """An Embree scene of fixed meshes. Build a new one to add a mesh (`with_mesh`)."""

    def __init__(self, meshes: list[Mesh]):
        from embreex.mesh_construction import TriangleMesh
        from embreex.rtcore_scene import EmbreeScene

        self.meshes = list(meshes)
        if self.meshes:
            allv = np.concatenate([m.vertices for m in self.meshes])
            self.centre = 0.5 * (allv.min(axis=0) + allv.max(axis=0))
            self.size = float(np.ptp(allv, axis=0).max())
        else:
            self.centre = np.zeros(3)
            self.size = 0.0
        self._scene = EmbreeScene(robust=True)
        for m in self.meshes:
            if len(m.faces):
                TriangleMesh(scene=self._scene, vertices=(m.vertices - self.centre).astype(np.float32),
                             indices=m.faces.astype(np.int32))
        # Embree numbers geometries in insertion order, skipping none of the non-empty ones.
        self._geom_to_mesh = np.array([i for i, m in enumerate(self.meshes) if len(m.faces)], np.int64)

    def with_mesh(self, mesh: Mesh) -> Raycaster:
        return Raycaster(self.meshes + [mesh])

    def first_hits(self, origins: np.ndarray, directions: np.ndarray,
                   t_min: float | np.ndarray = 0.0) -> Hits:
        """First hits along rays origins + t directions, t > t_min.

        origins, directions: (n, 3) float; directions need not be unit (they are normalised)."""
        origins = np.asarray(origins, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
        n = len(origins)
        t_min = np.broadcast_to(np.asarray(t_min, dtype=np.float64), (n,))
        start = origins + t_min[:, None] * directions - self.centre
        if not self._geom_to_mesh.size or n == 0:
            return self._misses(n)
        out = self._scene.run(start.astype(np.float32), directions.astype(np.float32), output=1)
        geom = out["geomID"].astype(np.int64)
        hit = geom >= 0
        mesh = np.full(n, -1, np.int64)
        mesh[hit] = self._geom_to_mesh[geom[hit]]
        face = np.where(hit, out["primID"].astype(np.int64), -1)
        t = np.full(n, np.inf)
        normals = np.zeros((n, 3))
        if hit.any():
            tri = self._triangles(mesh[hit], face[hit])
            ng = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            ng /= np.linalg.norm(ng, axis=1, keepdims=True)
            o, d = origins[hit], directions[hit]
            denom = np.einsum("ij,ij->i", ng, d)
            exact = np.einsum("ij,ij->i", ng, tri[:, 0] - o) / np.where(denom == 0, 1, denom)
            coarse = out["tfar"][hit].astype(np.float64) + t_min[hit]
            t[hit] = np.where(np.abs(exact - coarse) <= 1e-3 * (1 + np.abs(coarse)), exact, coarse)
            normals[hit] = ng * np.where(denom > 0, -1.0, 1.0)[:, None]
            front = np.zeros(n, dtype=bool)
            front[hit] = denom < 0
        else:
            front = np.zeros(n, dtype=bool)
        points = origins + np.where(hit, t, 0.0)[:, None] * directions
        points[~hit] = np.nan
        return Hits(t, points, normals, mesh, face, front)

    def _triangles(self, mesh: np.ndarray, face: np.ndarray) -> np.ndarray:
        out = np.empty((len(mesh), 3, 3))
        for i in np.unique(mesh):  # a loop over meshes, not rays
            sel = mesh == i
            m = self.meshes[i]
            out[sel] = m.vertices[m.faces[face[sel]]]
        return out

    def _misses(self, n: int) -> Hits:
        return Hits(np.full(n, np.inf), np.full((n, 3), np.nan), np.zeros((n, 3)),
                    np.full(n, -1, np.int64), np.full(n, -1, np.int64), np.zeros(n, dtype=bool))

    def offset_bounds(self, points: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(n,) the signed offset s at which points + s * directions meets the terrain from above.

        Outside the terrain it is minus the distance down to it (-inf with nothing below);
        inside a solid it is the distance up to its surface, so s >= bound keeps a point out of
        the terrain along its line. directions: (n, 3) unit. Both probes start a hair above the
        point (1e-7 of the scene's size), so a point lying exactly on a face is not missed."""
        eps = 1e-7 * max(1.0, self.size)
        start = points + eps * directions
        up = self.first_hits(start, directions)
        down = self.first_hits(start, -directions)
        inside = up.hit & ~up.front  # the way up leaves a solid
        bound = np.where(down.hit & down.front, eps - down.t, -np.inf)
        return np.where(inside, eps + up.t, bound)
