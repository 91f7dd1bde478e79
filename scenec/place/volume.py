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
The lattice's top layer then runs backwards there. F2 therefore untangles itself where det J,
certified per knot cell (spline.jacobian), shows a fold (`limit_offset_folds`): it smooths the
normals round the crease for a few rounds, then lowers the height a little; build_volume records
how many control points were changed, so the stage can say so.
"""

from __future__ import annotations

import numpy as np

from ..camera import Camera
from ..spline.jacobian import FOLDED, UNCERTAIN, certify_det_jacobian
from ..spline.knots import clamped_uniform_knots, greville
from ..spline.surface import surface_normals
from ..spline.trivariate import Trivariate

#: limit_offset_folds: OFFSET_ROUNDS rounds smoothing normals (OFFSET_PASSES neighbour averages
#: each), then OFFSET_LOWER_ROUNDS scaling heights by OFFSET_SHRINK, never below OFFSET_FLOOR of
#: the height (lower, a snake crossing a stair's inner corner is pinched to a ribbon, which looks
#: worse than the fold; lowering alone, tried first, did that).
OFFSET_ROUNDS, OFFSET_PASSES, OFFSET_LOWER_ROUNDS, OFFSET_SHRINK, OFFSET_FLOOR = 10, 3, 2, 0.7, 0.5


def lift_directions(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, pu: int, pv: int,
                    camera: Camera, kind: str, outward: np.ndarray | None = None) -> np.ndarray:
    """(nu, nv, 3) unit V_ij per control point: toward the eye (F1) or the normal (F2).

    F2's normals are turned to the side of `outward` (nu, nv, 3), the terrain's outside under
    each control point (contact.py: the camera does not see all of it), or toward the eye. With
    `outward` (the placement stage's case) F2 lifts every column of control points across the
    strip along their mean normal: the model bends with the terrain along the path and keeps its
    cross-section across it, where the paper's per-point normals would fan it out or squeeze it."""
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
    if outward is not None:
        # one lift per column across the strip: offsets along each point's own normal fan out
        # over a ridge and crowd in a trough, so a tube's round cross-section would not stay round
        mean = normals.mean(axis=1, keepdims=True)
        normals = np.broadcast_to(mean / np.linalg.norm(mean, axis=-1, keepdims=True), normals.shape).copy()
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


def _neighbour_mean(lift: np.ndarray) -> np.ndarray:
    """(nu, nv, 3) normalised sum of each direction and its 4 neighbours (edges repeated)."""
    padded = np.pad(lift, ((1, 1), (1, 1), (0, 0)), mode="edge")
    total = (padded[1:-1, 1:-1] + padded[:-2, 1:-1] + padded[2:, 1:-1]
             + padded[1:-1, :-2] + padded[1:-1, 2:])
    length = np.linalg.norm(total, axis=-1, keepdims=True)
    return np.divide(total, length, out=lift.copy(), where=length > 0)


def limit_offset_folds(ctrl: np.ndarray, lift: np.ndarray, knots: tuple, degrees: tuple, height: float,
                       rounds: int = OFFSET_ROUNDS, shrink: float = OFFSET_SHRINK,
                       floor: float = OFFSET_FLOOR) -> tuple[Trivariate, np.ndarray, np.ndarray, int]:
    """The F2 volume untangled where its offsets cross (a certified fold).

    ctrl, lift: (nu, nv, 3) S's net and the unit normals n_ij; knots, degrees: of u, v, w.
    Each round certifies det J per knot cell (spline.jacobian) and, over the control columns
    acting on a folded or undecided cell (and one more along u), averages each normal with its
    4 neighbours: the offset turns round a concave crease gradually instead of crossing itself,
    with its height kept. After `rounds` of that, what still folds has its heights scaled by
    `shrink` per round, not below floor * height. Returns (volume, lift (nu, nv, 3), heights
    (nu, nv), number of control points whose normal was smoothed).
    """
    w = greville(knots[2], degrees[2])
    heights = np.full(ctrl.shape[:2], float(height))
    lift = lift.copy()
    smoothed = np.zeros(ctrl.shape[:2], dtype=bool)
    tri = Trivariate(_lattice(ctrl, lift, heights, w), knots, degrees)
    u_range, orientation = None, None
    for round_ in range(rounds + OFFSET_LOWER_ROUNDS):  # a loop over rounds, each on all cells at once
        bounds = certify_det_jacobian(tri, orientation=orientation, u_range=u_range)
        orientation = bounds.orientation  # the whole volume's, from the first round
        # det J on the bottom face (w = 0) is h (S_u x S_v) . n: a fold there is S's own, not the
        # offset's; only cells whose bottom face is certified right (w index 0 > 0) are mended
        bottom = (orientation * bounds.coef[..., 0]).reshape(len(bounds.coef), -1).min(axis=1)
        folded = np.isin(bounds.status, (FOLDED, UNCERTAIN)) & (bottom > 0)
        if not folded.any():
            break
        mark = _supporting(tri, bounds.index[folded])
        if round_ < rounds:
            mark[1:] |= mark[:-1].copy()
            mark[:-1] |= mark[1:].copy()
            for _ in range(OFFSET_PASSES):
                lift[mark] = _neighbour_mean(lift)[mark]
            smoothed |= mark
        else:
            mark &= heights > floor * height * (1 + 1e-9)
            if not mark.any():
                break
            heights[mark] = np.maximum(heights[mark] * shrink, floor * height)
        tri = Trivariate(_lattice(ctrl, lift, heights, w), knots, degrees)
        rows = np.flatnonzero(mark.any(axis=1))  # the next round checks where these columns act
        first = max(rows[0] - 1, 0)
        last = min(rows[-1] + 1, ctrl.shape[0] - 1)
        u_range = (float(knots[0][first]), float(knots[0][last + degrees[0] + 1]))
    return tri, lift, heights, int(smoothed.sum())


def build_volume(ctrl: np.ndarray, knots_u: np.ndarray, knots_v: np.ndarray, degree: int,
                 camera: Camera, height: float, kind: str, nw: int = 2,
                 limit: bool = True, record: dict | None = None,
                 outward: np.ndarray | None = None) -> Trivariate:
    """ctrl (nu, nv, 3) float: the contact surface's control net. Returns F as a Trivariate.

    For F2 (`offset`) with limit the height is lowered per control point where the offsets
    would fold (limit_offset_folds); record, a dict, receives "offset_smoothed" (control points
    whose normal was smoothed), "offset_limited" (control points lowered), "offset_min_height"
    (the lowest height used) and "offset_limited_u"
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
        tri, lift, heights, smoothed = limit_offset_folds(ctrl, lift, knots, degrees, height)
    else:
        heights, smoothed = np.full((nu, nv), float(height)), 0
        tri = Trivariate(_lattice(ctrl, lift, heights, w), knots, degrees)
    if record is not None:
        limited = heights < height
        rows = np.flatnonzero(limited.any(axis=1))
        gu = greville(knots_u, pu)
        record.update(offset_smoothed=smoothed, offset_limited=int(limited.sum()),
                      offset_min_height=float(heights.min()),
                      offset_limited_u=[float(gu[rows[0]]), float(gu[rows[-1]])] if rows.size else None)
    return tri
