"""det J of a trivariate B-spline with a certified sign per knot cell (DESIGN.md "det J", paper §6).

On a knot cell (one non-empty span per axis) F is a tensor-product Bezier polynomial with
control points B_abc, a = 0..p, b = 0..q, c = 0..r (Bezier extraction, insert.py), in the cell's
local parameters x = (u - u_s) / h_u, y, z in [0, 1]. Its partials are Bezier polynomials too:

    F_u = (p / h_u) sum (B_{a+1,b,c} - B_abc) B_{a,p-1}(x) B_{b,q}(y) B_{c,r}(z)    degree (p-1, q, r)

and likewise F_v (p, q-1, r), F_w (p, q, r-1). The product of Bernstein polynomials is Bernstein,

    B_{i,m}(x) B_{j,n}(x) = C(m, i) C(n, j) / C(m + n, i + j) B_{i+j, m+n}(x),

so det J = F_u . (F_v x F_w) is a Bezier polynomial of degree (3p - 1, 3q - 1, 3r - 1) whose
coefficients are exact sums of triple products of the difference vectors (two products: the
cross product G = F_v x F_w, then F_u . G). By the convex hull property the smallest and largest
coefficient of a cell bound det J over the whole cell, and the corner coefficients are det J at
the cell's corners. Cells whose bounds straddle 0 are split at their midpoints by de Casteljau
a few levels: a sub-cell's corner coefficient of the wrong sign is an exact witness of a fold,
all sub-cells certified make the cell certified.

Everything is vectorised over cells; Python loops run over axes, chunks and subdivision levels.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from .trivariate import Trivariate

__all__ = ["FOLDED", "NEGATIVE", "POSITIVE", "STATUS_NAMES", "UNCERTAIN", "DetBounds",
           "bernstein_product_matrix", "cell_bezier_lattices", "certify_det_jacobian",
           "det_jacobian_bezier"]

#: Cell status codes; positive / negative: det J certified of that sign over the whole cell, and
#: it is the volume's orientation; folded: det J certainly takes the opposite sign somewhere in
#: the cell; uncertain: neither decided within the subdivision levels.
POSITIVE, NEGATIVE, FOLDED, UNCERTAIN = 0, 1, 2, 3
STATUS_NAMES = ("positive", "negative", "folded", "uncertain")

#: Cells per chunk, bounding the (chunk, ...) pairwise-product intermediates.
_CHUNK = 256
#: Largest number of coefficients held by the sub-cells of one subdivision level.
_LEAF_BUDGET = 1 << 22


def bernstein_product_matrix(m: int, n: int) -> np.ndarray:
    """E (m + n + 1, m + 1, n + 1): B_{i,m} B_{j,n} = sum_k E[k, i, j] B_{k,m+n} (one axis)."""
    E = np.zeros((m + n + 1, m + 1, n + 1))
    i, j = np.meshgrid(np.arange(m + 1), np.arange(n + 1), indexing="ij")
    weights = np.array([[comb(m, a) * comb(n, b) / comb(m + n, a + b) for b in range(n + 1)]
                        for a in range(m + 1)])
    E[i + j, i, j] = weights
    return E


def _split_matrices(d: int) -> tuple[np.ndarray, np.ndarray]:
    """(L, R), (d + 1, d + 1) each: de Casteljau halves, child_k = sum_i M[k, i] parent_i."""
    L = np.array([[comb(k, i) / 2.0 ** k if i <= k else 0.0 for i in range(d + 1)]
                  for k in range(d + 1)])
    return L, L[::-1, ::-1].copy()


def _extract_axis(ctrl: np.ndarray, position: int, C: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Replace the control axis at `position` by (span, Bezier index): bezier_s = C[s] @ rows."""
    idx = first[:, None] + np.arange(C.shape[1])  # (S, p + 1) control rows of each span
    local = np.moveaxis(np.take(ctrl, idx, axis=position), (position, position + 1), (0, 1))
    local = np.einsum("skr,sr...->sk...", C, local)
    return np.moveaxis(local, (0, 1), (position, position + 1))


def cell_bezier_lattices(tri: Trivariate) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bezier control points of every knot cell (Bezier extraction per axis, insert.py).

    Returns (bezier (n_cells, p + 1, q + 1, r + 1, 3), box (n_cells, 2, 3) the cell's parametric
    [low, high] corners, index (n_cells, 3) int64 the cell's span position per axis), the cells in
    C order over the (n_spans_u, n_spans_v, n_spans_w) grid (u slowest).
    """
    ctrl = tri.lattice
    lows, highs = [], []
    for axis in range(3):
        C, first, spans = tri.extraction(axis)
        ctrl = _extract_axis(ctrl, 2 * axis, C, first)  # earlier axes already span two dims
        lows.append(tri.knots[axis][spans])
        highs.append(tri.knots[axis][spans + 1])
    ctrl = ctrl.transpose(0, 2, 4, 1, 3, 5, 6)  # (S_u, S_v, S_w, p + 1, q + 1, r + 1, 3)
    bezier = np.ascontiguousarray(ctrl.reshape((-1,) + ctrl.shape[3:]))
    grid = np.meshgrid(*[np.arange(s) for s in ctrl.shape[:3]], indexing="ij")
    index = np.stack([g.ravel() for g in grid], axis=1).astype(np.int64)
    low = np.stack([lows[a][index[:, a]] for a in range(3)], axis=1)
    high = np.stack([highs[a][index[:, a]] for a in range(3)], axis=1)
    return bezier, np.stack([low, high], axis=1), index


def det_jacobian_bezier(bezier: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Bernstein coefficients of det J over each cell, in the volume's own parameters (u, v, w).

    bezier: (n, p + 1, q + 1, r + 1, 3) cell control points; widths: (n, 3) the cells' parametric
    sizes (h_u, h_v, h_w). Returns (n, 3p, 3q, 3r) float64: degree (3p - 1, 3q - 1, 3r - 1).
    Needs degrees >= 1 on every axis (a degree-0 axis has det J = 0 identically).
    """
    n, p1, q1, r1, _ = bezier.shape
    p, q, r = p1 - 1, q1 - 1, r1 - 1
    if min(p, q, r) < 1:
        raise ValueError(f"det J needs degree >= 1 on every axis, got {(p, q, r)}")
    widths = np.asarray(widths, dtype=np.float64)
    Eu1 = bernstein_product_matrix(p, p)  # G = F_v x F_w: degree (2p, 2q - 1, 2r - 1)
    Ev1 = bernstein_product_matrix(q - 1, q)
    Ew1 = bernstein_product_matrix(r, r - 1)
    Eu2 = bernstein_product_matrix(p - 1, 2 * p)  # F_u . G
    Ev2 = bernstein_product_matrix(q, 2 * q - 1)
    Ew2 = bernstein_product_matrix(r, 2 * r - 1)
    out = np.empty((n, 3 * p, 3 * q, 3 * r))
    for start in range(0, n, _CHUNK):
        b = bezier[start : start + _CHUNK]
        m = b.shape[0]
        Du = np.diff(b, axis=1)  # (m, p, q+1, r+1, 3); the factors p / h_u are applied at the end
        Dv = np.diff(b, axis=2)  # (m, p+1, q, r+1, 3)
        Dw = np.diff(b, axis=3)  # (m, p+1, q+1, r, 3)
        cross = np.cross(Dv[:, :, None, :, None, :, None, :], Dw[:, None, :, None, :, None, :, :])
        G = _contract(cross, Eu1, Ev1, Ew1)  # (m, 2p + 1, 2q, 2r, 3)
        dots = Du.reshape(m, -1, 3) @ G.reshape(m, -1, 3).transpose(0, 2, 1)
        dots = dots.reshape((m,) + Du.shape[1:4] + G.shape[1:4]).transpose(0, 1, 4, 2, 5, 3, 6)
        scale = (p * q * r) / np.prod(widths[start : start + _CHUNK], axis=1)
        out[start : start + _CHUNK] = _contract(dots, Eu2, Ev2, Ew2) * scale[:, None, None, None]
    return out


def _contract(pairs: np.ndarray, Eu: np.ndarray, Ev: np.ndarray, Ew: np.ndarray) -> np.ndarray:
    """Bernstein product coefficients from all pairwise products of two tensors' coefficients.

    pairs: (m, a, b, c, d, e, f, *tail), the product of coefficient (a, c, e) of one factor with
    (b, d, f) of the other; E*: bernstein_product_matrix per axis. Returns (m, I, J, K, *tail).
    """
    tail = pairs.ndim - 7
    out = pairs
    for E in (Eu, Ev, Ew):  # each contracts the two leading index axes into one, appended last
        out = np.tensordot(out, E, axes=([1, 2], [1, 2]))
    return np.moveaxis(out, (-3, -2, -1), (1, 2, 3)) if tail else out


def _split_all(coef: np.ndarray) -> np.ndarray:
    """(n, a, b, c) Bernstein tensors -> (8 n, a, b, c): the octants, child o of parent i at
    8 i + o with o = 4 su + 2 sv + sw (s = 0 low half, 1 high half)."""
    n, a, b, c = coef.shape
    out = coef
    for d in (a, b, c):  # halve along the leading parameter axis, append (half, index) last
        M = np.stack(_split_matrices(d - 1))  # (2, d, d): [half, child index, parent index]
        out = np.tensordot(out, M, axes=([1], [2]))
    # out: (n, su, Iu, sv, Iv, sw, Iw) after the three passes
    return out.transpose(0, 1, 3, 5, 2, 4, 6).reshape(8 * n, a, b, c)


def _corners(coef: np.ndarray) -> np.ndarray:
    """(n, 8) corner coefficients: det J exactly at the (sub-)cell's corners."""
    return coef[:, [0, -1]][:, :, [0, -1]][:, :, :, [0, -1]].reshape(coef.shape[0], 8)


@dataclass(frozen=True, eq=False)
class DetBounds:
    """det J per knot cell of a Trivariate, with a certified sign where one could be proven.

    coef: (n, 3p, 3q, 3r) Bernstein coefficients of det J per cell; low, high: (n,) their min and
    max, bounds of det J over the cell; box: (n, 2, 3) the cell's parametric [low, high] corners;
    index: (n, 3) int64 the cell's span position per axis; status: (n,) int8 codes POSITIVE,
    NEGATIVE, FOLDED, UNCERTAIN; orientation: +1 or -1, the sign of det J over most of the
    parametric volume (a globally mirrored volume is not folded).
    """

    coef: np.ndarray
    low: np.ndarray
    high: np.ndarray
    box: np.ndarray
    index: np.ndarray
    status: np.ndarray
    orientation: int

    def counts(self, mask: np.ndarray | None = None) -> dict[str, int]:
        """Cells per status name, over all cells or those selected by mask (n,) bool."""
        status = self.status if mask is None else self.status[mask]
        return {name: int(np.count_nonzero(status == code)) for code, name in enumerate(STATUS_NAMES)}


def _orientation(coef: np.ndarray, box: np.ndarray) -> int:
    """+1 or -1: the sign of det J over the larger part of the parametric volume, judged per
    cell by its mean coefficient (the mean of a Bernstein tensor is the polynomial's mean)."""
    volume = np.prod(box[:, 1] - box[:, 0], axis=1)
    mean = coef.reshape(coef.shape[0], -1).mean(axis=1)
    return 1 if float(np.sum(volume * np.sign(mean))) >= 0.0 else -1


def _subdivide(coef: np.ndarray, owner: np.ndarray, status: np.ndarray, levels: int) -> np.ndarray:
    """Halve undecided cells' det J tensors `levels` times; mark witnessed folds in status.

    coef: (m, ...) oriented coefficients (the volume's sign multiplied in, so > 0 is right) of
    the cells owner (m,) int64. Returns settled (n_cells,) bool: no sub-cell left undecided.
    """
    per_leaf = coef[0].size if coef.size else 1
    for _ in range(levels):
        if not owner.size or 8 * owner.size * per_leaf > _LEAF_BUDGET:
            break
        coef = _split_all(coef)
        owner = np.repeat(owner, 8)
        flat = coef.reshape(coef.shape[0], -1)
        witness = (_corners(coef) < 0).any(axis=1)
        status[owner[witness]] = FOLDED
        undecided = (flat.min(axis=1) <= 0) & (status[owner] == UNCERTAIN)
        coef, owner = coef[undecided], owner[undecided]
    settled = np.ones(status.size, dtype=bool)
    settled[owner] = False
    return settled


def certify_det_jacobian(tri: Trivariate, levels: int = 3, orientation: int | None = None,
                         u_range: tuple[float, float] | None = None) -> DetBounds:
    """Bound det J of tri on every knot cell and classify the cells (module docstring).

    levels: de Casteljau halvings (all three axes at once) tried on cells whose coefficient range
    straddles 0; orientation: +1 / -1 to impose, or None to take the sign over most of the
    (considered) volume; u_range: (u0, u1) to consider only the cells whose u-span meets it.
    """
    bezier, box, index = cell_bezier_lattices(tri)
    if u_range is not None:
        keep = (box[:, 1, 0] > u_range[0]) & (box[:, 0, 0] < u_range[1])
        keep |= (box[:, 0, 0] <= u_range[0]) & (box[:, 1, 0] >= u_range[0])  # a zero-length range
        bezier, box, index = bezier[keep], box[keep], index[keep]
    coef = det_jacobian_bezier(bezier, box[:, 1] - box[:, 0])
    flat = coef.reshape(coef.shape[0], -1)
    low, high = flat.min(axis=1), flat.max(axis=1)
    s = _orientation(coef, box) if orientation is None else (1 if orientation >= 0 else -1)
    oriented_low, oriented_high = (low, high) if s > 0 else (-high, -low)
    status = np.full(coef.shape[0], UNCERTAIN, dtype=np.int8)
    status[oriented_low > 0] = POSITIVE if s > 0 else NEGATIVE
    witness = (s * _corners(coef) < 0).any(axis=1) | (oriented_high < 0)
    status[witness] = FOLDED
    open_cells = np.flatnonzero(status == UNCERTAIN)
    settled = _subdivide(s * coef[open_cells], open_cells, status, levels)
    status[(status == UNCERTAIN) & settled] = POSITIVE if s > 0 else NEGATIVE
    return DetBounds(coef, low, high, box, index, status, s)
