"""The contact surface S(u, v) = F(u, v, 0) through the contact grid (§3.1), without ringing at
the terrain's sharp features (the paper's §6: step noses, cliff edges).

A least-squares B-spline through a staircase profile overshoots above each tread and dips below
it next to every nose (Gibbs ringing), and the model then floats and dents there. Schoenberg's
variation-diminishing approximation, control points taken from the data at their Greville
abscissae, never oscillates more than its data, but it only approximates smooth terrain to
O(spacing^2). So S uses both along u: the variation-diminishing control points within a few
control spacings of a sharp feature, found where the terrain's direction along the route turns
by more than `SHARP_TURN` between neighbouring samples, and the least-squares ones elsewhere,
blended linearly between the two. Across the strip (v) it is the least-squares fit.

Across the strip the parameters are the median over the rows of each row's chord-length
parameters (contact_grid_params), not their mean (P&T Eq. 9.18): the contact stage lays every
row out evenly in the world, except the few that straddle an edge the camera sees past (a
table's end, a gap's rim), where one step across jumps from the top to the floor. Their mean
bent the parameters of every row, so a strip lying flat on a table came out up to 13% wider at
one edge than the other; the median is the rows' own even spacing.
"""

from __future__ import annotations

import numpy as np

from ..spline.fit import chord_length_params, fit_curve, fit_surface_grid, surface_grid_params
from ..spline.knots import greville

SHARP_TURN = 20.0  # degrees between neighbouring samples of the route: a crease of the terrain
_REACH = 1.5  # the variation-diminishing points reach this many control supports past a crease


def sharp_samples(points: np.ndarray) -> np.ndarray:
    """(mu,) bool: grid rows where some column of the (mu, mv, 3) grid turns by more than
    SHARP_TURN degrees along u."""
    steps = np.diff(points, axis=0)
    length = np.linalg.norm(steps, axis=-1)
    unit = steps / np.where(length > 0, length, 1.0)[..., None]
    cosine = np.einsum("ijk,ijk->ij", unit[1:], unit[:-1])
    turn = (cosine < np.cos(np.radians(SHARP_TURN))).any(axis=1)
    return np.concatenate([[False], turn, [False]])


def crease_intervals(points: np.ndarray, u: np.ndarray, reach: float) -> np.ndarray:
    """(k, 2) u-intervals within `reach` (world, along the grid's middle row) of a crease of the
    (mu, mv, 3) contact grid sampled at u (mu,): where a model of that height cannot lie flat."""
    sharp = sharp_samples(points)
    if not sharp.any():
        return np.zeros((0, 2))
    middle = points[:, points.shape[1] // 2]
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(middle, axis=0), axis=1))])
    at = arc[sharp]
    return np.stack([np.interp(at - reach, arc, u), np.interp(at + reach, arc, u)], axis=1)


def _greville_rows(points: np.ndarray, params_u: np.ndarray, g: np.ndarray) -> np.ndarray:
    """(n, mv, 3) the grid's columns sampled at parameters g (n,) by linear interpolation."""
    mu, mv, d = points.shape
    flat = points.reshape(mu, mv * d)
    out = np.stack([np.interp(g, params_u, flat[:, k]) for k in range(mv * d)], axis=1)
    return out.reshape(len(g), mv, d)


def contact_grid_params(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(params_u (mu,), params_v (mv,)) of the (mu, mv, 3) contact grid: chord length along its
    middle row, and across it the median over the rows of each row's chord-length parameters
    (non-decreasing, since every row's are)."""
    params_u, _ = surface_grid_params(points)
    return params_u, np.median(chord_length_params(points), axis=0)


def fit_contact_surface(points: np.ndarray, nu: int, nv: int, pu: int, pv: int):
    """Control net (nu, nv, 3) and knots of S through the (mu, mv, 3) contact grid.

    Returns (ctrl, knots_u, knots_v, sharp) with sharp (nu,) the weight (0..1) of the
    variation-diminishing points in each column of control points."""
    params_u, params_v = contact_grid_params(points)
    ctrl, knots_u, knots_v = fit_surface_grid(points, nu, nv, pu, pv, params_u, params_v)
    crease = params_u[sharp_samples(points)]
    if not crease.size:
        return ctrl, knots_u, knots_v, np.zeros(nu)
    g = greville(knots_u, pu)
    reach = _REACH * (pu + 1) / max(nu - pu, 1)  # a control point's support is (p + 1) spans
    distance = np.abs(g[:, None] - crease[None, :]).min(axis=1)
    weight = np.clip(2.0 - distance / reach, 0.0, 1.0)
    rows = _greville_rows(points, params_u, g)  # (nu, mv, 3)
    across = rows.transpose(1, 0, 2).reshape(points.shape[1], nu * 3)
    schoenberg, _ = fit_curve(across, nv, pv, params=params_v)
    schoenberg = schoenberg.reshape(nv, nu, 3).transpose(1, 0, 2)
    blended = weight[:, None, None] * schoenberg + (1.0 - weight[:, None, None]) * ctrl
    return blended, knots_u, knots_v, weight


def round_concave(ctrl: np.ndarray, outward: np.ndarray, radius: float,
                  rounds: int = 200) -> tuple[np.ndarray, int]:
    """Fill the contact surface's concave bends tighter than `radius` (an F2 volume of height h
    folds where S's concave radius of curvature is under h, Eq. 6), by raising control points.

    ctrl, outward: (nu, nv, 3) the net and each point's outward (terrain) normal. A point whose
    control polygon bends toward the outward side (concave: the foot of a riser, the floor of a
    gap) with a curvature 8 ((P[i-1] + P[i+1]) / 2 - P[i]) . n / (|P[i-1] - P[i]| + |P[i+1] - P[i]|)^2
    over 1 / radius moves half-way to the middle of its neighbours' chord, along u and along v,
    round after round, so the corner becomes an arc the volume's height fits in; convex bends (a
    stair nose) keep their shape. Returns the net and the number of points raised."""
    ctrl = ctrl.copy()
    raised = np.zeros(ctrl.shape[:2], dtype=bool)
    for _ in range(rounds):  # relaxation rounds, each over the whole net at once
        move = np.zeros_like(ctrl)
        for axis in (0, 1):
            if ctrl.shape[axis] < 3:
                continue
            p = np.moveaxis(ctrl, axis, 0)
            n = np.moveaxis(outward, axis, 0)[1:-1]
            before, here, after = p[:-2], p[1:-1], p[2:]
            toward = 0.5 * (before + after) - here
            rise = np.einsum("...k,...k->...", toward, n)
            spread = np.linalg.norm(before - here, axis=-1) + np.linalg.norm(after - here, axis=-1)
            tight = (rise > 0) & (8.0 * rise > spread ** 2 / radius)
            step = np.zeros_like(p)
            step[1:-1] = np.where(tight[..., None], 0.5 * toward, 0.0)
            step = np.moveaxis(step, 0, axis)
            move = np.where((np.linalg.norm(step, axis=-1) > np.linalg.norm(move, axis=-1))[..., None],
                            step, move)
        moving = np.linalg.norm(move, axis=-1) > 1e-9 * max(radius, 1.0)
        if not moving.any():
            break
        raised |= moving
        ctrl += move
    return ctrl, int(raised.sum())
