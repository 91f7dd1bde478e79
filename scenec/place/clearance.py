"""Clearance: the contact surface S never cuts into the terrain.

This step runs for every placement, with or without springs, after the contact surface is fitted
(and relaxed): a fitted B-spline cuts the corners of the data it approximates (a stair nose, a
bump's crest) and can dip into the terrain between its samples.

Control points move along their outward directions (the terrain normal under them, not the
camera ray: part of the terrain under a model may be hidden from the camera, and a move toward
the eye from the far side of a bump goes into the bump). S is sampled `density` times per
control point in each direction (finer, up to 16 times, when the tolerance needs it) and every
sample is probed along its outward line (Raycaster.offset_bounds). For the samples inside the
terrain by delta, the lifts x solve the damped least-squares problem

    min |B x - (delta + tolerance / 2)|^2 + lambda |x|^2,   B[s, ij] = N_i(u_s) N_j(v_s),

restricted to the samples that dip; its normal equations are sparse and banded (a sample meets
(p + 1)(q + 1) control points), so they are solved directly (SuperLU), not iterated. Lifts are
clipped at 0 so nothing is lowered, and rounds repeat while samples still dip, keeping the best
net if a round makes things worse.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix, identity, kron
from scipy.sparse.linalg import spsolve

from ..geometry.ops import normalize
from ..raycast import Raycaster
from ..spline.basis import basis_matrix

_KEEP = 0.3  # weight of the samples that do not dip (halved each round): they should not move
_DAMPING = 1e-6  # lambda relative to the largest diagonal of B^T B: a tie-breaker, not a smoother



def _sample_counts(ctrl: np.ndarray, tolerance: float, density: int) -> tuple[int, int]:
    """Samples along u and v: a convex terrain corner can poke into the surface between two
    samples by about half their spacing times the bend, so the spacing follows the tolerance."""
    nu, nv, _ = ctrl.shape
    length_u = float(np.linalg.norm(np.diff(ctrl, axis=0), axis=-1).sum(axis=0).max())
    length_v = float(np.linalg.norm(np.diff(ctrl, axis=1), axis=-1).sum(axis=1).max())
    count_u = int(np.clip(np.ceil(length_u / (4.0 * tolerance + 1e-300)), density * nu, 16 * nu))
    count_v = int(np.clip(np.ceil(length_v / (4.0 * tolerance + 1e-300)), density * nv, 16 * nv))
    return count_u, count_v


def _lifts(B: csr_matrix, gram, rows: np.ndarray, target: np.ndarray, keep: float) -> np.ndarray:
    """Lifts of the control points that the dipping samples `rows` touch: least squares on the
    dipping samples (to their targets) and on every other sample those control points move
    (to no move, weighted by `keep`), so the surface rises where it dips and stays put around.

    gram: B^T B (CSC), computed once: the normal matrix is keep^2 B^T B + (1 - keep^2) B_r^T B_r
    over the touched columns, so only the dipping rows B_r are multiplied each round."""
    Br = B[rows]
    cols = np.unique(Br.indices)
    Br = Br[:, cols]
    normal = (keep**2 * gram[cols][:, cols] + (1.0 - keep**2) * (Br.T @ Br)).tocsc()
    damping = _DAMPING * float(normal.diagonal().max())
    solution = spsolve(normal + damping * identity(len(cols), format="csc"), Br.T @ target)
    lift = np.zeros(B.shape[1])
    lift[cols] = np.atleast_1d(solution)
    return lift


def lift_out_of_terrain(ctrl: np.ndarray, knots_u, knots_v, pu: int, pv: int, outward: np.ndarray,
                        raycaster: Raycaster, tolerance: float, density: int = 4,
                        max_rounds: int = 30) -> tuple[np.ndarray, int, float]:
    """Raise control points along `outward` until S clears the terrain within `tolerance`.

    ctrl, outward: (nu, nv, 3), outward unit vectors out of the terrain at each control point.
    Returns the new net, the number of control points raised and the largest remaining
    penetration (world units)."""
    nu, nv, _ = ctrl.shape
    count_u, count_v = _sample_counts(ctrl, tolerance, density)
    u = np.linspace(0.0, 1.0, count_u)
    v = np.linspace(0.0, 1.0, count_v)
    Bu, Bv = basis_matrix(knots_u, pu, u), basis_matrix(knots_v, pv, v)
    B = kron(csr_matrix(Bu), csr_matrix(Bv), format="csr")  # row a * len(v) + b, column i * nv + j
    gram = (B.T @ B).tocsr()
    directions = normalize(B @ outward.reshape(-1, 3))  # S's samples are B @ the net, exactly
    flat_out = outward.reshape(-1, 3)
    raised = np.zeros(nu * nv, dtype=bool)
    best = (np.inf, ctrl, raised)
    stalled = 0
    for round_ in range(max_rounds):  # rounds of lifting, not a loop over points
        points = B @ ctrl.reshape(-1, 3)
        depth = raycaster.offset_bounds(points, directions)  # > 0: inside
        penetration = float(max(0.0, np.nanmax(np.where(np.isfinite(depth), depth, 0.0))))
        if penetration < best[0]:
            best = (penetration, ctrl, raised.copy())
            stalled = 0
        else:
            stalled += 1  # a round that made it worse (a surface ringing over a cliff)
        if penetration <= tolerance or stalled >= 3:
            break
        rows = np.flatnonzero(depth > 0)
        keep = _KEEP * 0.5**round_  # the last few dips: lift them, whatever it costs around
        lift = np.clip(_lifts(B, gram, rows, depth[rows] + 0.5 * tolerance, keep), 0.0, 2.0 * penetration)
        raised |= lift > 1e-12
        ctrl = ctrl + (lift[:, None] * flat_out).reshape(nu, nv, 3)
    penetration, ctrl, raised = best
    return ctrl, int(raised.sum()), penetration


def outward_at_control_points(grid_u: np.ndarray, grid_normals: np.ndarray, knots_u, pu: int,
                              nv: int) -> np.ndarray:
    """(nu, nv, 3) the contact grid's route normals (nu_s, 3) at each control point's Greville
    parameter along u (the same across the strip)."""
    from ..spline.knots import greville

    g = greville(knots_u, pu)
    normals = np.stack([np.interp(g, grid_u, grid_normals[:, k]) for k in range(3)], axis=1)
    return np.broadcast_to(normalize(normals)[:, None, :], (len(g), nv, 3)).copy()
