"""B-spline basis functions, vectorised over parameters (Piegl & Tiller A2.1, A2.2, A2.3).

Symbols follow P&T: p = degree (the paper's order o = p + 1), U = knots, the span index i with
U[i] <= u < U[i + 1] selects the p + 1 non-zero functions N_{i-p,p} .. N_{i,p}. Loops run over
the degree only; every operation is vectorised over the m parameters.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DOMAIN_TOL", "basis_ders", "basis_funs", "basis_matrix", "find_span"]

#: Parameters this far outside the knot domain (relative to its length) are clamped, not refused.
DOMAIN_TOL = 1e-12


def find_span(knots, degree: int, u) -> np.ndarray:
    """Knot span index of each parameter (P&T A2.1, vectorised by binary search).

    Returns (m,) int64 i with knots[i] <= u < knots[i + 1] and knots[i] < knots[i + 1];
    u at the right end of the domain gets the last non-empty span (i = n_ctrl - 1), so clamped
    splines evaluate to their last control point there. Raises ValueError for u outside the
    domain [knots[p], knots[n_ctrl]] by more than DOMAIN_TOL of its length.
    """
    knots = np.asarray(knots, dtype=np.float64)
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    n_ctrl = knots.size - degree - 1
    lo, hi = knots[degree], knots[n_ctrl]
    tol = DOMAIN_TOL * (hi - lo)
    if u.size and (not np.all(u >= lo - tol) or not np.all(u <= hi + tol)):
        bad = u[~((u >= lo - tol) & (u <= hi + tol))][0]
        raise ValueError(f"parameter {bad} outside the knot domain [{lo}, {hi}]")
    span = np.searchsorted(knots, u, side="right") - 1
    return np.clip(span, degree, n_ctrl - 1).astype(np.int64)


def basis_funs(knots, degree: int, u, span) -> np.ndarray:
    """Non-zero basis values N_{span-p+r, p}(u), r = 0..p (Cox-de Boor, P&T A2.2).

    u: (m,) float; span: (m,) int from find_span. Returns (m, degree + 1) float64 summing to 1.
    """
    knots = np.asarray(knots, dtype=np.float64)
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    span = np.atleast_1d(np.asarray(span))
    p = degree
    m = u.size
    N = np.zeros((m, p + 1))
    N[:, 0] = 1.0
    left = np.empty((m, p + 1))
    right = np.empty((m, p + 1))
    for j in range(1, p + 1):
        left[:, j] = u - knots[span + 1 - j]
        right[:, j] = knots[span + j] - u
        saved = np.zeros(m)
        for r in range(j):
            # The denominator U[span+r+1] - U[span+1-j+r] spans the non-empty span: never 0.
            temp = N[:, r] / (right[:, r + 1] + left[:, j - r])
            N[:, r] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        N[:, j] = saved
    return N


def basis_ders(knots, degree: int, u, span, n_ders: int) -> np.ndarray:
    """Basis values and derivatives d^k/du^k N_{span-p+r, p}(u) (P&T A2.3).

    u: (m,) float; span: (m,) int. Returns (m, n_ders + 1, degree + 1) float64; row k holds the
    k-th derivatives (zero for k > degree).
    """
    knots = np.asarray(knots, dtype=np.float64)
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    span = np.atleast_1d(np.asarray(span))
    if n_ders < 0:
        raise ValueError(f"n_ders must be >= 0, got {n_ders}")
    p = degree
    m = u.size
    ndu = np.zeros((m, p + 1, p + 1))
    ndu[:, 0, 0] = 1.0
    left = np.empty((m, p + 1))
    right = np.empty((m, p + 1))
    for j in range(1, p + 1):
        left[:, j] = u - knots[span + 1 - j]
        right[:, j] = knots[span + j] - u
        saved = np.zeros(m)
        for r in range(j):
            ndu[:, j, r] = right[:, r + 1] + left[:, j - r]  # knot differences, lower triangle
            temp = ndu[:, r, j - 1] / ndu[:, j, r]
            ndu[:, r, j] = saved + right[:, r + 1] * temp
            saved = left[:, j - r] * temp
        ndu[:, j, j] = saved

    ders = np.zeros((m, n_ders + 1, p + 1))
    ders[:, 0, :] = ndu[:, :, p]
    n = min(n_ders, p)
    for r in range(p + 1):
        a = np.zeros((2, m, p + 1))
        a[0, :, 0] = 1.0
        s1, s2 = 0, 1
        for k in range(1, n + 1):
            d = np.zeros(m)
            rk, pk = r - k, p - k
            if r >= k:
                a[s2, :, 0] = a[s1, :, 0] / ndu[:, pk + 1, rk]
                d = a[s2, :, 0] * ndu[:, rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, :, j] = (a[s1, :, j] - a[s1, :, j - 1]) / ndu[:, pk + 1, rk + j]
                d = d + a[s2, :, j] * ndu[:, rk + j, pk]
            if r <= pk:
                a[s2, :, k] = -a[s1, :, k - 1] / ndu[:, pk + 1, r]
                d = d + a[s2, :, k] * ndu[:, r, pk]
            ders[:, k, r] = d
            s1, s2 = s2, s1
    factor = float(p)
    for k in range(1, n + 1):
        ders[:, k, :] *= factor
        factor *= p - k
    return ders


def basis_matrix(knots, degree: int, u, der: int = 0) -> np.ndarray:
    """Dense collocation matrix A[q, i] = d^der/du^der N_{i,p}(u[q]), (m, n_ctrl) float64.

    Used for fitting (P&T Sec. 9.2, 9.4), where the rows of A are the equations.
    """
    knots = np.asarray(knots, dtype=np.float64)
    u = np.atleast_1d(np.asarray(u, dtype=np.float64))
    n_ctrl = knots.size - degree - 1
    span = find_span(knots, degree, u)
    vals = basis_ders(knots, degree, u, span, der)[:, der, :]
    A = np.zeros((u.size, n_ctrl))
    cols = span[:, None] - degree + np.arange(degree + 1)
    np.put_along_axis(A, cols, vals, axis=1)
    return A
