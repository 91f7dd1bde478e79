"""First hits of many rays against the scene's solids, through Embree (embreex, robust mode).

Embree works in single precision; it is asked only which triangle each ray meets first, and the
distance is solved in double precision against that triangle's plane, so hits lie on the terrain
to ~1e-12 relative instead of ~1e-7 (a placed model then rests on the surface rather than a hair
above or below it).
Geometry is shifted to its bounding-box centre before it goes to Embree, for the same reason.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from .geometry.mesh import Mesh
from .jit import njit

#: Points per block of offset_bounds' probes (bounded memory; the rays are independent).
_PROBE_BLOCK = 1 << 16
#: offset_bounds splits calls of at least this many points across threads.
_THREAD_MIN = 1 << 15
#: A `reach`'s way down runs this many probe offsets (1e-7 of the scene) further: Embree's
#: single-precision distances are within one offset of the double-precision ones.
_REACH_MARGIN = 64.0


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


@njit(cache=True)
def _prepare(origins, directions, t_min, centre):
    """Unit directions (float64), and the float32 starts and directions Embree takes."""
    n = origins.shape[0]
    start32 = np.empty((n, 3), np.float32)
    dir32 = np.empty((n, 3), np.float32)
    unit = np.empty((n, 3))
    for i in range(n):
        length = np.sqrt(directions[i, 0] ** 2 + directions[i, 1] ** 2 + directions[i, 2] ** 2)
        for k in range(3):
            d = directions[i, k] / length
            unit[i, k] = d
            dir32[i, k] = d
            start32[i, k] = origins[i, k] + t_min[i] * d - centre[k]
    return start32, dir32, unit


@njit(cache=True)
def _finish(origins, unit, face_id, corner, normal, owner, face_start):
    """Per ray: the distance to the hit face's plane in double precision, the point, the normal
    facing the origin, whether the face was met from outside, the mesh and its face index."""
    n = origins.shape[0]
    t = np.empty(n)
    points = np.empty((n, 3))
    normals = np.empty((n, 3))
    front = np.empty(n, np.bool_)
    mesh = np.empty(n, np.int64)
    face = np.empty(n, np.int64)
    for i in range(n):
        f = face_id[i]
        if f < 0:
            t[i] = np.inf
            front[i] = False
            mesh[i] = -1
            face[i] = -1
            for k in range(3):
                points[i, k] = np.nan
                normals[i, k] = 0.0
            continue
        denom = normal[f, 0] * unit[i, 0] + normal[f, 1] * unit[i, 1] + normal[f, 2] * unit[i, 2]
        num = (normal[f, 0] * (corner[f, 0] - origins[i, 0]) + normal[f, 1] * (corner[f, 1] - origins[i, 1])
               + normal[f, 2] * (corner[f, 2] - origins[i, 2]))
        ti = num / denom if denom != 0.0 else 0.0
        t[i] = ti
        sign = -1.0 if denom > 0.0 else 1.0
        for k in range(3):
            points[i, k] = origins[i, k] + ti * unit[i, k]
            normals[i, k] = sign * normal[f, k]
        front[i] = denom < 0.0
        m = owner[f]
        mesh[i] = m
        face[i] = f - face_start[m]
    return t, points, normals, front, mesh, face


def _prepare_numpy(origins, directions, t_min, centre):
    """_prepare in numpy: the same operations in the same order, so the same arrays."""
    length = np.sqrt(directions[:, 0] ** 2 + directions[:, 1] ** 2 + directions[:, 2] ** 2)
    unit = directions / length[:, None]
    start = (origins + t_min[:, None] * unit - centre).astype(np.float32)
    return start, unit.astype(np.float32), unit


def _finish_numpy(origins, unit, face_id, corner, normal, owner, face_start):
    """_finish in numpy: the same operations in the same order, so the same arrays."""
    n = len(origins)
    hit = face_id >= 0
    f = face_id[hit]
    o, d, nf = origins[hit], unit[hit], normal[f]
    denom = nf[:, 0] * d[:, 0] + nf[:, 1] * d[:, 1] + nf[:, 2] * d[:, 2]
    to = corner[f] - o
    num = nf[:, 0] * to[:, 0] + nf[:, 1] * to[:, 1] + nf[:, 2] * to[:, 2]
    safe = np.where(denom != 0.0, denom, 1.0)
    ti = np.where(denom != 0.0, num / safe, 0.0)
    t = np.full(n, np.inf)
    t[hit] = ti
    points = np.full((n, 3), np.nan)
    points[hit] = o + ti[:, None] * d
    normals = np.zeros((n, 3))
    normals[hit] = np.where(denom > 0.0, -1.0, 1.0)[:, None] * nf
    front = np.zeros(n, dtype=np.bool_)
    front[hit] = denom < 0.0
    mesh = np.full(n, -1, dtype=np.int64)
    face = np.full(n, -1, dtype=np.int64)
    mesh[hit] = owner[f]
    face[hit] = f - face_start[owner[f]]
    return t, points, normals, front, mesh, face


@njit(cache=True, nogil=True)
def _probe_rays(points, directions, eps, centre):
    """The two probes of offset_bounds: starts points + eps d (float64, as first_hits takes
    them), their unit directions, and the float32 starts and up / down directions Embree takes."""
    n = points.shape[0]
    start = np.empty((n, 3))
    unit = np.empty((n, 3))
    start32 = np.empty((n, 3), np.float32)
    up32 = np.empty((n, 3), np.float32)
    down32 = np.empty((n, 3), np.float32)
    for i in range(n):
        length = np.sqrt(directions[i, 0] ** 2 + directions[i, 1] ** 2 + directions[i, 2] ** 2)
        for k in range(3):
            s = points[i, k] + eps * directions[i, k]
            d = directions[i, k] / length
            start[i, k] = s
            unit[i, k] = d
            up32[i, k] = d
            down32[i, k] = -d
            start32[i, k] = s + 0.0 * d - centre[k]
    return start, unit, start32, up32, down32


@njit(cache=True, nogil=True)
def _plane_t(f, start, unit, i, sign, corner, normal):
    """(t, denom) of ray i (direction sign * unit) against face f's plane, as _finish solves it."""
    d0, d1, d2 = sign * unit[i, 0], sign * unit[i, 1], sign * unit[i, 2]
    denom = normal[f, 0] * d0 + normal[f, 1] * d1 + normal[f, 2] * d2
    num = (normal[f, 0] * (corner[f, 0] - start[i, 0]) + normal[f, 1] * (corner[f, 1] - start[i, 1])
           + normal[f, 2] * (corner[f, 2] - start[i, 2]))
    return (num / denom if denom != 0.0 else 0.0), denom


@njit(cache=True, nogil=True)
def _offset_from_hits(start, unit, up_face, down_face, corner, normal, eps):
    """offset_bounds from the two probes' hit faces: inside (the way up leaves a solid through a
    face's back) eps + t_up; else over a face's front below, eps - t_down; else -inf."""
    n = start.shape[0]
    bound = np.empty(n)
    for i in range(n):
        f = up_face[i]
        if f >= 0:
            t, denom = _plane_t(f, start, unit, i, 1.0, corner, normal)
            if not denom < 0.0:
                bound[i] = eps + t
                continue
        f = down_face[i]
        bound[i] = -np.inf
        if f >= 0:
            t, denom = _plane_t(f, start, unit, i, -1.0, corner, normal)
            if denom < 0.0:
                bound[i] = eps - t
    return bound


@njit(cache=True)
def _cell_range(low, high, origin, cell, n):
    """(first, last + 1) of the cells along one axis that the interval [low, high] touches,
    clipped to [0, n); first >= last + 1 when none."""
    first = int(np.floor((low - origin) / cell))
    stop = int(np.floor((high - origin) / cell)) + 1
    return max(first, 0), min(stop, n)


@njit(cache=True)
def _mark_cells(low, high, corner, normal, origin, cell, shape, margin, max_work):
    """Raycaster.surface_cells: per face, the cells of its box grown by margin (and a cell's
    rounding), kept where the face's plane passes within margin of the cell's box."""
    marked = np.zeros((shape[0], shape[1], shape[2]), np.bool_)
    half = 0.5 * cell
    slack = margin + 1e-9 * cell
    work = 0
    for f in range(low.shape[0]):
        i0, i1 = _cell_range(low[f, 0] - slack, high[f, 0] + slack, origin[0], cell, shape[0])
        j0, j1 = _cell_range(low[f, 1] - slack, high[f, 1] + slack, origin[1], cell, shape[1])
        k0, k1 = _cell_range(low[f, 2] - slack, high[f, 2] + slack, origin[2], cell, shape[2])
        if i0 >= i1 or j0 >= j1 or k0 >= k1:
            continue
        work += (i1 - i0) * (j1 - j0) * (k1 - k0)
        if work > max_work:
            return marked, False
        n0, n1, n2 = normal[f, 0], normal[f, 1], normal[f, 2]
        reach = half * (abs(n0) + abs(n1) + abs(n2)) + slack  # the cell's box against the slab
        for i in range(i0, i1):
            x = origin[0] + (i + 0.5) * cell - corner[f, 0]
            for j in range(j0, j1):
                y = origin[1] + (j + 0.5) * cell - corner[f, 1]
                for k in range(k0, k1):
                    z = origin[2] + (k + 0.5) * cell - corner[f, 2]
                    if abs(n0 * x + n1 * y + n2 * z) <= reach:
                        marked[i, j, k] = True
    return marked, True


class Raycaster:
    """An Embree scene of fixed meshes, all in one Embree geometry so a hit's primitive index is a
    row of one face table. Build a new one to add a mesh (`with_mesh`)."""

    def __init__(self, meshes: list[Mesh]):
        from embreex.mesh_construction import TriangleMesh
        from embreex.rtcore_scene import EmbreeScene

        self.meshes = list(meshes)
        counts = [len(m.faces) for m in self.meshes]
        self._face_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._owner = np.repeat(np.arange(len(counts), dtype=np.int64), counts)
        self._scene = EmbreeScene(robust=True)
        if sum(counts):
            allv = np.concatenate([m.vertices for m in self.meshes])
            self.centre = 0.5 * (allv.min(axis=0) + allv.max(axis=0))
            self.size = float(np.ptp(allv, axis=0).max())
            vert_start = np.concatenate([[0], np.cumsum([len(m.vertices) for m in self.meshes])])
            faces = np.concatenate([m.faces + vert_start[i] for i, m in enumerate(self.meshes)])
            tri = allv[faces]
            cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            length = np.linalg.norm(cross, axis=1, keepdims=True)
            # per face, in double precision: a corner and the unit winding normal (the plane)
            self._corner = tri[:, 0]
            self._normal = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
            self._low, self._high = tri.min(axis=1), tri.max(axis=1)  # each face's box
            TriangleMesh(scene=self._scene, vertices=(allv - self.centre).astype(np.float32),
                         indices=faces.astype(np.int32))
        else:
            self.centre = np.zeros(3)
            self.size = 0.0
            self._corner = self._normal = self._low = self._high = np.zeros((0, 3))

    def with_mesh(self, mesh: Mesh) -> Raycaster:
        return Raycaster(self.meshes + [mesh])

    def first_hits(self, origins: np.ndarray, directions: np.ndarray,
                   t_min: float | np.ndarray = 0.0) -> Hits:
        """First hits along rays origins + t directions, t > t_min.

        origins, directions: (n, 3) float; directions need not be unit (they are normalised).
        Embree only says which triangle each ray hits first; the distance is then solved
        against that triangle's plane in double precision."""
        origins = np.ascontiguousarray(origins, dtype=np.float64)
        directions = np.ascontiguousarray(directions, dtype=np.float64)
        n = len(origins)
        if not len(self._corner) or n == 0:
            return self._misses(n)
        t_min = np.ascontiguousarray(np.broadcast_to(np.asarray(t_min, dtype=np.float64), (n,)))
        # numpy's twins (the same arithmetic) where no kernel has started numba yet and the
        # ahead-of-time build does not serve the call: a rigid scene's preview then never pays
        # numba's ~0.8 s start for two one-pass loops
        started = "numba" in sys.modules
        prepare = (_prepare if started or _prepare.serves(origins, directions, t_min, self.centre)
                   else _prepare_numpy)
        start32, dir32, unit = prepare(origins, directions, t_min, self.centre)
        face_id = self._scene.run(start32, dir32)
        args = (origins, unit, face_id, self._corner, self._normal, self._owner, self._face_start)
        finish = _finish if started or _finish.serves(*args) else _finish_numpy
        t, points, normals, front, mesh, face = finish(*args)
        return Hits(t, points, normals, mesh, face, front)

    def _misses(self, n: int) -> Hits:
        return Hits(np.full(n, np.inf), np.full((n, 3), np.nan), np.zeros((n, 3)),
                    np.full(n, -1, np.int64), np.full(n, -1, np.int64), np.zeros(n, dtype=bool))

    def surface_cells(self, origin: np.ndarray, cell: float, shape: tuple[int, int, int],
                      margin: float, max_work: int) -> np.ndarray | None:
        """(nx, ny, nz) bool: the cells of the grid origin + cell * [0, n) per axis that some
        face of the terrain comes within `margin` of (conservatively: the cell's box grown by
        margin meets both the face's box and the slab of its plane), so a point in an unmarked
        cell is farther than margin from every face. None when marking would visit more than
        max_work cells (large faces slanted across the grid), for the caller to do without."""
        shape = tuple(int(k) for k in shape)
        if not len(self._corner):
            return np.zeros(shape, dtype=bool)
        marked, done = _mark_cells(self._low, self._high, self._corner, self._normal,
                                   np.ascontiguousarray(origin, dtype=np.float64), float(cell),
                                   np.array(shape, dtype=np.int64), float(margin), int(max_work))
        return marked if done else None

    def offset_bounds(self, points: np.ndarray, directions: np.ndarray,
                      reach: float | np.ndarray | None = None) -> np.ndarray:
        """(n,) the signed offset s at which points + s * directions meets the terrain from above.

        Outside the terrain it is minus the distance down to it (-inf with nothing below);
        inside a solid it is the distance up to its surface, so s >= bound keeps a point out of
        the terrain along its line. directions: (n, 3) unit. Both probes start a hair above the
        point (1e-7 of the scene's size), so a point lying exactly on a face is not missed.
        Runs in blocks of at most _PROBE_BLOCK points (each ray is independent, so the result
        is the same), keeping the two probes' hits from growing with the model (1.6 GB at 1M
        faces), on a thread per CPU (up to 4) for calls of _THREAD_MIN points or more.
        reach: () or (n,) float >= 0, optional: the way down looks only this far (and a few
        probe offsets more) below each point, so bounds >= -reach are exact and lower ones may
        read -inf; a short reach is a cheap probe where only "inside or not" matters."""
        points = np.ascontiguousarray(points, dtype=np.float64)
        directions = np.ascontiguousarray(directions, dtype=np.float64)
        n = len(points)
        if not len(self._corner) or not n:
            return np.full(n, -np.inf)
        eps = 1e-7 * max(1.0, self.size)
        far = None if reach is None else np.ascontiguousarray(np.broadcast_to(
            np.asarray(reach, dtype=np.float64) + _REACH_MARGIN * eps, (n,)), dtype=np.float32)
        workers = _probe_threads() if n >= _THREAD_MIN else 1
        size = min(_PROBE_BLOCK, -(-n // workers))
        starts = range(0, n, size)
        if len(starts) == 1:
            return self._offset_block(points, directions, far)
        from concurrent.futures import ThreadPoolExecutor

        def block(i):
            return self._offset_block(points[i : i + size], directions[i : i + size],
                                      None if far is None else far[i : i + size])

        with ThreadPoolExecutor(workers) as pool:  # Embree and the kernels release the GIL
            return np.concatenate(list(pool.map(block, starts)))

    def _offset_block(self, points: np.ndarray, directions: np.ndarray,
                      far: np.ndarray | None = None) -> np.ndarray:
        eps = 1e-7 * max(1.0, self.size)
        start, unit, start32, up32, down32 = _probe_rays(points, directions, eps, self.centre)
        up = self._scene.run(start32, up32)
        down = self._scene.run(start32, down32, dists=far)
        return _offset_from_hits(start, unit, up, down, self._corner, self._normal, eps)


def _probe_threads() -> int:
    """Threads for offset_bounds' blocks: the CPUs this process may use, at most 4."""
    import os

    return max(1, min(4, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else (os.cpu_count() or 1)))
