"""Interpolating and least-squares B-spline curves and surfaces through data (P&T Ch. 9).

The contact surface of the paper's Sec. 3.1 is fitted through a u x v grid of ray hits with a
parametrisation that is chord-length along u, estimated on the middle row (v = 1/2), and
arc-length along v (each row across the strip measured separately, then averaged):
`surface_grid_params` computes both, `fit_surface_grid` does the fit.

With n_ctrl == number of points the spline interpolates (knots by averaging, P&T Eq. 9.8);
with fewer it is the least-squares fit that interpolates the two end points (P&T Sec. 9.4.1,
knots by Eqs. 9.68-9.69, which put a parameter in every span so the system is well-posed).
A surface is fitted along u for every column of the grid, then along v (tensor product, P&T
Sec. 9.2.5 / 9.4.3): both steps are linear maps, so polynomial data of the spline's degrees is
reproduced exactly.
"""

from __future__ import annotations

import numpy as np

from .basis import basis_matrix
from .knots import averaged_knots

__all__ = ["chord_length_params", "fit_curve", "fit_surface_grid", "surface_grid_params"]

def chord_length_params(points) -> np.ndarray:
    """Normalised cumulative chord length of polylines (P&T Eq. 9.5).

    points: (..., m, d) float, each (m, d) a polyline. Returns (..., m) float64 from 0 to 1;
    a polyline of zero length gets uniform parameters.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim < 2 or points.shape[-2] < 2:
        raise ValueError(f"need (..., m >= 2, d) points, got shape {points.shape}")
    steps = np.linalg.norm(np.diff(points, axis=-2), axis=-1)
    cum = np.concatenate([np.zeros(steps.shape[:-1] + (1,)), np.cumsum(steps, axis=-1)], axis=-1)
    total = cum[..., -1:]
    m = points.shape[-2]
    uniform = np.broadcast_to(np.linspace(0.0, 1.0, m), cum.shape)
    params = np.where(total > 0, cum / np.where(total > 0, total, 1.0), uniform)
    params[..., -1] = 1.0  # exact end, so the knots span [0, 1]
    return params


def surface_grid_params(points) -> tuple[np.ndarray, np.ndarray]:
    """Parameters of a (mu, mv, d) grid for the paper's Sec. 3.1 contact surface.

    u: chord length of the middle row points[:, mv // 2] (the mean of the two middle rows for
    even mv), the sketched path's centre line. v: chord length (the arc-length estimate) of
    each row points[i, :] across the strip, averaged over i (P&T Eq. 9.18).
    Returns (params_u (mu,), params_v (mv,)), each from 0 to 1.
    """
    points = _as_grid(points)
    mv = points.shape[1]
    if mv % 2:
        middle = points[:, mv // 2]
    else:
        middle = 0.5 * (points[:, mv // 2 - 1] + points[:, mv // 2])
    return chord_length_params(middle), chord_length_params(points).mean(axis=0)


def _as_grid(points) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3:
        raise ValueError(f"grid points must have shape (mu, mv, d), got {points.shape}")
    return points


def _check_params(params, m: int, name: str) -> np.ndarray:
    params = np.asarray(params, dtype=np.float64)
    if params.shape != (m,):
        raise ValueError(f"{name} must have shape ({m},), got {params.shape}")
    if np.any(np.diff(params) < 0) or not params[0] < params[-1]:
        raise ValueError(f"{name} must be non-decreasing with params[0] < params[-1]")
    return params


def _fit_axis(data: np.ndarray, params: np.ndarray, n_ctrl: int, degree: int):
    """Control points (n_ctrl, k) and knots for data (m, k) at params (m,) along one axis."""
    m = data.shape[0]
    knots = averaged_knots(params, n_ctrl, degree)
    A = basis_matrix(knots, degree, params)
    if n_ctrl == m:
        return np.linalg.solve(A, data), knots
    ctrl = np.empty((n_ctrl, data.shape[1]))
    ctrl[0], ctrl[-1] = data[0], data[-1]
    if n_ctrl > 2:
        rhs = data[1:-1] - np.outer(A[1:-1, 0], data[0]) - np.outer(A[1:-1, -1], data[-1])
        # (placements run it with one BLAS thread: stage.place_one; woken for this small solve
        # on a busy two-core machine, OpenBLAS's pool made a 128 x 16 springs refit 0.3 s)
        ctrl[1:-1] = np.linalg.lstsq(A[1:-1, 1:-1], rhs, rcond=None)[0]
    return ctrl, knots


def fit_curve(points, n_ctrl: int, degree: int, params=None):
    """B-spline curve through (n_ctrl == m) or closest to (n_ctrl < m) the points.

    points: (m, d) float; params: (m,) non-decreasing, default chord_length_params(points).
    Returns (ctrl (n_ctrl, d), knots (n_ctrl + degree + 1,)) on [params[0], params[-1]].
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2:
        raise ValueError(f"points must have shape (m, d), got {points.shape}")
    m = points.shape[0]
    params = chord_length_params(points) if params is None else _check_params(params, m, "params")
    return _fit_axis(points, params, n_ctrl, degree)


def fit_surface_grid(points, n_ctrl_u: int, n_ctrl_v: int, degree_u: int, degree_v: int,
                     params_u=None, params_v=None):
    """Tensor-product surface through (or closest to) a (mu, mv, d) grid of points.

    points[i, j] is the sample at (params_u[i], params_v[j]); missing parameters come from
    surface_grid_params (chord length along u on the middle row, arc length along v).
    Returns (ctrl (n_ctrl_u, n_ctrl_v, d), knots_u, knots_v).
    """
    points = _as_grid(points)
    mu, mv, d = points.shape
    if params_u is None or params_v is None:
        default_u, default_v = surface_grid_params(points)
        params_u = default_u if params_u is None else params_u
        params_v = default_v if params_v is None else params_v
    params_u = _check_params(params_u, mu, "params_u")
    params_v = _check_params(params_v, mv, "params_v")
    along_u, knots_u = _fit_axis(points.reshape(mu, mv * d), params_u, n_ctrl_u, degree_u)
    along_u = along_u.reshape(n_ctrl_u, mv, d).transpose(1, 0, 2).reshape(mv, n_ctrl_u * d)
    ctrl, knots_v = _fit_axis(along_u, params_v, n_ctrl_v, degree_v)
    return ctrl.reshape(n_ctrl_v, n_ctrl_u, d).transpose(1, 0, 2).copy(), knots_u, knots_v
