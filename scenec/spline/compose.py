"""Exact composition of the trivariate FFD with straight segments (paper Sec. 4.1, Fig. 9).

A model edge e(t) = a + t (b - a), t in [0, 1], in the FFD's parameter space maps to the curve

    E(t) = F(a + t (b - a)),

a piecewise polynomial of degree D = pu + pv + pw (3 (o - 1) for equal orders o = p + 1),
because u(t), v(t) and w(t) are linear. Its pieces break where u(t), v(t) or w(t) crosses a
knot of its axis. `compose_line` returns the Bezier control points of every piece, computed
exactly (no sampling): on a piece [t0, t1] the axis-u coordinate stays in one knot span s, where
N_{s-p+r,p}(u) = sum_k C[k, r] B_{k,p}(x) (Bezier extraction, insert.extraction_operators) with
x linear in the piece's own parameter tau = (t - t0) / (t1 - t0). Blossoming each of those
Bezier polynomials at x(0) (p - j times) and x(1) (j times) gives their Bernstein coefficients
in tau, A_u[r, j]; likewise A_v, A_w. The product of Bernstein polynomials is Bernstein:

    B_{i,pu} B_{j,pv} B_{h,pw} = C(pu,i) C(pv,j) C(pw,h) / C(D, i+j+h) B_{i+j+h,D},

so control point k of the piece is the sum over i + j + h = k of those weights times
sum_{r,q,l} A_u[r,i] A_v[q,j] A_w[l,h] lattice[i0+r, j0+q, k0+l]. All of this is vectorised over
pieces; Python loops run over the degrees only.

Each piece lies in the convex hull of its control points, so the largest distance of a control
point from the chord P1 P2 bounds the edge's deviation from the chord from above
(`chord_deviation`): the certified tolerance of DESIGN.md, unlike the older midpoint sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from .basis import DOMAIN_TOL, find_span
from .knots import breakpoints
from .trivariate import Trivariate

__all__ = ["LinePieces", "bezier_eval", "chord_deviation", "compose_line"]

#: Pieces per chunk, bounding the (chunk, pu+1, pv+1, pw+1, 3) gathered lattice.
_CHUNK = 1 << 11


@dataclass(frozen=True, eq=False)
class LinePieces:
    """Bezier pieces of E(t) = F(a + t (b - a)) for n segments.

    degree: D = pu + pv + pw. segment: (n_pieces,) int64, ascending; pieces of segment s are
    offsets[s] : offsets[s + 1] ((n + 1,) int64), in increasing t. t: (n_pieces, 2) float64,
    the piece's [t0, t1] within [0, 1]. ctrl: (n_pieces, D + 1, 3) float64, the Bernstein
    coefficients of E over the piece in tau = (t - t0) / (t1 - t0). Control point k of a piece
    sits at the nodal (Greville) parameter t0 + (k / D) (t1 - t0).
    """

    degree: int
    segment: np.ndarray
    t: np.ndarray
    ctrl: np.ndarray
    offsets: np.ndarray

    @property
    def n_segments(self) -> int:
        return self.offsets.size - 1

    def breaks(self, segment: int) -> np.ndarray:
        """Breakpoints 0 = t0 < t1 < ... < tk = 1 of one segment: (k + 1,) float64."""
        t = self.t[self.offsets[segment] : self.offsets[segment + 1]]
        return np.append(t[:, 0], t[-1, 1])

    def locate(self, segment, t) -> np.ndarray:
        """Index of the piece holding (segment[q], t[q]): (m,) int64."""
        segment = np.asarray(segment, dtype=np.int64)
        t = np.asarray(t, dtype=np.float64)
        # Pieces sorted by (segment, t0): one search on the key segment + t0 / 2.
        key = self.segment + 0.5 * self.t[:, 0]
        piece = np.searchsorted(key, segment + 0.5 * t, side="right") - 1
        return np.clip(piece, self.offsets[segment], self.offsets[segment + 1] - 1)

    def evaluate(self, segment, t) -> np.ndarray:
        """E at parameters t (m,) of segments segment (m,), from the Bezier pieces: (m, 3)."""
        piece = self.locate(segment, t)
        t0, t1 = self.t[piece, 0], self.t[piece, 1]
        return bezier_eval(self.ctrl[piece], (np.asarray(t) - t0) / (t1 - t0))


def bezier_eval(ctrl, tau) -> np.ndarray:
    """Bezier curves at one parameter each (de Casteljau): ctrl (m, D + 1, d), tau (m,) -> (m, d)."""
    c = np.array(ctrl, dtype=np.float64)
    tau = np.asarray(tau, dtype=np.float64)[:, None, None]
    for _ in range(c.shape[1] - 1):
        c = (1.0 - tau) * c[:, :-1] + tau * c[:, 1:]
    return c[:, 0]


def _as_points(x, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {x.shape}")
    if not np.all((x >= -DOMAIN_TOL) & (x <= 1.0 + DOMAIN_TOL)):
        raise ValueError(f"{name} must lie in the parameter cube [0, 1]^3")
    return np.clip(x, 0.0, 1.0)


def _piece_params(tri: Trivariate, a, b, merge_tol: float):
    """(segment, t0, t1) of every piece, sorted by segment then t."""
    d = b - a
    crossings = [np.zeros((a.shape[0], 1)), np.ones((a.shape[0], 1))]
    for axis in range(3):
        inner = breakpoints(tri.knots[axis], tri.degrees[axis])[1:-1]
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (inner[None, :] - a[:, axis, None]) / d[:, axis, None]
        ok = (tc > merge_tol) & (tc < 1.0 - merge_tol)
        crossings.append(np.where(ok, tc, 1.0))
    T = np.sort(np.concatenate(crossings, axis=1), axis=1)
    keep = np.ones(T.shape, dtype=bool)
    keep[:, 1:] = np.diff(T, axis=1) > merge_tol  # crossings closer than merge_tol are one
    flat = np.flatnonzero(keep.ravel())
    rows = flat // T.shape[1]
    vals = T.ravel()[flat]
    inner = rows[:-1] == rows[1:]
    return rows[:-1][inner], vals[:-1][inner], vals[1:][inner]


def _axis_bernstein(tri: Trivariate, axis: int, u0, u1, umid):
    """A (p + 1, m, p + 1): Bernstein coefficient j, in tau, of N_{first+r}(u(tau)) at [j, :, r].

    u(tau) = u0 + tau (u1 - u0) runs inside the span holding umid. Also returns first (m,).
    """
    t, p = tri.knots[axis], tri.degrees[axis]
    C, first, spans = tri.extraction(axis)
    s = find_span(t, p, umid)
    n = np.searchsorted(spans, s)
    h = t[s + 1] - t[s]
    x0, x1 = (u0 - t[s]) / h, (u1 - t[s]) / h
    coef = C[n]  # (m, k, r): Bezier coefficients in x of each local basis function
    A = np.empty((p + 1, s.size, p + 1))
    for j in range(p + 1):
        c = coef
        for step in range(p):  # blossom B(x0, ..., x0, x1, ..., x1), x1 repeated j times
            x = (x0 if step < p - j else x1)[:, None, None]
            c = (1.0 - x) * c[:, :-1] + x * c[:, 1:]
        A[j] = c[:, 0, :]
    return A, first[n]


def _bernstein_product(A, B, da: int, db: int) -> np.ndarray:
    """Bernstein coefficients of products of Bernstein polynomials (degrees da, db).

    A: (da + 1, m, ra) and B: (db + 1, m, rb) coefficients, degree index first so each update
    is contiguous; returns (da + db + 1, m, ra, rb), entry [:, :, r, q] the product of A's
    polynomial r and B's polynomial q: c_k = sum_{i+j=k} C(da, i) C(db, j) / C(da+db, k) a_i b_j.
    """
    out = np.zeros((da + db + 1, A.shape[1], A.shape[2], B.shape[2]))
    for i in range(da + 1):
        for j in range(db + 1):
            w = comb(da, i) * comb(db, j) / comb(da + db, i + j)
            out[i + j] += (w * A[i])[:, :, None] * B[j][:, None, :]
    return out


def _piece_ctrl(tri: Trivariate, a, b, seg, t0, t1) -> np.ndarray:
    d = (b - a)[seg]
    lo = np.clip(a[seg] + t0[:, None] * d, 0.0, 1.0)
    hi = np.clip(a[seg] + t1[:, None] * d, 0.0, 1.0)
    mid = 0.5 * (lo + hi)
    (Au, i0), (Av, j0), (Aw, k0) = (_axis_bernstein(tri, ax, lo[:, ax], hi[:, ax], mid[:, ax])
                                    for ax in range(3))
    pu, pv, pw = tri.degrees
    m = seg.size
    # Weights of lattice[i0 + r, j0 + q, k0 + l] in each of the D + 1 control points.
    uv = _bernstein_product(Au, Av, pu, pv).reshape(pu + pv + 1, m, -1)
    weights = _bernstein_product(uv, Aw, pu + pv, pw).reshape(pu + pv + pw + 1, m, -1)
    i = i0[:, None, None, None] + np.arange(pu + 1)[:, None, None]
    j = j0[:, None, None, None] + np.arange(pv + 1)[None, :, None]
    k = k0[:, None, None, None] + np.arange(pw + 1)[None, None, :]
    local = tri.lattice[i, j, k].reshape(m, -1, 3)  # (m, (pu+1)(pv+1)(pw+1), 3)
    return np.matmul(weights.transpose(1, 0, 2), local)


def compose_line(tri: Trivariate, a, b, merge_tol: float = 1e-13) -> LinePieces:
    """Exact Bezier pieces of E(t) = F(a + t (b - a)) for n segments at once.

    tri: the FFD; a, b: (n, 3) float segment ends in [0, 1]^3. Knot crossings closer than
    merge_tol in t are merged (the sliver between them is far below rounding for the result).
    Returns LinePieces of degree pu + pv + pw.
    """
    a, b = _as_points(a, "a"), _as_points(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"a and b must have the same shape, got {a.shape} and {b.shape}")
    seg, t0, t1 = _piece_params(tri, a, b, merge_tol)
    D = sum(tri.degrees)
    ctrl = np.empty((seg.size, D + 1, 3))
    for start in range(0, seg.size, _CHUNK):
        part = slice(start, start + _CHUNK)
        ctrl[part] = _piece_ctrl(tri, a, b, seg[part], t0[part], t1[part])
    offsets = np.searchsorted(seg, np.arange(a.shape[0] + 1))
    return LinePieces(D, seg, np.stack([t0, t1], axis=1), ctrl, offsets)


def chord_deviation(pieces: LinePieces, p1, p2) -> tuple[np.ndarray, np.ndarray]:
    """Certified bound on each edge's distance from its chord, and where to split it.

    p1, p2: (n, 3) float, the chord ends (normally E(0), E(1), the mapped vertices). Returns
    (bound (n,), t_split (n,)): the largest distance of a piece control point from the segment
    P1 P2 (from P1 if P1 == P2), and the nodal (Greville) parameter in t of that control point.
    The curve lies in the convex hull of its control points and the distance to a segment is
    convex, so bound >= max_t dist(E(t), [P1, P2]). The segment, not its line: a folded F can
    carry E on past P2 along the line and back, off the straight edge but on its line.
    """
    p1 = np.asarray(p1, dtype=np.float64)
    p2 = np.asarray(p2, dtype=np.float64)
    n = pieces.n_segments
    if p1.shape != (n, 3) or p2.shape != (n, 3):
        raise ValueError(f"p1 and p2 must have shape ({n}, 3), got {p1.shape} and {p2.shape}")
    seg = pieces.segment
    axis = p2 - p1
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    unit = np.divide(axis, length, out=np.zeros_like(axis), where=length > 0)[seg]
    rel = pieces.ctrl - p1[seg][:, None, :]
    along = np.clip(np.einsum("mkd,md->mk", rel, unit), 0.0, length[seg])
    rel -= along[:, :, None] * unit[:, None, :]
    dist = np.sqrt(np.einsum("mkd,mkd->mk", rel, rel))  # (n_pieces, D + 1)
    k = np.argmax(dist, axis=1)
    piece_max = dist[np.arange(k.size), k]
    piece_t = pieces.t[:, 0] + k / pieces.degree * (pieces.t[:, 1] - pieces.t[:, 0])
    bound = np.maximum.reduceat(piece_max, pieces.offsets[:-1])
    first = np.flatnonzero(piece_max == bound[seg])
    _, at = np.unique(seg[first], return_index=True)
    return bound, piece_t[first[at]]
