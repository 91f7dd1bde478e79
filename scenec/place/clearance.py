"""Clearance: the contact surface S never cuts into the terrain.

This step runs for every placement, with or without springs, after the contact surface is fitted
(and relaxed): a fitted B-spline rings between its data points and can dip into the terrain.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..raycast import Raycaster
from ..spline.surface import surface_eval


def lift_out_of_terrain(ctrl: np.ndarray, knots_u, knots_v, pu: int, pv: int, camera: Camera,
                        raycaster: Raycaster, tolerance: float, density: int = 4,
                        max_rounds: int = 30) -> tuple[np.ndarray, int, float]:
    """Raise control points until the surface S itself clears the terrain within `tolerance`.

    Points move back along their camera rays, toward the eye: the camera's ray reached the
    terrain before anything else, so that way out of the terrain always exists and is short,
    and the surface keeps its place in the image. S is sampled `density` times per control
    point in each direction (finer, up to 16 times, when the tolerance needs it) and each sample
    is probed along its ray (Raycaster.offset_bounds).
    For the samples inside the terrain by delta, the lifts x_ij solve the least-squares problem
    sum_ij N_ij(u, v) x_ij = delta + tolerance / 2 (scipy's sparse lsqr, the minimum-norm
    solution), clipped at 0 so nothing is lowered; repeated while samples still dip, keeping the
    best net if a round makes things worse.
    Returns the new net, the number of control points raised and the largest remaining
    penetration."""
    from scipy.sparse import csr_matrix, kron
    from scipy.sparse.linalg import lsqr

    from ..spline.basis import basis_matrix

    nu, nv, _ = ctrl.shape
    # a convex terrain corner can poke into the surface between two samples by about half their
    # spacing times the bend; sample finely enough that this stays within the tolerance
    length_u = float(np.linalg.norm(np.diff(ctrl, axis=0), axis=-1).sum(axis=0).max())
    length_v = float(np.linalg.norm(np.diff(ctrl, axis=1), axis=-1).sum(axis=1).max())
    count_u = int(np.clip(np.ceil(length_u / (4.0 * tolerance + 1e-300)), density * nu, 16 * nu))
    count_v = int(np.clip(np.ceil(length_v / (4.0 * tolerance + 1e-300)), density * nv, 16 * nv))
    u = np.linspace(0.0, 1.0, count_u)
    v = np.linspace(0.0, 1.0, count_v)
    Bu, Bv = basis_matrix(knots_u, pu, u), basis_matrix(knots_v, pv, v)
    B = kron(csr_matrix(Bu), csr_matrix(Bv), format="csr")  # row a * len(v) + b, column i * nv + j
    uu, vv = np.meshgrid(u, v, indexing="ij")
    raised = np.zeros(nu * nv, dtype=bool)
    best = (np.inf, ctrl, raised)
    stalled = 0
    for _ in range(max_rounds):  # rounds of lifting, not a loop over points
        points = surface_eval(ctrl, knots_u, knots_v, pu, pv, uu.ravel(), vv.ravel())
        depth = raycaster.offset_bounds(points, camera.toward_eye(points))  # > 0: inside
        penetration = float(max(0.0, np.nanmax(np.where(np.isfinite(depth), depth, 0.0))))
        if penetration < best[0]:
            best = (penetration, ctrl, raised.copy())
            stalled = 0
        else:
            stalled += 1  # a round that made it worse (a surface ringing over a cliff)
        if penetration <= tolerance or stalled >= 3:
            break
        rows = np.flatnonzero(depth > 0)
        target = depth[rows] + 0.5 * tolerance
        lift = np.clip(lsqr(B[rows], target, atol=1e-10, btol=1e-10)[0], 0.0, 2.0 * penetration)
        raised |= lift > 1e-12
        ctrl = ctrl + lift.reshape(nu, nv)[..., None] * camera.toward_eye(ctrl)
    penetration, ctrl, raised = best
    return ctrl, int(raised.sum()), penetration
