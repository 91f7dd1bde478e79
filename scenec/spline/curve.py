"""B-spline curves C(u) = sum_i N_{i,p}(u) P_i in any dimension, vectorised over parameters.

Used for the sketched path C(u) of the paper's Sec. 3.1 and for fitting. P&T A3.1 / A3.2.
"""

from __future__ import annotations

import numpy as np

from .basis import basis_ders, find_span
from .knots import validate_knots

__all__ = ["curve_eval"]


def _as_ctrl(ctrl, n_axes: int) -> np.ndarray:
    ctrl = np.asarray(ctrl, dtype=np.float64)
    if ctrl.ndim != n_axes + 1:
        raise ValueError(f"control points must have {n_axes + 1} dimensions (..., d), "
                         f"got shape {ctrl.shape}")
    return ctrl


def _as_params(u, name: str = "u") -> np.ndarray:
    u = np.asarray(u, dtype=np.float64)
    if u.ndim > 1:
        raise ValueError(f"{name} must be a scalar or 1-D, got shape {u.shape}")
    return np.atleast_1d(u)


def curve_eval(ctrl, knots, degree: int, u, der: int = 0) -> np.ndarray:
    """Point (der = 0) or der-th derivative of a clamped B-spline curve (P&T A3.1, A3.2).

    ctrl: (n, d) float; knots: (n + degree + 1,); u: (m,) in the knot domain.
    Returns (m, d) float64.
    """
    ctrl = _as_ctrl(ctrl, 1)
    knots = validate_knots(knots, degree, ctrl.shape[0])
    u = _as_params(u)
    if der < 0:
        raise ValueError(f"der must be >= 0, got {der}")
    span = find_span(knots, degree, u)
    N = basis_ders(knots, degree, u, span, der)[:, der, :]
    idx = span[:, None] - degree + np.arange(degree + 1)
    return np.einsum("mr,mrd->md", N, ctrl[idx])
