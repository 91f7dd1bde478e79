"""Certified adaptive refinement of a model before its deformation (paper §4.2, DESIGN.md).

Mapping only the vertices through F leaves every edge straight, while the exact image of edge
e(t) = a + t (b - a) (parameter space, t in [0, 1]) is the curve E(t) = F(e(t)), piecewise
polynomial of degree D = pu + pv + pw (3 (o - 1) for order o = p + 1). Two ways to decide which
edges to split, side by side (`method`):

    midpoint  the older method [10]: the error is estimated at the middle, Equation (2),
              |F(mid) - (F(a) + F(b)) / 2|; the edge is split at t = 1/2 while that estimate
              exceeds the tolerance. A sample, so it can accept edges that bend elsewhere.
    maxerror  the paper's: the exact Bezier control points of E's pieces (spline.compose's
              construction) lie around E, and the largest distance of a control point from the
              line P1 P2 = F(a) F(b) bounds the distance of the whole curve from it (convex hull
              property; the distance to a line is convex). The edge is split at the nodal
              (Greville) parameter of that control point and accepted only when the bound is
              within the tolerance. The kernel here computes the same numbers as
              compose.compose_line + chord_deviation (the tests check it), fused per edge and
              compiled, since the refinement bounds every edge of the mesh once per round.

Both report `certified_max_bound`, the maxerror bound over the result's edges, so a midpoint
mesh shows what it left above the tolerance.

Subdivision scheme: longest-edge bisection (Rivara). Each round marks the edges to split; a
triangle with any marked edge also gets its longest edge (of the flat deformed triangle, the
geometry that is rendered) marked, repeated until stable (the closure). Then every triangle is
cut by its marks, always first from the midpoint of its longest edge to the opposite corner,
then from there to the split points of its other marked edges: 1, 2 or 3 marked edges give 2, 3
or 4 triangles, orientation kept. Why this scheme: marks live on edges, so both triangles of an
edge split it at the same new vertex (no T-junctions, a closed mesh stays closed); and cutting
through the longest edge keeps angles bounded away from zero however often a corner is split
(Rivara's theorem, for midpoint splits), where the simpler "1 -> 2 green split" cuts one corner
again and again into slivers. Rivara's bound holds for midpoint bisection only; maxerror's
off-centre splits are kept inside [margin, 1 - margin] of the edge (progress: every split
shortens the edge by that fraction), and a face whose children would fall below half the
quality of its input ancestor has its marked edges bisected instead (`_guard`), so every
triangle is either checked or a midpoint descendant of a checked one.

Edges are identified by sorted pairs of *welded* vertex ids: the shapes make sharp creases by
duplicating vertices, so the two sides of a crease are different index pairs over the same
segment. Each canonical edge gets one split parameter and one new position; each duplicate
(raw) edge gets its own new vertex there, so creases keep their two normals. New vertices get
the model position and uvw by linear interpolation of the edge's ends (the model-to-uvw map is
affine, so this is exact and needs no fitted inverse), normals interpolated and normalised.

Faces (`faces yes`, beyond the paper): a triangle whose edges are all within tolerance can still
bulge inside. With its world normal n (of the flat triangle P0 P1 P2), the distance of F over
the parameter triangle T from the triangle's plane is |phi| with

    phi(x) = n . (F(x) - P0) - s np . (x - a),   s = n . (J_F(centroid) np),

where np is T's unit normal in parameter space: the second term vanishes on T, so it changes
nothing there, and it cancels the first-order bulge across T. On each knot cell meeting T's
parameter box B, phi is one tensor-product polynomial of degrees (pu, pv, pw); its Bernstein
coefficients over B intersected with the cell are those of n . F (blossoming, as in compose) minus the
affine term at the uniform grid points (linear precision, degrees >= 1). A Bernstein
polynomial lies between its extreme coefficients, so the largest |coefficient| over the cells
bounds |phi| on T from above, with no samples. It shrinks like the triangle's size squared,
the true bulge's rate. A face over tolerance gets its longest edge marked (split at t = 1/2).
The midpoint method's face test is the same kind of sample: n . (F(centroid) - P0).

All of it runs in parameter space, before the stage deforms the result (normals from the
Jacobian there). Python loops run over rounds and the closure only; the per-edge and per-face
bounds are numba kernels, the topology numpy.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from math import comb

import numpy as np
from numba import njit, prange

from ..geometry.mesh import Mesh
from ..geometry.ops import normalize, weld
from ..spline.knots import breakpoints
from ..spline.trivariate import Trivariate

__all__ = ["RefineOptions", "edge_bounds", "face_bounds", "refine", "refine_mesh"]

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
_BLOCK = 512


@dataclass(frozen=True)
class RefineOptions:
    """Everything the refinement needs to know; built from a `refine { }` block by `refine`.

    tolerance: world units. split_margin: maxerror's split parameter is kept in
    [margin, 1 - margin]. weld_tol: parameter-space distance under which vertices are one.
    max_rounds, max_triangles: stop (report converged false) rather than run away.
    """

    tolerance: float
    method: str = "maxerror"
    faces: bool = False
    split_margin: float = 0.1
    weld_tol: float = 1e-9
    merge_tol: float = 1e-13
    max_rounds: int = 48
    max_triangles: int = 4_000_000


# ---- compiled kernels ------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _cell(bp, nb, u):
    """Index c of the knot cell bp[c] <= u < bp[c + 1]; u = 1 maps to the last cell."""
    c = np.searchsorted(bp[:nb], u, side="right") - 1
    return min(max(c, 0), nb - 2)


@njit(cache=True, inline="always")
def _blossom(coef, p, x0, x1, A, scratch):
    """A[j, r]: Bernstein coefficient j (in tau) of the cell's local basis function r over
    x(tau) = x0 + tau (x1 - x0); coef[k, r] its Bezier coefficients in the cell coordinate x.
    The blossom at (x0 repeated p - j times, x1 j times), by de Casteljau steps."""
    for j in range(p + 1):
        for r in range(p + 1):
            for k in range(p + 1):
                scratch[k] = coef[k, r]
            for step in range(p):
                x = x0 if step < p - j else x1
                for k in range(p - step):
                    scratch[k] = (1.0 - x) * scratch[k] + x * scratch[k + 1]
            A[j, r] = scratch[0]


@njit(cache=True)
def _edge_block(lattice, bp, nbp, coef, first, deg, weights, a, b, p1, p2, merge_tol,
                bound, t_split, start, stop):
    pu, pv, pw = deg[0], deg[1], deg[2]
    D = pu + pv + pw
    P = max(pu, pv, pw) + 1
    T = np.empty(2 + nbp[0] + nbp[1] + nbp[2])
    A = np.zeros((3, P, P))
    scratch = np.empty(P)
    G = np.zeros((P, P, P, 3))
    H = np.zeros((P, P, P, 3))
    ctrl = np.zeros((D + 1, 3))
    lo = np.empty(3)
    hi = np.empty(3)
    fst = np.empty(3, dtype=np.int64)
    axis = np.empty(3)
    for e in range(start, stop):
        # Piece breaks: where u(t), v(t) or w(t) crosses an interior knot (compose._piece_params).
        n = 2
        T[0] = 0.0
        T[1] = 1.0
        for ax in range(3):
            d = b[e, ax] - a[e, ax]
            if d == 0.0:
                continue
            nb = nbp[ax]
            for i in range(1, nb - 1):
                tc = (bp[ax, i] - a[e, ax]) / d
                if tc > merge_tol and tc < 1.0 - merge_tol:
                    T[n] = tc
                    n += 1
        for i in range(1, n):  # insertion sort: a handful of values
            v = T[i]
            j = i - 1
            while j >= 0 and T[j] > v:
                T[j + 1] = T[j]
                j -= 1
            T[j + 1] = v
        m = 1
        for i in range(1, n):  # values closer than merge_tol to the previous one are one
            if T[i] - T[i - 1] > merge_tol:
                T[m] = T[i]
                m += 1
        length = 0.0
        for ax in range(3):
            axis[ax] = p2[e, ax] - p1[e, ax]
            length += axis[ax] * axis[ax]
        length = np.sqrt(length)
        for ax in range(3):
            axis[ax] = axis[ax] / length if length > 0.0 else 0.0
        best = -1.0
        best_t = 0.0
        for q in range(m - 1):
            t0, t1 = T[q], T[q + 1]
            for ax in range(3):
                d = b[e, ax] - a[e, ax]
                lo[ax] = min(max(a[e, ax] + t0 * d, 0.0), 1.0)
                hi[ax] = min(max(a[e, ax] + t1 * d, 0.0), 1.0)
                c = _cell(bp[ax], nbp[ax], 0.5 * (lo[ax] + hi[ax]))
                h = bp[ax, c + 1] - bp[ax, c]
                _blossom(coef[ax, c], deg[ax], (lo[ax] - bp[ax, c]) / h, (hi[ax] - bp[ax, c]) / h,
                         A[ax], scratch)
                fst[ax] = first[ax, c]
            # Sum factorisation: contract u, then v, then w; then the Bernstein product.
            for i in range(pu + 1):
                for jq in range(pv + 1):
                    for lq in range(pw + 1):
                        for dd in range(3):
                            s = 0.0
                            for r in range(pu + 1):
                                s += A[0, i, r] * lattice[fst[0] + r, fst[1] + jq, fst[2] + lq, dd]
                            G[i, jq, lq, dd] = s
            for i in range(pu + 1):
                for j in range(pv + 1):
                    for lq in range(pw + 1):
                        for dd in range(3):
                            s = 0.0
                            for q2 in range(pv + 1):
                                s += A[1, j, q2] * G[i, q2, lq, dd]
                            H[i, j, lq, dd] = s
            ctrl[:] = 0.0
            for i in range(pu + 1):
                for j in range(pv + 1):
                    for hh in range(pw + 1):
                        w = weights[i, j, hh]
                        for dd in range(3):
                            s = 0.0
                            for lq in range(pw + 1):
                                s += A[2, hh, lq] * H[i, j, lq, dd]
                            ctrl[i + j + hh, dd] += w * s
            for k in range(D + 1):
                r0 = ctrl[k, 0] - p1[e, 0]
                r1 = ctrl[k, 1] - p1[e, 1]
                r2 = ctrl[k, 2] - p1[e, 2]
                proj = r0 * axis[0] + r1 * axis[1] + r2 * axis[2]
                r0 -= proj * axis[0]
                r1 -= proj * axis[1]
                r2 -= proj * axis[2]
                dist = np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
                if dist > best:
                    best = dist
                    best_t = t0 + k / D * (t1 - t0)
        bound[e] = best
        t_split[e] = best_t


@njit(parallel=True, cache=True)
def _edge_kernel(lattice, bp, nbp, coef, first, deg, weights, a, b, p1, p2, merge_tol,
                 bound, t_split):
    n = a.shape[0]
    n_blocks = (n + _BLOCK - 1) // _BLOCK
    for blk in prange(n_blocks):
        _edge_block(lattice, bp, nbp, coef, first, deg, weights, a, b, p1, p2, merge_tol,
                    bound, t_split, blk * _BLOCK, min(n, (blk + 1) * _BLOCK))


@njit(cache=True)
def _face_block(lattice, bp, nbp, coef, first, deg, corner, p0, normal, slope, bound,
                start, stop):
    pu, pv, pw = deg[0], deg[1], deg[2]
    P = max(pu, pv, pw) + 1
    A = np.zeros((3, P, P))
    scratch = np.empty(P)
    L = np.zeros((P, P, P))
    G = np.zeros((P, P, P))
    H = np.zeros((P, P, P))
    box_lo = np.empty(3)
    box_hi = np.empty(3)
    c_lo = np.empty(3, dtype=np.int64)
    c_hi = np.empty(3, dtype=np.int64)
    lo = np.empty(3)
    hi = np.empty(3)
    fst = np.empty(3, dtype=np.int64)
    cells = np.empty(3, dtype=np.int64)
    for f in range(start, stop):
        for ax in range(3):
            box_lo[ax] = min(corner[f, 0, ax], corner[f, 1, ax], corner[f, 2, ax])
            box_hi[ax] = max(corner[f, 0, ax], corner[f, 1, ax], corner[f, 2, ax])
            nb = nbp[ax]
            c_lo[ax] = min(max(np.searchsorted(bp[ax, :nb], box_lo[ax], side="right") - 1, 0),
                           nb - 2)
            c_hi[ax] = min(max(np.searchsorted(bp[ax, :nb], box_hi[ax], side="left") - 1,
                               c_lo[ax]), nb - 2)
        off = 0.0
        for ax in range(3):
            off += normal[f, ax] * p0[f, ax]
        best = 0.0
        for cu in range(c_lo[0], c_hi[0] + 1):
            for cv in range(c_lo[1], c_hi[1] + 1):
                for cw in range(c_lo[2], c_hi[2] + 1):
                    cells[0], cells[1], cells[2] = cu, cv, cw
                    for ax in range(3):
                        c = cells[ax]
                        lo[ax] = max(box_lo[ax], bp[ax, c])
                        hi[ax] = max(lo[ax], min(box_hi[ax], bp[ax, c + 1]))
                        h = bp[ax, c + 1] - bp[ax, c]
                        _blossom(coef[ax, c], deg[ax], (lo[ax] - bp[ax, c]) / h,
                                 (hi[ax] - bp[ax, c]) / h, A[ax], scratch)
                        fst[ax] = first[ax, c]
                    for r in range(pu + 1):
                        for q in range(pv + 1):
                            for lq in range(pw + 1):
                                s = -off
                                for dd in range(3):
                                    s += normal[f, dd] * lattice[fst[0] + r, fst[1] + q,
                                                                 fst[2] + lq, dd]
                                L[r, q, lq] = s
                    for i in range(pu + 1):
                        for q in range(pv + 1):
                            for lq in range(pw + 1):
                                s = 0.0
                                for r in range(pu + 1):
                                    s += A[0, i, r] * L[r, q, lq]
                                G[i, q, lq] = s
                    for i in range(pu + 1):
                        for j in range(pv + 1):
                            for lq in range(pw + 1):
                                s = 0.0
                                for q in range(pv + 1):
                                    s += A[1, j, q] * G[i, q, lq]
                                H[i, j, lq] = s
                    base = 0.0
                    for ax in range(3):
                        base += slope[f, ax] * (lo[ax] - corner[f, 0, ax])
                    for i in range(pu + 1):
                        lin_u = slope[f, 0] * (hi[0] - lo[0]) * i / pu
                        for j in range(pv + 1):
                            lin_v = slope[f, 1] * (hi[1] - lo[1]) * j / pv
                            for hh in range(pw + 1):
                                s = 0.0
                                for lq in range(pw + 1):
                                    s += A[2, hh, lq] * H[i, j, lq]
                                lin = base + lin_u + lin_v + slope[f, 2] * (hi[2] - lo[2]) * hh / pw
                                dev = abs(s - lin)
                                if dev > best:
                                    best = dev
        bound[f] = best


@njit(parallel=True, cache=True)
def _face_kernel(lattice, bp, nbp, coef, first, deg, corner, p0, normal, slope, bound):
    n = corner.shape[0]
    n_blocks = (n + _BLOCK - 1) // _BLOCK
    for blk in prange(n_blocks):
        _face_block(lattice, bp, nbp, coef, first, deg, corner, p0, normal, slope, bound,
                    blk * _BLOCK, min(n, (blk + 1) * _BLOCK))


# ---- bounds on arrays ------------------------------------------------------------------------


def _tables(volume: Trivariate):
    """Padded per-axis breakpoints, Bezier extraction and first indices for the kernels."""
    if min(volume.degrees) < 1:
        raise ValueError(f"refinement needs degrees >= 1 on every axis, got {volume.degrees}")
    bps = [breakpoints(volume.knots[ax], volume.degrees[ax]) for ax in range(3)]
    nbp = np.array([b.size for b in bps], dtype=np.int64)
    P = max(volume.degrees) + 1
    bp = np.ones((3, nbp.max()))
    coef = np.zeros((3, nbp.max() - 1, P, P))
    first = np.zeros((3, nbp.max() - 1), dtype=np.int64)
    for ax in range(3):
        C, fst, _ = volume.extraction(ax)
        p = volume.degrees[ax]
        bp[ax, : nbp[ax]] = bps[ax]
        coef[ax, : C.shape[0], : p + 1, : p + 1] = C
        first[ax, : C.shape[0]] = fst
    return volume.lattice, bp, nbp, coef, first, np.array(volume.degrees, dtype=np.int64)


def _product_weights(degrees) -> np.ndarray:
    """(pu+1, pv+1, pw+1): C(pu,i) C(pv,j) C(pw,h) / C(D, i+j+h), the Bernstein product."""
    pu, pv, pw = degrees
    D = pu + pv + pw
    w = np.empty((pu + 1, pv + 1, pw + 1))
    for i in range(pu + 1):
        for j in range(pv + 1):
            for h in range(pw + 1):
                w[i, j, h] = comb(pu, i) * comb(pv, j) * comb(pw, h) / comb(D, i + j + h)
    return w


def _cube(x, name: str) -> np.ndarray:
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {x.shape}")
    return np.clip(x, 0.0, 1.0)


def edge_bounds(volume: Trivariate, a, b, p1=None, p2=None,
                merge_tol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    """Certified chord deviation of E(t) = F(a + t (b - a)) and where to split, per edge.

    a, b: (n, 3) float parameter-space ends; p1, p2: (n, 3) chord ends (default F(a), F(b)).
    Returns (bound (n,), t_split (n,)), the same numbers as
    compose.chord_deviation(compose_line(volume, a, b), p1, p2), one compiled pass per edge.
    """
    a, b = _cube(a, "a"), _cube(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    p1 = volume.evaluate(a) if p1 is None else np.ascontiguousarray(p1, dtype=np.float64)
    p2 = volume.evaluate(b) if p2 is None else np.ascontiguousarray(p2, dtype=np.float64)
    bound, t_split = np.empty(a.shape[0]), np.empty(a.shape[0])
    if a.shape[0]:
        _edge_kernel(*_tables(volume), _product_weights(volume.degrees), a, b, p1, p2,
                     float(merge_tol), bound, t_split)
    return bound, t_split


def _planes(volume: Trivariate, corner_uvw, corner_world):
    """(unit world normal (m, 3), slope (m, 3) = s np, flat (m,) bool) of each flat triangle."""
    normal = np.cross(corner_world[:, 1] - corner_world[:, 0], corner_world[:, 2] - corner_world[:, 0])
    area = np.linalg.norm(normal, axis=1)
    scale = np.max(np.linalg.norm(corner_world - corner_world[:, :1], axis=2), axis=1)
    flat = area > 1e-12 * np.maximum(scale, 1e-300) ** 2
    normal = np.where(flat[:, None], normal, 0.0) / np.where(flat, area, 1.0)[:, None]
    np_ = np.cross(corner_uvw[:, 1] - corner_uvw[:, 0], corner_uvw[:, 2] - corner_uvw[:, 0])
    np_ = normalize(np_, (0.0, 0.0, 0.0))
    jac = volume.jacobian(np.clip(corner_uvw.mean(axis=1), 0.0, 1.0))
    s = np.einsum("mi,mij,mj->m", normal, jac, np_)
    return normal, s[:, None] * np_, flat


def face_bounds(volume: Trivariate, corner_uvw, corner_world=None) -> np.ndarray:
    """Certified distance of F over each parameter triangle from its flat triangle's plane.

    corner_uvw: (m, 3, 3) float, the corners in parameter space; corner_world: (m, 3, 3) the
    flat triangle (default F at the corners). Returns (m,) float, >= max over the triangle of
    |n . (F(x) - P0)| (the module docstring's phi); 0 for triangles without a plane.
    """
    corner_uvw = np.clip(np.ascontiguousarray(corner_uvw, dtype=np.float64), 0.0, 1.0)
    if corner_uvw.ndim != 3 or corner_uvw.shape[1:] != (3, 3):
        raise ValueError(f"corner_uvw must have shape (m, 3, 3), got {corner_uvw.shape}")
    if corner_world is None:
        corner_world = volume.evaluate(corner_uvw.reshape(-1, 3)).reshape(corner_uvw.shape)
    corner_world = np.ascontiguousarray(corner_world, dtype=np.float64)
    bound = np.zeros(corner_uvw.shape[0])
    if not bound.size:
        return bound
    normal, slope, flat = _planes(volume, corner_uvw, corner_world)
    _face_kernel(*_tables(volume), corner_uvw, np.ascontiguousarray(corner_world[:, 0]),
                 np.ascontiguousarray(normal), np.ascontiguousarray(slope), bound)
    return np.where(flat, bound, 0.0)


def _midpoint_estimates(volume, a, b, p1, p2) -> np.ndarray:
    """Equation (2) at the middle: |F((a + b) / 2) - (P1 + P2) / 2|, (n,)."""
    return np.linalg.norm(volume.evaluate(0.5 * (a + b)) - 0.5 * (p1 + p2), axis=1)


def _centroid_estimates(volume, corner_uvw, corner_world) -> np.ndarray:
    normal, _, flat = _planes(volume, corner_uvw, corner_world)
    dev = volume.evaluate(corner_uvw.mean(axis=1)) - corner_world[:, 0]
    return np.where(flat, np.abs(np.einsum("md,md->m", dev, normal)), 0.0)


# ---- the mesh ---------------------------------------------------------------------------------


@dataclass
class _State:
    """The mesh being refined: raw vertices (as emitted) and canonical (welded) positions."""

    faces: np.ndarray  # (m, 3) raw indices
    canon: np.ndarray  # (n,) raw -> canonical id
    normals: np.ndarray  # (n, 3) raw
    c_uvw: np.ndarray  # (k, 3)
    c_xyz: np.ndarray  # (k, 3) model frame
    c_world: np.ndarray  # (k, 3) F(c_uvw)
    root_quality: np.ndarray  # (m,) quality of each face's ancestor in the input (the guard)

    def mesh(self) -> tuple[Mesh, np.ndarray]:
        return Mesh(self.c_xyz[self.canon], self.faces, self.normals), self.c_uvw[self.canon]


def _edges(faces, canon):
    """(face_edge (m, 3) into the unique canonical edges, lo (E,), hi (E,), key (E,) sorted)."""
    ends = canon[faces]
    start, end = ends, ends[:, _NEXT]
    key = np.minimum(start, end) * _KEY + np.maximum(start, end)
    ukey, inverse = np.unique(key.ravel(), return_inverse=True)
    return inverse.reshape(faces.shape), ukey // _KEY, ukey % _KEY, ukey


def _close(face_edge, longest, mark) -> np.ndarray:
    """Marks closed under 'a triangle with a marked edge has its longest edge marked'."""
    mark = mark.copy()
    own = face_edge[np.arange(len(face_edge)), longest]
    while True:
        need = mark[face_edge].any(axis=1) & ~mark[own]
        if not need.any():
            return mark
        mark[own[need]] = True


def quality(corners) -> np.ndarray:
    """(m,) 4 sqrt(3) area / sum of squared sides of triangles (m, 3, 3): 1 equilateral, 0 flat."""
    sides = corners - corners[:, [1, 2, 0]]
    area2 = np.linalg.norm(np.cross(sides[:, 0], -sides[:, 2]), axis=1)
    total = np.einsum("mkd,mkd->m", sides, sides)
    return 2.0 * np.sqrt(3.0) * area2 / np.where(total > 0, total, 1.0)


def _cut(faces, longest, mid):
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


def _guard(state: _State, face_edge, lo, hi, longest, mark, t, movable) -> np.ndarray:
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
    corners = state.c_world[state.canon[state.faces[active]]]
    n = len(active)
    while True:
        tt = t[fe][..., None]
        split_world = (1 - tt) * state.c_world[lo[fe]] + tt * state.c_world[hi[fe]]
        points = np.concatenate([corners, split_world], axis=1)  # (n, 6, 3): corners, then mids
        slot = np.arange(n)[:, None] * 6
        mid = np.where(mark[fe], slot + 3 + np.arange(3), -1)
        children, parent = _cut(slot + np.arange(3), longest[active], mid)
        q = quality(points.reshape(-1, 3)[children])
        worst = np.full(n, np.inf)
        np.minimum.at(worst, parent, q)
        bad = worst < 0.5 * state.root_quality[active]
        move = fe[bad][mark[fe[bad]] & movable[fe[bad]] & (t[fe[bad]] != 0.5)]
        if not move.size:
            return t
        t[move] = 0.5


def _split(state: _State, volume, face_edge, lo, hi, longest, mark, t) -> _State:
    """Split the marked canonical edges at t (E,) and re-triangulate (longest-edge bisection)."""
    faces, canon = state.faces, state.canon
    m, n, k = len(faces), len(canon), len(state.c_uvw)
    split = np.flatnonzero(mark)
    tt = t[split, None]
    new_c = np.full(mark.size, -1, dtype=np.int64)
    new_c[split] = k + np.arange(split.size)
    c_uvw = np.concatenate([state.c_uvw, (1 - tt) * state.c_uvw[lo[split]] + tt * state.c_uvw[hi[split]]])
    c_xyz = np.concatenate([state.c_xyz, (1 - tt) * state.c_xyz[lo[split]] + tt * state.c_xyz[hi[split]]])
    c_world = np.concatenate([state.c_world, volume.evaluate(np.clip(c_uvw[k:], 0.0, 1.0))])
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
    new_faces, parent = _cut(faces, longest, mid)
    return _State(new_faces, np.concatenate([canon, new_c[r_edge[r_split]]]),
                  np.concatenate([state.normals, normals]), c_uvw, c_xyz, c_world,
                  state.root_quality[parent])


def _start(volume, model: Mesh, uvw: np.ndarray, weld_tol: float) -> _State:
    """Weld by parameter position; raw vertices snap onto their representative (< weld_tol)."""
    uvw = np.asarray(uvw, dtype=np.float64)
    if uvw.shape != model.vertices.shape:
        raise ValueError(f"uvw {uvw.shape} must match the model's vertices {model.vertices.shape}")
    canon, rep = weld(uvw, weld_tol) if len(uvw) else (np.zeros(0, np.int64), np.zeros(0, np.int64))
    c_uvw = np.clip(uvw[rep], 0.0, 1.0)
    c_world = volume.evaluate(c_uvw)
    return _State(model.faces.copy(), canon, model.normals.copy(), c_uvw, model.vertices[rep].copy(),
                  c_world, quality(c_world[canon[model.faces]]))


class _Cache:
    """Accepted canonical edges (their ids never change meaning) and their values."""

    def __init__(self):
        self.key = np.zeros(0, dtype=np.int64)
        self.value = np.zeros(0)

    def lookup(self, key) -> tuple[np.ndarray, np.ndarray]:
        at = np.clip(np.searchsorted(self.key, key), 0, max(self.key.size - 1, 0))
        hit = (self.key[at] == key) if self.key.size else np.zeros(key.size, dtype=bool)
        return hit, (self.value[at] if self.key.size else np.zeros(key.size))

    def add(self, key, value) -> None:
        k, v = np.concatenate([self.key, key]), np.concatenate([self.value, value])
        order = np.argsort(k, kind="stable")
        self.key, self.value = k[order], v[order]


def _face_corners(state: _State):
    c = state.canon[state.faces]
    return state.c_uvw[c], state.c_world[c]


def refine_mesh(volume: Trivariate, model: Mesh, uvw, options: RefineOptions):
    """(refined Mesh in the model frame, its uvw (n', 3), report dict); see the module doc."""
    if options.method not in ("maxerror", "midpoint"):
        raise ValueError(f"method must be maxerror or midpoint, got {options.method!r}")
    clock = time.perf_counter()
    tol = options.tolerance
    state = _start(volume, model, uvw, options.weld_tol)
    cache = _Cache()
    rounds = edges_split = faces_split = 0
    converged = True
    while True:
        face_edge, lo, hi, key = _edges(state.faces, state.canon)
        a, b = state.c_uvw[lo], state.c_uvw[hi]
        p1, p2 = state.c_world[lo], state.c_world[hi]
        hit, _ = cache.lookup(key)
        todo = np.flatnonzero(~hit)
        value, t = np.zeros(key.size), np.full(key.size, 0.5)
        if options.method == "maxerror":
            value[todo], t[todo] = edge_bounds(volume, a[todo], b[todo], p1[todo], p2[todo],
                                               options.merge_tol)
            t = np.clip(t, options.split_margin, 1.0 - options.split_margin)
        else:
            value[todo] = _midpoint_estimates(volume, a[todo], b[todo], p1[todo], p2[todo])
        mark = value > tol
        cache.add(key[todo[~mark[todo]]], value[todo[~mark[todo]]])
        length = np.linalg.norm(p2 - p1, axis=1)
        longest = np.argmax(length[face_edge], axis=1)
        if options.faces:
            check = np.flatnonzero(~mark[face_edge].any(axis=1))
            corner_uvw, corner_world = _face_corners(state)
            estimate = face_bounds if options.method == "maxerror" else _centroid_estimates
            fb = estimate(volume, corner_uvw[check], corner_world[check])
            bulge = check[fb > tol]
            faces_split += bulge.size
            mark[face_edge[bulge, longest[bulge]]] = True  # t stays 1/2: bisection
        if not mark.any():
            break
        if rounds >= options.max_rounds or len(state.faces) > options.max_triangles:
            converged = False
            break
        mark = _close(face_edge, longest, mark)
        t = np.where(value > tol, t, 0.5)  # closure and face marks bisect
        t = _guard(state, face_edge, lo, hi, longest, mark, t, value > tol)
        state = _split(state, volume, face_edge, lo, hi, longest, mark, t)
        rounds += 1
        edges_split += int(mark.sum())
    mesh, out_uvw = state.mesh()
    report = _report(volume, state, options, model, rounds, edges_split, faces_split, converged)
    report["seconds"] = round(time.perf_counter() - clock, 4)
    return mesh, out_uvw, report


def _report(volume, state, options, model, rounds, edges_split, faces_split, converged) -> dict:
    """The maxerror bound over the result's edges (and faces), whichever method refined it."""
    face_edge, lo, hi, _ = _edges(state.faces, state.canon)
    bound, _ = edge_bounds(volume, state.c_uvw[lo], state.c_uvw[hi], state.c_world[lo],
                           state.c_world[hi], options.merge_tol)
    tol = options.tolerance
    report = {
        "method": options.method, "tolerance": tol,
        "triangles_in": int(len(model.faces)), "triangles_out": int(len(state.faces)),
        "vertices_in": int(len(model.vertices)), "vertices_out": int(len(state.canon)),
        "edges_split": edges_split, "rounds": rounds, "converged": converged,
        "edges": int(lo.size),
        "certified_max_bound": float(bound.max()) if bound.size else 0.0,
        "edges_over_tolerance": int(np.count_nonzero(bound > tol)),
    }
    if options.faces:
        fb = face_bounds(volume, *_face_corners(state))
        report["faces"] = {
            "certified_max_bound": float(fb.max()) if fb.size else 0.0,
            "faces_over_tolerance": int(np.count_nonzero(fb > tol)),
            "faces_split": faces_split,
        }
    return report


def refine(volume: Trivariate, model: Mesh, uvw, settings: dict):
    """The stage's hook: settings is the parsed `refine { tolerance method faces }` block."""
    options = RefineOptions(tolerance=float(settings["tolerance"]),
                            method=settings.get("method", "maxerror"),
                            faces=bool(settings.get("faces", False)))
    return refine_mesh(volume, model, uvw, options)
