"""The deformation volume F(u, v, w) over the contact surface S (§3.1, Equations 5 and 6).

Both volumes keep S's control net as the layer k = 0 (open end conditions, so F(u, v, 0) = S)
and raise layer k by the Greville abscissa w_k of the w knots times the height h, so that F is
exactly linear in w: with the default NW = 2 and degree 1 in w, w = 1 is the top of the volume.

  F1, `extrude` (Eq. 5): P_ijk = P_ij0 + w_k h V_ij. For a perspective camera V_ij is the unit
      vector from P_ij0 back to the eye, i.e. along the camera ray through that control point;
      for an orthographic camera it is the reversed view direction. Seen from the camera the
      volume then covers exactly the strip, whatever its height.
  F2, `offset` (Eq. 6): P_ijk = P_ij0 + w_k h n_ij, n_ij the unit normal of S at the nodal
      (Greville) parameters of P_ij0, turned to face the camera. The model stands up from the
      terrain, as a physical object would.

An offset along normals folds (det J < 0, the volume turns inside out) where h exceeds the
concave radius of curvature of S (DESIGN.md "Offset curves"): a floor meeting a wall, a groove.
The lattice's top layer then runs backwards there. F2 therefore lowers its height where det J,
certified per knot cell (spline.jacobian), shows a fold (`limit_offset_folds`), a few rounds;
build_volume records how many control points were lowered, so the stage can say so.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..spline.jacobian import FOLDED, UNCERTAIN, certify_det_jacobian
from ..spline.knots import clamped_uniform_knots, greville
from ..spline.surface import surface_normals
from ..spline.trivariate import Trivariate

#: Each round of limit_offset_folds scales the heights over a folded cell by this factor, at most
#: OFFSET_ROUNDS times (0.7 ** 10 = 3%).
OFFSET_SHRINK, OFFSET_ROUNDS = 0.7, 10


def lift_directions(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, pu: int, pv: int,
                    camera: Camera, kind: str, outward: np.ndarray | None = None) -> np.ndarray:
    """(nu, nv, 3) unit V_ij per control point: toward the eye (F1) or the normal (F2).

    F2's normals are turned to the side of `outward` (nu, nv, 3), the terrain's outside under
    each control point (contact.py: the camera does not see all of it), or toward the eye."""
    toward_eye = camera.toward_eye(ctrl)
    if kind == "extrude":
        return toward_eye
    gu, gv = np.meshgrid(greville(knots_u, pu), greville(knots_v, pv), indexing="ij")
    normals = surface_normals(ctrl, knots_u, knots_v, pu, pv, gu.ravel(), gv.ravel())
    normals = normals.reshape(ctrl.shape)
    side = toward_eye if outward is None else outward
    flip = np.einsum("ijk,ijk->ij", normals, side) < 0
    normals[flip] *= -1
    degenerate = np.linalg.norm(normals, axis=-1) == 0
    normals[degenerate] = side[degenerate]
    return normals


def _supporting(tri: Trivariate, cells: np.ndarray) -> np.ndarray:
    """(nu, nv) bool: the control columns (i, j) acting on any of the knot cells (m, 3) int64."""
    mark = np.zeros(tri.shape[:2], dtype=bool)
    first_u, first_v = tri.extraction(0)[1], tri.extraction(1)[1]
    pu, pv = tri.degrees[:2]
    i = first_u[cells[:, 0]][:, None, None] + np.arange(pu + 1)[None, :, None]
    j = first_v[cells[:, 1]][:, None, None] + np.arange(pv + 1)[None, None, :]
    mark[i, j] = True  # (m, pu + 1, 1) and (m, 1, pv + 1) broadcast to every column of each cell
    return mark


def _lattice(ctrl: np.ndarray, lift: np.ndarray, heights: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(nu, nv, nw, 3) P_ijk = P_ij0 + w_k h_ij V_ij."""
    return ctrl[:, :, None, :] + (w[None, None, :, None] * heights[:, :, None, None]) * lift[:, :, None, :]


def limit_offset_folds(ctrl: np.ndarray, lift: np.ndarray, knots: tuple, degrees: tuple, height: float,
                       shrink: float = OFFSET_SHRINK, rounds: int = OFFSET_ROUNDS
                       ) -> tuple[Trivariate, np.ndarray]:
    """The F2 volume with its height lowered where the offsets cross (a certified fold).

    ctrl, lift: (nu, nv, 3) S's net and the unit normals n_ij; knots, degrees: of u, v, w.
    Each round certifies det J per knot cell (spline.jacobian) and multiplies the heights of the
    control columns acting on a folded or undecided cell by `shrink`: the offset then stays within the concave
    radius of curvature of S there. Returns (volume, heights (nu, nv) float64).
    """
    w = greville(knots[2], degrees[2])
    heights = np.full(ctrl.shape[:2], float(height))
    tri = Trivariate(_lattice(ctrl, lift, heights, w), knots, degrees)
    u_range, orientation = None, None
    for _ in range(rounds):  # a loop over rounds; each certifies the cells in question at once
        bounds = certify_det_jacobian(tri, orientation=orientation, u_range=u_range)
        orientation = bounds.orientation  # the whole volume's, from the first round
        # det J on the bottom face (w = 0) is h (S_u x S_v) . n, whatever h: lowering mends a
        # cell only where that face is certified right (its coefficients, w index 0, all > 0)
        bottom = (orientation * bounds.coef[..., 0]).reshape(len(bounds.coef), -1).min(axis=1)
        folded = np.isin(bounds.status, (FOLDED, UNCERTAIN)) & (bottom > 0)
        if not folded.any():
            break
        lower = _supporting(tri, bounds.index[folded])
        heights[lower] *= shrink
        tri = Trivariate(_lattice(ctrl, lift, heights, w), knots, degrees)
        rows = np.flatnonzero(lower.any(axis=1))  # the next round checks where these columns act
        u_range = (float(knots[0][rows[0]]), float(knots[0][rows[-1] + degrees[0] + 1]))
    return tri, heights


def build_volume(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, degree: int,
                 camera: Camera, height: float, kind: str, nw: int = 2,
                 limit: bool = True, record: dict | None = None,
                 outward: np.ndarray | None = None) -> Trivariate:
    """ctrl (nu, nv, 3) float: the contact surface's control net. Returns F as a Trivariate.

    For F2 (`offset`) with limit the height is lowered per control point where the offsets
    would fold (limit_offset_folds); record, a dict, receives "offset_limited" (control
    points limited), "offset_min_height" (the lowest height used) and "offset_limited_u"
    ([u0, u1] Greville range of the limited points, or None).
    """
    nu, nv, _ = ctrl.shape
    pu, pv = min(degree, nu - 1), min(degree, nv - 1)
    pw = min(degree, nw - 1)
    knots_w = clamped_uniform_knots(nw, pw)
    w = greville(knots_w, pw)
    lift = lift_directions(ctrl, knots_u, knots_v, pu, pv, camera, kind, outward)
    knots, degrees = (knots_u, knots_v, knots_w), (pu, pv, pw)
    if kind == "offset" and limit:
        tri, heights = limit_offset_folds(ctrl, lift, knots, degrees, height)
    else:
        heights = np.full((nu, nv), float(height))
        tri = Trivariate(_lattice(ctrl, lift, heights, w), knots, degrees)
    if record is not None:
        limited = heights < height
        rows = np.flatnonzero(limited.any(axis=1))
        gu = greville(knots_u, pu)
        record.update(offset_limited=int(limited.sum()), offset_min_height=float(heights.min()),
                      offset_limited_u=[float(gu[rows[0]]), float(gu[rows[-1]])] if rows.size else None)
    return tri
