"""Knot insertion (Boehm, P&T A5.4) and Bezier extraction of curves, surfaces and lattices.

All functions act along one axis of a control array, so the same code refines a curve (n, d), a
surface net (nu, nv, d) along u or v, or a lattice (nu, nv, nw, 3) along u, v or w. The control
array is viewed as (n, rest) with the chosen axis first; each step of A5.4 is one vectorised
operation on all rest columns, so the Python loops run over inserted knots and the degree only.

Bezier extraction refines every interior knot to multiplicity p (the degree); the p + 1 control
points of each non-empty span are then the Bernstein (Bezier) coefficients of that polynomial
piece over the span, parametrised by x = (u - knots[s]) / (knots[s + 1] - knots[s]) in [0, 1].
"""

from __future__ import annotations

import numpy as np

from .basis import find_span
from .knots import validate_knots

__all__ = ["bezier_extract", "extraction_operators", "insert_knot", "refine_knots"]


def _front(ctrl, axis: int) -> tuple[np.ndarray, tuple]:
    """ctrl with `axis` moved first and the rest flattened: ((n, rest) view, original shape)."""
    ctrl = np.asarray(ctrl, dtype=np.float64)
    if ctrl.ndim < 2:
        raise ValueError(f"control points must be (..., n, ..., d), got shape {ctrl.shape}")
    if not -ctrl.ndim + 1 <= axis < ctrl.ndim - 1:
        raise ValueError(f"axis {axis} is not a parameter axis of shape {ctrl.shape}")
    moved = np.moveaxis(ctrl, axis, 0)
    return moved.reshape(moved.shape[0], -1), moved.shape


def _back(flat: np.ndarray, moved_shape: tuple, axis: int) -> np.ndarray:
    out = flat.reshape((flat.shape[0],) + moved_shape[1:])
    return np.ascontiguousarray(np.moveaxis(out, 0, axis))


def refine_knots(ctrl, knots, degree: int, new_knots, axis: int = 0):
    """Insert all of new_knots at once (knot refinement, P&T A5.4; the spline is unchanged).

    ctrl: (..., n, ..., d) float with n control points along `axis`; knots: (n + p + 1,)
    clamped; new_knots: (r,) values strictly inside the domain, repeats allowed (the resulting
    multiplicity may not exceed p + 1). Returns (ctrl' with n + r points along axis, knots').
    """
    flat, moved_shape = _front(ctrl, axis)
    n = flat.shape[0]
    p = degree
    U = validate_knots(knots, p, n)
    X = np.sort(np.asarray(new_knots, dtype=np.float64).ravel())
    if X.size == 0:
        return _back(flat.copy(), moved_shape, axis), U.copy()
    if not (X[0] > U[p] and X[-1] < U[n]):
        raise ValueError(f"inserted knots must lie strictly inside the domain ({U[p]}, {U[n]})")
    r = X.size - 1
    m = n + p  # index of the last knot; P&T's n is n - 1 here
    a = int(find_span(U, p, X[0])[0])
    b = int(find_span(U, p, X[r])[0]) + 1
    Q = np.empty((n + r + 1, flat.shape[1]))
    Ubar = np.empty(m + r + 2)
    Q[: a - p + 1] = flat[: a - p + 1]
    Q[b + r :] = flat[b - 1 :]
    Ubar[: a + 1] = U[: a + 1]
    Ubar[b + p + r + 1 :] = U[b + p :]
    i = b + p - 1
    k = b + p + r
    for j in range(r, -1, -1):
        while X[j] <= U[i] and i > a:
            Q[k - p - 1] = flat[i - p - 1]
            Ubar[k] = U[i]
            k -= 1
            i -= 1
        Q[k - p - 1] = Q[k - p]
        for ell in range(1, p + 1):
            ind = k - p + ell
            alpha = Ubar[k + ell] - X[j]
            if alpha == 0.0:
                Q[ind - 1] = Q[ind]
            else:
                alpha /= Ubar[k + ell] - U[i - p + ell]
                Q[ind - 1] = alpha * Q[ind - 1] + (1.0 - alpha) * Q[ind]
        Ubar[k] = X[j]
        k -= 1
    return _back(Q, moved_shape, axis), validate_knots(Ubar, p, n + r + 1)


def insert_knot(ctrl, knots, degree: int, u: float, times: int = 1, axis: int = 0):
    """Insert the knot u `times` times along `axis` (Boehm's algorithm via refine_knots)."""
    if times < 0:
        raise ValueError(f"times must be >= 0, got {times}")
    return refine_knots(ctrl, knots, degree, np.full(times, float(u)), axis)


def _missing_for_bezier(knots: np.ndarray, degree: int) -> np.ndarray:
    """Knots to insert so that every interior breakpoint has multiplicity >= degree."""
    n_ctrl = knots.size - degree - 1
    values, counts = np.unique(knots[degree + 1 : n_ctrl], return_counts=True)
    return np.repeat(values, np.maximum(degree - counts, 0))


def _nonempty_spans(knots: np.ndarray, degree: int) -> np.ndarray:
    """Indices s in [p, n_ctrl - 1] with knots[s] < knots[s + 1], ascending."""
    n_ctrl = knots.size - degree - 1
    s = np.arange(degree, n_ctrl)
    return s[knots[s] < knots[s + 1]]


def bezier_extract(ctrl, knots, degree: int, axis: int = 0):
    """Bezier control points of every polynomial piece along `axis`.

    ctrl: (..., n, ..., d); returns (bezier, breaks): bezier (n_spans, ...) where bezier[s] has
    ctrl's layout with p + 1 points along axis, the Bernstein coefficients over
    [breaks[s], breaks[s + 1]]; breaks (n_spans + 1,) the distinct knots of the domain.
    """
    flat, moved_shape = _front(ctrl, axis)
    knots = validate_knots(knots, degree, flat.shape[0])
    refined, rknots = refine_knots(flat, knots, degree, _missing_for_bezier(knots, degree))
    spans = _nonempty_spans(rknots, degree)
    idx = spans[:, None] - degree + np.arange(degree + 1)
    pieces = refined[idx]  # (n_spans, p + 1, rest)
    out = pieces.reshape((spans.size, degree + 1) + moved_shape[1:])
    out = np.moveaxis(out, 1, axis + 1 if axis >= 0 else axis)
    return np.ascontiguousarray(out), rknots[np.append(spans, spans[-1] + 1)]


def extraction_operators(knots, degree: int):
    """Per-span matrices C with bezier_s = C[s] @ ctrl[first[s] : first[s] + p + 1].

    Returns (C (n_spans, p + 1, p + 1), first (n_spans,) int64, spans (n_spans,) int64) where
    spans[s] is the span index in `knots` (knots[spans] < knots[spans + 1]) and first = spans - p.
    Row k of C[s] holds the local basis functions' k-th Bernstein coefficients:
    N_{first + r, p}(u) = sum_k C[s, k, r] B_{k,p}(x) on the span.
    """
    knots = np.asarray(knots, dtype=np.float64)
    n_ctrl = knots.size - degree - 1
    knots = validate_knots(knots, degree, n_ctrl)
    bez, _ = bezier_extract(np.eye(n_ctrl), knots, degree)  # (n_spans, p + 1, n_ctrl)
    spans = _nonempty_spans(knots, degree)
    first = spans - degree
    cols = first[:, None] + np.arange(degree + 1)
    C = np.take_along_axis(bez, cols[:, None, :], axis=2)
    return C, first, spans
