"""Knot vectors: clamped (open) uniform and averaged knots, validation, Greville abscissae.

A B-spline of degree p (the paper's order o = p + 1) with n_ctrl control points has a knot vector
of n_ctrl + p + 1 non-decreasing values. "Clamped" (the paper's open end condition) means the first
and the last p + 1 knots coincide, so the spline interpolates its end control points; the domain
is [knots[p], knots[n_ctrl]]. Every kernel in scenec.spline assumes clamped knots.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MAX_DEGREE",
    "averaged_knots",
    "breakpoints",
    "clamped_knots",
    "clamped_uniform_knots",
    "greville",
    "validate_knots",
]

#: Highest degree accepted; the test suite covers degrees 1..5 (orders 2..6).
MAX_DEGREE = 7


def _check_degree(degree: int) -> int:
    if isinstance(degree, bool) or int(degree) != degree:
        raise ValueError(f"degree must be an integer, got {degree!r}")
    degree = int(degree)
    if not 1 <= degree <= MAX_DEGREE:
        raise ValueError(f"degree must be in 1..{MAX_DEGREE} (order = degree + 1), got {degree}")
    return degree


def clamped_uniform_knots(n_ctrl: int, degree: int) -> np.ndarray:
    """Open uniform knots on [0, 1]: p + 1 zeros, n_ctrl - p - 1 equally spaced, p + 1 ones.

    Returns (n_ctrl + degree + 1,) float64.
    """
    degree = _check_degree(degree)
    if n_ctrl < degree + 1:
        raise ValueError(
            f"degree {degree} needs at least {degree + 1} control points, got {n_ctrl}"
        )
    n_spans = n_ctrl - degree
    interior = np.arange(1, n_spans, dtype=np.float64) / n_spans
    return np.concatenate([np.zeros(degree + 1), interior, np.ones(degree + 1)])


def clamped_knots(interior, degree: int, domain=(0.0, 1.0)) -> np.ndarray:
    """General clamped knots: p + 1 copies of each domain end around the given interior knots.

    interior: (k,) non-decreasing values strictly inside domain, each repeated at most p + 1
    times. Returns (k + 2 p + 2,) float64 for k + p + 1 control points, checked by validate_knots.
    """
    degree = _check_degree(degree)
    interior = np.asarray(interior, dtype=np.float64).ravel()
    lo, hi = (float(x) for x in domain)
    knots = np.concatenate([np.full(degree + 1, lo), interior, np.full(degree + 1, hi)])
    return validate_knots(knots, degree, interior.size + degree + 1)


def validate_knots(knots, degree: int, n_ctrl: int) -> np.ndarray:
    """Check a clamped knot vector for a degree-p spline with n_ctrl control points.

    Checks: 1-D, finite, length n_ctrl + p + 1, n_ctrl >= p + 1, non-decreasing, first and last
    p + 1 knots equal and no other knot equal to them (end multiplicity exactly p + 1, the open
    end condition), non-empty domain, interior multiplicity <= p + 1. An interior multiplicity
    of p + 1 makes the spline discontinuous there; it is then evaluated from the right, except at
    the domain's right end. Returns the knots as a (n_ctrl + p + 1,) float64 array; raises ValueError.
    """
    degree = _check_degree(degree)
    knots = np.asarray(knots, dtype=np.float64)
    if knots.ndim != 1:
        raise ValueError(f"knots must be 1-D, got shape {knots.shape}")
    if n_ctrl < degree + 1:
        raise ValueError(
            f"degree {degree} needs at least {degree + 1} control points, got {n_ctrl}"
        )
    if knots.size != n_ctrl + degree + 1:
        raise ValueError(
            f"{n_ctrl} control points of degree {degree} need {n_ctrl + degree + 1} knots, "
            f"got {knots.size}"
        )
    if not np.all(np.isfinite(knots)):
        raise ValueError("knots must be finite")
    steps = np.diff(knots)
    if np.any(steps < 0):
        i = int(np.argmax(steps < 0))
        raise ValueError(f"knots must be non-decreasing: knots[{i}]={knots[i]} > "
                         f"knots[{i + 1}]={knots[i + 1]}")
    lo, hi = knots[degree], knots[n_ctrl]
    if np.any(knots[: degree + 1] != lo) or np.any(knots[n_ctrl:] != hi):
        raise ValueError(f"knots must be clamped: the first and last {degree + 1} knots must "
                         f"be equal (open end condition)")
    if not lo < hi:
        raise ValueError(f"knot domain is empty: [{lo}, {hi}]")
    interior = knots[degree + 1 : n_ctrl]
    if interior.size:
        values, counts = np.unique(interior, return_counts=True)
        if np.any(counts > degree + 1):
            bad = values[np.argmax(counts > degree + 1)]
            raise ValueError(f"interior knot {bad} has multiplicity {counts.max()} > degree + 1 "
                             f"= {degree + 1}")
        if values[0] == lo or values[-1] == hi:
            raise ValueError(f"end knots must have multiplicity exactly {degree + 1}")
    return knots


def breakpoints(knots, degree: int) -> np.ndarray:
    """Distinct knot values of the domain, ends included: (n_spans + 1,) float64."""
    knots = np.asarray(knots, dtype=np.float64)
    n_ctrl = knots.size - degree - 1
    return np.unique(knots[degree : n_ctrl + 1])


def greville(knots, degree: int) -> np.ndarray:
    """Greville abscissae (the paper's nodal values) g_i = mean(knots[i+1 : i+p+1]).

    sum_i g_i N_{i,p}(u) = u (linear precision), so control points at (g_i) give the identity.
    Returns (n_ctrl,) float64.
    """
    knots = np.asarray(knots, dtype=np.float64)
    n_ctrl = knots.size - degree - 1
    csum = np.concatenate([[0.0], np.cumsum(knots)])
    idx = np.arange(n_ctrl)
    g = (csum[idx + degree + 1] - csum[idx + 1]) / degree
    # Cumulative sums lose the exact end values; the clamped ends are exactly the domain ends.
    g[0], g[-1] = knots[degree], knots[n_ctrl]
    return g


def averaged_knots(params, n_ctrl: int, degree: int) -> np.ndarray:
    """Clamped knots on [params[0], params[-1]] adapted to data parameters.

    Interpolation (n_ctrl == len(params)): knot averaging, P&T Eq. (9.8).
    Least squares (n_ctrl < len(params)): P&T Eqs. (9.68)-(9.69), which put at least one
    parameter in every span so the normal equations are non-singular.
    params: (m,) non-decreasing. Returns (n_ctrl + degree + 1,) float64.
    """
    degree = _check_degree(degree)
    params = np.asarray(params, dtype=np.float64)
    m = params.size
    if params.ndim != 1 or m < degree + 1:
        raise ValueError(f"need at least {degree + 1} parameters for degree {degree}, got {m}")
    if n_ctrl < degree + 1 or n_ctrl > m:
        raise ValueError(f"n_ctrl must be in {degree + 1}..{m} for {m} points of degree "
                         f"{degree}, got {n_ctrl}")
    if np.any(np.diff(params) < 0):
        raise ValueError("parameters must be non-decreasing")
    j = np.arange(1, n_ctrl - degree)
    if n_ctrl == m:
        csum = np.concatenate([[0.0], np.cumsum(params)])
        interior = (csum[j + degree] - csum[j]) / degree
    else:
        d = m / (n_ctrl - degree)
        i = (j * d).astype(np.int64)
        alpha = j * d - i
        interior = (1.0 - alpha) * params[i - 1] + alpha * params[i]
    lo, hi = params[0], params[-1]
    return np.concatenate([np.full(degree + 1, lo), interior, np.full(degree + 1, hi)])
