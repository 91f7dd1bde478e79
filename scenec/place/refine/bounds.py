"""Certified bounds of the refinement (paper §4.2): per edge, and per face (`faces yes`).

Edge bound. E(t) = F(a + t (b - a)), t in [0, 1], is piecewise polynomial of degree
D = pu + pv + pw, with breaks where u(t), v(t) or w(t) crosses a knot (DESIGN.md). On each
piece its Bezier control points (the blossom of F at the piece's ends, spline.compose's
construction) contain the curve (convex hull). The distance to the chord *segment* P1 P2 is a
convex function (the distance to a convex set), so the largest distance of a control point from
the segment bounds max_t dist(E(t), [P1, P2]) from above; with E(0) = P1 and E(1) = P2 that is
also the Hausdorff distance between the curve and the emitted straight edge (every point of the
segment is the projection of some curve point). The segment, not its line: where F folds
(det J < 0, a crumpled contact surface), E can run on past P2 along the line and come back, at
zero distance from the line but visibly off the edge (issue 9: 93 edges up to 3.5 x the
tolerance on a folded lattice, all within it from the line). The split parameter is the
farthest control point's nodal (Greville) value, the paper's maxerror point.

Face bound (beyond the paper). With the flat triangle's unit world normal n and T's unit
normal np in parameter space, the distance of F over the parameter triangle T from the
triangle's plane is |phi|, phi(x) = n . (F(x) - P0) - s np . (x - a), s = n . (J_F(centroid) np):
the second term vanishes on T and cancels the first-order bulge across it. On each knot cell
meeting T's parameter box, phi is one tensor-product polynomial; its Bernstein coefficients over
the box within the cell bound |phi| there. It shrinks like the triangle's size squared.

The kernels are numba, parallel over blocks of edges or faces; one pass per round of `refine`.
"""

from __future__ import annotations

from math import comb

import numpy as np

from ...geometry.ops import normalize
from ...jit import njit, prange
from ...spline.knots import breakpoints
from ...spline.trivariate import Trivariate

__all__ = ["centroid_estimates", "edge_bounds", "edge_screen", "edge_screen_at", "face_bounds",
           "midpoint_estimates", "second_derivative_bounds"]

#: Edges or faces per parallel work item.
_BLOCK = 512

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
                # to the nearest point of the segment, not of its line (the module doc)
                proj = min(max(r0 * axis[0] + r1 * axis[1] + r2 * axis[2], 0.0), length)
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


@njit(cache=True, inline="always")
def _screen_edge(bp, nbp, curv, pa, ia, pb, ib, factor, pad, cell):
    """The screen of the edge from pa[ia] to pb[ib] (rows of (k, 3) parameter arrays): inf
    unless one knot cell holds it; cell: (3,) int64 scratch."""
    for ax in range(3):
        lo, hi = min(pa[ia, ax], pb[ib, ax]), max(pa[ia, ax], pb[ib, ax])
        c = _cell(bp[ax], nbp[ax], lo)
        # one piece of _edge_block's only if no breakpoint lies strictly inside (lo, hi)
        if hi > bp[ax, c + 1] or lo < bp[ax, c]:
            return np.inf
        cell[ax] = c
    s = 0.0
    for i in range(3):
        di = abs(pb[ib, i] - pa[ia, i])
        for j in range(3):
            s += di * abs(pb[ib, j] - pa[ia, j]) * curv[cell[0], cell[1], cell[2], i, j]
    return factor * s + pad


@njit(cache=True)
def _screen_block(bp, nbp, curv, a, b, factor, pad, upper, start, stop):
    cell = np.empty(3, dtype=np.int64)
    for e in range(start, stop):
        upper[e] = _screen_edge(bp, nbp, curv, a, e, b, e, factor, pad, cell)


@njit(parallel=True, cache=True)
def _screen_kernel(bp, nbp, curv, a, b, factor, pad, upper):
    n = a.shape[0]
    size = 8 * _BLOCK
    n_blocks = (n + size - 1) // size
    for blk in prange(n_blocks):
        _screen_block(bp, nbp, curv, a, b, factor, pad, upper, blk * size,
                      min(n, (blk + 1) * size))


@njit(cache=True)
def _screen_at_block(bp, nbp, curv, c_uvw, lo, hi, edges, factor, pad, upper, start, stop):
    """_screen_block of edge edges[q] running from c_uvw[lo[e]] to c_uvw[hi[e]], read where
    it is used: the same operations on the same numbers, without gathering a and b."""
    cell = np.empty(3, dtype=np.int64)
    for q in range(start, stop):
        e = edges[q]
        upper[q] = _screen_edge(bp, nbp, curv, c_uvw, lo[e], c_uvw, hi[e], factor, pad, cell)


@njit(parallel=True, cache=True)
def _screen_at_kernel(bp, nbp, curv, c_uvw, lo, hi, edges, factor, pad, upper):
    n = edges.shape[0]
    size = 8 * _BLOCK
    n_blocks = (n + size - 1) // size
    for blk in prange(n_blocks):
        _screen_at_block(bp, nbp, curv, c_uvw, lo, hi, edges, factor, pad, upper, blk * size,
                         min(n, (blk + 1) * size))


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
    if x.size and x.min() >= 0.0 and x.max() <= 1.0:  # already inside: no (n, 3) copy
        return x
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


def _cell_nets(volume: Trivariate) -> np.ndarray:
    """(cu, cv, cw, pu+1, pv+1, pw+1, 3): every knot cell's Bezier control net (extraction)."""
    mats = []
    for ax in range(3):
        C, fst, _ = volume.extraction(ax)
        p, n = volume.degrees[ax], volume.shape[ax]
        E = np.zeros((C.shape[0], p + 1, n))
        rows = np.arange(C.shape[0])[:, None, None]
        E[rows, np.arange(p + 1)[None, :, None], fst[:, None, None] + np.arange(p + 1)] = C
        mats.append(E)
    return np.einsum("aip,bjq,ckr,pqrd->abcijkd", *mats, volume.lattice, optimize=True)


def second_derivative_bounds(volume: Trivariate) -> np.ndarray:
    """(cu, cv, cw, 3, 3) float: per knot cell, M[a, b] >= |d2F / dx_a dx_b| over the cell.

    The second differences of the cell's Bezier net (in the cell's own coordinates, times
    p (p - 1), or p_a p_b for mixed ones) are the Bezier net of that derivative, whose values
    lie in its convex hull: their largest norm over the cell widths h_a h_b bounds it."""
    nets = _cell_nets(volume)
    bps = [breakpoints(volume.knots[ax], volume.degrees[ax]) for ax in range(3)]
    widths = np.meshgrid(*[np.diff(b) for b in bps], indexing="ij")  # (cu, cv, cw) each
    M = np.zeros(nets.shape[:3] + (3, 3))
    for i in range(3):
        for j in range(i, 3):
            pi, pj = volume.degrees[i], volume.degrees[j]
            if i == j:
                if pi < 2:
                    continue
                net = pi * (pi - 1) * np.diff(nets, n=2, axis=3 + i)
            else:
                net = pi * pj * np.diff(np.diff(nets, axis=3 + i), axis=3 + j)
            top = np.linalg.norm(net, axis=-1).max(axis=(3, 4, 5))
            M[..., i, j] = M[..., j, i] = top / (widths[i] * widths[j])
    return M


def edge_screen(volume: Trivariate, a, b, curvature: np.ndarray | None = None) -> np.ndarray:
    """(n,) float upper bounds of edge_bounds' values, cheap; inf for edges that cross a knot.

    Inside one knot cell E(t) = F(a + t (b - a)) has Bezier points b_0..b_D (D = pu + pv + pw);
    D (D - 1) times their second differences are the Bezier coefficients of E'', which are
    convex combinations of the cell's d2F nets along d = b - a, so at most
    S = sum_ij |d_i| |d_j| M_ij (second_derivative_bounds). A sequence whose second differences
    stay within S / (D (D - 1)) stays within k (D - k) / 2 times that of the chord's point at
    k / D, so every control point is within D S / (8 (D - 1)) of the segment (plus rounding,
    padded): never below the exact bound, so an edge screened within the tolerance is within
    it exactly. a, b: (n, 3) float parameter-space ends; curvature: second_derivative_bounds."""
    a, b = _cube(a, "a"), _cube(b, "b")
    lattice, bp, nbp, _, _, deg = _tables(volume)
    curv = second_derivative_bounds(volume) if curvature is None else curvature
    D = int(deg.sum())
    pad = 1e-10 * (1.0 + float(np.abs(lattice).max()))  # F's evaluation vs its blossom
    upper = np.empty(a.shape[0])
    if a.shape[0]:
        _screen_kernel(bp, nbp, np.ascontiguousarray(curv), a, b, D / (8.0 * (D - 1)), pad,
                       upper)
    return upper


def edge_screen_at(volume: Trivariate, c_uvw: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   edges: np.ndarray, curvature: np.ndarray | None = None) -> np.ndarray:
    """edge_screen(volume, c_uvw[lo[edges]], c_uvw[hi[edges]], curvature), bit for bit, with
    the ends read in the kernel rather than gathered into (n, 3) arrays first (the
    refinement's screen of a 4M-triangle mesh gathered 6M edges' ends twice). c_uvw (k, 3)
    float, already in [0, 1] (edge_screen clips its ends; the refinement's are clipped when
    they are made); lo, hi (E,) int; edges (n,) int indices into lo and hi."""
    c_uvw = np.ascontiguousarray(c_uvw, dtype=np.float64)
    if c_uvw.ndim != 2 or c_uvw.shape[1] != 3:
        raise ValueError(f"c_uvw must be (k, 3), got {c_uvw.shape}")
    lattice, bp, nbp, _, _, deg = _tables(volume)
    curv = second_derivative_bounds(volume) if curvature is None else curvature
    D = int(deg.sum())
    pad = 1e-10 * (1.0 + float(np.abs(lattice).max()))
    edges = np.ascontiguousarray(edges, dtype=np.int64)
    upper = np.empty(edges.shape[0])
    if edges.shape[0]:
        _screen_at_kernel(bp, nbp, np.ascontiguousarray(curv), c_uvw,
                          np.ascontiguousarray(lo, dtype=np.int32),
                          np.ascontiguousarray(hi, dtype=np.int32), edges, D / (8.0 * (D - 1)),
                          pad, upper)
    return upper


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




def midpoint_estimates(volume: Trivariate, a, b, p1, p2) -> np.ndarray:
    """The older method's sample [10], Equation (2): |F((a + b) / 2) - (P1 + P2) / 2|, (n,).

    a, b, p1, p2: (n, 3) float. Not a bound: an edge can bend away from its chord elsewhere."""
    return np.linalg.norm(volume.evaluate(0.5 * (a + b)) - 0.5 * (p1 + p2), axis=1)


def centroid_estimates(volume: Trivariate, corner_uvw, corner_world) -> np.ndarray:
    """The midpoint method's face sample: |n . (F(centroid) - P0)|, (m,); corners (m, 3, 3)."""
    normal, _, flat = _planes(volume, corner_uvw, corner_world)
    dev = volume.evaluate(corner_uvw.mean(axis=1)) - corner_world[:, 0]
    return np.where(flat, np.abs(np.einsum("md,md->m", dev, normal)), 0.0)
