"""Clearance: the contact surface S never cuts into the terrain.

This step runs for every placement, with or without springs, after the contact surface is fitted
(and relaxed): a fitted B-spline cuts the corners of the data it approximates (a stair nose, a
bump's crest) and can dip into the terrain between its samples.

Control points move along their outward directions (the terrain normal under them, not the
camera ray: part of the terrain under a model may be hidden from the camera, and a move toward
the eye from the far side of a bump goes into the bump). S is sampled `density` times per
control point in each direction (finer, up to 16 times, when the tolerance needs it) and every
sample is probed along its outward line (Raycaster.offset_bounds). For the samples inside the
terrain by delta > tolerance / 4 (the deepest in each half knot span: its neighbours ask for
nearly the same), the lifts x >= 0 are the smallest move of the surface that clears them:

    min |B x|^2   subject to   (B x)_s >= delta_s + tolerance / 2   at the dipping samples s,
                               0 <= x <= cap,                   B[s, ij] = N_i(u_s) N_j(v_s),

a convex quadratic programme over the control points the dipping samples touch, solved by the
interior-point method of the springs stage (springs_solve.interior_minimum: banded Cholesky,
a few dozen iterations). A least-squares fit of the dips (the scheme before) lifted whole treads
with a stair nose: the samples that do not dip could only be weighted, not held, and every
round lifted the nose's neighbours further. Rounds repeat (the probes are re-shot: the terrain
is not linear) while samples still dip, keeping the best net if a round makes things worse.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
from scipy.sparse import csr_matrix, identity, kron, vstack

from ..geometry.ops import normalize
from ..raycast import Raycaster
from ..spline.basis import basis_matrix
from .springs_solve import interior_minimum

_DAMPING = 1e-6  # of the largest diagonal of B^T B: a tie-breaker for the control points


def _sample_counts(ctrl: np.ndarray, tolerance: float, density: int) -> tuple[int, int]:
    """Samples along u and v: a convex terrain corner can poke into the surface between two
    samples by about half their spacing times the bend, so the spacing follows the tolerance."""
    nu, nv, _ = ctrl.shape
    length_u = float(np.linalg.norm(np.diff(ctrl, axis=0), axis=-1).sum(axis=0).max())
    length_v = float(np.linalg.norm(np.diff(ctrl, axis=1), axis=-1).sum(axis=1).max())
    count_u = int(np.clip(np.ceil(length_u / (4.0 * tolerance + 1e-300)), density * nu, 16 * nu))
    count_v = int(np.clip(np.ceil(length_v / (4.0 * tolerance + 1e-300)), density * nv, 16 * nv))
    return count_u, count_v


@lru_cache(maxsize=8)
def _sampling(knots_u: bytes, knots_v: bytes, pu: int, pv: int, count_u: int, count_v: int):
    """(B, B^T B), CSR: S's samples on the count_u x count_v grid from its net, row
    a * count_v + b, column i * nv + j. Cached by value: an animation's frames and copies place
    on the same knots (ant_row: the gram product was a third of the clearance stage). kron's
    CSR has sorted indices, so no later use rewrites the shared matrices in place."""
    Bu = basis_matrix(np.frombuffer(knots_u), pu, np.linspace(0.0, 1.0, count_u))
    Bv = basis_matrix(np.frombuffer(knots_v), pv, np.linspace(0.0, 1.0, count_v))
    B = kron(csr_matrix(Bu), csr_matrix(Bv), format="csr")
    return B, (B.T @ B).tocsr()


def _lifts(B: csr_matrix, gram, rows: np.ndarray, target: np.ndarray, cap: float,
           tolerance: float) -> np.ndarray:
    """(n,) lifts of the control points: the smallest move of S (|B x|^2 over all its samples)
    that raises the dipping samples `rows` by at least `target` (m,), with 0 <= x <= cap.

    gram: B^T B (CSR), computed once; only the control points the dipping samples touch move."""
    Br = B[rows]
    cols = np.unique(Br.indices)
    n = len(cols)
    H = gram[cols][:, cols]
    H = (H + _DAMPING * float(H.diagonal().max()) * identity(n, format="csr")).tocsr()
    constraints = vstack([Br[:, cols], identity(n, format="csr")], format="csr")
    bound = np.concatenate([target, np.zeros(n)])
    # the solver's unit of force: a typical control point's stiffness times the largest lift
    force = float(H.diagonal().mean()) * cap * n
    x, _, _ = interior_minimum(H, np.zeros(n), constraints, bound, np.ones(n, dtype=bool),
                               np.zeros(n), cap, tolerance, force, max_iter=200)
    lift = np.zeros(B.shape[1])
    lift[cols] = x
    return lift


def _deepest_per_block(rows: np.ndarray, depth: np.ndarray, count_u: int, count_v: int,
                       blocks_u: int, blocks_v: int) -> np.ndarray:
    """The deepest of the dipping samples `rows` in each of blocks_u x blocks_v blocks of the
    (count_u, count_v) sample grid (half a knot span each way): neighbouring samples give nearly
    the same constraint, and the next round's probes catch what one sample per block missed."""
    a, b = np.divmod(rows, count_v)
    block = (a * blocks_u // count_u) * blocks_v + b * blocks_v // count_v
    order = np.lexsort((-depth[rows], block))
    first = np.concatenate([[True], np.diff(block[order]) != 0])
    return np.sort(rows[order[first]])


def lift_out_of_terrain(ctrl: np.ndarray, knots_u, knots_v, pu: int, pv: int, outward: np.ndarray,
                        raycaster: Raycaster, tolerance: float, density: int = 4,
                        max_rounds: int = 30, tick: Callable[[int], None] | None = None
                        ) -> tuple[np.ndarray, int, float]:
    """Raise control points along `outward` until S clears the terrain within `tolerance`.

    ctrl, outward: (nu, nv, 3), outward unit vectors out of the terrain at each control point.
    Returns the new net, the number of control points raised and the largest remaining
    penetration (world units). tick(1) after each round, for progress."""
    nu, nv, _ = ctrl.shape
    count_u, count_v = _sample_counts(ctrl, tolerance, density)
    B, gram = _sampling(np.asarray(knots_u, dtype=np.float64).tobytes(),
                        np.asarray(knots_v, dtype=np.float64).tobytes(), pu, pv, count_u, count_v)
    directions = normalize(B @ outward.reshape(-1, 3))  # S's samples are B @ the net, exactly
    flat_out = outward.reshape(-1, 3)
    raised = np.zeros(nu * nv, dtype=bool)
    best = (np.inf, ctrl, raised)
    stalled = 0
    for _ in range(max_rounds):  # rounds of lifting, not a loop over points
        points = B @ ctrl.reshape(-1, 3)
        depth = raycaster.offset_bounds(points, directions, 0.0)  # > 0: inside (all it reads)
        penetration = float(max(0.0, np.nanmax(np.where(np.isfinite(depth), depth, 0.0))))
        if penetration < best[0]:
            best = (penetration, ctrl, raised.copy())
            stalled = 0
        else:
            stalled += 1  # a round that made it worse (a surface ringing over a cliff)
        if penetration <= tolerance or stalled >= 3:
            break
        rows = _deepest_per_block(np.flatnonzero(depth > 0.25 * tolerance), depth, count_u, count_v,
                                  2 * (nu - pu), 2 * (nv - pv))
        cap = 2.0 * penetration
        lift = np.clip(_lifts(B, gram, rows, depth[rows] + 0.5 * tolerance, cap, tolerance), 0.0, cap)
        raised |= lift > 1e-12
        ctrl = ctrl + (lift[:, None] * flat_out).reshape(nu, nv, 3)
        if tick:
            tick(1)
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
