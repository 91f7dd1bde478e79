"""Crack-free longest-edge bisection of a mesh whose vertices live in parameter space (§4.2).

Scheme (Rivara): each round marks edges to split; a triangle with a marked edge also gets its
longest edge (of the flat deformed triangle, the geometry that is rendered) marked, repeated
until stable (`close`). Every triangle is then cut by its marks, first from the split point of
its longest edge to the opposite corner, then from there to the split points of its other
marked edges: 1, 2 or 3 marked edges give 2, 3 or 4 triangles, orientation kept (`cut`). Marks
live on edges, so both triangles of an edge split it at the same new vertex (no T-junctions, a
closed mesh stays closed), and cutting through the longest edge keeps angles bounded away from
zero (Rivara's theorem, for midpoint splits). maxerror's off-centre splits are kept inside
[margin, 1 - margin]; a face whose children would fall below half the quality of its input
ancestor has its marked edges bisected instead (`guard`).

Edges are identified by sorted pairs of *welded* vertex ids: the shapes make sharp creases by
duplicating vertices, so the two sides of a crease are different index pairs over the same
segment. Each canonical edge gets one split parameter and one new position; each duplicate
(raw) edge gets its own new vertex there, so creases keep their two normals. New vertices get
the model position and uvw by linear interpolation of the edge's ends (the model-to-uvw map is
affine, so this is exact), normals interpolated and normalised; every child face remembers
its input ancestor (`root`), so it keeps that face's material. numpy, and one compiled pass
for the edge table; no per-edge Python loops.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...geometry.mesh import Mesh
from ...geometry.ops import _sort_by_other, weld
from ...jit import njit
from ...spline.trivariate import Trivariate

__all__ = ["EdgeCache", "MeshState", "close_marks", "cut_faces", "edge_keys", "edge_table",
           "face_corners",
           "guard_splits", "longest_sides", "quality", "split_marked", "start_state"]

#: Edge key = low id * _KEY + high id (ids stay below 2**31).
_KEY = np.int64(1) << 32
#: Local edge k of a face runs from corner k to corner k + 1.
_NEXT = np.array([1, 2, 0])
#: Longest-edge bisection templates over the slots (a, b, c, m0, m1, m2), edge 0 = (a, b) the
#: longest; index = marks of edges (a, b), (b, c), (c, a) as bits 1, 2, 4 (-1: no triangle).
_TEMPLATES = np.full((8, 4, 3), -1, dtype=np.int64)
_TEMPLATES[0, :1] = [(0, 1, 2)]
_TEMPLATES[1, :2] = [(0, 3, 2), (3, 1, 2)]
_TEMPLATES[3, :3] = [(0, 3, 2), (3, 1, 4), (3, 4, 2)]
_TEMPLATES[5, :3] = [(0, 3, 5), (5, 3, 2), (3, 1, 2)]
_TEMPLATES[7, :4] = [(0, 3, 5), (5, 3, 2), (3, 1, 4), (3, 4, 2)]


@dataclass
class MeshState:
    """The mesh being refined: raw vertices (as emitted) and canonical (welded) positions."""

    faces: np.ndarray  # (m, 3) raw indices
    canon: np.ndarray  # (n,) raw -> canonical id
    normals: np.ndarray  # (n, 3) raw
    c_uvw: np.ndarray  # (k, 3)
    c_xyz: np.ndarray  # (k, 3) model frame
    c_world: np.ndarray  # (k, 3) F(c_uvw)
    root: np.ndarray | None  # (m,) the input face each face descends from (its material, the
    # guard); None before the first split: face i is input face i (1M triangles: 8 MB less)
    model: Mesh  # the input mesh (its materials)

    def root_quality(self, faces: np.ndarray) -> np.ndarray:
        """quality of the input ancestors of `faces` (indices), flat through F: the input's
        vertices keep their ids and positions, so it is computed only where the guard asks."""
        ancestors = self.model.faces[faces if self.root is None else self.root[faces]]
        return quality(self.c_world[self.canon[ancestors]])

    def mesh(self) -> tuple[Mesh, np.ndarray]:
        vertices, uvw = self.c_xyz[self.canon], self.c_uvw[self.canon]
        return self.model.with_geometry(vertices, self.faces, self.normals, self.root), uvw


def edge_keys(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The edges' int64 keys lo * _KEY + hi (ascending in edge_table's order)."""
    return lo.astype(np.int64) * _KEY + hi


def edge_table(faces: np.ndarray, canon: np.ndarray, keys: bool = True):
    """(face_edge (m, 3) int32 into the unique canonical edges, lo (E,) int32, hi (E,) int32,
    key (E,) int64, sorted; keys False leaves the keys out (edge_keys makes them where a cache
    needs them). The ids are below 2**31 (_KEY), so int32 holds them: 1M triangles' 1.5M edges
    in 12 MB less at the refinement's peak.

    np.unique of the keys lo * _KEY + hi with its inverse, by one compiled counting sort on
    lo and a short sort of each lo's few edges by hi (an argsort of 3m keys was a quarter of a
    1M-triangle refinement); the same arrays (test_bisect holds it to np.unique)."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    canon = np.ascontiguousarray(canon, dtype=np.int64)
    if not len(faces):
        empty = np.zeros(0, dtype=np.int32)
        return ((np.zeros((0, 3), dtype=np.int32), empty, empty)
                + ((np.zeros(0, dtype=np.int64),) if keys else ()))
    inverse, lo, hi = _edge_table(faces, canon, int(canon.max()) + 1)
    return (inverse, lo, hi) + ((edge_keys(lo, hi),) if keys else ())


@njit(cache=True)
def _edge_table(faces, canon, n):
    """(inverse (m, 3), lo (E,), hi (E,)) of edge_table: directed edges 3f + k bucketed by
    their lower canonical end (in order), each bucket sorted by the higher end, runs of one
    (lo, hi) numbered in that order, which is the keys' ascending order. The runs are counted
    first, so lo and hi are made once at E, not at 3m and copied (1M triangles: 24 MB less at
    the refinement's peak)."""
    m = faces.shape[0]
    start = np.zeros(n + 1, np.int64)
    for f in range(m):
        for k in range(3):
            a, b = canon[faces[f, k]], canon[faces[f, (k + 1) % 3]]
            start[min(a, b) + 1] += 1
    for v in range(n):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    edges = np.empty(3 * m, np.int32)  # ids < 2**31 (_KEY), 3 m too: half the bytes
    high = np.empty(3 * m, np.int32)
    for f in range(m):
        for k in range(3):
            a, b = canon[faces[f, k]], canon[faces[f, (k + 1) % 3]]
            v = min(a, b)
            edges[fill[v]] = 3 * f + k
            high[fill[v]] = max(a, b)
            fill[v] += 1
    count = 0  # the edges, counted on the sorted buckets: lo and hi are made at their size
    for v in range(n):
        s, e = start[v], start[v + 1]
        _sort_by_other(edges, high, s, e)  # stably, by the higher end
        for i in range(s, e):
            if i == s or high[i] != high[i - 1]:
                count += 1
    inverse = np.empty((m, 3), np.int32)  # E < 3 m < 2**31: half the bytes of int64
    lo = np.empty(count, np.int32)  # ids < 2**31 (_KEY)
    hi = np.empty(count, np.int32)
    u = -1
    for v in range(n):
        for i in range(start[v], start[v + 1]):
            if i == start[v] or high[i] != high[i - 1]:
                u += 1
                lo[u], hi[u] = v, high[i]
            inverse[edges[i] // 3, edges[i] % 3] = u
    return inverse, lo, hi


def _edge_table_numpy(faces: np.ndarray, canon: np.ndarray):
    """edge_table by np.unique: the reference for the compiled one."""
    ends = canon[faces]
    nxt = ends[:, _NEXT]
    key = (np.minimum(ends, nxt) * _KEY + np.maximum(ends, nxt)).ravel()
    ukey, inverse = np.unique(key, return_inverse=True)
    return (inverse.reshape(faces.shape), (ukey // _KEY).astype(np.int32),
            (ukey % _KEY).astype(np.int32), ukey)


def longest_sides(c_world: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                  face_edge: np.ndarray) -> np.ndarray:
    """(m,) int8 the side (0, 1, 2) of each face whose edge is longest in the world, the first of
    equals: np.argmax(np.linalg.norm(c_world[hi] - c_world[lo], axis=1)[face_edge], axis=1),
    the same numbers, in one compiled pass without its (E, 3) temporaries (~430 MB at 4M)."""
    return _longest_sides(np.ascontiguousarray(c_world, dtype=np.float64),
                          np.ascontiguousarray(lo, dtype=np.int32),
                          np.ascontiguousarray(hi, dtype=np.int32),
                          np.ascontiguousarray(face_edge, dtype=np.int32))


@njit(cache=True, inline="always")
def _edge_length(c_world, a, b):
    d0 = c_world[b, 0] - c_world[a, 0]
    d1 = c_world[b, 1] - c_world[a, 1]
    d2 = c_world[b, 2] - c_world[a, 2]
    return np.sqrt((d0 * d0 + d1 * d1) + d2 * d2)


@njit(cache=True)
def _longest_sides(c_world, lo, hi, face_edge):
    """Each face's three edge lengths computed where they are compared (the same numbers as
    an (E,) table of them, without it: 48 MB at 4M triangles)."""
    longest = np.empty(face_edge.shape[0], np.int8)  # 0, 1 or 2: an eighth of int64's bytes
    for f in range(face_edge.shape[0]):
        best = 0
        e = face_edge[f, 0]
        top = _edge_length(c_world, lo[e], hi[e])
        for k in range(1, 3):
            e = face_edge[f, k]
            length = _edge_length(c_world, lo[e], hi[e])
            if length > top:
                best, top = k, length
        longest[f] = best
    return longest


def close_marks(face_edge: np.ndarray, longest: np.ndarray, mark: np.ndarray) -> np.ndarray:
    """Marks (E,) bool closed under 'a triangle with a marked edge has its longest edge marked'.

    face_edge: (m, 3) int edge of each face side; longest: (m,) int the side of the longest."""
    mark = mark.copy()
    own = face_edge[np.arange(len(face_edge)), longest]
    while True:
        need = mark[face_edge].any(axis=1) & ~mark[own]
        if not need.any():
            return mark
        mark[own[need]] = True


def quality(corners: np.ndarray) -> np.ndarray:
    """(m,) 4 sqrt(3) area / sum of squared sides of triangles (m, 3, 3): 1 equilateral, 0 flat."""
    sides = corners - corners[:, [1, 2, 0]]
    area2 = np.linalg.norm(np.cross(sides[:, 0], -sides[:, 2]), axis=1)
    total = np.einsum("mkd,mkd->m", sides, sides)
    return 2.0 * np.sqrt(3.0) * area2 / np.where(total > 0, total, 1.0)


def cut_faces(faces: np.ndarray, longest: np.ndarray, mid: np.ndarray):
    """Cut faces (m, 3) by split vertices mid (m, 3) (-1: edge not split), longest edge first.

    Returns (children (c, 3), parent (c,)): indices into the slots of `faces` and `mid`."""
    m = len(faces)
    rows = np.arange(m)[:, None]
    rot = (longest[:, None] + np.arange(3)) % 3
    slots = np.concatenate([faces[rows, rot], mid[rows, rot]], axis=1)
    code = (mid[rows, rot] >= 0) @ np.array([1, 2, 4])
    tmpl = _TEMPLATES[code]  # (m, 4, 3)
    valid = tmpl[:, :, 0] >= 0
    children = np.take_along_axis(slots[:, None, :].repeat(4, axis=1), np.maximum(tmpl, 0), axis=2)
    return children[valid], np.repeat(np.arange(m), valid.sum(axis=1))


def guard_splits(state: MeshState, face_edge: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 longest: np.ndarray, mark: np.ndarray, t: np.ndarray,
                 movable: np.ndarray) -> np.ndarray:
    """Split parameters with off-centre ones moved to 1/2 where they would make slivers.

    A face whose children (flat, from the chords) would fall below half its input ancestor's
    quality has all its marked edges bisected instead. Every triangle is then either checked
    or a midpoint longest-edge descendant of a checked one, whose angles Rivara bounds below
    by half of that ancestor's. movable: (E,) bool, the edges split off-centre by maxerror.
    """
    t = t.copy()
    active = np.flatnonzero(mark[face_edge].any(axis=1))
    if not active.size:
        return t
    fe = face_edge[active]
    root_quality = state.root_quality(active)
    corners = state.c_world[state.canon[state.faces[active]]]
    n = len(active)
    while True:
        tt = t[fe][..., None]
        split_world = (1 - tt) * state.c_world[lo[fe]] + tt * state.c_world[hi[fe]]
        points = np.concatenate([corners, split_world], axis=1)  # (n, 6, 3): corners, then mids
        slot = np.arange(n)[:, None] * 6
        mid = np.where(mark[fe], slot + 3 + np.arange(3), -1)
        children, parent = cut_faces(slot + np.arange(3), longest[active], mid)
        q = quality(points.reshape(-1, 3)[children])
        worst = np.full(n, np.inf)
        np.minimum.at(worst, parent, q)
        bad = worst < 0.5 * root_quality
        move = fe[bad][mark[fe[bad]] & movable[fe[bad]] & (t[fe[bad]] != 0.5)]
        if not move.size:
            return t
        t[move] = 0.5


def split_marked(state: MeshState, volume: Trivariate, face_edge: np.ndarray, lo: np.ndarray,
                 hi: np.ndarray, longest: np.ndarray, mark: np.ndarray, t: np.ndarray) -> MeshState:
    """Split the marked canonical edges at t (E,) and re-triangulate (longest-edge bisection).

    The new points' uvw are clipped onto [0, 1]^3 (rounding of the interpolation) before F is
    evaluated, so the emitted uvw and the chord ends the bounds use are the same numbers."""
    faces, canon = state.faces, state.canon
    m, n, k = len(faces), len(canon), len(state.c_uvw)
    split = np.flatnonzero(mark)
    tt = t[split, None]
    new_c = np.full(mark.size, -1, dtype=np.int64)
    new_c[split] = k + np.arange(split.size)
    new_uvw = np.clip((1 - tt) * state.c_uvw[lo[split]] + tt * state.c_uvw[hi[split]], 0.0, 1.0)
    c_uvw = np.concatenate([state.c_uvw, new_uvw])
    c_xyz = np.concatenate([state.c_xyz, (1 - tt) * state.c_xyz[lo[split]] + tt * state.c_xyz[hi[split]]])
    c_world = np.concatenate([state.c_world, volume.evaluate(new_uvw)])
    # One new raw vertex per raw edge over a split canonical edge (creases keep two normals).
    start, end = faces, faces[:, _NEXT]
    rkey = (np.minimum(start, end) * _KEY + np.maximum(start, end)).ravel()
    ukey, first, rinv = np.unique(rkey, return_index=True, return_inverse=True)
    r_edge = face_edge.ravel()[first]
    r_split = mark[r_edge]
    r_lo, r_hi = ukey // _KEY, ukey % _KEY
    flip = canon[r_lo] != lo[r_edge]
    r_from = np.where(flip, r_hi, r_lo)[r_split]
    r_to = np.where(flip, r_lo, r_hi)[r_split]
    w = t[r_edge[r_split], None]
    fallback = state.normals[r_from]
    blend = (1 - w) * state.normals[r_from] + w * state.normals[r_to]
    length = np.linalg.norm(blend, axis=1, keepdims=True)
    normals = np.where(length > 1e-12, blend / np.where(length > 1e-12, length, 1.0), fallback)
    r_new = np.full(ukey.size, -1, dtype=np.int64)
    r_new[r_split] = n + np.arange(int(r_split.sum()))
    mid = r_new[rinv].reshape(m, 3)
    new_faces, parent = cut_faces(faces, longest, mid)
    return MeshState(new_faces, np.concatenate([canon, new_c[r_edge[r_split]]]),
                     np.concatenate([state.normals, normals]), c_uvw, c_xyz, c_world,
                     parent if state.root is None else state.root[parent], state.model)


def start_state(volume: Trivariate, model: Mesh, uvw: np.ndarray, weld_tol: float) -> MeshState:
    """Weld by parameter position; raw vertices snap onto their representative (< weld_tol)."""
    uvw = np.asarray(uvw, dtype=np.float64)
    if uvw.shape != model.vertices.shape:
        raise ValueError(f"uvw {uvw.shape} must match the model's vertices {model.vertices.shape}")
    canon, rep = weld(uvw, weld_tol) if len(uvw) else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    c_uvw = np.clip(uvw[rep], 0.0, 1.0)
    c_world = volume.evaluate(c_uvw)
    # the model's faces and normals themselves: no round changes a state's arrays in place
    return MeshState(model.faces, canon, model.normals, c_uvw, model.vertices[rep], c_world,
                     None, model)


class EdgeCache:
    """Accepted canonical edges (their ids never change meaning), their values and whether
    each value is the exact bound (or an upper bound of it, bounds.edge_screen)."""

    def __init__(self):
        self.key = np.zeros(0, dtype=np.int64)
        self.value = np.zeros(0)
        self.exact = np.zeros(0, dtype=bool)

    def lookup(self, key: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(hit (n,) bool, value (n,), exact (n,) bool) of keys (n,) int64; None when the cache
        is empty (no key hits)."""
        if not self.key.size:  # the first round: nothing cached (no (n,) arrays to make)
            return None
        at = np.clip(np.searchsorted(self.key, key), 0, self.key.size - 1)
        return self.key[at] == key, self.value[at], self.exact[at]

    def add(self, key: np.ndarray, value: np.ndarray, exact: np.ndarray | None = None) -> None:
        exact = np.ones(key.size, dtype=bool) if exact is None else exact
        if not self.key.size and (key.size < 2 or bool(np.all(key[1:] > key[:-1]))):
            self.key, self.value, self.exact = key, value, exact  # edge_table's keys: sorted
            return
        k, v = np.concatenate([self.key, key]), np.concatenate([self.value, value])
        order = np.argsort(k, kind="stable")
        self.key, self.value = k[order], v[order]
        self.exact = np.concatenate([self.exact, exact])[order]


def face_corners(state: MeshState) -> tuple[np.ndarray, np.ndarray]:
    """(uvw (m, 3, 3), world (m, 3, 3)) of every face's corners."""
    c = state.canon[state.faces]
    return state.c_uvw[c], state.c_world[c]

